"""The fabrication error budget (calib/pattern/tolerances.py): against the closed
forms of docs/tolerances.md, against vanishing points computed here independently
(from the printed strokes' end points, f by root finding), and against noise-free
renders of mis-made prints calibrated by the whole pipeline."""

import json
import math

import numpy as np
import pytest
from printrender import calibrate_print, render_print, shift_pct
from scipy.optimize import brentq

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern import (
    Design,
    DesignParams,
    PrintError,
    default_camera,
    design_pattern,
    exact_shift,
    fabrication_tolerances,
    print_points,
)
from focalgrid.calib.pattern.tolerances import (
    TARGETS_PCT,
    exact_limits,
    line_level_focal,
    tilted_pose,
)


@pytest.fixture(scope="module")
def design():
    cam, lens, sensor = default_camera()
    return design_pattern(
        DesignParams(camera=cam, lens_mm=lens, sensor_width_mm=sensor)
    )


@pytest.fixture(scope="module")
def tol(design):
    return fabrication_tolerances(design)


def _independent_shift(design, error: PrintError, T) -> float:
    """Δf/f from the printed strokes themselves: two strokes of each family moved
    by the print, projected, intersected (the vanishing point), and f found by
    root finding of the angle between the back-projected directions."""
    cam = design.camera
    vps = []
    for fam in design.families:
        lines = []
        for s in (fam.strokes[2], fam.strokes[-3]):
            q = print_points(design.plate, error, np.array([s.p0_mm, s.p1_mm]))
            X = q @ T[:3, :3].T + T[:3, 3]
            px = cam.project(X)
            lines.append(np.cross([*px[0], 1.0], [*px[1], 1.0]))
        v = np.cross(*lines)
        vps.append(v[:2] / v[2] - np.array(cam.principal_point_px))
    alpha = math.radians(design.alpha_deg)

    def g(f):
        a, b = np.array([*vps[0], f]), np.array([*vps[1], f])
        a = a if a[2] > 0 else -a
        return math.acos(a @ b / np.linalg.norm(a) / np.linalg.norm(b)) - alpha

    f0 = cam.focal_length_px
    return brentq(g, 0.5 * f0, 2.0 * f0, xtol=1e-12) / f0 - 1.0


def test_closed_forms_at_every_tilt(design, tol):
    """(1/f)∂f/∂α = −1/(sin α sin²β), mismatch 1/sin²β, skew at 45° 1/sin²β per
    radian; the mismatch at 45° and the aligned skew vanish to first order."""
    sa = math.sin(math.radians(design.alpha_deg))
    for r in (tol.at_pose, *tol.vs_tilt):
        s2 = math.sin(math.radians(r.tilt_deg)) ** 2
        assert r.dfdalpha_pct_per_deg == pytest.approx(
            -100 * math.radians(1) / (sa * s2), rel=1e-6
        )
        assert r.mismatch_pct_per_pct == pytest.approx(1 / s2, rel=1e-5)
        assert r.skew_45deg_pct_per_tenth_deg == pytest.approx(
            100 * math.radians(0.1) / s2, rel=1e-5
        )
        assert abs(r.mismatch_45deg_pct_per_pct) < 1e-6
        assert abs(r.skew_pct_per_tenth_deg) < 1e-6
    assert tol.at_pose.dfdalpha_pct_per_deg == pytest.approx(-3.3325, abs=1e-4)
    assert tol.at_pose.mismatch_pct_per_pct == pytest.approx(1.750, abs=1e-3)


@pytest.mark.parametrize(
    "error, kind, e",
    [
        (PrintError(scale_x=1.002, scale_y=0.998), "mismatch", 0.004),
        (PrintError(scale_x=0.998, scale_y=1.002), "mismatch", -0.004),
        (PrintError(skew_deg=0.2), "skew", math.radians(0.2)),
        (PrintError(skew_deg=0.2, bed_angle_deg=45.0), "skew45", math.radians(0.2)),
        (PrintError(skew_deg=3.0), "skew", math.radians(3.0)),
    ],
)
@pytest.mark.parametrize("tilt", [35.0, None, 60.0])
def test_exact_shift_against_independent_vanishing_points(design, error, kind, e, tilt):
    T = design.T_cam_plate if tilt is None else tilted_pose(design, tilt)
    mine = float(exact_shift(design, T, kind, e)[0])
    ref = _independent_shift(design, error, T)
    assert mine == pytest.approx(ref, rel=1e-6, abs=1e-10)


def test_first_order_and_second_order(design, tol):
    """The issue's 1.002 × 0.998 print: +0.7004 % exactly against 0.7000 % to first
    order; an aligned skew of 0.2° is of second order, −cos α σ²/(2 sin²β)."""
    T = design.T_cam_plate
    s = float(exact_shift(design, T, "mismatch", 0.004)[0])
    assert 100 * s == pytest.approx(0.4 * tol.at_pose.mismatch_pct_per_pct, rel=1e-3)
    sigma = math.radians(0.2)
    beta = math.radians(design.beta_deg)
    second = (
        -math.cos(math.radians(design.alpha_deg)) * sigma**2 / (2 * math.sin(beta) ** 2)
    )
    assert float(exact_shift(design, T, "skew", sigma)[0]) == pytest.approx(
        second, rel=0.02
    )


def test_limits_reach_their_targets(design, tol):
    T = design.T_cam_plate
    for kind, key, unit in (
        ("mismatch", "mismatch_pct", 0.01),
        ("skew", "skew_deg", math.radians(1)),
        ("skew45", "skew_45deg_deg", math.radians(1)),
        ("angle", "angle_deg", math.radians(1)),
    ):
        for h in tol.hold:
            e = getattr(h, key) * unit
            worst = np.abs(exact_shift(design, T, kind, [e, -e])).max()
            assert 100 * worst == pytest.approx(h.f_within_pct, rel=1e-3)
            below = np.abs(exact_shift(design, T, kind, [0.99 * e, -0.99 * e])).max()
            assert 100 * below < h.f_within_pct
    h = tol.hold[0]
    assert h.square_sides_differ_mm == pytest.approx(h.mismatch_pct / 100 * 185.0)
    assert [h.f_within_pct for h in tol.hold] == list(TARGETS_PCT)
    assert exact_limits(design, T, "skew", [50.0]) == [None]  # beyond 20°


def test_bow_is_linear_and_flat_print_exact(design):
    T = design.T_cam_plate
    f0 = design.camera.focal_length_px
    flat = line_level_focal(design, [T], [PrintError()])[0, 0]
    assert flat == pytest.approx(f0, rel=1e-10)
    hs = [0.1, 0.5, -0.5]
    f = line_level_focal(design, [T], [PrintError(bow_x_mm=h) for h in hs])[0] / f0 - 1
    slopes = f / np.array(hs)
    # linear to about 1 % up to 0.5 mm (its quadratic term), as documented
    assert slopes == pytest.approx(slopes[0], rel=0.02)
    assert abs(slopes[1] - slopes[0]) > 1e-4 * abs(slopes[0])  # but not exactly


def test_design_json_round_trip_with_the_blocks(design, tmp_path):
    p = design.save(tmp_path / "d.json")
    obj = json.loads(p.read_text())
    assert obj["schema"] == "focalgrid.design/1"
    t = obj["tolerances"]
    assert set(t) >= {"at_pose", "hold", "vs_tilt", "advice", "plate_width_mm"}
    assert t["at_pose"]["mismatch_pct_per_pct"] == pytest.approx(1.75, abs=1e-3)
    assert [h["f_within_pct"] for h in t["hold"]] == [0.1, 0.3, 1.0]
    assert set(t["advice"]) == {"general", "print", "fdm", "laser"}
    again = Design.load(p)
    assert again.to_json() == design.to_json()


def test_old_designs_without_the_blocks_still_load(design, tmp_path):
    new = design.to_dict()
    old = {k: v for k, v in new.items() if k not in ("tolerances", "reference_square")}
    p = tmp_path / "old.json"
    p.write_text(json.dumps(old))
    d = Design.load(p)
    assert d.to_dict() == new  # written again, it gains the blocks
    # a stale block is never read: the design's own numbers are written back
    stale = {**old, "tolerances": {"at_pose": {"mismatch_pct_per_pct": 99}}}
    assert Design.from_dict(stale).to_dict()["tolerances"] == new["tolerances"]


@pytest.mark.parametrize(
    "kwargs",
    [{"alpha_deg": 90.0, "beta_deg": 45.0}, {"alpha_deg": 40.0}, {"beta_deg": 30.0}],
)
def test_other_designs_write_strict_json(kwargs):
    cam = Camera(1500.0, 1280, 720)
    d = design_pattern(DesignParams(camera=cam, **kwargs))
    text = json.dumps(d.to_dict(), allow_nan=False)  # no NaN anywhere
    t = json.loads(text)["tolerances"]
    s2 = math.sin(math.radians(d.beta_deg)) ** 2
    assert t["at_pose"]["mismatch_pct_per_pct"] == pytest.approx(1 / s2, rel=1e-5)


def test_cli_design_prints_the_budget(tmp_path):
    from clirun import run_cli

    r = run_cli("design", "--out", str(tmp_path / "d.json"))
    assert r.returncode == 0, r.stderr
    for text in ("tolerances", "reference square 185.0 mm", "+1.750 % per %", "advice"):
        assert text in r.stdout
    assert "tolerances" in json.loads((tmp_path / "d.json").read_text())


# ------------------------------------------------------------ against renders
@pytest.fixture(scope="module")
def small():
    """A 960 × 540 design (a 35 mm lens on a 36 mm sensor), its budget and the
    exact print's calibrated shift (the renderer's and detector's own bias)."""
    d = design_pattern(DesignParams(camera=Camera(35 / 36 * 960, 960, 540)))
    base = shift_pct(calibrate_print(render_print(d), d), d)
    return d, d.tolerances.at_pose, base


@pytest.mark.parametrize(
    "error, predict, rel",
    [
        # affine: the exact vanishing points; a noise-free render's f has σ ≈ 3e-4 %
        # of f, 0.05 % of these shifts: 1 % of the shift catches a wrong factor
        (
            PrintError(scale_x=1.002, scale_y=0.998),
            lambda t: 0.4 * t.mismatch_pct_per_pct,
            0.01,
        ),
        (
            PrintError(skew_deg=0.2, bed_angle_deg=45.0),
            lambda t: 2 * t.skew_45deg_pct_per_tenth_deg,
            0.01,
        ),
        # bow: the line level predicts the detector's lines (its crossing masks
        # emulated); measured 1.7 % and 6 % off at this frame, 10 % is the bound
        (PrintError(bow_x_mm=0.5), lambda t: 0.5 * t.bow_x_pct_per_mm, 0.10),
        (PrintError(bow_y_mm=0.5), lambda t: 0.5 * t.bow_y_pct_per_mm, 0.10),
    ],
    ids=["mismatch", "skew45", "bow_x", "bow_y"],
)
def test_predicted_shift_on_renders(small, error, predict, rel):
    d, at_pose, base = small
    got = shift_pct(calibrate_print(render_print(d, error), d), d) - base
    assert got == pytest.approx(predict(at_pose), rel=rel)
