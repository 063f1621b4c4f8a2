"""Build the linux-x64 extension zip for this Python, install it like *Install from
Disk* into this venv's bpy, drive it.

Run in the default venv (Python 3.13, bpy 5.x) this builds and drives the cp313 zip
(Blender 5.1-5.3); run in ``.venv-bpy-4.5.18`` (``./scripts/test --bpy 4.5.18``) the
cp311 zip (Blender 4.5 LTS and 5.0), with Blender 4.5's numpy 1.26.

One module-scoped fixture runs, each in its own process:

1. ``scripts/build_extension.py --platform linux-x64 --python 3.X`` (downloads the
   wheels from PyPI into a temporary cache, or into ``$FOCALGRID_WHEELS_DIR`` when
   set, builds with ``blender_ext.py build --split-platforms`` and validates the zip);
2. ``python -S scripts/check_extension_install.py <zip>``: a fresh
   ``BLENDER_USER_RESOURCES``, only Blender's own packages on ``sys.path`` (so a
   missing wheel cannot hide behind the dev venv), network connections blocked, install
   + enable, generate (twice), render_verify at 480×270 / 16 samples, calibrate_image,
   export, disable, uninstall.

The tests below assert on the JSON summary the checker prints. render_verify and
export are skipped only while the *repository* itself still lacks the calibrator or
the fabrication code (the installed copy must then report the same reason).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import pytest

pytestmark = [pytest.mark.blender, pytest.mark.slow, pytest.mark.install]

ROOT = Path(__file__).resolve().parents[2]
PLATFORM = "linux-x64"
PYTHON = f"{sys.version_info[0]}.{sys.version_info[1]}"
#: The Blender range each Python's zip declares (scripts/build_extension.py PYTHONS).
RANGES = {
    "3.11": ("4.5.0", "5.1.0", "blender4.5-5.0"),
    "3.13": ("5.1.0", "5.4.0", "blender5.1-5.3"),
}
MAX_ZIP_MB = 350.0
FRAME = "480x270"
SAMPLES = 16  # 8 works too, but seed 0 then lands at 1.95 σ: too near the edge


def _run(cmd: list[str], *, timeout: float) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        cmd, capture_output=True, text=True, timeout=timeout, check=False, cwd=ROOT
    )
    # Shown by pytest when a test fails.
    print(f"$ {' '.join(cmd)}\n--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}")
    return proc


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict:
    """Build the linux-x64 zip; return the build script's JSON entry for it."""
    tmp = tmp_path_factory.mktemp("extension")
    wheels = Path(os.environ.get("FOCALGRID_WHEELS_DIR") or tmp / "wheels")
    proc = _run(
        [
            sys.executable,
            str(ROOT / "scripts" / "build_extension.py"),
            *("--platform", PLATFORM, "--python", PYTHON, "--out", str(tmp / "dist")),
            *("--build-dir", str(tmp / "build"), "--wheels-dir", str(wheels)),
            "--json",
        ],
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    info = json.loads(proc.stdout.strip().splitlines()[-1])[PLATFORM][PYTHON]
    info["log"] = proc.stdout
    return info


@pytest.fixture(scope="module")
def checked(built, tmp_path_factory) -> dict:
    """Run the install checker on the zip; return its JSON summary."""
    work = tmp_path_factory.mktemp("install") / "work"
    proc = _run(
        [
            sys.executable,
            "-S",
            str(ROOT / "scripts" / "check_extension_install.py"),
            built["zip"],
            *("--work-dir", str(work), "--frame", FRAME, "--samples", str(SAMPLES)),
            *("--site-packages", sysconfig.get_paths()["purelib"]),
        ],
        timeout=600,
    )
    lines = proc.stdout.strip().splitlines()
    assert lines, proc.stderr[-4000:]
    summary = json.loads(lines[-1])
    summary["returncode"] = proc.returncode
    summary["stderr"] = proc.stderr
    return summary


def _step(summary: dict, name: str) -> dict:
    step = summary["steps"].get(name)
    assert step is not None, f"step {name} did not run: {summary['stderr'][-3000:]}"
    assert step["ok"], f"{name}: {step.get('error')}\n{summary['stderr'][-3000:]}"
    return step


def test_zip_is_built_validated_and_small(built):
    zip_path = Path(built["zip"])
    vmin, vmax, label = RANGES[PYTHON]
    tag = "cp" + PYTHON.replace(".", "")
    assert zip_path.name == f"focalgrid-0.1.0-{label}-{tag}-linux_x64.zip"
    size_mb = zip_path.stat().st_size / 1e6
    assert size_mb < MAX_ZIP_MB
    assert "blender_ext validate" in built["log"]
    with zipfile.ZipFile(zip_path) as zf:
        manifest = tomllib.loads(zf.read("blender_manifest.toml").decode())
        names = zf.namelist()
    assert manifest["platforms"] == [PLATFORM]
    assert manifest["blender_version_min"] == vmin
    assert manifest["blender_version_max"] == vmax
    import bpy

    # this venv's Blender is inside the zip's range (max is exclusive)
    here = tuple(bpy.app.version)
    assert tuple(map(int, vmin.split("."))) <= here < tuple(map(int, vmax.split(".")))
    wheels = [Path(w).name for w in manifest["wheels"]]
    assert all(f"wheels/{w}" in names for w in wheels)
    dists = {w.split("-")[0].lower() for w in wheels}
    assert {
        "opencv_python_headless",
        "build123d",
        "cadquery_ocp_novtk",
        "scipy",
    } <= dists
    assert not dists & {"numpy", "requests", "urllib3", "certifi", "bpy"}
    # Every binary wheel is for linux x86_64 (the platform tag is the last field)
    # and this Python (cpXY, or an abi3 wheel built for an older one).
    for w in wheels:
        pytag, abi, plat = w[: -len(".whl")].split("-")[-3:]
        assert plat == "any" or ("linux" in plat and "x86_64" in plat), w
        assert {"py3", tag} & set(pytag.split(".")) or abi == "abi3", w
    # the wheels are exactly the committed list's (less Windows' colorama)
    listed = set()
    for line in (ROOT / "requirements" / f"{tag}.txt").read_text().splitlines():
        pin, _, marker = line.split("#")[0].partition(";")
        if pin.strip() and 'sys_platform == "win32"' not in marker:
            listed.add(pin.split("==")[0].strip().lower().replace("-", "_"))
    assert {w.split("-")[0].lower() for w in wheels} == listed


def test_installs_and_enables_like_install_from_disk(checked):
    _step(checked, "import_bpy")
    install = _step(checked, "install")
    assert {
        "__init__.py",
        "blender_manifest.toml",
        "addon",
        "calib",
        "cad",
        "cli",
    } <= set(install["package_entries"])
    assert install["site_packages_entries"] > 0
    enabled = _step(checked, "enabled")
    assert "/extensions/user_default/focalgrid/" in enabled["module_file"]
    for op in (
        "generate_rig",
        "render_verify",
        "export_fabrication",
        "calibrate_image",
        "import_camera",
    ):
        assert f"focalgrid.{op}" in enabled["operators"]


def test_bundled_wheels_are_what_gets_imported(checked):
    origins = _step(checked, "bundled_imports")["origins"]
    for module in ("cv2", "build123d", "scipy", "OCP", "matplotlib"):
        assert "/extensions/.local/lib/" in origins[module], origins


def test_generate_builds_the_rig_and_poses_the_camera(checked):
    gen = _step(checked, "generate")
    assert gen["strokes"] >= 2 * 2
    assert all(v > 0 for v in gen["plate_m"])


def test_generate_again_leaves_no_leftovers(checked):
    _step(checked, "generate_again")


def test_render_verify_recovers_the_focal_length(checked):
    assert not checked.get("calibrator_missing"), checked.get("calibrator_missing")
    result = _step(checked, "render_verify")
    lo, hi = result["ci_px"]
    assert lo <= result["f_true_px"] <= hi
    assert result["inside"]
    # The same render through calibrate_image (the photo path of the panel).
    photo = _step(checked, "calibrate_image")
    assert abs(photo["f_px"] - result["f_true_px"]) < 0.05 * result["f_true_px"]


def test_export_writes_the_fabrication_files(checked):
    assert not checked.get("fabrication_missing"), checked.get("fabrication_missing")
    files = _step(checked, "export")["files"]
    assert files


def test_blender_command_line_runs_the_installed_cli(checked, tmp_path):
    """``blender -c focalgrid verify ...`` / ``... calibrate ...``: the command the
    installed extension registered (bpy.utils.register_cli_command), called as
    Blender calls it; same output and exit status as ``focalgrid``."""
    step = _step(checked, "cli_command")
    result = step["verify_result"]
    assert step["verify_exit"] == (0 if result["inside"] else 1)
    for line in ("true f", "recovered f", "95 % CI", "verdict"):
        assert line in step["verify_text"]
    lo, hi = result["ci_px"]
    assert lo < result["focal_length_px"] < hi
    assert step["calibrate_exit"] == 0 and step["bad_input_exit"] == 2
    # the same calibrate with this checkout's `focalgrid`: the same numbers
    proc = _run(
        [
            sys.executable,
            *("-m", "focalgrid.cli", "calibrate", step["render"]),
            *("--principal-point", step["principal_point"], "--json"),
        ],
        timeout=300,
    )
    assert proc.returncode == 0
    mine = json.loads(proc.stdout[proc.stdout.index("{") :])
    assert mine["focal_length_px"] == step["calibrate_f_px"]
    assert mine["ci_px"] == step["calibrate_json"]["ci_px"]


def test_nothing_goes_online(checked):
    """The checker fails every network connection; none may have been tried."""
    assert checked["network_attempts"] == []


def test_disables_and_uninstalls_cleanly(checked):
    _step(checked, "disable")
    _step(checked, "uninstall")
    assert checked["ok"] and checked["returncode"] == 0
