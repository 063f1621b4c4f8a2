"""Depth of field and diffraction of the design (calib/pattern/optics.py), against
the thin lens by hand and the numbers issue 14 measured on the default design."""

import math

import pytest
from clirun import run_cli

from focalgrid.calib.camera.model import blender_intrinsics
from focalgrid.calib.core.errors import InputError
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.pattern.optics import (
    RESOLVABLE_GAP_FACTOR,
    OpticsParams,
    airy_diameter_mm,
    balanced_focus_mm,
    blur_circle_mm,
    clear_gap_px,
    optics_report,
    pattern_depths_mm,
)


def _design(**kw):
    cam = blender_intrinsics(35.0, 36.0, 1920, 1080).camera()
    return design_pattern(
        DesignParams(camera=cam, lens_mm=35.0, sensor_width_mm=36.0, **kw)
    )


@pytest.fixture(scope="module")
def design():
    return _design()


def test_thin_lens_by_hand():
    # f = 50 mm at f/2 focused at 1 m: a point at 2 m blurs to
    # A f (d - s) / (d (s - f)) = 25 * 50 * 1000 / (2000 * 950) mm
    c = blur_circle_mm(50.0, 2.0, 1000.0, 2000.0)
    assert c == pytest.approx(25 * 50 * 1000 / (2000 * 950), rel=1e-12)
    assert blur_circle_mm(50.0, 2.0, 1000.0, 1000.0) == 0.0
    n, f = 300.0, 600.0
    s = balanced_focus_mm(n, f)
    a, b = blur_circle_mm(35.0, 4.0, s, [n, f])
    assert a == pytest.approx(b, rel=1e-12)
    assert airy_diameter_mm(22.0, 550.0) == pytest.approx(2.44 * 550e-6 * 22)
    with pytest.raises(InputError):
        blur_circle_mm(50.0, 2.0, 40.0, 100.0)  # focus inside the focal length


def test_default_design_against_the_issue(design):
    """Issue 14 measured the default design (35 mm, 36 mm sensor, 1920x1080):
    pattern 155-288 mm away; blur 42 px at f/2.8, 15 px at f/8, 5.4 px at f/22;
    diffraction about 1.6 px at f/22 (without the magnification's 1 + m)."""
    near, far = pattern_depths_mm(design)
    assert near == pytest.approx(155, abs=1) and far == pytest.approx(288, abs=1)
    for n, blur in ((2.8, 42.0), (8.0, 15.0), (22.0, 5.4)):
        r = optics_report(design, OpticsParams(f_number=n))
        assert r.blur_px_near == pytest.approx(blur, rel=0.03)
        assert r.blur_px_far == pytest.approx(r.blur_px_near, rel=1e-9)  # balanced
    r = optics_report(design, OpticsParams(f_number=22.0))
    m = 35.0 / (r.focus_distance_mm - 35.0)
    assert r.diffraction_px / (1 + m) == pytest.approx(1.6, rel=0.03)
    assert r.spread_px == pytest.approx(math.hypot(r.blur_px_near, r.diffraction_px))


def test_resolvable_range_edges(design):
    r = optics_report(design, OpticsParams(f_number=2.8))
    assert not r.resolvable and "stop down" in r.advice[0]
    lo, hi = r.resolvable_f_numbers
    gap = clear_gap_px(design)
    at_lo = optics_report(design, OpticsParams(f_number=lo))
    assert at_lo.resolvable
    assert at_lo.spread_px * RESOLVABLE_GAP_FACTOR == pytest.approx(gap, rel=1e-6)
    assert not optics_report(design, OpticsParams(f_number=lo * 0.99)).resolvable
    assert optics_report(design, OpticsParams(f_number=11.0)).resolvable
    assert optics_report(design, OpticsParams(f_number=11.0)).advice == ()
    assert hi > lo


def test_dense_pattern_has_no_resolvable_f_number():
    d = _design(lines_per_family=61, stroke_width_px=2.0)
    r = optics_report(d, OpticsParams(f_number=8.0, pixel_pitch_um=3.0))
    assert r.resolvable_f_numbers is None and not r.resolvable
    assert "fewer lines" in r.advice[0]


def test_bad_optics_parameters(design):
    for bad in (
        OpticsParams(f_number=0.0),
        OpticsParams(f_number=8.0, focus_distance_mm=-1.0),
        OpticsParams(f_number=8.0, pixel_pitch_um=0.0),
        OpticsParams(f_number=8.0, wavelength_nm=50.0),
    ):
        with pytest.raises(InputError):
            optics_report(design, bad)


def test_cli_optics_block_and_errors(tmp_path):
    import json

    out = tmp_path / "d.json"
    r = run_cli("design", "--f-number", "2.8", "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert json.loads(out.read_text()) == d
    keys = {"f_number", "focus_distance_mm", "blur_px_near", "blur_px_far"}
    assert keys | {"diffraction_px"} <= set(d["optics"])
    assert d["optics"]["f_number"] == 2.8 and not d["optics"]["resolvable"]
    text = run_cli("design", "--f-number", "2.8").stdout
    assert "NOT resolvable" in text and "stop down to f/" in text
    plain = run_cli("design", "--json")
    assert "optics" not in json.loads(plain.stdout)
    for bad in (["--focus-mm", "200"], ["--f-number", "0"]):
        r = run_cli("design", *bad, "--out", str(tmp_path / "x.json"))
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "x.json").exists()


def test_optimize_for_optics_fits_the_spread():
    """f/2.8 blurs 42 px at the default design's edges: the strokes widen to the
    spread and the lines thin out to the most that keep the gap; two more would
    not; a sharp enough lens keeps the default number of lines."""
    from dataclasses import replace

    from focalgrid.calib.pattern.optics import optimize_for_optics

    cam = blender_intrinsics(35.0, 36.0, 1920, 1080).camera()
    params = DesignParams(camera=cam, lens_mm=35.0, sensor_width_mm=36.0)
    lens = OpticsParams(f_number=2.8)
    d = optimize_for_optics(params, lens)
    rec = d.extra["optics_optimization"]
    spread = optics_report(d, lens).spread_px
    assert rec["spread_px"] == pytest.approx(spread)
    assert d.stroke_width_px == pytest.approx(spread, abs=0.05)
    assert 3 <= d.lines_per_family < 21 and d.lines_per_family % 2 == 1
    assert clear_gap_px(d) >= RESOLVABLE_GAP_FACTOR * spread
    more = design_pattern(
        replace(
            params,
            lines_per_family=d.lines_per_family + 2,
            stroke_width_px=d.stroke_width_px,
        )
    )
    assert clear_gap_px(more) < RESOLVABLE_GAP_FACTOR * spread
    assert set(rec["changed"]) == {"lines_per_family", "stroke_width_px"}
    assert rec["lines_per_family_before"] == 21
    # narrow aperture, 4 px strokes wider than the spread: nothing to change
    sharp = optimize_for_optics(
        replace(params, stroke_width_px=8.0), OpticsParams(f_number=22.0)
    )
    assert sharp.extra["optics_optimization"]["changed"] == []
    assert (
        sharp.lines_per_family
        == design_pattern(replace(params, stroke_width_px=8.0)).lines_per_family
    )
    with pytest.raises(InputError, match="even 3 lines"):
        optimize_for_optics(params, OpticsParams(f_number=0.5))


def test_cli_optimize_for_optics(tmp_path):
    import json

    out = tmp_path / "d.json"
    r = run_cli(
        "design", "--f-number", "2.8", "--optimize-for-optics", "--out", str(out)
    )
    assert r.returncode == 0, r.stderr
    assert "optimized   for f/2.8" in r.stdout and "lines 21 ->" in r.stdout
    d = json.loads(out.read_text())
    rec = d["extra"]["optics_optimization"]
    assert d["lines_per_family"] == rec["lines_per_family"] < 21
    assert d["optics"]["resolvable"]
    r = run_cli("design", "--optimize-for-optics", "--out", str(tmp_path / "x.json"))
    assert r.returncode == 2 and "needs --f-number" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.json").exists()
    assert "--optimize-for-optics" in run_cli("design", "--help").stdout
