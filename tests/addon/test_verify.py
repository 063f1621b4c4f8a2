"""The headless verification: ``focalgrid verify`` (in process, and through the
Blender entry script cli/blender_entry.py under the bpy module), its core
``run_verification`` in process, and the render_verify / calibrate_image operators.

Each checks the recovered focal length against the truth of the rendered camera.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest
from scipy.stats import t as student_t

ROOT = Path(__file__).resolve().parents[2]
ENTRY = ROOT / "cli" / "blender_entry.py"

#: Small and quick: the whole file must stay within a minute or so.
SMALL = ["--resolution", "480x270", "--samples", "8"]


def _check_result(result: dict) -> None:
    """The recovered f is close to the truth and consistent with its interval.

    One render is one draw: a correct 95 % interval misses the truth 1 time in 20,
    so a single run is held to 3 σ (and the reported ``inside`` must agree with
    the interval); coverage itself is the verification study's business.
    """
    f_true = result["true_focal_length_px"]
    f, sd = result["focal_length_px"], result["std_px"]
    lo, hi = result["ci_px"]
    assert lo < f < hi and sd > 0
    assert result["ci_px"] == pytest.approx(result["ci95_px"])  # confidence 0.95
    # Student's t on the noise level's degrees of freedom (normal if none given)
    dof = result["calibration"].get("dof")
    z = student_t.ppf(0.975, dof) if dof is not None else 1.959964
    assert hi - lo == pytest.approx(2 * z * sd, rel=1e-3)
    assert result["inside"] == (lo <= f_true <= hi)
    assert abs(f - f_true) < 3 * sd, result["message"]
    assert abs(f - f_true) < 0.01 * f_true


# --- pure: argument handling ------------------------------------------------------


def test_script_argv_under_blender_and_python():
    from focalgrid.cli.blender_entry import script_argv

    assert script_argv(
        ["blender", "-b", "-P", "e.py", "--", "verify", "--lens", "35"]
    ) == [
        "verify",
        "--lens",
        "35",
    ]
    assert script_argv(["blender", "-b", "-P", "e.py"]) == []
    assert script_argv(["cli/blender_entry.py", "verify", "--lens", "50"]) == [
        "verify",
        "--lens",
        "50",
    ]


def test_cli_forwards_every_option():
    from focalgrid.cli import verify as cmd

    parser = argparse.ArgumentParser()
    cmd.add_arguments(parser)
    argv = [
        "--lens", "50", "--sensor-width", "24", "--resolution", "640x480",
        "--percentage", "50", "--shift-x", "0.1", "--shift-y", "-0.05",
        "--samples", "4", "--lines", "9", "--out", "x/y", "--engine", "CYCLES",
        "--seed", "3", "--json", "--no-light-box", "--alpha", "70", "--beta", "45",
        "--k1", "-0.15", "--k2", "0.03", "--lens-supersample", "3",
    ]  # fmt: skip
    args = parser.parse_args(argv)
    forwarded = parser.parse_args(cmd.script_argv(args))
    assert vars(forwarded) == vars(args)
    args.blender = "/opt/blender/blender"
    line = cmd.command(args)
    assert line[:5] == ["/opt/blender/blender", "-b", "-P", str(ENTRY), "--"]
    assert ENTRY.is_file()
    assert line[5] == "verify"
    assert vars(parser.parse_args(line[6:])) == {**vars(args), "blender": None}


def test_bad_resolution_is_a_user_error():
    from focalgrid.cli import main

    assert main(["verify", "--resolution", "big"]) == 2


def _text_result() -> dict:
    """A verification result as :func:`format_result` reads it."""
    return {
        "lens_mm": 35.0, "sensor_width_mm": 36.0, "resolution_px": [640, 360],
        "principal_point_px": [319.5, 179.5], "alpha_deg": 66.42, "beta_deg": 49.1,
        "lines_per_family": 9, "engine": "CYCLES", "samples": 8,
        "render_seconds": 1.0, "render": "r.png", "true_focal_length_px": 622.22,
        "focal_length_px": 623.0, "std_px": 0.5, "ci_px": [622.0, 624.0],
        "error_px": 0.78, "confidence": 0.95, "lens_mm_recovered": 35.04,
        "inside": True,
    }  # fmt: skip


def test_format_result_reads_well():
    from focalgrid.cli.verify import format_result

    r = _text_result()
    text = format_result(r)
    assert "622.220" in text and "623.000" in text and "PASS" in text
    r["inside"] = False
    assert "FAIL" in format_result(r)


def test_format_result_shows_the_lens():
    from focalgrid.cli.verify import format_result

    lens = {
        "k1": -0.2, "k2": 0.05, "supersample": 2,
        "source": {"resolution": [2079, 1173]},
    }  # fmt: skip
    text = format_result({**_text_result(), "lens_distortion": lens})
    assert "k1 = -0.2000, k2 = +0.0500" in text and "2079x1173" in text
    assert "estimated" not in text  # not calibrated yet
    lens.update(k1_estimated=-0.19992, k1_std=0.00024, k2_estimated=0.0497)
    text = format_result(
        {**_text_result(), "lens_distortion": {**lens, "k2_std": 9e-4}}
    )
    assert "estimated k1 = -0.1999 ± 0.0002, k2 = +0.0497 ± 0.0009" in text


# --- the Blender entry script under the bpy module, in a subprocess -----------------


@pytest.mark.blender
def test_script_runs_headless(tmp_path):
    out = tmp_path / "verify"
    proc = subprocess.run(
        # as ``blender -b -P ENTRY -- verify ...``, with this Python's bpy module
        [
            sys.executable,
            str(ENTRY),
            "verify",
            "--lens",
            "35",
            *SMALL,
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert (out / "render.png").is_file()
    assert (out / "design.json").is_file()
    result = json.loads((out / "result.json").read_text())
    assert result["true_focal_length_px"] == pytest.approx(35 / 36 * 480)
    assert proc.returncode in (0, 1), proc.stderr
    assert (out / "overlay.png").is_file()
    assert "true f" in proc.stdout and "recovered f" in proc.stdout
    assert proc.returncode == (0 if result["inside"] else 1)
    _check_result(result)


@pytest.mark.blender
def test_focalgrid_verify_command_with_shift(tmp_path):
    out = tmp_path / "v"
    proc = subprocess.run(
        [sys.executable, "-m", "focalgrid.cli", "verify", "--lens", "28",
         *SMALL, "--shift-x", "0.05", "--shift-y", "-0.04", "--percentage", "100",
         "--out", str(out), "--json"],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
    )  # fmt: skip
    result = json.loads((out / "result.json").read_text())
    # Lens shift moves the principal point the calibrator is given.
    assert result["principal_point_px"] == pytest.approx(
        [239.5 - 0.05 * 480, 134.5 - 0.04 * 480]
    )
    printed = json.loads(proc.stdout[proc.stdout.index("{") :])
    assert printed["focal_length_px"] == result["focal_length_px"]
    assert proc.returncode == (0 if result["inside"] else 1)
    _check_result(result)


# --- in process --------------------------------------------------------------------


@pytest.mark.blender
def test_run_verification_twice_in_one_process(tmp_path):
    import bpy

    from focalgrid.addon.verify import VerifyParams, run_verification

    results = []
    for lens in (30.0, 45.0):
        params = VerifyParams(
            lens_mm=lens, resolution=(480, 270), samples=8, out_dir=tmp_path / str(lens)
        )
        results.append(run_verification(params))
        # Each run starts from an empty file: one camera and the rig only.
        assert sorted(o.type for o in bpy.data.objects) == [
            "CAMERA",
            "MESH",
            "MESH",
            "MESH",
        ]
        assert len(bpy.data.meshes) == 3 and len(bpy.data.materials) == 3
    assert [r["true_focal_length_px"] for r in results] == pytest.approx(
        [30 / 36 * 480, 45 / 36 * 480]
    )
    for r in results:
        _check_result(r)


@pytest.mark.blender
def test_render_verify_operator(focalgrid_addon, tmp_path):
    import bpy

    sc = bpy.context.scene
    bpy.data.objects.remove(bpy.data.objects["Cube"])  # it would sit on the rig
    sc.render.resolution_x, sc.render.resolution_y = 480, 270
    p = sc.focalgrid
    p.samples = 8
    p.output_dir = str(tmp_path / "op")
    assert not bpy.ops.focalgrid.render_verify.poll()  # no rig yet
    bpy.ops.focalgrid.generate_rig()
    assert bpy.ops.focalgrid.render_verify() == {"FINISHED"}
    result = json.loads((tmp_path / "op" / "result.json").read_text())
    assert p.has_result and p.result_f_px == pytest.approx(result["focal_length_px"])
    assert p.result_true_f_px == pytest.approx(sc.camera.data.lens / 36 * 480)
    assert (tmp_path / "op" / "overlay.png").is_file()
    _check_result(result)


@pytest.mark.blender
def test_calibrate_image_operator(focalgrid_addon, tmp_path):
    import bpy

    from focalgrid.addon.verify import VerifyParams, run_verification
    from focalgrid.calib.core.errors import FocalgridError

    params = VerifyParams(
        lens_mm=40.0, resolution=(480, 270), samples=8, out_dir=tmp_path
    )
    try:
        run_verification(params)
    except FocalgridError:
        pass
    photo = tmp_path / "render.png"
    sc = bpy.context.scene
    assert bpy.ops.focalgrid.calibrate_image(filepath=str(photo)) == {"FINISHED"}
    assert sc.focalgrid.has_result
    # the camera matched to the photo: 36 mm along the longer side, as rendered
    assert sc.camera.name == "focalgrid render"
    assert sc.camera.data.lens == pytest.approx(40.0, rel=0.03)
    with pytest.raises(RuntimeError, match="no such photo"):
        bpy.ops.focalgrid.calibrate_image(filepath=str(tmp_path / "missing.png"))
