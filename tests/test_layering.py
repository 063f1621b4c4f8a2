"""The package's floors: each room uses only the rooms below it.

    calib  <  cad  <  study  <  addon  <  cli

``calib`` (the maths) uses only itself; ``cad`` (fabrication) uses ``calib``;
``study`` (the verification study) uses ``calib`` only and is handed its renderer;
``addon`` (Blender) uses ``calib``, ``cad`` and ``study`` (its renderer implements
the study's ``Renderer``); ``cli`` (the command line) is the top floor and may use
every room. A room may not exist (yet): it is skipped.

Every module of every room is parsed (AST, nothing is imported) and a room fails
if it reaches a room it may not use:

* by import: ``from ..addon import ids``, ``import focalgrid.cad``,
  ``from .. import cli``;
* by string: a module path (``"addon"``, ``".cad.command"``,
  ``import_module(pkg + ".addon.verify")``, ``"focalgrid.cli"``) or a path
  (``Path(__file__).parents[1] / "addon"``, ``"addon/verify.py"``) naming it;
* by attribute: ``package.addon``.

Docstrings are not looked at. One package identity, too: no module patches
``sys.modules`` or loads a file under a name of its own. And ``calib`` and ``cad``
import and work with ``bpy`` made unimportable.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Bottom to top.
ROOMS = ("calib", "cad", "study", "addon", "cli")

#: The rooms each room may use (itself included).
ALLOWED = {
    "calib": {"calib"},
    "cad": {"calib", "cad"},
    "addon": {"calib", "cad", "study", "addon"},
    "study": {"calib", "study"},  # the renderer is injected, never imported
    "cli": set(ROOMS),
}


def _modules(room: str) -> list[Path]:
    folder = ROOT / room
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.rglob("*.py") if "__pycache__" not in p.parts)


def _docstrings(tree: ast.AST) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        if isinstance(
            node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef
        ):
            body = node.body
            if (
                body
                and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)
            ):
                ids.add(id(body[0].value))
    return ids


def _string_patterns(room: str) -> list[re.Pattern]:
    r = re.escape(room)
    dot = r"\.(?!py$)"  # a module path goes on; a file name "cli.py" is not one
    return [
        re.compile(rf"^\.*{r}({dot}|$)"),  # "addon", ".addon", "..addon.verify"
        re.compile(rf"\.{r}{dot}"),  # ".cad.command", "pkg.addon.ids"
        re.compile(rf"(^|\.)focalgrid\.{r}({dot}|$)"),  # "focalgrid.cli"
        re.compile(rf"(^|[/\\]){r}([/\\]|$)"),  # "addon/verify.py", ".../cli"
    ]


def _import_targets(path: Path, tree: ast.AST):
    """(line, text, room or None) of every import in the module."""
    rel = path.relative_to(ROOT)
    package = list(rel.parts[:-1])  # e.g. ["calib"] for calib/x.py and calib/__init__
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "focalgrid":
                    yield node.lineno, f"import {alias.name}", (parts[1:] or [None])[0]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                parts = (node.module or "").split(".")
                if parts[0] != "focalgrid":
                    continue
                target = parts[1:]
            else:
                if node.level - 1 > len(package):
                    continue
                base = package[: len(package) - (node.level - 1)]
                target = base + (node.module.split(".") if node.module else [])
            text = f"from {'.' * node.level}{node.module or ''} import " + ", ".join(
                a.name for a in node.names
            )
            if target:
                yield node.lineno, text, target[0]
            else:  # from .. import addon
                for alias in node.names:
                    yield node.lineno, text, alias.name


def violations(room: str) -> list[str]:
    """Every way a module of ``room`` reaches a room it may not use."""
    out = []
    banned = [r for r in ROOMS if r not in ALLOWED[room]]
    patterns = {r: _string_patterns(r) for r in banned}
    for path in _modules(room):
        rel = path.relative_to(ROOT).as_posix()
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=rel)
        for line, text, target in _import_targets(path, tree):
            if target in banned:
                out.append(f"{rel}:{line}: imports {target} ({text})")
        docs = _docstrings(tree)
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Constant)
                and isinstance(node.value, str)
                and id(node) not in docs
            ):
                for r in banned:
                    if any(p.search(node.value) for p in patterns[r]):
                        out.append(f"{rel}:{node.lineno}: names {r} in {node.value!r}")
            elif isinstance(node, ast.Attribute) and node.attr in banned:
                out.append(f"{rel}:{node.lineno}: reaches {node.attr} (.{node.attr})")
    return out


@pytest.mark.parametrize("room", ROOMS)
def test_room_uses_only_the_rooms_below(room):
    assert _modules(room), f"no {room}/ in this tree"
    found = violations(room)
    may = ", ".join(sorted(ALLOWED[room], key=ROOMS.index))
    assert not found, f"{room}/ may use only {may}:\n" + "\n".join(found)


def test_the_checker_sees_every_kind_of_reach(tmp_path, monkeypatch):
    """A calib module that reaches up in every way is caught every time."""
    bad = tmp_path / "calib" / "bad.py"
    bad.parent.mkdir()
    bad.write_text(
        textwrap.dedent(
            '''
            """Docstrings may say addon/verify.py and focalgrid.cli freely."""
            import importlib
            from pathlib import Path
            import focalgrid.cad
            from ..addon import ids
            from .. import cli
            from focalgrid.study import run_study
            m = importlib.import_module(".cad.command", "focalgrid")
            n = importlib.import_module(__package__ + ".addon.verify")
            p = Path(__file__).resolve().parents[1] / "addon" / "verify.py"
            q = "addon/study.py"
            r = package.cli
            ok = ("calib", ".calib.design", "the add-on", "focalgrid.study/1", "cli.py")
            '''
        )
    )
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    found = violations("calib")
    lines = sorted({int(v.split(":")[1]) for v in found})
    assert lines == [5, 6, 7, 8, 9, 10, 11, 12, 13], found
    assert violations("cad") == []  # no cad/ here


def test_one_package_identity():
    """Nothing patches ``sys.modules`` or loads a file under a made-up name."""
    found = []
    for room in ROOMS:
        for path in _modules(room):
            rel = path.relative_to(ROOT).as_posix()
            tree = ast.parse(path.read_text(encoding="utf-8"))
            for node in ast.walk(tree):
                if isinstance(node, ast.Attribute) and node.attr in (
                    "spec_from_file_location",
                    "module_from_spec",
                ):
                    found.append(f"{rel}:{node.lineno}: {node.attr}")
                targets = []
                if isinstance(node, ast.Assign):
                    targets = node.targets
                elif isinstance(node, ast.AugAssign | ast.AnnAssign):
                    targets = [node.target]
                for t in targets:
                    if (
                        isinstance(t, ast.Subscript)
                        and isinstance(t.value, ast.Attribute)
                        and t.value.attr == "modules"
                    ):
                        found.append(f"{rel}:{node.lineno}: assigns sys.modules[...]")
    assert not found, "\n".join(found)


def test_calib_and_cad_import_without_bpy():
    """calib/ and cad/ import and work without Blender (bpy made unimportable), and
    the command line's parser needs neither bpy nor the add-on."""
    code = textwrap.dedent(
        """
        import importlib, pkgutil, sys
        sys.modules["bpy"] = None        # `import bpy` now raises ImportError
        sys.modules["mathutils"] = None
        import focalgrid.calib, focalgrid.cad
        names = []
        for pkg in (focalgrid.calib, focalgrid.cad):
            for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
                importlib.import_module(m.name)
                names.append(m.name)
        from focalgrid.calib.pattern.design import (
            DesignParams,
            default_camera,
            design_pattern,
        )
        design_pattern(DesignParams(camera=default_camera()[0]))
        assert not any(k.startswith("focalgrid.addon") for k in sys.modules), "addon"
        assert not any(k.startswith("focalgrid.cli") for k in sys.modules), "cli"
        from focalgrid.cli import build_parser
        build_parser()
        assert not any(k.startswith("focalgrid.addon") for k in sys.modules), "addon"
        print(len(names))
        """
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr
    assert int(r.stdout.strip()) >= 5
