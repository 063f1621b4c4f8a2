"""The extension manifest and scripts/build_extension.py's pure parts (fast, no
network).

The full build + install + drive check is
tests/scripts/test_check_extension_install.py.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import build_extension  # scripts/ is on pytest's pythonpath
import check_extension_install as check_install
import pytest

ROOT = Path(__file__).resolve().parents[2]
MANIFEST = ROOT / "blender_manifest.toml"


def test_manifest_declares_what_the_issue_asks():
    m = tomllib.loads(MANIFEST.read_text())
    assert m["schema_version"] == "1.0.0"
    assert m["id"] == "focalgrid"
    assert m["type"] == "add-on"
    assert m["blender_version_min"] == "5.1.0"
    assert m["license"] == ["SPDX:GPL-3.0-or-later"]
    assert m["permissions"]["files"].strip()
    assert set(m["platforms"]) == {str(p) for p in build_extension.Platform}
    assert "wheels" not in m  # added by the build only
    assert "paths" not in m["build"]
    assert m["build"]["paths_exclude_pattern"]
    # The version is the package's.
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert m["version"] == pyproject["project"]["version"]
    assert "GNU GENERAL PUBLIC LICENSE" in (ROOT / "LICENSE").read_text()[:200]


def test_committed_manifest_validates_with_blender_ext():
    blender_ext = build_extension.find_blender_ext()
    proc = subprocess.run(
        [sys.executable, str(blender_ext), "validate", str(ROOT)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_generated_manifest_sets_platform_and_wheels():
    text = MANIFEST.read_text()
    wheels = [
        "./wheels/a-1.0-py3-none-any.whl",
        "./wheels/b-2-cp313-cp313-win_amd64.whl",
    ]
    out = build_extension.generated_manifest(
        text, build_extension.Platform.WINDOWS_X64, wheels
    )
    original, generated = tomllib.loads(text), tomllib.loads(out)
    assert generated["platforms"] == ["windows-x64"]
    assert generated["wheels"] == wheels
    for key in ("platforms", "wheels"):
        original.pop(key, None)
        generated.pop(key)
    assert generated == original
    with pytest.raises(build_extension.BuildError):
        build_extension.generated_manifest(out, build_extension.Platform.LINUX_X64, [])


def test_requirements_come_from_pyproject():
    reqs = build_extension.requirements_from_pyproject(ROOT / "pyproject.toml")
    names = [
        build_extension.canonical_name(r.split(">")[0].split("=")[0]) for r in reqs
    ]
    assert names == ["opencv-python-headless", "build123d", "scipy", "matplotlib"]


def test_blender_shipped_is_what_bpy_brings():
    """Never leave out a wheel that Blender's own Python does not have."""
    purelib = Path(sysconfig.get_paths()["purelib"])
    closure = check_install.blender_python_closure(purelib)
    assert "numpy" in closure and "bpy" in closure
    assert build_extension.BLENDER_SHIPPED <= closure


def test_zip_contains_the_package_and_nothing_else(tmp_path):
    """Build a wheel-less zip from a copy of the tree with junk in it, and list it."""
    src = tmp_path / "src"
    skip = {".git", ".venv", "wheels", "build", "dist", "renders", "out", "benchmarks"}
    shutil.copytree(
        ROOT,
        src,
        ignore=lambda d, names: (
            [n for n in names if Path(d) == ROOT and n in skip]
            + [n for n in names if n in {"__pycache__", ".pytest_cache", ".ruff_cache"}]
        ),
    )
    junk = [
        ".venv/pyvenv.cfg",
        ".git/HEAD",
        "wheels/linux-x64/junk-1.0-py3-none-any.whl",
        "wheels/junk-2.0-py3-none-any.whl",
        "addon/__pycache__/x.cpython-313.pyc",
        "focalgrid.egg-info/PKG-INFO",
        "renders/a.png",
        "dist/old.zip",
        "build/extension/x.py",
        "tests/test_x.py",
        "docs/x.md",
        "scripts/x.py",
        "benchmarks/x.py",
        "README.md",
        "NOTES.md",
        "focalgrid-0.0.1-linux_x64.zip",
        "addon/scene.blend1",
    ]
    for rel in junk:
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_text("junk")
    out = tmp_path / "out"
    out.mkdir()
    blender_ext = build_extension.find_blender_ext()
    proc = subprocess.run(
        [
            *(sys.executable, str(blender_ext), "build"),
            *("--source-dir", str(src), "--output-filepath", str(out / "fg.zip")),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    names = zipfile.ZipFile(out / "fg.zip").namelist()
    tops = {n.split("/", 1)[0] for n in names}
    assert {"__init__.py", "blender_manifest.toml", "LICENSE"} <= tops
    assert {"addon", "calib", "cad", "cli", "study"} <= tops
    allowed = {
        "__init__.py",
        "blender_manifest.toml",
        "LICENSE",
        "addon",
        "calib",
        "cad",
        "cli",
        "study",
    }
    assert tops <= allowed, tops - allowed
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    # Every .py of the package sub-trees is in.
    for sub in ("addon", "calib", "cad", "cli", "study"):
        for f in (ROOT / sub).rglob("*.py"):
            if "__pycache__" not in f.parts:
                assert f.relative_to(ROOT).as_posix() in names


@pytest.mark.parametrize(
    ("platform", "good", "bad"),
    [
        (
            "linux-x64",
            [
                "numpy-2.5.5-cp313-cp313-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl",
                "opencv_python_headless-5.1.0.95-cp37-abi3-manylinux_2_28_x86_64.whl",
                "lib3mf-2.5.0-py3-none-manylinux2014_x86_64.whl",
                "ptyprocess-0.7.0-py2.py3-none-any.whl",
            ],
            [
                "x-1-cp312-cp312-manylinux_2_28_x86_64.whl",
                "x-1-cp313-cp313-manylinux_2_28_aarch64.whl",
                "x-1-cp313-cp313-win_amd64.whl",
                "x-1-py2-none-any.whl",
            ],
        ),
        (
            "windows-x64",
            ["x-1-cp313-cp313-win_amd64.whl", "x-1-py3-none-any.whl"],
            ["x-1-cp313-cp313-win32.whl", "x-1-cp313-cp313-macosx_11_0_arm64.whl"],
        ),
        (
            "macos-arm64",
            [
                "x-1-cp313-cp313-macosx_11_0_arm64.whl",
                "fonttools-4.69.1-cp313-cp313-macosx_10_13_universal2.whl",
            ],
            ["x-1-cp313-cp313-macosx_10_13_x86_64.whl"],
        ),
    ],
)
def test_wheel_tag_check(platform, good, bad):
    p = build_extension.Platform(platform)
    assert build_extension.wheel_tag_problems(p, good) == []
    assert len(build_extension.wheel_tag_problems(p, bad)) == len(bad)


@pytest.mark.slow
@pytest.mark.parametrize("platform", ["windows-x64", "macos-arm64"])
def test_other_platforms_resolve_to_usable_wheels(platform, tmp_path):
    """The zips not built in CI: pip resolves a complete, loadable set (network)."""
    p = build_extension.Platform(platform)
    reqs = build_extension.requirements_from_pyproject(ROOT / "pyproject.toml")
    wheels = build_extension.resolve_wheels(p, reqs, work_dir=tmp_path)
    names = {w.name for w in wheels}
    assert {"opencv-python-headless", "build123d", "cadquery-ocp-novtk"} <= names
    assert {"scipy", "matplotlib", "threejs-materials"} <= names
    assert not names & build_extension.BLENDER_SHIPPED
    assert build_extension.wheel_tag_problems(p, [w.filename for w in wheels]) == []
    if p is build_extension.Platform.WINDOWS_X64:
        assert "colorama" in names and "pexpect" not in names
    else:
        assert "pexpect" in names and "colorama" not in names


def test_network_block_catches_downloads():
    """The install check's offline guard really stops (and records) a download."""
    code = (
        "import sys, urllib.request\n"
        f"sys.path.insert(0, {str(ROOT / 'scripts')!r})\n"
        "import check_extension_install as c\n"
        "attempts = []\n"
        "c.block_network(attempts)\n"
        "try:\n"
        "    urllib.request.urlopen('http://pypi.org/simple/', timeout=5)\n"
        "except OSError as exc:\n"
        "    print('blocked:', exc)\n"
        "print(len(attempts))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stderr
    assert "blocked:" in proc.stdout
    assert int(proc.stdout.strip().splitlines()[-1]) >= 1
