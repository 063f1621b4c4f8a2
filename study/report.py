"""The Markdown report (``report.md``), one function per section, each built from
its section of report.json (a stage result's ``to_dict()``); and the writer of
report.json, report.md and the figures."""

from __future__ import annotations

import math
from pathlib import Path

from .cache import write_json
from .config import (
    GOAL_LENS_ERROR_PCT,
    GOAL_OPENCV_RMS_RATIO,
    GOAL_OPENCV_TIME_RATIO,
)
from .figures import write_figures

Row = tuple[str, str, str, str]


def fmt(v, spec: str = ".3f", none: str = "–") -> str:
    """``v`` formatted with ``spec``; ``none`` for None, yes / **no** for bools."""
    if v is None:
        return none
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    return format(v, spec)


def span(values, spec: str = ".2f") -> str:
    """ "lo-hi" of the values, or one value when both round alike."""
    lo, hi = format(min(values), spec), format(max(values), spec)
    return lo if lo == hi else f"{lo}-{hi}"


def cached_note(cached: dict | None) -> str:
    """The provenance table's note for Monte Carlo results taken from the cache
    (same configuration and calibrator sources, run earlier)."""
    if not cached:
        return ""
    when = cached["first_utc"]
    if cached["last_utc"] and cached["last_utc"] != when:
        when = f"{when} to {cached['last_utc']}"
    commits = ", ".join(f"`{c}`" for c in cached["commits"]) or "unknown commit"
    n = cached["conditions"]
    what = (
        "1 Monte Carlo condition was" if n == 1 else f"{n} Monte Carlo conditions were"
    )
    note = (
        f" ({what} taken from the cache: run {when} UTC at {commits}, "
        f"{cached['seconds']:.0f} s)"
    )
    if cached.get("unknown"):
        note = note[:-1] + f"; {cached['unknown']} of unknown date)"
    return note


# --- the summary table ---


def lens_headline(lens: dict | None) -> list[Row]:
    """The summary rows of the lens sweep (and its seeds)."""
    if not (lens and lens.get("rows")):
        return []
    r = lens["rows"]
    ok = [x for x in r if "f" in x]
    worst = max((abs(x["error_pct"]) for x in ok), default=float("nan"))
    n_in = sum(x["inside"] for x in ok)
    rows = [
        (
            "lens sweep: f error, truth inside the 95 % interval",
            f"< {GOAL_LENS_ERROR_PCT} % and inside, every row",
            f"largest error {worst:.4f} %; inside {n_in}/{len(r)}",
            "yes" if lens["all_pass"] else "no",
        )
    ]
    sd = lens.get("seeds")
    if sd:
        lo, hi = sd["coverage_ci"]
        rows.append(
            (
                f"lens sweep, {sd['seeds']} Cycles seeds per camera: coverage "
                "of the 95 % interval",
                "(no goal: one render is one draw)",
                f"{sd['inside']}/{sd['renders']} = {100 * sd['coverage']:.0f} % "
                f"[95 % CI {100 * lo:.0f}-{100 * hi:.0f}]; error/σ std "
                f"{fmt(sd['z_std'], '.2f')}",
                "–",
            )
        )
    return rows


def noise_headline(noise: dict | None) -> list[Row]:
    """The summary rows of the noise study and the OpenCV baseline."""
    conds = [c for c in (noise or {}).get("conditions", []) if c["focalgrid"].get("n")]
    if not conds:
        return []
    cov = [c["focalgrid"]["coverage"] for c in conds]
    ros = [c["focalgrid"]["rms_over_sigma"] for c in conds]
    rows = [
        (
            f"noise study: coverage of the 95 % interval ({noise['trials']} "
            "trials per condition)",
            "90-98 % in every condition",
            f"{100 * min(cov):.0f}-{100 * max(cov):.0f} %",
            "yes" if all(c["coverage_pass"] for c in conds) else "no",
        ),
        (
            "noise study: RMS error / mean predicted σ",
            "within 25 % (0.75-1.25)",
            f"{min(ros):.2f}-{max(ros):.2f}",
            "yes" if all(c["rms_pass"] for c in conds) else "no",
        ),
    ]
    oc = [c for c in conds if c.get("rms_ratio") is not None]
    if oc:
        rr = [c["rms_ratio"] for c in oc]
        tr = [c["time_ratio"] for c in oc]
        rows.append(
            (
                "vs OpenCV checkerboard: RMS error ratio",
                f"≤ {GOAL_OPENCV_RMS_RATIO} at every level",
                span(rr),
                "yes" if max(rr) <= GOAL_OPENCV_RMS_RATIO else "no",
            )
        )
        rows.append(
            (
                "vs OpenCV checkerboard: time per image ratio",
                f"≤ {GOAL_OPENCV_TIME_RATIO} at every level",
                span(tr),
                "yes" if max(tr) <= GOAL_OPENCV_TIME_RATIO else "no",
            )
        )
    return rows


def claim_headline(claim: dict | None) -> list[Row]:
    """The summary row of the paper's claim."""
    if not (claim and "measured_std_ratio" in claim):
        return []
    lo, hi = claim["std_ratio_ci95"]
    return [
        (
            "optimal vs square grid: std ratio of f",
            f"the paper's {claim['predicted_std_ratio']:.3f}",
            f"{claim['measured_std_ratio']:.3f} [95 % CI {lo:.3f}-{hi:.3f}]",
            "yes" if lo <= claim["predicted_std_ratio"] <= hi else "no",
        )
    ]


def beta_headline(beta: dict | None) -> list[Row]:
    """The summary rows of the β sweeps."""
    rows = []
    if beta and beta.get("fixed_parabola_min_beta_deg") is not None:
        bmin = beta["fixed_parabola_min_beta_deg"]
        rows.append(
            (
                "β sweep (one pattern turned to each β): minimum of the error curve",
                f"near β* = {beta['beta_star_deg']:.1f}°",
                f"{bmin:.1f}° (parabola fit); smallest measured at "
                f"{beta['fixed_argmin_measured_std_beta_deg']:.1f}°",
                "yes" if abs(bmin - beta["beta_star_deg"]) <= 5.0 else "no",
            )
        )
    if beta and beta.get("argmin_measured_std_beta_deg") is not None:
        rows.append(
            (
                "β sweep (pattern redesigned to fill the frame at each β)",
                "(no goal: the plate grows with β)",
                "smallest measured error at "
                f"{beta['argmin_measured_std_beta_deg']:.1f}°",
                "–",
            )
        )
    return rows


def optics_headline(optics: dict | None) -> list[Row]:
    """The summary rows of the real-optics stage."""
    rows = [r for r in (optics or {}).get("rows", []) if "f" in r["clean"]]
    if not rows:
        return []
    dist = [r for r in rows if r["kind"] == "distortion"]
    worst = max(abs(r["clean"]["error_pct"]) for r in rows)
    n_in = sum(r["clean"]["inside"] for r in rows)
    k1_worst = max(
        (abs(r["clean"].get("k1_error_pct") or math.inf) for r in dist), default=0.0
    )
    out = [
        (
            "real optics (f-numbers, distortion): f error on the clean render, "
            "truth inside",
            f"< {GOAL_LENS_ERROR_PCT} % and inside"
            + (", k1 within 5 %" if dist else ""),
            f"largest error {worst:.4f} %; inside {n_in}/{len(rows)}"
            + (f"; largest k1 error {k1_worst:.2f} %" if dist else ""),
            "yes" if optics["all_pass"] else "no",
        )
    ]
    cov = [r["focalgrid"]["coverage"] for r in rows if r["focalgrid"].get("n")]
    if cov:
        out.append(
            (
                f"real optics: coverage of the 95 % interval ({optics['trials']} "
                f"trials of {optics['noise']} per condition)",
                "90-98 % in every condition (within its Wilson interval)",
                f"{100 * min(cov):.0f}-{100 * max(cov):.0f} %",
                "yes" if all(r["coverage_pass"] for r in rows) else "no",
            )
        )
    return out


def asmade_headline(asmade: dict | None) -> list[Row]:
    """The summary row of the pattern as made."""
    rows = (asmade or {}).get("rows") or []
    if not rows:
        return []
    worst = asmade.get("worst_rel_error")
    under = sum(1 for r in rows if r["ok"] and not r["checked"])
    return [
        (
            "pattern as made: f shift of mis-made prints (scale, skew, bow) against "
            "the design's tolerances",
            f"within {100 * asmade['rel_tolerance']:g} % wherever the shift is "
            f"≥ {asmade['min_z']:g}σ",
            f"{asmade['confirmed']}/{asmade['checked']} checked prints"
            + ("" if worst is None else f" (worst {100 * worst:.1f} %)")
            + (f"; {under} under {asmade['min_z']:g}σ" if under else ""),
            "yes" if asmade["all_confirmed"] else "no",
        )
    ]


def camera_headline(camera: dict | None) -> list[Row]:
    """The summary row of the camera pipeline stage: green's coverage per
    condition, and luma's under lateral CA."""
    rows = [r for r in (camera or {}).get("conditions", []) if r["g"].get("n")]
    if not rows:
        return []
    cov = [r["g"]["coverage"] for r in rows]
    n_pass = sum(r["coverage_pass"] for r in rows)
    return [
        (
            f"camera pipeline ({len(rows)} conditions, {camera['trials']} trials "
            "each): coverage of green's 95 % interval",
            "90-98 % in every condition",
            f"{100 * min(cov):.0f}-{100 * max(cov):.0f} %; {n_pass}/{len(rows)} "
            "conditions within",
            "yes" if n_pass == len(rows) else "no",
        )
    ]


def headline(report: dict) -> list[Row]:
    """The summary table: (claim, goal, measured, met?) per goal of the issue."""
    return (
        lens_headline(report.get("lens"))
        + noise_headline(report.get("noise"))
        + claim_headline(report.get("claim"))
        + beta_headline(report.get("beta"))
        + optics_headline(report.get("optics"))
        + asmade_headline(report.get("asmade"))
        + camera_headline(report.get("camera"))
    )


# --- sections ---


def header_section(report: dict) -> list[str]:
    """Title, mode, machine, commit, wall time, and how to rerun."""
    m = report["machine"]
    return [
        "# focalgrid verification study",
        "",
        f"Mode: **{'quick (smoke test)' if report['quick'] else 'full'}**; "
        f"made {m['date_utc']} UTC on `{m['host']}` ({m['cpu']}, "
        f"{m['cpus_available']} CPUs available, shared), Blender {m['blender']}, "
        f"OpenCV {m['opencv']}, Python {m['python']}; code at commit "
        f"`{m.get('git_commit')}` (calibrator sources "
        f"`{m.get('calibrator_fingerprint')}`); wall time "
        f"{report['seconds'] / 60:.1f} min; Cycles {report['samples']} samples; "
        f"seed {report['seed']}."
        + (
            ""
            if report.get("complete", True)
            else " **Partial report: the study did not finish.**"
        ),
        "",
        "Rerun: `focalgrid study" + (" --quick" if report["quick"] else "") + "`.",
        "",
    ]


def summary_section(head: list[Row]) -> list[str]:
    """The summary table of :func:`headline`'s rows (nothing without rows)."""
    if not head:
        return []
    L = [
        "## Summary",
        "",
        "| claim | goal | measured | met? |",
        "| --- | --- | --- | --- |",
    ]
    L += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in head]
    L.append("")
    return L


def _cam_label(row: dict) -> str:
    w, h = row["resolution"]
    return row["label"] if "×" in row["label"] else f"{row['label']} ({w}×{h})"


def lens_section(lens: dict) -> list[str]:
    """The lens sweep's table, its goal and the render noise."""
    L = [
        "## Lens sweep (clean renders)",
        "",
        "| camera | N | true f (px) | recovered f | σ | 95 % interval | error (px) "
        "| error (%) | truth inside? |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in lens["rows"]:
        if "f" not in r:
            L.append(
                f"| {_cam_label(r)} | – | – | failed: {r['error']} | | | | | **no** |"
            )
            continue
        L.append(
            f"| {_cam_label(r)} "
            f"| {r['lines_per_family']} | {r['f_true']:.2f} | {r['f']:.2f} "
            f"| {r['sigma']:.3f} | [{r['ci95'][0]:.2f}, {r['ci95'][1]:.2f}] "
            f"| {r['error_px']:+.3f} | {r['error_pct']:+.4f} "
            f"| {fmt(r['inside'])} |"
        )
    rn = lens["render_noise"]
    L += [
        "",
        f"Goal: error < {GOAL_LENS_ERROR_PCT} % and truth inside, every row: "
        f"**{'met' if lens['all_pass'] else 'NOT met'}**.",
        "",
        f"Render noise ({rn['camera']}, {rn['samples']} samples, seeds 0 and 1): "
        f"RMS {rn['pixel_noise_rms_grey']:.3f} grey levels per pixel over the "
        f"frame ({rn['pixel_noise_rms_grey_max_in_edges']:.2f} over the pixels "
        f"that differ); f differs by {fmt(rn['f_difference_px'], '+.3f')} px "
        f"between the seeds (σ = {fmt(rn['sigma'])} px).",
        "",
    ]
    return L


def lens_seeds_section(sd: dict | None) -> list[str]:
    """Every camera with more Cycles seeds: coverage and error/σ per seed."""
    if not sd:
        return []
    lo, hi = sd["coverage_ci"]
    L = [
        f"### Every camera with {sd['seeds']} Cycles seeds",
        "",
        "On a clean render the only error is the render's own sampling "
        "noise, so whether one row's interval holds the truth is a single "
        "draw (nine honest 95 % intervals all hold it only 63 % of the "
        "time). Rendered again with other seeds (seed 0 is the row above), "
        f"the truth is inside **{sd['inside']} of {sd['renders']}** intervals "
        f"({100 * sd['coverage']:.0f} %, 95 % CI {100 * lo:.0f}-"
        f"{100 * hi:.0f} %); error/σ has mean {fmt(sd['z_mean'], '+.2f')} "
        f"and standard deviation {fmt(sd['z_std'], '.2f')}.",
        "",
        "| camera | error/σ per seed | inside |",
        "| --- | --- | --- |",
    ]
    for c in sd["cameras"]:
        zs = ", ".join(
            f"{r['error_px'] / r['sigma']:+.2f}" if r.get("sigma") else "failed"
            for r in c["renders"]
        )
        k = sum(bool(r["inside"]) for r in c["renders"])
        L.append(f"| {c['label']} | {zs} | {k}/{len(c['renders'])} |")
    L.append("")
    return L


def noise_section(noise: dict) -> list[str]:
    """The noise study's table per condition and its goals."""
    L = [
        f"## Noise study ({noise['camera']}, true f = {noise['f_true']:.2f} px, "
        f"{noise['trials']} trials per condition)",
        "",
        "Blur, JPEG and the gradient each come with 1 % sensor noise (the "
        "trials' randomness); the gradient's direction is random per trial. "
        "Order: gradient, blur, noise, JPEG. "
        f"The trials cycle through {noise.get('render_seeds', 1)} renders of "
        "the scene with different Cycles seeds: a render's own sampling noise "
        "is as large as 1 % sensor noise near the strokes, and with one render "
        "it would be the same in every trial (a fixed bias the trials' scatter "
        "does not show, while each trial's σ rightly counts it).",
        "",
        "| condition | bias (px) | std (px) | RMS error (px) | mean σ (px) "
        "| RMS/σ | coverage [95 % CI] | failures |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in noise["conditions"]:
        s = r["focalgrid"]
        if not s.get("n"):
            L.append(f"| {r['condition']} | – | – | – | – | – | – | {s['failures']} |")
            continue
        ci = s["coverage_ci95"]
        L.append(
            f"| {r['condition']} | {s['bias_px']:+.3f} | {s['std_px']:.3f} "
            f"| {s['rms_px']:.3f} | {s['mean_sigma_px']:.3f} "
            f"| {s['rms_over_sigma']:.2f} | {100 * s['coverage']:.0f} % "
            f"[{100 * ci[0]:.0f}, {100 * ci[1]:.0f}] | {s['failures']} |"
        )
    ok_cov = all(r["coverage_pass"] for r in noise["conditions"])
    ok_rms = all(r["rms_pass"] for r in noise["conditions"])
    L += [
        "",
        f"Goals: coverage in 90-98 % **{'met' if ok_cov else 'NOT met'}**; "
        f"RMS error within 25 % of the predicted σ "
        f"**{'met' if ok_rms else 'NOT met'}** (every condition).",
        "",
    ]
    return L


def _opencv_setup(oc: dict) -> str:
    """The paragraph on the checkerboard, its OpenCV calibration and the tilt."""
    b = oc["board"]
    return (
        f"Checkerboard {b['inner_corners'][0]}×{b['inner_corners'][1]} inner "
        f"corners, {b['width_mm']:.1f} mm wide (the focalgrid plate's width), "
        f"squares {oc['square_mm']:.2f} mm, white border one square; at "
        f"{oc['distance_mm']:.0f} mm so that it fills the frame (focalgrid's "
        f"plate: {oc['grid_distance_mm']:.0f} mm). `findChessboardCornersSB` "
        "(NORMALIZE_IMAGE | ACCURACY) + `calibrateCamera` with "
        "USE_INTRINSIC_GUESS (f₀ = the larger frame side), FIX_PRINCIPAL_POINT "
        "(the true one), FIX_ASPECT_RATIO, ZERO_TANGENT_DIST, FIX_K1..K6. "
        "Best tilt from the pre-study ("
        + oc["prestudy_condition"]
        + "): "
        + ", ".join(
            f"{p['tilt_deg']:g}° → RMS {fmt(p.get('rms_px'))} px"
            + (f" ({p['failures']} not found)" if p["failures"] else "")
            for p in oc["tilt_prestudy"]
        )
        + f"; chosen **{oc['best_tilt_deg']:g}°**. Same camera, same "
        "degradations with the same random draws, timed trial by trial in "
        "the same process (median time per image)."
    )


def opencv_section(noise: dict) -> list[str]:
    """focalgrid against OpenCV per condition (nothing without a chosen tilt)."""
    oc = noise.get("opencv")
    if not (oc and "best_tilt_deg" in oc):
        return []
    L = [
        "## Against OpenCV (one checkerboard view)",
        "",
        _opencv_setup(oc),
        "",
        "| condition | focalgrid RMS (px) | OpenCV RMS (px) | ratio "
        "| focalgrid ms | OpenCV ms | ratio | OpenCV not found | goal met? |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in noise["conditions"]:
        if "opencv" not in r:
            continue
        f, o = r["focalgrid"], r["opencv"]
        L.append(
            f"| {r['condition']} | {fmt(f.get('rms_px'))} | "
            f"{fmt(o.get('rms_px'))} | {fmt(r.get('rms_ratio'), '.2f')} | "
            f"{1e3 * f.get('seconds_per_image', float('nan')):.0f} | "
            f"{1e3 * o.get('seconds_per_image', float('nan')):.0f} | "
            f"{fmt(r.get('time_ratio'), '.2f')} | {o['failures']} | "
            f"{fmt(r.get('opencv_pass'))} |"
        )
    L += [
        "",
        f"Goal: RMS ratio ≤ {GOAL_OPENCV_RMS_RATIO} and time ratio ≤ "
        f"{GOAL_OPENCV_TIME_RATIO} at every level.",
        "",
    ]
    return L


def claim_section(claim: dict) -> list[str]:
    """The optimal and the square grid side by side, and the ratios."""
    L = [
        "## The paper's claim: optimal vs square grid",
        "",
        "| pattern | α | β | N | distance (mm) | plate (mm) | std of f (px) "
        "| RMS (px) | mean σ (px) | coverage |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name in ("optimal", "square"):
        s = claim[name]
        L.append(
            f"| {name} | {s['alpha_deg']:.2f}° | {s['beta_deg']:.2f}° "
            f"| {s['lines_per_family']} | {s['distance_mm']:.1f} "
            f"| {s['plate_mm'][0]:.1f} × {s['plate_mm'][1]:.1f} "
            f"| {fmt(s.get('std_px'))} | {fmt(s.get('rms_px'))} "
            f"| {fmt(s.get('mean_sigma_px'))} "
            f"| {fmt(100 * s['coverage'] if 'coverage' in s else None, '.0f')} % |"
        )
    if "measured_std_ratio" in claim:
        lo, hi = claim["std_ratio_ci95"]
        L += [
            "",
            "Measured std ratio optimal/square: "
            f"**{claim['measured_std_ratio']:.3f}** "
            f"(95 % CI [{lo:.3f}, {hi:.3f}], {claim['trials']} trials each, "
            f"{claim['noise']}); RMS ratio {claim['measured_rms_ratio']:.3f}; the "
            f"calibrator's predicted σ ratio {claim['predicted_sigma_ratio']:.3f}; "
            f"the paper: {claim['predicted_std_ratio']:.4f}.",
        ]
    L += ["", "Held equal: " + claim["held_equal"], ""]
    return L


def beta_section(beta: dict) -> list[str]:
    """The redesigned-pattern β table and its minima, then the fixed pattern's."""
    L = [
        f"## The pose: error vs β (optimal α, {beta['noise']}, {beta['trials']} "
        "trials per β, same distance and N)",
        "",
        "| β | std of f (px) | RMS (px) | mean σ (px) | coverage | failures |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in beta["rows"]:
        if not r.get("n"):
            L.append(f"| {r['beta_deg']:.2f}° | – | – | – | – | {r['failures']} |")
            continue
        L.append(
            f"| {r['beta_deg']:.2f}° | {r['std_px']:.3f} | {r['rms_px']:.3f} "
            f"| {r['mean_sigma_px']:.3f} | {100 * r['coverage']:.0f} % "
            f"| {r['failures']} |"
        )
    if "parabola_min_beta_deg" in beta:
        L += [
            "",
            "(a) Above, the pattern is **redesigned at each β** to fill the frame "
            "(as `focalgrid design --beta` would): at a fixed distance the plate, "
            "its line spacing and length grow with β, so this is not the paper's "
            "setting. Minimum of a parabola fitted to the measured std: "
            f"{fmt(beta['parabola_min_beta_deg'], '.1f')}°; smallest measured std "
            f"at {beta['argmin_measured_std_beta_deg']:.1f}°; smallest predicted σ "
            f"at {beta['argmin_predicted_sigma_beta_deg']:.1f}°.",
        ]
    L += beta_fixed_section(beta)
    L.append("")
    return L


def _fixed_row(r: dict, v0: float | None, s0: float | None) -> str:
    th = math.sqrt(r["theory_var_eq31"] / v0) if v0 else None
    if not r.get("n"):
        return (
            f"| {r['beta_deg']:.2f}° | – | – | – | – | {fmt(th, '.3f')} "
            f"| – | {r['failures']} |"
        )
    return (
        f"| {r['beta_deg']:.2f}° | {r['std_px']:.3f} | {r['rms_px']:.3f} "
        f"| {r['mean_sigma_px']:.3f} | {100 * r['coverage']:.0f} % "
        f"| {fmt(th, '.3f')} "
        f"| {fmt(r['std_px'] / s0 if s0 else None, '.3f')} "
        f"| {r['failures']} |"
    )


def beta_fixed_section(beta: dict) -> list[str]:
    """(b): one pattern turned to each β, against eq. 31 (nothing without rows)."""
    fixed = beta.get("fixed_pattern_rows")
    if not fixed:
        return []
    L = [
        "",
        "(b) **One pattern** (the one designed for β*: same plate, strokes and "
        "distance) turned about its tilt axis to each β — the paper's setting "
        "of fixed r, d and l; away from β* it underfills the frame or runs out "
        "of it. The eq. 31 column is the paper's V[f] for θ = θ' at that β, "
        "relative to β*.",
        "",
        "| β | std of f (px) | RMS (px) | mean σ (px) | coverage "
        "| eq. 31 σ/σ(β*) | measured std/std(β*) | failures |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    ref = [r for r in fixed if abs(r["beta_deg"] - beta["beta_star_deg"]) < 1e-3]
    v0 = ref[0]["theory_var_eq31"] if ref else None
    s0 = ref[0].get("std_px") if ref else None
    L += [_fixed_row(r, v0, s0) for r in fixed]
    if beta.get("fixed_parabola_min_beta_deg") is not None:
        L += [
            "",
            "Minimum of a parabola fitted to the measured std: "
            f"{beta['fixed_parabola_min_beta_deg']:.1f}°; smallest measured "
            f"std at {beta['fixed_argmin_measured_std_beta_deg']:.1f}°; β* = "
            f"{beta['beta_star_deg']:.2f}°.",
        ]
    return L


def _optics_line(r: dict) -> str:
    c, fg = r["clean"], r["focalgrid"]
    if "f" not in c:
        return f"| {r['condition']} | – | – | – | – | – | – | {c.get('error', '')} |"
    k1 = (
        f"{c['k1_estimated']:+.4f} ({c['k1_error_pct']:+.2f} %)"
        if c.get("k1_estimated") is not None
        else "–"
    )
    cov = fg.get("coverage")
    lo, hi = fg.get("coverage_ci95", (math.nan, math.nan))
    return (
        f"| {r['condition']} | {c['error_pct']:+.4f} % | "
        f"{'yes' if c['inside'] else 'NO'} | {k1} | {fmt(fg.get('rms_px'))} | "
        f"{fmt(fg.get('mean_sigma_px'))} | "
        + (
            f"{100 * cov:.0f} % [{100 * lo:.0f}-{100 * hi:.0f}]"
            if cov is not None
            else "–"
        )
        + f" | {fg.get('failures', 0)} |"
    )


def optics_section(optics: dict) -> list[str]:
    """The real-optics table: per f-number and lens, the clean render's error
    and k1, the trials' RMS error, mean σ and coverage."""
    L = [
        f"## Real optics: depth of field and lens distortion ({optics['noise']}, "
        f"{optics['trials']} trials per condition)",
        "",
        "Depth of field: the camera's f-stop, focused at the distance that "
        "balances the blur at the pattern's near and far edges. Distortion: a "
        "wide, supersampled pinhole render remapped through OpenCV's k1, k2 "
        "(normalised by the true f), k1 and k2 estimated by the calibrator.",
        "",
        "| condition | clean: f error | inside | clean: k1 estimated | RMS error "
        "(px) | mean σ (px) | coverage [95 % CI] | failures |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    return [*L, *(_optics_line(r) for r in optics["rows"]), ""]


def _z(z: float | None) -> str:
    """z to one decimal under 10 (4.9 must not read as 5), else whole."""
    return "–" if z is None else (f"{z:.1f}" if z < 10 else f"{z:.0f}")


def _asmade_line(r: dict) -> str:
    pose = "design" if r["tilt_deg"] is None else f"tilt {r['tilt_deg']:g}°"
    if not r["ok"]:
        return f"| {r['label']} | {pose} | {fmt(r['predicted_pct'], '+.4f')} | – | " + (
            f"failed: {r.get('error', '')} | – | – | no |"
        )
    rel = r.get("rel_error")
    return (
        f"| {r['label']} | {pose} | {fmt(r['predicted_pct'], '+.4f')} "
        f"| {fmt(r['line_level_pct'], '+.4f')} "
        f"| {r['measured_pct']:+.4f} ± {r['sigma_pct']:.4f} "
        f"| {_z(r['z_predicted'])} "
        f"| {'–' if rel is None else f'{100 * rel:+.1f} %'} "
        f"| {'yes' if r['confirmed'] else ('no' if r['checked'] else '(under 5σ)')} |"
    )


def asmade_section(asmade: dict) -> list[str]:
    """The mis-made prints: predicted and measured shifts of f."""
    L = [
        "## The pattern as made: mis-made prints against the fabrication budget",
        "",
        "Each print rendered clean with its strokes moved by its error "
        "(calib.pattern.print_points: x/y scale, skew, the plate's x at an angle "
        "to the machine's, bow across the width or along the slope), calibrated "
        "with the designed angle; the shift is f's against the exact print's at "
        "the same pose, σ the two calibrations' in quadrature. Predicted: the "
        "design's tolerances block, first order; line level: the detector's "
        "lines on the whole print (docs/tolerances.md). Checked where the "
        f"prediction is ≥ {asmade['min_z']:g}σ: within "
        f"{100 * asmade['rel_tolerance']:g} %.",
        "",
        "| print | pose | predicted (% of f) | line level (%) | measured ± σ (%) "
        "| z | measured/predicted − 1 | confirmed |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    return [*L, *(_asmade_line(r) for r in asmade["rows"]), ""]


def _camera_cells(s: dict) -> str:
    if not s.get("n"):
        return "– | – | – | –"
    lo, hi = s.get("coverage_ci95", (math.nan, math.nan))
    return (
        f"{1e5 * s['bias_rel']:+.2f} | {s['mean_z']:+.2f} | {s['max_abs_z']:.1f} | "
        f"{100 * s['coverage']:.0f} % [{100 * lo:.0f}-{100 * hi:.0f}]"
    )


def camera_section(camera: dict) -> list[str]:
    """The camera pipeline table: per condition, green's and luma's relative
    bias, mean z, largest |z| and coverage, and the lateral CA green's lines
    measured."""
    noise = camera.get("base_noise", {})
    L = [
        f"## Camera pipeline ({camera['camera']}, {camera['trials']} trials per "
        f"condition over {camera['render_seeds']} renders)",
        "",
        "The renders through a colour camera (calib/synth/camera.py), each effect "
        "alone and all together; every condition carries Poisson noise of a "
        f"{noise.get('full_well_e', 0):g} e- full well and "
        f"{noise.get('read_noise_e', 0):g} e- read noise. Green is the default "
        "(docs/colour.md); luma is the grey of a colour photo, which lateral CA "
        "biases by 0.299 a_r + 0.114 a_b. Bias in 1e-5 of f.",
        "",
        "| condition | green: bias | mean z | max abs z | coverage [95 % CI] | "
        "luma: bias | mean z | max abs z | coverage | CA measured − true (r, b; "
        "1e-5) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in camera["conditions"]:
        ca = r.get("ca_error") or {}
        ca_txt = ", ".join(
            "–" if ca.get(c) is None else f"{1e5 * ca[c]:+.2f}" for c in ("r", "b")
        )
        L.append(
            f"| {r['condition']} | {_camera_cells(r['g'])} | "
            f"{_camera_cells(r['luma'])} | {ca_txt} |"
        )
    return [*L, ""]


def provenance_section(runs: dict) -> list[str]:
    """When, at which commit and with which calibrator each stage ran."""
    if not runs:
        return []
    L = [
        "## Provenance of each stage",
        "",
        "| stage | run at (UTC) | commit | calibrator sources | seconds |",
        "| --- | --- | --- | --- | --- |",
    ]
    L += [
        f"| {k} | {v.get('date_utc')}{cached_note(v.get('cached_trials'))} "
        f"| `{v.get('git_commit')}` "
        f"| `{v.get('calibrator_fingerprint')}` | {fmt(v.get('seconds'), '.0f')} |"
        for k, v in runs.items()
    ]
    L.append("")
    return L


def figures_section(names: list[str] | None) -> list[str]:
    """The figures, as images."""
    if not names:
        return []
    return ["## Figures", ""] + [f"![{n}]({n})" for n in names] + [""]


def errors_section(errors: dict | None) -> list[str]:
    """The stages that failed and why."""
    if not errors:
        return []
    return (
        ["## Stages that failed", ""]
        + [f"- {k}: {v}" for k, v in errors.items()]
        + [""]
    )


def format_report(report: dict) -> str:
    """The Markdown report of a report.json's content.

    Args:
        report (dict): ``machine``, ``quick``, ``seconds``, ``samples``, ``seed``
            and the sections present (``lens``, ``noise``, ``claim``, ``beta``,
            ``stage_runs``, ``figures``, ``errors``).

    Returns:
        str: the report (lines joined by newlines, no final newline).
    """
    L = header_section(report)
    L += summary_section(headline(report))
    if report.get("lens"):
        L += lens_section(report["lens"])
        L += lens_seeds_section(report["lens"].get("seeds"))
    if report.get("noise"):
        L += noise_section(report["noise"])
        L += opencv_section(report["noise"])
    if report.get("claim"):
        L += claim_section(report["claim"])
    if report.get("beta"):
        L += beta_section(report["beta"])
    if report.get("optics"):
        L += optics_section(report["optics"])
    if report.get("asmade"):
        L += asmade_section(report["asmade"])
    if report.get("camera"):
        L += camera_section(report["camera"])
    L += provenance_section(report.get("stage_runs", {}))
    L += figures_section(report.get("figures"))
    L += errors_section(report.get("errors"))
    return "\n".join(L)


def write_report(report: dict, out_dir: Path) -> None:
    """Draw the figures (their names into ``report["figures"]``), then write
    ``report.json`` and ``report.md`` into ``out_dir``."""
    report["figures"] = write_figures(report, out_dir)
    write_json(out_dir / "report.json", report)
    (out_dir / "report.md").write_text(format_report(report))
