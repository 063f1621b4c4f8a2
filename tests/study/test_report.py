"""study/report.py: each section of report.md from a small hand-made stage result."""

from __future__ import annotations

import pytest

from focalgrid.study import report as rp
from focalgrid.study.stages import BetaResult, ClaimResult, LensResult, NoiseResult
from focalgrid.study.stages.beta import fixed_fit, redesigned_fit
from focalgrid.study.stages.claim import claim_ratios, held_equal


def _stats(n=10, **kw):
    s = {
        "n": n,
        "bias_px": 0.1,
        "std_px": 1.0,
        "rms_px": 1.2,
        "mean_sigma_px": 1.1,
        "rms_over_sigma": 1.2 / 1.1,
        "coverage": 0.9,
        "coverage_ci95": [0.6, 0.98],
        "failures": 0,
        "seconds_per_image": 0.05,
    }
    s.update(kw)
    return s


def _lens() -> LensResult:
    rows = [
        {
            "label": "35 mm",
            "resolution": [640, 360],
            "lines_per_family": 7,
            "f_true": 622.2222,
            "f": 622.5,
            "sigma": 0.4,
            "ci95": [621.7, 623.3],
            "error_px": 0.2778,
            "error_pct": 0.04465,
            "inside": True,
            "pass": True,
        },
        {
            "label": "85 mm",
            "resolution": [640, 360],
            "error": "PatternNotFoundError: no lines",
            "pass": False,
        },
    ]
    seeds = {
        "seeds": 2,
        "cameras": [
            {
                "label": "35 mm",
                "renders": [
                    {"seed": 0, "error_px": 0.2778, "sigma": 0.4, "inside": True},
                    {"seed": 1, "error_px": -0.8, "sigma": 0.4, "inside": False},
                ],
            }
        ],
        "renders": 2,
        "inside": 1,
        "coverage": 0.5,
        "coverage_ci": [0.1, 0.9],
        "z_mean": -0.3,
        "z_std": 1.5,
    }
    noise = {
        "camera": "35 mm",
        "samples": 16,
        "pixel_noise_rms_grey": 0.5,
        "pixel_noise_rms_grey_max_in_edges": 2.25,
        "f_seed0": 622.5,
        "f_seed1": 622.0,
        "sigma": 0.4,
        "f_difference_px": 0.5,
    }
    return LensResult(rows=rows, seeds=seeds, render_noise=noise, all_pass=False)


def test_lens_result_to_dict_keys():
    assert list(_lens().to_dict()) == ["rows", "seeds", "render_noise", "all_pass"]


def test_lens_section():
    L = rp.lens_section(_lens().to_dict())
    assert L[0] == "## Lens sweep (clean renders)"
    assert (
        "| 35 mm (640×360) | 7 | 622.22 | 622.50 | 0.400 | [621.70, 623.30] "
        "| +0.278 | +0.0447 | yes |"
    ) in L
    assert (
        "| 85 mm (640×360) | – | – | failed: PatternNotFoundError: no lines "
        "| | | | | **no** |"
    ) in L
    assert "Goal: error < 0.05 % and truth inside, every row: **NOT met**." in L
    assert any(
        line.startswith("Render noise (35 mm, 16 samples, seeds 0 and 1): RMS 0.500")
        and "f differs by +0.500 px" in line
        and "(σ = 0.400 px)" in line
        for line in L
    )


def test_lens_seeds_section():
    L = rp.lens_seeds_section(_lens().seeds)
    assert L[0] == "### Every camera with 2 Cycles seeds"
    assert "| 35 mm | +0.69, -2.00 | 1/2 |" in L
    assert "inside **1 of 2** intervals (50 %, 95 % CI 10-90 %)" in L[2]
    assert rp.lens_seeds_section(None) == []


def test_lens_headline():
    rows = rp.lens_headline(_lens().to_dict())
    assert rows[0] == (
        "lens sweep: f error, truth inside the 95 % interval",
        "< 0.05 % and inside, every row",
        "largest error 0.0447 %; inside 1/2",
        "no",
    )
    assert rows[1][2] == "1/2 = 50 % [95 % CI 10-90]; error/σ std 1.50"


def _noise(opencv=True) -> NoiseResult:
    cond = {
        "condition": "noise 2 %",
        "degradation": {},
        "focalgrid": _stats(),
        "coverage_pass": True,
        "rms_pass": True,
    }
    failed = {
        "condition": "blur 1 px + noise 1 %",
        "degradation": {},
        "focalgrid": {"n": 0, "failures": 8},
        "coverage_pass": False,
        "rms_pass": False,
    }
    if opencv:
        cond.update(
            opencv=_stats(rms_px=2.4, seconds_per_image=0.2),
            rms_ratio=0.5,
            time_ratio=0.25,
            opencv_pass=False,
        )
    res = NoiseResult(
        camera="35 mm",
        f_true=622.2222,
        lines_per_family=7,
        trials=10,
        render_seeds=2,
        conditions=[cond, failed],
    )
    if opencv:
        res.opencv = {
            "tilt_prestudy": [
                {"tilt_deg": 40.0, "rms_px": 3.0, "failures": 0},
                {"tilt_deg": 50.0, "rms_px": 2.0, "failures": 1},
            ],
            "prestudy_condition": "noise 2 %",
            "best_tilt_deg": 50.0,
            "board": {"inner_corners": [9, 6], "width_mm": 300.0},
            "square_mm": 25.0,
            "distance_mm": 412.3,
            "grid_distance_mm": 201.7,
        }
    return res


def test_noise_result_to_dict():
    assert list(_noise(opencv=False).to_dict())[-1] == "conditions"
    assert list(_noise().to_dict())[-2:] == ["conditions", "opencv"]


def test_noise_section():
    L = rp.noise_section(_noise().to_dict())
    assert L[0] == (
        "## Noise study (35 mm, true f = 622.22 px, 10 trials per condition)"
    )
    assert "The trials cycle through 2 renders" in L[2]
    assert (
        "| noise 2 % | +0.100 | 1.000 | 1.200 | 1.100 | 1.09 | 90 % [60, 98] | 0 |" in L
    )
    assert "| blur 1 px + noise 1 % | – | – | – | – | – | – | 8 |" in L
    assert L[-2] == (
        "Goals: coverage in 90-98 % **NOT met**; RMS error within 25 % of the "
        "predicted σ **NOT met** (every condition)."
    )


def test_opencv_section():
    L = rp.opencv_section(_noise().to_dict())
    assert L[0] == "## Against OpenCV (one checkerboard view)"
    assert L[2].startswith("Checkerboard 9×6 inner corners, 300.0 mm wide")
    assert (
        "40° → RMS 3.000 px, 50° → RMS 2.000 px (1 not found); chosen **50°**" in L[2]
    )
    assert "| noise 2 % | 1.200 | 2.400 | 0.50 | 50 | 200 | 0.25 | 0 | **no** |" in L
    assert L[-2] == "Goal: RMS ratio ≤ 0.5 and time ratio ≤ 0.2 at every level."
    assert rp.opencv_section(_noise(opencv=False).to_dict()) == []


def test_noise_headline():
    rows = rp.noise_headline(_noise().to_dict())
    assert rows[0][2] == "90-90 %" and rows[0][3] == "yes"
    assert rows[2] == (
        "vs OpenCV checkerboard: RMS error ratio",
        "≤ 0.5 at every level",
        "0.50",
        "yes",
    )
    assert rows[3][2:] == ("0.25", "no")


def _claim() -> ClaimResult:
    def pattern(alpha, std, sigma):
        return {
            "alpha_deg": alpha,
            "beta_deg": 49.1066,
            "lines_per_family": 7,
            "distance_mm": 201.73,
            "plate_mm": [150.0, 120.5],
            **_stats(n=8, std_px=std, rms_px=std, mean_sigma_px=sigma),
        }

    o, s = pattern(63.43, 0.9, 0.85), pattern(90.0, 1.0, 1.0)
    return ClaimResult(
        noise="noise 2 %",
        trials=8,
        predicted_std_ratio=0.8843,
        optimal=o,
        square=s,
        held_equal=held_equal(201.73, 7),
        ratios=claim_ratios(o, s),
    )


def test_claim_ratios():
    c = _claim()
    assert c.ratios["measured_std_ratio"] == pytest.approx(0.9)
    assert c.ratios["predicted_sigma_ratio"] == pytest.approx(0.85)
    lo, hi = c.ratios["std_ratio_ci95"]
    assert lo < 0.9 < hi
    assert claim_ratios(c.optimal, {"n": 0}) == {}
    keys = list(c.to_dict())
    assert keys[:5] == ["noise", "trials", "predicted_std_ratio", "optimal", "square"]
    assert keys[-1] == "held_equal" and "std_ratio_ci95" in keys


def test_claim_section():
    c = _claim()
    L = rp.claim_section(c.to_dict())
    assert L[0] == "## The paper's claim: optimal vs square grid"
    assert (
        "| optimal | 63.43° | 49.11° | 7 | 201.7 | 150.0 × 120.5 | 0.900 | 0.900 "
        "| 0.850 | 90 % |"
    ) in L
    assert any(
        line.startswith("Measured std ratio optimal/square: **0.900** (95 % CI [")
        and "8 trials each, noise 2 %); RMS ratio 0.900;" in line
        and line.endswith("the paper: 0.8843.")
        for line in L
    )
    assert L[-2].startswith("Held equal: camera (lens, sensor, frame")
    assert "(201.7 mm), lines per family (N = 7), stroke width in the image" in L[-2]
    head = rp.claim_headline(c.to_dict())
    assert head[0][1] == "the paper's 0.884" and head[0][3] == "yes"


def _beta() -> BetaResult:
    def row(b, std, var, n=6):
        return {"beta_deg": b, "theory_var_eq31": var, **_stats(n=n, std_px=std)}

    rows = [row(40.0, 1.2, 1.0), row(49.1066053, 1.0, 0.8), row(58.0, 1.1, 0.9)]
    fixed = [
        row(40.0, 1.3, 1.25),
        row(49.1066053, 1.0, 1.0),
        {"beta_deg": 58.0, "theory_var_eq31": 1.21, "n": 0, "failures": 6},
    ]
    return BetaResult(
        noise="noise 2 %",
        trials=6,
        rows=rows,
        fixed_pattern_rows=fixed,
        beta_star_deg=49.1066053,
        fixed_fit=fixed_fit(fixed),
        redesigned_fit=redesigned_fit(rows),
    )


def test_beta_fits():
    b = _beta()
    assert b.fixed_fit == {}  # two usable rows only
    assert b.redesigned_fit["argmin_measured_std_beta_deg"] == pytest.approx(49.1066053)
    assert 40.0 < b.redesigned_fit["parabola_min_beta_deg"] < 58.0
    d = b.to_dict()
    assert list(d)[:5] == [
        "noise",
        "trials",
        "rows",
        "fixed_pattern_rows",
        "beta_star_deg",
    ]
    assert "fixed_parabola_min_beta_deg" not in d


def test_beta_section():
    L = rp.beta_section(_beta().to_dict())
    assert L[0] == (
        "## The pose: error vs β (optimal α, noise 2 %, 6 trials per β, same "
        "distance and N)"
    )
    assert "| 40.00° | 1.200 | 1.200 | 1.100 | 90 % | 0 |" in L
    assert any(line.startswith("(a) Above, the pattern is **redesigned") for line in L)
    # the fixed pattern: eq. 31 relative to β* and the measured std relative to β*'s
    assert "| 40.00° | 1.300 | 1.200 | 1.100 | 90 % | 1.118 | 1.300 | 0 |" in L
    assert "| 58.00° | – | – | – | – | 1.100 | – | 6 |" in L
    assert L[-1] == ""
    assert rp.beta_headline(_beta().to_dict()) == [
        (
            "β sweep (pattern redesigned to fill the frame at each β)",
            "(no goal: the plate grows with β)",
            "smallest measured error at 49.1°",
            "–",
        )
    ]


def test_provenance_figures_errors():
    runs = {
        "noise": {
            "date_utc": "2026-01-02 03:04:05",
            "git_commit": "abc1234",
            "calibrator_fingerprint": "f00",
            "seconds": 12.4,
            "cached_trials": {
                "conditions": 2,
                "first_utc": "2026-01-01 00:00:00",
                "last_utc": "2026-01-01 00:10:00",
                "commits": ["abc1234"],
                "seconds": 30.0,
                "unknown": 1,
            },
        }
    }
    L = rp.provenance_section(runs)
    assert L[-2] == (
        "| noise | 2026-01-02 03:04:05 (2 Monte Carlo conditions were taken from the "
        "cache: run 2026-01-01 00:00:00 to 2026-01-01 00:10:00 UTC at `abc1234`, "
        "30 s; 1 of unknown date) | `abc1234` | `f00` | 12 |"
    )
    assert rp.figures_section(["fig_beta.png"]) == [
        "## Figures",
        "",
        "![fig_beta.png](fig_beta.png)",
        "",
    ]
    assert rp.errors_section({"lens": "X: y"}) == [
        "## Stages that failed",
        "",
        "- lens: X: y",
        "",
    ]
    assert rp.provenance_section({}) == rp.errors_section({}) == []


def _report(**sections) -> dict:
    return {
        "quick": True,
        "samples": 16,
        "seed": 2026,
        "seconds": 30.0,
        "machine": {
            "date_utc": "2026-01-02 03:04:05",
            "host": "vm",
            "cpu": "cpu",
            "cpus_available": 2,
            "blender": "5.2",
            "opencv": "5.1",
            "python": "3.13",
            "git_commit": "abc",
            "calibrator_fingerprint": "f00",
        },
        "errors": {},
        **sections,
    }


def test_header_and_whole_report():
    rep = _report(
        lens=_lens().to_dict(),
        noise=_noise().to_dict(),
        claim=_claim().to_dict(),
        beta=_beta().to_dict(),
        complete=False,
    )
    L = rp.header_section(rep)
    assert L[2].startswith("Mode: **quick (smoke test)**; made 2026-01-02 03:04:05 UTC")
    assert "wall time 0.5 min; Cycles 16 samples; seed 2026." in L[2]
    assert L[2].endswith(" **Partial report: the study did not finish.**")
    assert L[4] == "Rerun: `focalgrid study --quick`."
    md = rp.format_report(rep)
    order = [
        "## Summary",
        "## Lens sweep",
        "### Every camera",
        "## Noise study",
        "## Against OpenCV",
        "## The paper's claim",
        "## The pose",
    ]
    at = [md.index(h) for h in order]
    assert at == sorted(at)
    assert md.count("\n| lens sweep") == 2 and md.endswith("| 6 |\n")
    assert rp.format_report(_report()).count("\n") == 5  # header only


def test_report_md_as_before_the_restructuring():
    """``data/quick_report.{json,md}``: a ``focalgrid study --quick`` made by the
    study before it was split into sections (commit c0e945f, addon/study.py); the
    Markdown of that report.json must be the same, character for character."""
    import json
    from pathlib import Path

    data = Path(__file__).with_name("data")
    report = json.loads((data / "quick_report.json").read_text())
    assert rp.format_report(report) == (data / "quick_report.md").read_text()
