"""Defocus that varies across the plate (calib/grid/defocus.py, the aperture renderer in
calib/synth/degrade.py and calib/synth/synthetic.py): the lopsided profile against its
derivation, the measured blur field against the lens's, and f under depth of field
with and without the correction (seeded Monte Carlo)."""

import itertools

import numpy as np
import pytest
from mcstats import coverage_bounds, mean_bound

from focalgrid.calib import (
    CalibrationOptions,
    DetectionOptions,
    ImageOptions,
    calibrate,
)
from focalgrid.calib.camera.model import blender_intrinsics
from focalgrid.calib.core.imageio import linear_to_srgb8, srgb_to_linear
from focalgrid.calib.grid import defocus
from focalgrid.calib.grid.defocus import (
    SCREEN_TAIL,
    blur_field,
    blur_varies,
    correct_detection,
    fit_blur_field,
    profile_samples,
    srgb_decoded,
)
from focalgrid.calib.grid.detection import detect_grid_lines
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.pattern.optics import OpticsParams, optics_report
from focalgrid.calib.synth.degrade import defocus_aperture
from focalgrid.calib.synth.synthetic import (
    blur_radius_plane,
    path_traced,
    render_design,
    render_design_defocus,
)


def _vertical_line(x0=100.0, width=4.0, shape=(60, 200)):
    h, w = shape
    x = np.arange(w, dtype=float)
    # exact pixel coverage of a dark bar [x0 - width/2, x0 + width/2]
    cover = np.clip(
        np.minimum(x + 0.5, x0 + width / 2) - np.maximum(x - 0.5, x0 - width / 2),
        0,
        1,
    )
    return np.tile(1.0 - cover, (h, 1)).astype(np.float32)


def _ink_moments(img, row=30):
    ink = 1.0 - img[row].astype(float)
    x = np.arange(len(ink))
    m = (ink * x).sum() / ink.sum()
    return m, (ink * (x - m) ** 2).sum() / ink.sum()


@pytest.mark.parametrize("gx", [0.04, -0.04, 0.08])
def test_lopsided_profile_against_its_derivation(gx):
    """Through the aperture a stroke's ink centroid moves by R (∂R/∂n) / 4 and its
    variance grows by R² / 4 (derived in calib/grid/defocus.py's docstring)."""
    x0, r_at_line = 100.0, 8.0
    sharp = _vertical_line(x0)
    plane = (r_at_line - gx * x0, gx, 0.0)
    blurred = defocus_aperture(sharp, plane, samples=4000)
    m0, v0 = _ink_moments(sharp)
    m1, v1 = _ink_moments(blurred)
    assert m0 == pytest.approx(x0, abs=1e-9)
    assert m1 - m0 == pytest.approx(r_at_line * gx / 4, rel=0.1)
    assert v1 - v0 == pytest.approx(r_at_line**2 / 4, rel=0.05)
    # a uniform blur (no gradient) leaves the centroid where it was
    flat = defocus_aperture(sharp, (r_at_line, 0.0, 0.0), samples=4000)
    assert _ink_moments(flat)[0] == pytest.approx(x0, abs=2e-3)


def _design(w=1920, h=1080):
    cam = blender_intrinsics(35.0, 36.0, w, h).camera()
    return design_pattern(DesignParams(camera=cam, lens_mm=35.0, sensor_width_mm=36.0))


@pytest.fixture(scope="module")
def defocused():
    """The default design (1920x1080) through f/2.8: the render's moments (about
    20 s; at 960x540 the blurred strokes are too faint to be found)."""
    design = _design()
    rep = optics_report(design, OpticsParams(f_number=2.8))
    return design, rep, render_design_defocus(design, rep)


def test_blur_radius_plane_is_the_thin_lens(defocused):
    design, rep, _ = defocused
    r0, gx, gy = blur_radius_plane(design, rep)
    # balanced focus: the grid region's far corners blur as much as its near
    # ones, with the opposite sign, by the report's blur circle
    R = r0 + design.to_image(design.region_mm) @ [gx, gy]
    assert R.max() == pytest.approx(-R.min(), rel=1e-6)
    assert 2 * R.max() == pytest.approx(rep.blur_px_far, rel=1e-6)


def test_measured_blur_field_matches_the_lens(defocused):
    """The fitted σ² field's gradient is the lens's ∇(R²/4) = R ∇R / 2 where the
    lines are (in linear light, from a noise-free render)."""
    design, rep, (mean, _) = defocused
    grey = linear_to_srgb8(mean).astype(np.float32) / 255.0
    det = detect_grid_lines(grey)
    field = blur_field(srgb_decoded(grey), det.families)
    assert field is not None and field.n_samples > 50
    r0, gx, gy = blur_radius_plane(design, rep)
    pts = np.concatenate([ln.points for fam in det.families for ln in fam])
    R = r0 + pts @ [gx, gy]
    want = R[:, None] * np.array([gx, gy]) / 2
    got = field.gradient(pts)
    err = np.linalg.norm(got - want, axis=1)
    assert np.median(err) < 0.15 * np.median(np.linalg.norm(want, axis=1))


def test_sharp_image_is_left_alone(monkeypatch):
    """The screen finds no varying blur, and the full measurement (the screen
    bypassed) would not have found any either: skipping it changes nothing."""
    design = _design()
    grey = render_design(design, noise=0.01, rng=np.random.default_rng(3)).image
    grey = grey.astype(np.float32) / 255.0
    det = detect_grid_lines(grey)
    assert not blur_varies(grey, det.families)
    assert correct_detection(grey, det) is det
    monkeypatch.setattr(defocus, "blur_varies", lambda *a, **k: True)
    assert correct_detection(grey, det) is det


def test_screen_passes_a_blur_gradient_and_then_changes_nothing(defocused, monkeypatch):
    """On f/2.8 (noise-free render) the screen sees the gradient, and the
    correction is the full one's, bit for bit."""
    _, _, (mean, _) = defocused
    grey = linear_to_srgb8(mean).astype(np.float32) / 255.0
    det = detect_grid_lines(grey)
    assert blur_varies(grey, det.families)
    got = correct_detection(grey, det)
    monkeypatch.setattr(defocus, "blur_varies", lambda *a, **k: True)
    want = correct_detection(grey, det)
    assert got is not det
    for fg, fw in zip(got.families, want.families, strict=True):
        for a, b in zip(fg, fw, strict=True):
            assert np.array_equal(a.points, b.points)
            assert np.array_equal(a.extent, b.extent)


def _midpoints_one_by_one(families, per_line):
    """The profile positions line by line, crossing by crossing (the loop that
    :func:`.profiles.crossing_midpoints` vectorises)."""
    out = []
    for k in (0, 1):
        for line in families[k]:
            length = float(np.hypot(*(line.extent[1] - line.extent[0])))
            ts = []
            for o in families[1 - k]:
                d, e = line.direction, o.direction
                den = d[0] * e[1] - d[1] * e[0]
                if abs(den) > 1e-9:
                    w = o.midpoint - line.extent[0]
                    ts.append(float((w[0] * e[1] - w[1] * e[0]) / den))
            mids = list(itertools.pairwise(sorted(t for t in ts if 0 < t < length)))
            for t0, t1 in mids[:: max(1, len(mids) // per_line)]:
                if 0.45 * (t1 - t0) >= 4:
                    out.append(line.extent[0] + 0.5 * (t0 + t1) * line.direction)
    return np.array(out)


@pytest.mark.parametrize("per_line", [16, 3])
def test_profile_positions_match_the_line_by_line_loop(per_line, monkeypatch):
    design = _design(960, 540)
    grey = render_design(design, noise=0.01, rng=np.random.default_rng(5)).image
    det = detect_grid_lines(grey.astype(np.float32) / 255.0)
    seen = {}

    def spy(image, centres, *args, **kw):
        seen["c"] = centres
        return np.full(len(centres), 1.0)

    monkeypatch.setattr("focalgrid.calib.grid.defocus.profile_variances", spy)
    profile_samples(grey, det.families, per_line=per_line)
    want = _midpoints_one_by_one(det.families, per_line)
    assert len(want) > 50
    assert np.array_equal(seen["c"], want)


def test_no_lines_no_field():
    """A detection that lost its lines (a video frame without the grid) is left
    as it is, by the screen and by the full measurement alike."""
    grey = np.full((540, 960), 0.5, np.float32)
    assert not blur_varies(grey, ([], []))
    assert blur_field(grey, ([], [])) is None


def test_screen_false_alarm_rate():
    """Seeded Monte Carlo: σ² that does not vary (white noise at about the
    screen's count of profiles) passes the screen's F test at its nominal rate,
    within the binomial bounds of the trial count (both sides)."""
    rng = np.random.default_rng(11)
    trials = 4000
    hits = 0
    for _ in range(trials):
        pts = rng.uniform([0, 0], [1920, 1080], size=(70, 2))
        var = 3.0 + 0.3 * rng.standard_normal(70)
        hits += fit_blur_field(pts, var, tail=SCREEN_TAIL) is not None
    lo, hi = coverage_bounds(trials, 1 - SCREEN_TAIL)
    assert lo <= 1 - hits / trials <= hi


def test_srgb_round_trip():
    v = np.arange(256, dtype=np.uint8)
    assert np.array_equal(linear_to_srgb8(srgb_to_linear(v)), v)


@pytest.mark.slow
def test_f_under_depth_of_field_is_unbiased_and_covered(defocused):
    """Seeded Monte Carlo, f/2.8 on the default design (960x540, a path tracer's
    noise at 64 rays, as in benchmarks/defocus.md): without the correction the
    mean z is below what the trials allow for an unbiased f; with it the mean z is
    within that bound of 0 (plus a model allowance of 0.4 σ for the correction's
    residual, measured +0.39 σ at f/2.8 in benchmarks/defocus.md), and the 95 %
    interval's coverage is within the binomial bounds for the trial count."""
    design, _, (mean, second) = defocused
    f = design.camera.focal_length_px
    trials = 24
    z = {False: [], True: []}
    inside = 0
    for seed in range(trials):
        img = path_traced(
            mean, second, samples=64, rng=np.random.default_rng([28, seed])
        )
        for on in (False, True):
            cal = calibrate(
                img,
                CalibrationOptions(
                    angle_deg=design.alpha_deg,
                    principal_point=design.camera.principal_point_px,
                    detection=DetectionOptions(defocus_correction=on),
                ),
            )
            z[on].append((cal.focal_length_px - f) / cal.std_px)
            if on:
                lo, hi = cal.ci_px
                inside += lo <= f <= hi
    bound = mean_bound(trials)
    assert np.mean(z[False]) < -bound  # the bias the correction removes
    assert abs(np.mean(z[True])) < bound + 0.4
    lo, hi = coverage_bounds(trials)
    assert lo <= inside / trials <= hi


def _sharpen8(img8, sigma, amount):
    """A camera's unsharp mask on the 8-bit sRGB-encoded image."""
    import cv2

    v = img8.astype(np.float32) / 255.0
    b = cv2.GaussianBlur(v, (0, 0), sigma, sigma, borderType=cv2.BORDER_REFLECT)
    return np.clip(np.rint((v + amount * (v - b)) * 255.0), 0, 255).astype(np.uint8)


def test_the_mask_is_found_on_a_defocused_render(defocused):
    """f/2.8, noise-free: the mask's variance a σ² is found within 15 % (σ and a
    less well: to first order a mask acts on a blurred profile through a σ²
    alone), and an unsharpened render has none, so it is corrected exactly as
    before."""
    from focalgrid.calib.grid.unsharp import estimate_unsharp

    _, _, (mean, _) = defocused
    g8 = linear_to_srgb8(mean)
    grey = g8.astype(np.float32) / 255.0
    det = detect_grid_lines(grey)
    assert estimate_unsharp(grey, det.families) is None
    a = correct_detection(grey, det)
    b = correct_detection(grey, det, undo_sharpening=False)
    for fa, fb in zip(a.families, b.families, strict=True):
        for x, y in zip(fa, fb, strict=True):
            assert np.array_equal(x.points, y.points)
    assert "unsharp_mask" not in (a.refine or {})
    for s, amt in ((1.25, 0.75), (1.5, 1.0)):
        q = _sharpen8(g8, s, amt).astype(np.float32) / 255.0
        m = estimate_unsharp(q, detect_grid_lines(q).families)
        assert m is not None and m.variance_px2 == pytest.approx(amt * s * s, rel=0.15)


@pytest.mark.slow
def test_sharpening_with_depth_of_field_does_not_bias_f(defocused):
    """Seeded Monte Carlo, f/2.8 on the default design (1920x1080, a path
    tracer's noise at 256 rays, where the mask's bias stands well above the
    noise: benchmarks/sharpen.md), an unsharp mask of σ 1.25 px and amount 0.75
    on the 8-bit sRGB image. Without undoing it the mean z is beyond what the
    trials allow for an unbiased f; with it |mean z| is within the issue's 0.5
    plus the trials' tolerance (mcstats.mean_bound of their spread)."""
    design, _, (mean, second) = defocused
    f = design.camera.focal_length_px
    trials = 20
    z = {False: [], True: []}
    for seed in range(trials):
        img = path_traced(
            mean, second, samples=256, rng=np.random.default_rng([28, 256, seed])
        )
        q = _sharpen8(img, 1.25, 0.75)
        for undo in (False, True):
            cal = calibrate(
                q,
                CalibrationOptions(
                    angle_deg=design.alpha_deg,
                    principal_point=design.camera.principal_point_px,
                    image=ImageOptions(undo_sharpening=undo),
                ),
            )
            z[undo].append((cal.focal_length_px - f) / cal.std_px)
            assert (cal.unsharp_mask is not None) == undo
    off, on = np.array(z[False]), np.array(z[True])
    assert off.mean() > mean_bound(trials, off.std(ddof=1))  # the bias is there
    assert abs(on.mean()) <= 0.5 + mean_bound(trials, on.std(ddof=1)), on.mean()
