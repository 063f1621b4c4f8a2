"""Issue 7 on real photos: OpenCV's twelve sample views (../shared/data/opencv-left),
checkerboard rows and columns at 90°, principal point (342.05, 235.98), reference
f = 536.45 px from a 12-view calibration.

Runs ``scripts/real_photos.py``, whose every cell is one call of the product's
``calibrate()`` with ``board=(9, 6)`` (the table in docs/real-photos.md), and the
CLI itself on one view. Known misses are marked ``xfail(strict=True)``: they fail
today and the mark makes the test fail if they start passing unnoticed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from focalgrid.calib.camera.distortion import Distortion

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT.parent / "shared/data/opencv-left"

pytestmark = pytest.mark.skipif(
    not (DATA / "left01.jpg").is_file(), reason=f"sample photos not found in {DATA}"
)

STRONG = ["left02", "left05", "left06", "left08", "left09", "left11", "left13"]
WEAK = ["left01", "left03", "left04", "left07", "left12"]


#: OpenCV's single view with the corners undistorted at the reference f (the
#: distortion normalised by its own f, as "reference, camera file").
OPENCV_AT_F = "OpenCV single view, corners undistorted (reference f)"


def _script():
    """scripts/real_photos.py (scripts/ is on pytest's pythonpath)."""
    import real_photos

    return real_photos


@pytest.fixture(scope="module")
def table():
    rp = _script()
    results = rp.run_all(DATA)
    return {m: {r.name: r for r in rs} for m, rs in results.items()}


@pytest.mark.slow
def test_all_twelve_views_found(table):
    for rs in table.values():
        assert sorted(rs) == sorted(STRONG + WEAK)


def test_ignoring_distortion_is_refused(table):
    """Taken as a pinhole this lens gives f off by up to +59 % (OpenCV's own single
    view, README of the data); the board's corners contradict a pinhole (k1 fitted
    with f is far from 0), so every view is refused with what to supply."""
    for r in table["no distortion"].values():
        assert r.refused and not math.isfinite(r.f), (r.name, r.f)
        assert "--camera-file" in r.refused and "--distortion" in r.refused


_LEFT11 = pytest.mark.xfail(
    strict=True,
    reason="left11: -1.0 % at 3.5 sigma (its jackknife sigma, 1.5 px, is the "
    "smallest of the seven); the seven views' sum of z^2 is consistent with "
    "chi^2(7) (test_interval_consistency_chi_square; docs/real-photos.md)",
)
_COVER_MISSES = {"left11": _LEFT11}


@pytest.mark.parametrize("mode", ["reference, camera file", "reference, tentative f"])
@pytest.mark.parametrize("view", STRONG)
def test_reference_distortion_within_1_5pct(table, mode, view):
    """Issue 13: every view tilted >= 24 degrees within 1.5 % with the reference
    distortion (normalised by its own f, or by the f being estimated)."""
    r = table[mode][view]
    assert r.refused is None
    assert abs(r.error_pct()) <= 1.5


@pytest.mark.parametrize("mode", ["reference, camera file", "reference, tentative f"])
def test_median_error_no_worse_than_opencv(table, mode):
    """Issue 13: the median |error| over the seven views is no worse than OpenCV's
    one-view calibrateCamera on the same corners with the same assumptions (the
    same distortion convention)."""
    other = {
        "reference, camera file": OPENCV_AT_F,
        "reference, tentative f": _script().OPENCV_MODE,
    }[mode]
    ours = np.median([abs(table[mode][v].error_pct()) for v in STRONG])
    theirs = np.median([abs(table[other][v].error_pct()) for v in STRONG])
    assert ours <= theirs + 0.02, (ours, theirs)


@pytest.mark.parametrize("view", STRONG)
def test_reference_distortion_within_2pct(table, view):
    r = table["reference, camera file"][view]
    assert r.refused is None
    assert abs(r.error_pct()) <= 2.0


@pytest.mark.parametrize(
    "view",
    [
        pytest.param(v, marks=_COVER_MISSES[v]) if v in _COVER_MISSES else v
        for v in STRONG
    ],
)
def test_reference_distortion_interval_contains_truth(table, view):
    r = table["reference, camera file"][view]
    assert r.covers()


_LEFT11_FILE = pytest.mark.xfail(
    strict=True,
    reason="left11: -1.0 % at 2.6 sigma even with the camera file's covariance; "
    "one miss in seven 95 % intervals has probability 0.26 (docs/real-photos.md)",
)


def _lens_modes():
    rp = _script()
    return [rp.LENS_ALL, rp.LENS_LOO]


@pytest.mark.parametrize("mode", _lens_modes())
@pytest.mark.parametrize(
    "view",
    [pytest.param(v, marks=_LEFT11_FILE) if v == "left11" else v for v in STRONG],
)
def test_camera_file_covariance_interval_contains_truth(table, mode, view):
    """With the lens calibration's covariance (``focalgrid lens``, jackknife over
    views) propagated, the reference distortion's own uncertainty widens the
    interval where the view is sensitive to it (left06: to p1)."""
    r = table[mode][view]
    assert r.refused is None
    assert r.extra["std_camera_px"] > 0
    assert r.covers(), (r.f, r.half)


@pytest.mark.parametrize("view", STRONG)
def test_camera_file_covariance_within_2pct(table, view):
    r = table[_script().LENS_ALL][view]
    assert abs(r.error_pct()) <= 2.0


@pytest.mark.parametrize("mode", _lens_modes())
def test_camera_file_covariance_weak_views_refused_or_covered(table, mode):
    for view in WEAK:
        r = table[mode][view]
        assert r.refused or r.covers(), (view, r.f, r.std)


def test_interval_consistency_chi_square(table):
    """The seven views' standardised errors (f - 536.45) / sigma: their sum of
    squares is consistent with chi^2(7) (below its 99 % quantile, 18.5) with the
    camera file's covariance and also with the reference distortion and principal
    point taken as exact (sigma from the grouped jackknife over corner rows and
    columns carries what the residuals do not)."""
    from scipy.stats import chi2

    q99 = chi2.ppf(0.99, len(STRONG))

    def chi_square(mode):
        return sum(
            ((table[mode][v].f - 536.45) / table[mode][v].std) ** 2 for v in STRONG
        )

    assert chi_square(_script().LENS_ALL) < q99
    assert chi_square("reference, camera file") < q99
    assert chi_square("reference, tentative f") < q99
    # and not trivially: the first-order sigma from the residuals alone is too small
    assert (
        sum(
            (
                (table["reference, camera file"][v].f - 536.45)
                / table["reference, camera file"][v].extra["std_formal_px"]
            )
            ** 2
            for v in STRONG
        )
        > q99
    )


@pytest.mark.parametrize("view", STRONG)
def test_reference_distortion_tentative_f_within_3pct(table, view):
    """--distortion without the calibration's own f: normalised by the tentative f
    (the fixed point f = F(f) is solved, not iterated by substitution)."""
    r = table["reference, tentative f"][view]
    assert r.refused is None
    assert abs(r.error_pct()) <= 3.0


_ESTIMATED = ["estimated k1", "estimated k1, k2", "estimated (division model)"]


@pytest.mark.parametrize("mode", _ESTIMATED)
@pytest.mark.parametrize("view", STRONG)
def test_estimated_distortion_within_3pct_or_refused(table, mode, view):
    """Issue 13: with the distortion estimated from the one view, an answer within
    3 % whose interval misses the truth by no more than 3 sigma, or a refusal that
    names what to supply (on this lens: refused, k1 is far from 0 and one view of
    a 9x6 board does not pin it down)."""
    r = table[mode][view]
    if r.refused:
        assert "--camera-file" in r.refused and "--distortion" in r.refused
        return
    assert abs(r.error_pct()) <= 3.0
    assert abs(r.f - 536.45) <= 3 * r.std


@pytest.mark.parametrize(
    "mode",
    [
        "reference, camera file",
        "reference, tentative f",
        "estimated k1",
        "estimated (division model)",
    ],
)
def test_weak_views_are_refused_or_covered(table, mode):
    for view in WEAK:
        r = table[mode][view]
        assert r.refused or r.covers(), (view, r.f, r.std)


def test_estimated_k1_is_reported_in_the_refusal(table):
    """The refusal quotes the k1 the view gave, with its standard error."""
    import re

    for r in table["estimated k1"].values():
        m = re.search(r"k1 = ([-+0-9.]+) \+- ([0-9.]+)", r.refused or "")
        assert m, r.refused
        assert -0.35 < float(m.group(1)) < -0.2 and 0 < float(m.group(2)) < 0.03


def test_markdown_table(table, tmp_path):
    rp = _script()
    results = {m: list(rs.values()) for m, rs in table.items()}
    md = rp.to_markdown(results)
    assert md.count("| left") >= 19  # the main table + focalgrid against OpenCV
    assert "Σz²" in md and "OpenCV" in md
    assert "conditional" in md
    readme = rp.to_readme_markdown(results)
    assert readme.count("\n| left") == 12 and "focalgrid lens" in readme


def test_edge_method_never_crashes():
    """Without --board (the board-size-free edge method) every view gives a
    result or the project's own error; left13 used to crash in kappa."""
    from focalgrid.calib import (
        CalibrationOptions,
        DetectionOptions,
        LensOptions,
        calibrate,
    )
    from focalgrid.calib.core.errors import FocalgridError

    rp = _script()
    for view in ("left06", "left13"):
        for lens in (
            LensOptions(),
            rp.MODES["reference, camera file"]["lens"],
            LensOptions(estimate="k1"),
        ):
            try:
                cal = calibrate(
                    DATA / f"{view}.jpg",
                    CalibrationOptions(
                        angle_deg=90.0,
                        principal_point=rp.REFERENCE_PP,
                        detection=DetectionOptions(target="checkerboard"),
                        lens=lens,
                    ),
                )
            except FocalgridError:
                continue
            assert math.isfinite(cal.focal_length_px) and cal.std_px > 0


#: ``focalgrid calibrate`` on left08 as a user types it (options follow).
_LEFT08 = [
    "calibrate",
    str(DATA / "left08.jpg"),
    "--angle",
    "90",
    "--principal-point",
    "342.05,235.98",
    "--board",
    "9x6",
]


def test_cli_board_with_estimated_distortion(capsys):
    """The product path as a user types it: the default estimates k1, which this
    lens refuses (exit 2, naming what to supply); the reference distortion in the
    space form (leading minus) answers."""
    import json

    from focalgrid.cli import main

    rc = main([*_LEFT08, "--json"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--camera-file" in err and "--distortion" in err
    for dist in (
        ["--distortion", "-0.2659,-0.0414,0.0020,-0.0003,0.2419@536.45"],
        ["--distortion=-0.2659,-0.0414,0.0020,-0.0003,0.2419@536.45"],
    ):
        rc = main([*_LEFT08, *dist, "--json"])
        out = json.loads(capsys.readouterr().out)
        assert rc == 0
        assert out["board"] == [9, 6] and out["distortion_source"] == "given"
        assert out["conditional_on_principal_point"]
        lo, hi = out["ci_px"]
        assert lo <= 536.45 <= hi
        assert abs(out["focal_length_px"] / 536.45 - 1) < 0.015
    rc = main([*_LEFT08, "--distortion", "-0.2659,-0.0414,0.0020,-0.0003,0.2419"])
    text = capsys.readouterr().out
    assert rc == 0
    assert "conditional on the principal point (342.05, 235.98)" in text
    assert "distortion     given" in text


def test_cli_refuses_a_near_fronto_parallel_view(capsys):
    from focalgrid.cli import main

    args = ["calibrate", str(DATA / "left04.jpg"), "--angle", "90", "--board", "9x6"]
    args += ["--distortion", "-0.2659,-0.0414,0.0020,-0.0003,0.2419"]
    assert main([*args, "--principal-point", "342.05,235.98"]) == 2
    assert "fronto-parallel" in capsys.readouterr().err


def test_calibrate_photo_board_as_the_blender_operator():
    """The Blender operator's path (calib.photo.calibrate_photo with the
    Checkerboard field): the board with the reference distortion within 1.5 %
    inside its interval, also with the size found ('auto'); the operator's
    default (k1 estimated) refused with what to supply."""
    from focalgrid.calib.core.errors import FocalgridError
    from focalgrid.calib.photo import DistortionSetup, PhotoSetup, calibrate_photo

    rp = _script()
    given = PhotoSetup(
        DistortionSetup.GIVEN,
        coefficients=Distortion(*rp.REFERENCE_DIST),
        principal_point=rp.REFERENCE_PP,
    )
    for kw in ({"board": "9x6"}, {"target": "checkerboard"}):
        out = calibrate_photo(DATA / "left08.jpg", given, alpha_deg=66.4, **kw)
        lo, hi = out.calibration.ci95_px
        assert lo <= 536.45 <= hi
        assert abs(out.focal_length_px / 536.45 - 1) < 0.015
        assert "every corner of the 9x6 board" in out.message
        assert out.to_dict()["ci95_px"] == [lo, hi]
    estimated = PhotoSetup(
        DistortionSetup.ESTIMATED,
        principal_point=rp.REFERENCE_PP,
        distortion_required=False,
    )
    with pytest.raises(FocalgridError, match="--camera-file"):
        calibrate_photo(DATA / "left08.jpg", estimated, alpha_deg=66.4, board="9x6")


def test_cli_without_board_finds_the_size(capsys):
    """No --board: the size is found (9x6) and every corner used."""
    import json

    from focalgrid.cli import main

    argv = [
        "calibrate",
        str(DATA / "left09.jpg"),
        "--target",
        "checkerboard",
        "--angle",
        "90",
        "--principal-point",
        "342.05,235.98",
        "--distortion",
        "-0.2659,-0.0414,0.0020,-0.0003,0.2419",
        "--json",
    ]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["board"] == [9, 6] and "size found" in out["method"]
    lo, hi = out["ci95_px"]
    assert lo <= 536.45 <= hi


def test_board_size_found_on_every_view():
    """Without --board the size is found, 9x6, on all twelve photos, the same
    every run (OpenCV's RNG seeded)."""
    from focalgrid.calib.checkerboard.corners import find_board_size
    from focalgrid.calib.core.imageio import load_image

    for view in (*STRONG, *WEAK):
        g = load_image(DATA / f"{view}.jpg")
        assert find_board_size(g) == (9, 6), view
    g = load_image(DATA / "left12.jpg")
    assert {find_board_size(g) for _ in range(3)} == {(9, 6)}
