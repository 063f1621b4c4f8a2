"""The extension manifest and scripts/build_extension.py's pure parts (fast, no
network).

The full build + install + drive check is
tests/scripts/test_check_extension_install.py.
"""

from __future__ import annotations

import itertools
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
    assert m["blender_version_min"] == "4.5.0"  # Blender 4.5 LTS
    assert "blender_version_max" not in m  # set per zip, by its Python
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


@pytest.mark.parametrize(
    ("python", "vmin", "vmax", "label"),
    [
        ("3.11", "4.5.0", "5.1.0", "blender4.5-5.0"),
        ("3.13", "5.1.0", "5.4.0", "blender5.1-5.3"),
    ],
)
def test_each_python_declares_its_blender_range(python, vmin, vmax, label):
    """The cp311 zip is for Blender 4.5 LTS and 5.0, the cp313 one for 5.1-5.3: the
    generated manifest says so, and so does the zip's name."""
    target = build_extension.PYTHONS[python]
    text = MANIFEST.read_text()
    out = build_extension.generated_manifest(
        text, build_extension.Platform.LINUX_X64, [], target
    )
    original, generated = tomllib.loads(text), tomllib.loads(out)
    assert generated["blender_version_min"] == vmin
    assert generated["blender_version_max"] == vmax
    for key in ("platforms", "wheels", "blender_version_min", "blender_version_max"):
        original.pop(key, None)
        generated.pop(key)
    assert generated == original
    name = build_extension.zip_name(
        tomllib.loads(out), build_extension.Platform.MACOS_ARM64, target
    )
    assert name == f"focalgrid-0.1.0-{label}-{target.tag}-macos_arm64.zip"
    # a manifest that already sets a maximum, or starts above the Python's range
    with pytest.raises(build_extension.BuildError):
        build_extension.generated_manifest(
            text.replace(
                'blender_version_min = "4.5.0"', 'blender_version_min = "5.2.0"'
            ),
            build_extension.Platform.LINUX_X64,
            [],
            target,
        )
    with pytest.raises(build_extension.BuildError):
        build_extension.generated_manifest(
            text + '\nblender_version_max = "6.0.0"\n',
            build_extension.Platform.LINUX_X64,
            [],
            target,
        )


def test_python_ranges_meet_end_to_end():
    """Every Blender from the extension's minimum to the newest tested one has exactly
    one zip: the ranges follow each other without a gap or an overlap, and the last
    one ends where pyproject.toml's bpy range does."""
    targets = list(build_extension.PYTHONS.values())
    m = tomllib.loads(MANIFEST.read_text())
    assert targets[0].blender_min == m["blender_version_min"]
    for a, b in itertools.pairwise(targets):
        assert a.blender_max == b.blender_min
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    bpy_pin = next(d for d in deps["dependencies"] if d.startswith("bpy"))
    major, minor = targets[-1].blender_max.split(".")[:2]
    assert f"<{major}.{minor}" in bpy_pin


def test_requirements_come_from_pyproject():
    reqs = build_extension.requirements_from_pyproject(ROOT / "pyproject.toml")
    names = [
        build_extension.canonical_name(r.split(">")[0].split("=")[0]) for r in reqs
    ]
    assert names == ["opencv-python-headless", "build123d", "scipy", "matplotlib"]


@pytest.mark.parametrize("python", sorted(build_extension.PYTHONS))
def test_requirement_lists_meet_pyproject(python):
    """requirements/cpXY.txt: exact pins that meet pyproject.toml's, nothing that
    Blender ships (numpy above all)."""
    target = build_extension.PYTHONS[python]
    pins = build_extension.read_pins(target.requirements)
    names = {p.name for p in pins}
    assert {"opencv-python-headless", "build123d", "cadquery-ocp-novtk"} <= names
    assert not names & build_extension.BLENDER_SHIPPED
    reqs = build_extension.requirements_from_pyproject(ROOT / "pyproject.toml")
    assert build_extension.pin_problems(pins, reqs) == []
    # the check can fail: a pin below pyproject's range, a missing name
    bad = [p for p in pins if p.name != "build123d"]
    bad.append(build_extension.Pin("build123d", "0.7.0"))
    assert len(build_extension.pin_problems(bad, reqs)) == 1
    assert len(build_extension.pin_problems(bad[:-1], reqs)) == 1


def test_read_pins_refuses_what_is_not_an_exact_pin(tmp_path):
    good = tmp_path / "good.txt"
    good.write_text('# c\n\nA_b.c==1.0\ncolorama==0.4.6 ; sys_platform == "win32"\n')
    pins = build_extension.read_pins(good)
    assert pins == [
        build_extension.Pin("a-b-c", "1.0"),
        build_extension.Pin("colorama", "0.4.6", 'sys_platform == "win32"'),
    ]
    win = build_extension.marker_environment(
        build_extension.Platform.WINDOWS_X64, build_extension.PYTHONS["3.11"]
    )
    linux = build_extension.marker_environment(
        build_extension.Platform.LINUX_X64, build_extension.PYTHONS["3.11"]
    )
    assert pins[1].applies(win) and not pins[1].applies(linux)
    for text in ("x>=1.0\n", "x==1.0\nX==2.0\n", "x\n"):
        (tmp_path / "bad.txt").write_text(text)
        with pytest.raises(build_extension.BuildError):
            build_extension.read_pins(tmp_path / "bad.txt")


def test_closure_check_finds_what_is_missing():
    """A wheel set may need only itself and what Blender ships; numpy>=2 from a
    wheel outside NUMPY_DECLARED_NOT_NEEDED fails for Blender 4.5's numpy 1.26."""
    py311, py313 = build_extension.PYTHONS["3.11"], build_extension.PYTHONS["3.13"]
    env = build_extension.marker_environment(build_extension.Platform.LINUX_X64, py311)
    ok = {
        "build123d": {"version": "0.13.0", "requires_dist": ["numpy<3,>=2", "ezdxf"]},
        "ezdxf": {
            "version": "1.4.5",
            "requires_dist": [
                "numpy",
                "requests",
                'colorama; sys_platform == "win32"',
                'pytest; extra == "test"',
            ],
        },
    }
    problems, notes = build_extension.closure_problems(ok, env, py311)
    assert problems == [] and len(notes) == 1 and "build123d" in notes[0]
    assert build_extension.closure_problems(ok, env, py313) == ([], [])
    missing = {**ok, "x": {"version": "1", "requires_dist": ["notthere>=1"]}}
    assert len(build_extension.closure_problems(missing, env, py311)[0]) == 1
    old = {**ok, "y": {"version": "1", "requires_dist": ["ezdxf>=2"]}}
    assert len(build_extension.closure_problems(old, env, py311)[0]) == 1
    numpy2 = {**ok, "z": {"version": "1", "requires_dist": ["numpy>=2"]}}
    assert len(build_extension.closure_problems(numpy2, env, py311)[0]) == 1
    assert build_extension.closure_problems(numpy2, env, py313)[0] == []


def _requirement_names(dist, env) -> set[str]:
    from packaging.requirements import Requirement

    names = set()
    for text in dist.requires or []:
        req = Requirement(text)
        if req.marker is None or req.marker.evaluate(env):
            names.add(build_extension.canonical_name(req.name))
    return names


def test_blender_shipped_is_what_bpy_brings():
    """Never leave out a wheel that this Blender's own Python does not have: what
    the list's distributions (as installed here) need and the list leaves out must
    come with this venv's bpy (bpy 4.5 and 5.0 bring no attrs/cattrs, 5.1+ do;
    neither is needed)."""
    from importlib import metadata

    purelib = Path(sysconfig.get_paths()["purelib"])
    closure = check_install.blender_python_closure(purelib)
    assert "numpy" in closure and "bpy" in closure
    python = f"{sys.version_info[0]}.{sys.version_info[1]}"
    target = build_extension.PYTHONS[python]
    env = {"extra": "", "python_version": python}
    listed = {p.name for p in build_extension.read_pins(target.requirements)}
    needed = set()
    for name in sorted(listed):
        try:
            dist = metadata.distribution(name)
        except metadata.PackageNotFoundError:
            continue  # another platform's (colorama)
        needed |= _requirement_names(dist, env) - listed
    assert "numpy" in needed
    assert needed <= build_extension.BLENDER_SHIPPED
    assert needed <= closure, needed - closure


def test_zip_contains_the_package_and_nothing_else(tmp_path):
    """Build a wheel-less zip from a copy of the tree with junk in it, and list it."""
    src = tmp_path / "src"
    skip = {"wheels", "build", "dist", "renders", "out", "benchmarks"}
    shutil.copytree(
        ROOT,
        src,
        ignore=lambda d, names: (
            [
                n
                for n in names
                if Path(d) == ROOT
                and (n in skip or n.startswith(".venv") or n == ".git")
            ]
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
        "requirements/x.txt",
        ".venv-bpy-4.5.18/pyvenv.cfg",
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


def test_wheel_tag_check_per_python():
    """cp311 wheels load in Blender 4.5/5.0 only, cp313 ones in 5.1+ only; abi3 wheels
    built for an older Python load in both, those for a newer one in neither."""
    p = build_extension.Platform.LINUX_X64
    cp311 = "x-1-cp311-cp311-manylinux_2_28_x86_64.whl"
    cp313 = "x-1-cp313-cp313-manylinux_2_28_x86_64.whl"
    abi3 = "opencv_python_headless-5.1.0.95-cp37-abi3-manylinux_2_28_x86_64.whl"
    abi3_new = "x-1-cp312-abi3-manylinux_2_28_x86_64.whl"
    assert build_extension.wheel_tag_problems(p, [cp311, abi3], "3.11") == []
    assert build_extension.wheel_tag_problems(p, [cp313, abi3, abi3_new], "3.13") == []
    assert len(build_extension.wheel_tag_problems(p, [cp313, abi3_new], "3.11")) == 2
    assert len(build_extension.wheel_tag_problems(p, [cp311], "3.13")) == 1


@pytest.mark.slow
@pytest.mark.parametrize("python", ["3.11", "3.13"])
@pytest.mark.parametrize("platform", ["windows-x64", "macos-arm64"])
def test_other_platforms_resolve_to_usable_wheels(platform, python, tmp_path):
    """The zips not built in CI: every pin of the list has a loadable wheel there and
    the set is complete (network)."""
    p = build_extension.Platform(platform)
    target = build_extension.PYTHONS[python]
    wheels = build_extension.resolve_wheels(p, target, work_dir=tmp_path)
    names = {w.name for w in wheels}
    assert {"opencv-python-headless", "build123d", "cadquery-ocp-novtk"} <= names
    assert {"scipy", "matplotlib", "threejs-materials"} <= names
    assert not names & build_extension.BLENDER_SHIPPED
    filenames = [w.filename for w in wheels]
    assert build_extension.wheel_tag_problems(p, filenames, python) == []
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
