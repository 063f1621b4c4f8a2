"""Issue 7 on real photos: OpenCV's twelve sample views (../shared/data/opencv-left),
checkerboard rows and columns at 90°, principal point (342.05, 235.98), reference
f = 536.45 px from a 12-view calibration.

Runs ``scripts/real_photos.py``, whose every cell is one call of the product's
``calibrate()`` with ``board=(9, 6)`` (the table in docs/real-photos.md), and the
CLI itself on one view. Known misses are marked ``xfail(strict=True)``: they fail
today and the mark makes the test fail if they start passing unnoticed.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT.parent / "shared/data/opencv-left"

pytestmark = pytest.mark.skipif(
    not (DATA / "left01.jpg").is_file(), reason=f"sample photos not found in {DATA}"
)

STRONG = ["left02", "left05", "left06", "left08", "left09", "left11", "left13"]
WEAK = ["left01", "left03", "left04", "left07", "left12"]


def _script():
    name = "focalgrid_real_photos_script"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts/real_photos.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def table():
    rp = _script()
    results = rp.run_all(DATA)
    return {m: {r.name: r for r in rs} for m, rs in results.items()}


@pytest.mark.slow
def test_all_twelve_views_found(table):
    for rs in table.values():
        assert sorted(rs) == sorted(STRONG + WEAK)


def test_ignoring_distortion_is_far_off(table):
    errs = [
        abs(r.error_pct())
        for r in table["no distortion"].values()
        if math.isfinite(r.f)
    ]
    assert np.median(errs) > 5.0 and max(errs) > 20.0


_LEFT06 = pytest.mark.xfail(
    strict=True,
    reason="left06: -1.8 % (reference) / +4.2 % (estimated k1) at 4-5 sigma; a "
    "systematic error the noise-based interval does not carry (docs/real-photos.md)",
)
_LEFT09 = pytest.mark.xfail(
    strict=True,
    reason="left09: -1.2 % with the reference distortion at 4 sigma "
    "(docs/real-photos.md)",
)
_COVER_MISSES = {"left06": _LEFT06, "left09": _LEFT09}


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


_LEFT09_FILE = pytest.mark.xfail(
    strict=True,
    reason="left09: -1.2 % at 2.3-2.5 sigma even with the camera file's covariance; "
    "one miss in seven 95 % intervals has probability 0.26 (docs/real-photos.md)",
)


def _lens_modes():
    rp = _script()
    return [rp.LENS_ALL, rp.LENS_LOO]


@pytest.mark.parametrize("mode", _lens_modes())
@pytest.mark.parametrize(
    "view",
    [pytest.param(v, marks=_LEFT09_FILE) if v == "left09" else v for v in STRONG],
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
    """The seven views' standardised errors (f - 536.45) / sigma: with the camera
    file's covariance their sum of squares is consistent with chi^2(7) (below its
    99 % quantile, 18.5); taking the reference distortion as exact is not."""
    from scipy.stats import chi2

    q99 = chi2.ppf(0.99, len(STRONG))

    def chi_square(mode):
        return sum(
            ((table[mode][v].f - 536.45) / table[mode][v].std) ** 2 for v in STRONG
        )

    assert chi_square(_script().LENS_ALL) < q99
    assert chi_square("reference, camera file") > q99


@pytest.mark.parametrize("view", STRONG)
def test_reference_distortion_tentative_f_within_3pct(table, view):
    """--distortion without the calibration's own f: normalised by the tentative f
    (the fixed point f = F(f) is solved, not iterated by substitution)."""
    r = table["reference, tentative f"][view]
    assert r.refused is None
    assert abs(r.error_pct()) <= 3.0


@pytest.mark.parametrize(
    "view", [pytest.param(v, marks=_LEFT06) if v == "left06" else v for v in STRONG]
)
def test_estimated_distortion_within_3pct(table, view):
    r = table["estimated k1"][view]
    assert r.refused is None
    assert abs(r.error_pct()) <= 3.0


@pytest.mark.parametrize("view", STRONG)
def test_estimated_division_model_within_3pct(table, view):
    """``--estimate-distortion division``: one parameter that fits this strongly
    barrel-distorting lens better than OpenCV's k1 alone (over the frame, against
    the reference model: 0.9 px RMS against 2.2 px)."""
    r = table["estimated (division model)"][view]
    assert r.refused is None
    assert abs(r.error_pct()) <= 3.0
    assert r.distortion["model"] == "division"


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


def test_estimated_k1_has_standard_errors(table):
    for r in table["estimated k1"].values():
        d = r.distortion
        assert d is not None and d["estimated"]
        assert -0.35 < d["k1"] < -0.2
        assert 0 < d["std"]["k1"] < 0.02
        assert r.std_distortion > 0


def test_markdown_table(table, tmp_path):
    rp = _script()
    results = {m: list(rs.values()) for m, rs in table.items()}
    md = rp.to_markdown(results)
    assert md.count("| left") >= 24  # the main table + the k1 table
    assert "conditional" in md
    readme = rp.to_readme_markdown(results)
    assert readme.count("\n| left") == 12 and "focalgrid lens" in readme


def test_edge_method_never_crashes():
    """Without --board (the board-size-free edge method) every view gives a
    result or the project's own error; left13 used to crash in kappa."""
    from focalgrid.calib.errors import FocalgridError
    from focalgrid.calib.pipeline import CalibrationOptions, calibrate

    rp = _script()
    for view in ("left06", "left13"):
        for kw in (
            {},
            {"distortion": rp.MODES["reference, camera file"]["distortion"]},
            {"estimate_distortion": "k1"},
        ):
            try:
                cal = calibrate(
                    DATA / f"{view}.jpg",
                    CalibrationOptions(
                        target="checkerboard",
                        angle_deg=90.0,
                        principal_point=rp.REFERENCE_PP,
                        **kw,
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
    """The product path as a user types it: the default estimates k1."""
    import json

    from focalgrid.cli import main

    rc = main([*_LEFT08, "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["board"] == [9, 6]
    assert out["distortion"]["estimated"] and out["std_distortion_px"] > 0
    assert out["conditional_on_principal_point"]
    lo, hi = out["ci_px"]
    assert lo <= 536.45 <= hi
    assert abs(out["focal_length_px"] / 536.45 - 1) < 0.03
    rc = main([*_LEFT08, "--distortion=-0.2659,-0.0414,0.0020,-0.0003,0.2419@536.45"])
    text = capsys.readouterr().out
    assert rc == 0
    assert "conditional on the principal point (342.05, 235.98)" in text
    assert "distortion     given" in text


def test_cli_refuses_a_near_fronto_parallel_view(capsys):
    from focalgrid.cli import main

    args = ["calibrate", str(DATA / "left04.jpg"), "--angle", "90", "--board", "9x6"]
    assert main([*args, "--principal-point", "342.05,235.98"]) == 2
    assert "fronto-parallel" in capsys.readouterr().err
