"""The pattern as made through the pipeline, on renders of mis-made prints
(calib.synth.synthetic.render_design(print_affine=...)) at 960x540: exact and
the default leave f as it was; std_pattern_px is f sin(alpha) sigma_alpha / |D|
and D the view's own (a finite difference of the solver agrees); with the four
readings (the true lengths to 0.1 mm, sigma 0.05) the truth is inside and, at
the design's tilt and at 60 degrees, within 0.1 %; with nothing measured the
truth is inside and the pattern's part at most 0.7 % of f at the design's pose;
--angle estimate on three poses of one print; checkerboards: the readings of the
inner-corner rectangle correct the cells' aspect and skew, --cell with them and
a square board refused.

The prints are drawn at random from a seed (not chosen to pass): each axis's
scale within +-0.3 % (x and y up to 0.6 % apart, as the issue's printers), the
skew within +-0.2 deg.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from focalgrid.calib import CalibrationOptions, PatternOptions, calibrate
from focalgrid.calib.camera import Camera
from focalgrid.calib.core import InputError, NotObservableError
from focalgrid.calib.estimate import ViewObservation, fuse_views
from focalgrid.calib.pattern import (
    DesignParams,
    design_pattern,
    pose_matrix,
    readings_from_metric,
)
from focalgrid.calib.synth.synthetic import (
    printer_affine,
    render_checkerboard,
    render_design,
)

CAM = Camera(35.0 / 36.0 * 960, 960, 540)
SQUARE = 185.0


@pytest.fixture(scope="module")
def design():
    return design_pattern(DesignParams(camera=CAM, stroke_width_px=3.0))


def _at_tilt(design, beta_deg):
    return replace(
        design, T_cam_plate=pose_matrix(math.radians(beta_deg), design.distance_mm)
    )


def _render(design, A, beta_deg, seed, **kw):
    return render_design(
        _at_tilt(design, beta_deg),
        print_affine=A,
        noise=0.02,
        blur_px=0.6,
        rng=np.random.default_rng(seed),
        **kw,
    )


def _calibrate(image, design, pattern):
    return calibrate(
        image,
        CalibrationOptions(
            angle_deg=design.alpha_deg,
            principal_point=CAM.principal_point_px,
            pattern=pattern,
        ),
    )


def _prints(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        ex, ey = rng.uniform(-0.003, 0.003, 2)
        out.append(printer_affine(1 + ex, 1 + ey, rng.uniform(-0.2, 0.2)))
    return out


def _readings(A, q=0.1):
    L = readings_from_metric(A.T @ A, (SQUARE, SQUARE))
    return ",".join(f"{v:.1f}" for v in np.round(L / q) * q) + f"@{SQUARE:g}"


def test_exact_and_the_default_leave_f_as_it_was(design):
    """On a render of the design: the library's default is exact (no pattern
    part); exact and the process's default give f bit for bit as before, the
    default adding its part of sigma only."""
    img = _render(design, None, design.beta_deg, 1).image
    before = _calibrate(img, design, PatternOptions())
    assert before.pattern.source == "exact" and before.std_pattern_px == 0.0
    assert before.std_px == before.std_lines_px
    for pattern in (PatternOptions.exact(), PatternOptions.process_default("fdm")):
        cal = _calibrate(img, design, pattern)
        assert cal.focal_length_px == before.focal_length_px
        assert cal.std_lines_px == before.std_lines_px
        assert cal.angle_deg == before.angle_deg
    assert cal.std_px == pytest.approx(math.hypot(cal.std_lines_px, cal.std_pattern_px))


def test_the_pattern_part_is_the_views_own_df_dalpha(design):
    """std_pattern_px = |df/dalpha| sigma_alpha with df/dalpha = -f sin(alpha) / D
    from the view's own vanishing points: the solver's f at alpha +- 0.01 deg
    agrees (to 0.5 %), and so does the symmetric pose's closed form
    -1 / (sin(alpha) sin^2(beta)) at the design's tilt (to 2 %)."""
    A = printer_affine(1.002, 0.998, 0.1)
    img = _render(design, A, design.beta_deg, 2).image
    cal = _calibrate(img, design, PatternOptions.process_default())
    h = 0.01
    f = [
        calibrate(
            img,
            CalibrationOptions(
                angle_deg=design.alpha_deg + s * h,
                principal_point=CAM.principal_point_px,
            ),
        ).focal_length_px
        for s in (1, -1)
    ]
    per_degree = (f[0] - f[1]) / (2 * h) / cal.focal_length_px
    assert cal.pattern.focal_per_degree == pytest.approx(per_degree, rel=5e-3)
    sigma = math.radians(cal.pattern.angle_std_deg)
    assert cal.std_pattern_px == pytest.approx(
        cal.focal_length_px * abs(math.degrees(cal.pattern.focal_per_degree)) * sigma,
        rel=1e-9,
    )
    a, b = math.radians(design.alpha_deg), math.radians(design.beta_deg)
    closed = -1 / (math.sin(a) * math.sin(b) ** 2) * math.pi / 180
    assert cal.pattern.focal_per_degree == pytest.approx(closed, rel=0.02)


@pytest.mark.parametrize("beta", [35.0, None, 60.0])
def test_mis_made_prints_with_readings_and_with_nothing_measured(design, beta):
    """Four random prints per tilt. With the readings (the printed lengths to
    0.1 mm, --as-built-sigma 0.05): the truth inside the 95 % interval, and
    within 0.1 % at the design's tilt and at 60 degrees (at 35 degrees 0.1 mm on
    a 185 mm square is (0.1/185)/sin^2(35) = 0.16 %: the interval only). With
    nothing measured: inside, the pattern's part at most 0.7 % of f at the
    design's tilt."""
    beta = design.beta_deg if beta is None else beta
    f_true = CAM.focal_length_px
    for k, A in enumerate(_prints(4, seed=round(beta * 10))):
        img = _render(design, A, beta, 100 + k).image
        nominal = _calibrate(img, design, PatternOptions.exact())
        measured = _calibrate(
            img, design, PatternOptions.from_readings(_readings(A), 0.05)
        )
        default = _calibrate(img, design, PatternOptions.process_default())
        for cal in (measured, default):
            lo, hi = cal.ci95_px
            assert lo <= f_true <= hi, (k, cal.pattern.source, cal.focal_length_px)
        err = abs(measured.focal_length_px / f_true - 1)
        assert err < abs(nominal.focal_length_px / f_true - 1) or err < 2e-4
        if beta >= design.beta_deg - 1e-9:
            assert err <= 1e-3, err
        if beta == design.beta_deg:
            assert default.std_pattern_px <= 0.007 * default.focal_length_px


def test_angle_estimate_on_three_poses_of_one_print(design):
    """One random print at tilts 35, 49.1 and 60 degrees: --angle estimate's
    angle interval holds the print's angle, and f is within 0.3 % and inside
    its interval; rolls of one tilt are refused."""
    (A,) = _prints(1, seed=4242)
    imgs = [
        _render(design, A, b, 300 + k)
        for k, b in enumerate((35.0, design.beta_deg, 60.0))
    ]
    views = [
        ViewObservation.from_calibration(
            _calibrate(i.image, design, PatternOptions.process_default()), str(k)
        )
        for k, i in enumerate(imgs)
    ]
    j = fuse_views(views, estimate_angle=True)
    lo, hi = j.angle_ci95_deg
    assert lo <= imgs[0].angle_deg <= hi, (j.pattern.angle_deg, imgs[0].angle_deg)
    assert abs(j.focal_length_px / CAM.focal_length_px - 1) <= 3e-3
    lo, hi = j.ci95_px
    assert lo <= CAM.focal_length_px <= hi
    rolled = [
        ViewObservation.from_calibration(
            _calibrate(
                _render(design, A, design.beta_deg, 400 + k, roll_deg=r).image,
                design,
                PatternOptions.process_default(),
            )
        )
        for k, r in enumerate((0.0, 20.0, -30.0))
    ]
    with pytest.raises(NotObservableError, match="rolling the camera"):
        fuse_views(rolled, estimate_angle=True)


# ---------------------------------------------------------------- checkerboards
BOARD_CAM = Camera(1400.0, 1280, 960)
ROWS, COLS, SQ = 7, 10, 20.0  # squares: inner corners 9 x 6
BOARD = (COLS - 1, ROWS - 1)


def _board_image(A, yaw, seed):
    return render_checkerboard(
        BOARD_CAM,
        rows=ROWS,
        cols=COLS,
        square_mm=SQ,
        beta_deg=40.0,
        distance_mm=380.0,
        board_yaw_deg=yaw,
        print_affine=A,
        noise=0.01,
        blur_px=0.6,
        rng=np.random.default_rng(seed),
    ).image


def _board_cal(image, pattern, cell=None):
    from focalgrid.calib import DetectionOptions, LensOptions

    return calibrate(
        image,
        CalibrationOptions(
            angle_deg=90.0,
            principal_point=BOARD_CAM.principal_point_px,
            detection=DetectionOptions(board=BOARD, cell=cell),
            lens=LensOptions(),
            pattern=pattern,
        ),
    )


def _board_readings(A, swap=False):
    nominal = ((BOARD[0] - 1) * SQ, (BOARD[1] - 1) * SQ)
    X, Y, D1, D2 = readings_from_metric(A.T @ A, nominal)
    if swap:
        D1, D2 = D2, D1
    return f"{X:.2f},{Y:.2f},{D1:.2f},{D2:.2f}@{nominal[0]:g},{nominal[1]:g}"


@pytest.mark.parametrize("yaw", [0.0, 25.0])
def test_board_readings_correct_the_cells_aspect_and_skew(yaw):
    """A board printed 0.3 % long in y with 0.1 deg of skew (inside the print
    default's envelope: 0.5 % and 0.1 deg), at its natural pose and turned 25
    deg: square cells bias f beyond their interval; the readings (to 0.01 mm, a
    caliper) put the truth inside with the error a few times smaller; the
    mirrored readings (D1, D2 swapped) differ where the skew matters; nothing
    measured, the default tolerance covers it."""
    A = printer_affine(1.0, 1.003, 0.1)
    img = _board_image(A, yaw, 7)
    f_true = BOARD_CAM.focal_length_px
    square = _board_cal(img, PatternOptions.exact())
    measured = _board_cal(img, PatternOptions.from_readings(_board_readings(A), 0.01))
    default = _board_cal(img, PatternOptions.process_default())
    e_sq = square.focal_length_px / f_true - 1
    e_m = measured.focal_length_px / f_true - 1
    assert abs(e_sq) > 2 * square.std_px / f_true  # square cells: biased, outside
    lo, hi = measured.ci95_px
    assert lo <= f_true <= hi and abs(e_m) < abs(e_sq) / 3
    lo, hi = default.ci95_px
    assert lo <= f_true <= hi and default.std_pattern_px > 0
    assert measured.pattern.gradient_px is not None
    mirror = _board_cal(
        img, PatternOptions.from_readings(_board_readings(A, True), 0.01)
    )
    if yaw:
        assert abs(mirror.focal_length_px - measured.focal_length_px) > measured.std_px


def test_board_readings_refusals():
    A = printer_affine(1.0, 1.003, 0.2)
    img = _board_image(A, 25.0, 8)
    with pytest.raises(InputError, match="--cell or by --as-built"):
        _board_cal(img, PatternOptions.from_readings(_board_readings(A), 0.01), (1, 1))
    square = render_checkerboard(
        BOARD_CAM,
        rows=8,
        cols=8,
        square_mm=SQ,
        beta_deg=40.0,
        distance_mm=380.0,
        board_yaw_deg=25.0,
        noise=0.01,
        blur_px=0.6,
        rng=np.random.default_rng(9),
    ).image
    from focalgrid.calib import DetectionOptions

    with pytest.raises(InputError, match="cannot be told apart"):
        calibrate(
            square,
            CalibrationOptions(
                angle_deg=90.0,
                principal_point=BOARD_CAM.principal_point_px,
                detection=DetectionOptions(board=(7, 7)),
                pattern=PatternOptions.from_readings(
                    "120.1,120.0,169.8,169.8@120", 0.01
                ),
            ),
        )


def test_board_angle_estimate_fits_f_the_aspect_and_the_skew():
    """Four views of one board print (tilts 30-55 deg, turned -20..40 deg in its
    plane), first order in each view's cell: f, the cells' mismatch and skew
    jointly, the truth inside each 95 % interval; from three of them the aspect
    is no better than the default tolerance, and that is refused."""
    from focalgrid.calib import DetectionOptions
    from focalgrid.calib.core import quantile

    A = printer_affine(1.0, 1.003, 0.1)
    G = A.T @ A
    d_true = (G[0, 0] - G[1, 1]) / (G[0, 0] + G[1, 1])
    s_true = math.degrees(2 * G[0, 1] / (G[0, 0] + G[1, 1]))
    views = []
    for k, (beta, yaw) in enumerate([(40, 25), (30, -20), (55, 10), (45, 40)]):
        img = render_checkerboard(
            BOARD_CAM,
            rows=ROWS,
            cols=COLS,
            square_mm=SQ,
            beta_deg=beta,
            distance_mm=380.0,
            board_yaw_deg=yaw,
            print_affine=A,
            noise=0.01,
            blur_px=0.6,
            rng=np.random.default_rng(60 + k),
        ).image
        cal = calibrate(
            img,
            CalibrationOptions(
                angle_deg=90.0,
                principal_point=BOARD_CAM.principal_point_px,
                detection=DetectionOptions(board=BOARD),
                pattern=PatternOptions.process_default(),
            ),
        )
        views.append(ViewObservation.from_calibration(cal, f"{beta}/{yaw}"))
    j = fuse_views(views, estimate_angle=True)
    pat = j.pattern
    assert pat.cell_estimated == (True, True)
    lo, hi = j.ci95_px
    assert lo <= BOARD_CAM.focal_length_px <= hi
    z = [quantile(0.95, v) for v in pat.cell_dof]
    assert abs(pat.cell_mismatch - d_true) <= z[0] * pat.cell_mismatch_std
    assert abs(pat.cell_skew_deg - s_true) <= z[1] * pat.cell_skew_std_deg
    lo, hi = j.angle_ci95_deg
    assert lo <= 90.0 - s_true <= hi
    with pytest.raises(NotObservableError, match="cell's aspect"):
        fuse_views(views[:3], estimate_angle=True)
