"""The house inside the floors: ``calib``'s rooms and their doors, no import
circles, no reaches for another module's private names, no long functions, and
tests that mirror the tree.

``calib`` is split into rooms (sub-packages), bottom to top::

    core  <  camera  <  grid  <  checkerboard, estimate  <  pattern  <  synth

and the stages at its top (``pipeline``, ``photo``, ``video``, ``overlay``,
``clip``), which may use every room. A room uses only the rooms
:data:`CALIB_ALLOWED` lists. Every room's ``__init__`` is its door: product code
outside a room imports only what the door exports (``from ..calib.grid import
RidgeLine``), never a module behind it (``from ..calib.grid.lines import
RidgeLine``); tests may reach a room's inside.

Every product module ``<room>/<path>/<module>.py`` has its tests in
``tests/<room>/<path>/test_<module>.py`` or, split by aspect, in
``tests/<room>/<path>/test_<module>_<aspect>.py`` (a package's ``__init__`` and
the modules in :data:`NO_TEST_FILE` aside).

Everything is read from the source (AST); nothing is imported.
"""

from __future__ import annotations

import ast
import textwrap
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The product's packages (the repository root is the package ``focalgrid``).
PRODUCT = ("calib", "cad", "study", "addon", "cli")

#: calib's rooms, bottom to top, and the rooms each may use (itself included).
CALIB_ROOMS = ("core", "camera", "grid", "checkerboard", "estimate", "pattern", "synth")
CALIB_ALLOWED = {
    "core": {"core"},
    "camera": {"core", "camera"},
    "grid": {"core", "grid"},
    "checkerboard": {"core", "camera", "grid", "checkerboard"},
    "estimate": {"core", "camera", "grid", "estimate"},
    "pattern": {"core", "camera", "grid", "estimate", "pattern"},
    "synth": {"core", "camera", "grid", "estimate", "pattern", "synth"},
}
#: calib's top stages (modules directly in calib/): they may use every room.
CALIB_STAGES = ("pipeline", "colour", "photo", "video", "overlay", "clip")

#: A function this long or longer (docstring not counted) is to be split into
#: named steps.
MAX_FUNCTION_LINES = 100

#: Product modules without a test file of their own, and why.
NO_TEST_FILE = {
    # ``python -m focalgrid.cli``: two lines calling cli.main, which every CLI
    # test runs (tests/clirun.py runs it this way)
    "cli/__main__.py": "runs cli.main",
}


def product_modules(root: Path = ROOT) -> list[Path]:
    files = [root / "__init__.py"] if (root / "__init__.py").exists() else []
    for pkg in PRODUCT:
        if (root / pkg).is_dir():
            files += sorted(
                p for p in (root / pkg).rglob("*.py") if "__pycache__" not in p.parts
            )
    return files


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(["focalgrid", *parts])


def _package_of(path: Path, root: Path) -> list[str]:
    name = module_name(path, root).split(".")
    return name if path.name == "__init__.py" else name[:-1]


def imports(path: Path, root: Path = ROOT):
    """(line, absolute module imported, names) of every import of a module; for
    ``from X import a, b`` the module is X (its names are given too)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    pkg = _package_of(path, root)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "focalgrid":
                    yield node.lineno, alias.name, []
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] == "focalgrid":
                yield node.lineno, mod, [a.name for a in node.names]


def _is_module(name: str, root: Path) -> bool:
    rel = Path(*name.split(".")[1:])
    return (root / rel).with_suffix(".py").is_file() or (
        root / rel / "__init__.py"
    ).is_file()


def calib_room(module: str) -> str | None:
    """The calib room of a module name (``focalgrid.calib.grid.lines`` -> grid),
    "stage" for calib's top modules and calib itself, None outside calib."""
    parts = module.split(".")
    if parts[:2] != ["focalgrid", "calib"]:
        return None
    return parts[2] if len(parts) > 2 and parts[2] in CALIB_ROOMS else "stage"


def room_violations(root: Path = ROOT) -> list[str]:
    out = []
    for path in product_modules(root):
        me = module_name(path, root)
        mine = calib_room(me)
        rel = path.relative_to(root).as_posix()
        for line, mod, names in imports(path, root):
            target = calib_room(mod)
            if target is None:
                continue
            # "from ..calib import grid": the module named, not its package
            if target == "stage" and mod == "focalgrid.calib":
                rooms = [n for n in names if n in CALIB_ROOMS]
                if rooms and mine not in (None, "stage"):
                    target = rooms[0]
            if mine not in (None, "stage") and target not in CALIB_ALLOWED[mine]:
                out.append(f"{rel}:{line}: the {mine} room uses {target} ({mod})")
            if target in CALIB_ROOMS and target != mine:
                depth = len(mod.split("."))
                if depth > 3:
                    out.append(f"{rel}:{line}: reaches past the {target} door ({mod})")
    return out


def private_imports(root: Path = ROOT) -> list[str]:
    out = []
    for path in product_modules(root):
        rel = path.relative_to(root).as_posix()
        for line, mod, names in imports(path, root):
            bad = [n for n in names if n.startswith("_") and not n.startswith("__")]
            if bad:
                out.append(f"{rel}:{line}: {', '.join(bad)} from {mod}")
    return out


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Module -> the product modules it imports (at any depth of the code: a
    circle closed inside a function is a circle too)."""
    graph: dict[str, set[str]] = defaultdict(set)
    for path in product_modules(root):
        me = module_name(path, root)
        graph[me]
        for _, mod, names in imports(path, root):
            for n in names:
                if _is_module(f"{mod}.{n}", root):
                    graph[me].add(f"{mod}.{n}")
            if _is_module(mod, root) and mod != me:
                graph[me].add(mod)
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The graph's strongly connected components of more than one module
    (Tarjan), each sorted. A package's ``__init__`` importing its own modules is
    not a circle unless a module of it imports the package back."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _without_packages(graph: dict[str, set[str]], root: Path) -> dict[str, set[str]]:
    """The edges from a package to its own modules, and from a module to its own
    package's door when the door only re-exports, are how Python loads a package,
    not a design circle: a module importing its package (``from . import x``
    resolves ``x`` as a sibling module, recorded as such) is kept."""
    out = {}
    for v, ws in graph.items():
        out[v] = {w for w in ws if not w.startswith(v + ".")}
    return out


def long_functions(root: Path = ROOT) -> list[str]:
    out = []
    for path in product_modules(root):
        rel = path.relative_to(root).as_posix()
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            size = node.end_lineno - node.lineno + 1
            first = node.body[0]
            if (
                isinstance(first, ast.Expr)
                and isinstance(first.value, ast.Constant)
                and isinstance(first.value.value, str)
            ):
                size -= first.end_lineno - first.lineno + 1
            if size >= MAX_FUNCTION_LINES:
                out.append(f"{rel}:{node.lineno} {node.name}: {size} lines")
    return out


def mirrored_test_file(path: Path, root: Path = ROOT) -> Path:
    """Where the tests of a product module go: ``tests/<its folder>/test_<name>.py``."""
    rel = path.relative_to(root)
    return root / "tests" / rel.parent / f"test_{path.stem}.py"


def _tested_module(test_name: str, modules: set[str]) -> str | None:
    """The module a ``test_<name>.py`` tests: the longest of ``modules`` that
    ``<name>`` is or starts with followed by ``_<aspect>`` (so
    ``test_calibrate_views.py`` is ``calibrate_views``', not ``calibrate``')."""
    name = test_name.removeprefix("test_")
    hits = [m for m in modules if name == m or name.startswith(m + "_")]
    return max(hits, key=len) if hits else None


def modules_without_tests(root: Path = ROOT) -> list[str]:
    """The product modules with neither ``test_<module>.py`` nor a
    ``test_<module>_<aspect>.py`` of their own in the mirrored folder of
    ``root/tests``."""
    folders: dict[Path, set[str]] = defaultdict(set)
    for path in product_modules(root):
        rel = path.relative_to(root).as_posix()
        if path.name != "__init__.py" and rel not in NO_TEST_FILE:
            folders[path.parent].add(path.stem)
    out = []
    for folder, modules in sorted(folders.items()):
        tests = mirrored_test_file(folder / "x.py", root).parent
        tested = {
            _tested_module(t.stem, modules) for t in sorted(tests.glob("test_*.py"))
        }
        for m in sorted(modules - tested):
            want = mirrored_test_file(folder / f"{m}.py", root)
            rel = (folder / f"{m}.py").relative_to(root).as_posix()
            out.append(f"{rel}: no {want.relative_to(root).as_posix()}")
    return out


def test_calib_rooms_use_only_the_rooms_below_and_their_doors():
    assert all((ROOT / "calib" / r / "__init__.py").is_file() for r in CALIB_ROOMS)
    found = room_violations()
    assert not found, "\n".join(found)


def test_no_module_imports_another_modules_private_names():
    found = private_imports()
    assert not found, "\n".join(found)


def test_no_import_circles():
    found = circles(_without_packages(import_graph(), ROOT))
    assert not found, "\n".join(" <-> ".join(c) for c in found)


def test_no_function_of_a_hundred_lines():
    found = long_functions()
    assert not found, "split into named steps:\n" + "\n".join(found)


def test_every_module_has_its_test_file():
    found = modules_without_tests()
    assert not found, "tests mirror the tree:\n" + "\n".join(found)
    for rel in NO_TEST_FILE:
        assert (ROOT / rel).is_file(), f"{rel} is gone: drop it from NO_TEST_FILE"


@pytest.fixture
def tiny_house(tmp_path):
    """A product tree with every fault once."""

    def write(rel: str, text: str) -> None:
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text))

    write("__init__.py", "")
    write("calib/__init__.py", "")
    for room in CALIB_ROOMS:
        write(f"calib/{room}/__init__.py", "")
    write("calib/core/errors.py", "from ..grid import detection\n")  # core uses grid
    write("calib/grid/lines.py", "from ..core.errors import _Hidden\n")  # past a door
    write("cad/a.py", "from .b import x\n")
    write("cad/b.py", "from . import a\n")  # a circle
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES - 1))
    write("cli/long.py", f'def f():\n    """doc"""\n{body}\n')
    write("cli/__main__.py", "")  # exempt (NO_TEST_FILE)
    write("cad/c.py", "")
    write("cad/c_d.py", "")
    # tests: errors' own file, lines' by aspect, a's; b's in the wrong folder and
    # under a name that only starts like it; c_d's, which is not c's; none for
    # cli/long.py
    for rel in (
        "calib/core/test_errors.py",
        "calib/grid/test_lines_coarse.py",
        "cad/test_a.py",
        "test_b.py",
        "cad/test_bb.py",
        "cad/test_c_d_aspect.py",
    ):
        write(f"tests/{rel}", "")
    return tmp_path


def test_the_checks_see_each_fault(tiny_house):
    rooms = room_violations(tiny_house)
    assert any("the core room uses grid" in v for v in rooms), rooms
    assert any("reaches past the core door" in v for v in rooms), rooms
    assert private_imports(tiny_house) == [
        "calib/grid/lines.py:1: _Hidden from focalgrid.calib.core.errors"
    ]
    found = circles(_without_packages(import_graph(tiny_house), tiny_house))
    assert found == [["focalgrid.cad.a", "focalgrid.cad.b"]], found
    assert long_functions(tiny_house) == [
        f"cli/long.py:1 f: {MAX_FUNCTION_LINES} lines"
    ]
    assert modules_without_tests(tiny_house) == [
        "cad/b.py: no tests/cad/test_b.py",
        "cad/c.py: no tests/cad/test_c.py",
        "cli/long.py: no tests/cli/test_long.py",
    ]
