#!/usr/bin/env python3
"""Rewrite the committed requirement lists from pyproject.toml's pins.

For each Python Blender runs (``build_extension.PYTHONS``: 3.11, 3.13) pip's resolver
(``pip install --dry-run --report --only-binary=:all: --python-version 3.X
--platform manylinux...``) resolves

- ``requirements/cpXY.txt``: the closure of opencv-python-headless, build123d, scipy
  and matplotlib (what the extension zips bundle), and
- ``requirements/dev-cpXY.txt``: what a ``.venv-bpy-VERSION`` needs besides (the
  ``[dev]`` tools and tqdm),

less numpy and everything else Blender ships (``BLENDER_SHIPPED``). pip resolves
numpy>=2 for opencv-python-headless 5.1 and build123d 0.13 on 3.11 too; numpy is left
out, and Blender 4.5/5.0's numpy 1.26 is what they get (see docs/extension.md).
IPython's platform-dependent dependencies get markers (pexpect, ptyprocess off
Windows; colorama on Windows).

Then run ``./scripts/setup --bpy 4.5.18`` and the tests (``./scripts/test --bpy
4.5.18``, ``./scripts/test``): the lists are committed only when they pass.

Usage::

    python scripts/lock_requirements.py [--python 3.11|3.13|all] [--check]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import build_extension as be

#: Requirements only a test venv needs (pyproject.toml's [dev] and the study's tqdm).
DEV_EXTRA = ("tqdm",)
#: name -> marker for the distributions that are platform-dependent.
MARKERS = {
    "pexpect": 'sys_platform != "win32"',
    "ptyprocess": 'sys_platform != "win32"',
    "colorama": 'sys_platform == "win32"',
}
#: Resolved on Linux only; added for Windows with its marker.
WINDOWS_ONLY = ("colorama>=0.4.4",)


def _resolve(python: be.PythonTarget, requirements: list[str], tmp: Path) -> dict:
    spec = be.PLATFORMS[be.Platform.LINUX_X64]
    report = tmp / f"report-{python.tag}-{len(requirements)}.json"
    cmd = [
        sys.executable, "-m", "pip", "install", "--dry-run", "--ignore-installed",
        "--quiet", "--disable-pip-version-check", "--report", str(report),
        *be._pip_platform_args(spec, python), *requirements,
    ]  # fmt: skip
    subprocess.run(cmd, check=True)
    items = json.loads(report.read_text())["install"]
    return {
        be.canonical_name(i["metadata"]["name"]): i["metadata"]["version"]
        for i in items
    }


def _header(text: str) -> str:
    return "".join(f"# {line}".rstrip() + "\n" for line in text.strip().splitlines())


def lists_for(python: be.PythonTarget, tmp: Path) -> tuple[str, str]:
    """The texts of requirements/cpXY.txt and dev-cpXY.txt for ``python``."""
    project = tomllib.loads((be.REPO_ROOT / "pyproject.toml").read_text())["project"]
    runtime = be.requirements_from_pyproject(be.REPO_ROOT / "pyproject.toml")
    deps = {be.canonical_name(d.split(">")[0].split("<")[0].split("=")[0]): d
            for d in project["dependencies"]}  # fmt: skip
    dev = [*project["optional-dependencies"]["dev"], *(deps[n] for n in DEV_EXTRA)]
    rt = _resolve(python, [*runtime, "pexpect>4.6"], tmp)
    full = _resolve(python, [*runtime, "pexpect>4.6", *dev], tmp)
    win = _resolve(python, list(WINDOWS_ONLY), tmp)
    for name in be.BLENDER_SHIPPED:
        rt.pop(name, None)
        full.pop(name, None)
    rt["colorama"] = win["colorama"]

    def line(name: str, version: str) -> str:
        marker = MARKERS.get(name)
        return f"{name}=={version}" + (f" ; {marker}" if marker else "")

    blender = "Blender " + python.label.removeprefix("blender")
    head = _header(
        f"What the focalgrid extension bundles for Python {python.version} "
        f"({blender}; the oldest numpy they ship: {python.numpy}).\n"
        "Exact pins of the closure of opencv-python-headless, build123d, scipy and "
        "matplotlib\n(pyproject.toml's pins), less what Blender ships (numpy, "
        "requests, ...:\nBLENDER_SHIPPED in scripts/build_extension.py). Installed "
        "with pip --no-deps, both\ninto the extension zips (scripts/build_extension.py "
        f"--python {python.version}) and into\n.venv-bpy-VERSION (scripts/setup --bpy "
        "VERSION): pip's resolver cannot put\nopencv-python-headless 5.1 and build123d "
        "0.13 (they declare numpy>=2) beside Blender\n4.5/5.0's numpy 1.26, on which "
        "they import and pass the tests.\nWritten by scripts/lock_requirements.py; "
        "see docs/extension.md."
    )
    dev_head = _header(
        f"Besides requirements/{python.tag}.txt, what a .venv-bpy-VERSION for Python "
        f"{python.version} needs to run\nthe tests: pyproject.toml's [dev] tools and "
        "tqdm (the study's progress bars), exact\npins, installed with pip --no-deps. "
        "Not bundled in the extension.\nWritten by scripts/lock_requirements.py."
    )
    runtime_text = head + "".join(line(n, v) + "\n" for n, v in sorted(rt.items()))
    dev_pins = sorted((n, v) for n, v in full.items() if n not in rt)
    dev_text = dev_head + "".join(line(n, v) + "\n" for n, v in dev_pins)
    return runtime_text, dev_text


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status (1: --check found a stale list)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--python", default="all", choices=[*be.PYTHONS, "all"])
    parser.add_argument(
        "--check", action="store_true", help="only report lists that would change"
    )
    args = parser.parse_args(argv)
    pythons = be.PYTHONS.values() if args.python == "all" else [be.PYTHONS[args.python]]
    stale = []
    with tempfile.TemporaryDirectory() as tmp:
        for python in pythons:
            texts = lists_for(python, Path(tmp))
            paths = (python.requirements, be.REQUIREMENTS_DIR / f"dev-{python.tag}.txt")
            for path, text in zip(paths, texts, strict=True):
                old = path.read_text() if path.is_file() else ""
                old_pins = [x for x in old.splitlines() if x and not x.startswith("#")]
                new_pins = [x for x in text.splitlines() if x and not x.startswith("#")]
                if old_pins != new_pins:
                    stale.append(path.name)
                if text != old and not args.check:
                    path.write_text(text)
                print(f"{path.name}: {'changed' if old_pins != new_pins else 'same'}")
    return 1 if (args.check and stale) else 0


if __name__ == "__main__":
    sys.exit(main())
