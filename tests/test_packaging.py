"""The wheel holds the whole product: pyproject.toml lists every package of the
tree, and a wheel built from it, installed (not editable) into a fresh venv,
imports every module and runs ``focalgrid --help``.

The fresh venv sees the project venv's third-party packages (numpy, OpenCV,
build123d, bpy) through a path entry, so that nothing is downloaded: the test is
of the wheel's contents, not of the resolver. A path entry is not a site dir, so
the project venv's editable finder for ``focalgrid`` is not loaded: ``focalgrid``
comes from the wheel alone.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import textwrap
import tomllib
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The product's code folders (the repository root is the package ``focalgrid``).
CODE = ("addon", "cad", "calib", "cli", "study")


def tree_packages() -> set[str]:
    found = {"focalgrid"}
    for top in CODE:
        for init in (ROOT / top).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT).parts
            found.add(".".join(["focalgrid", *rel]))
    return found


def tree_modules() -> set[str]:
    out = set()
    for top in CODE:
        for p in (ROOT / top).rglob("*.py"):
            if "__pycache__" in p.parts:
                continue
            parts = list(p.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out.add(".".join(["focalgrid", *parts]))
    return out


def test_pyproject_lists_every_package():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())
    listed = set(conf["tool"]["setuptools"]["packages"])
    assert listed == tree_packages()


@pytest.mark.slow
def test_the_wheel_installs_and_imports_every_module(tmp_path):
    # built from a copy of the project's files (setuptools writes build/ beside
    # the sources; the checkout stays as it is)
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE", "__init__.py"):
        shutil.copy(ROOT / name, src / name)
    for top in CODE:
        shutil.copytree(
            ROOT / top, src / top, ignore=shutil.ignore_patterns("__pycache__")
        )
    wheels = tmp_path / "wheels"
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", wheels, src],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    (wheel,) = wheels.glob("focalgrid-*.whl")
    env = tmp_path / "venv"
    venv.create(env, with_pip=False)
    py = env / "bin" / "python"
    site = Path(
        subprocess.run(
            [py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    # the project venv's packages, after the fresh venv's own
    (site / "project_packages.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    r = subprocess.run(
        [
            *(sys.executable, "-m", "pip", "--python", py, "install"),
            *("--no-deps", "--no-index", "-q", wheel),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    code = textwrap.dedent(
        """
        import importlib, json, pkgutil, sys
        import focalgrid
        names = []
        for m in pkgutil.walk_packages(focalgrid.__path__, "focalgrid."):
            if m.name.endswith(".__main__"):  # runs the command line
                names.append(m.name)
                continue
            importlib.import_module(m.name)
            names.append(m.name)
        print(json.dumps({"file": focalgrid.__file__, "modules": names}))
        """
    )
    r = subprocess.run(
        [py, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=600
    )
    assert r.returncode == 0, r.stderr
    import json

    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert str(site) in out["file"], out["file"]  # the wheel's, not the checkout
    missing = tree_modules() - {"focalgrid"} - set(out["modules"])
    assert not missing, f"not in the wheel: {sorted(missing)}"
    cli = env / "bin" / "focalgrid"
    r = subprocess.run(
        [cli, "--help"], capture_output=True, text=True, cwd=tmp_path, timeout=300
    )
    assert r.returncode == 0, r.stderr
    assert "calibrate" in r.stdout and "fabricate" in r.stdout
