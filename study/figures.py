"""The study's figures (PNG, matplotlib's Agg backend), drawn from report.json's
sections: error vs lens, coverage vs noise, focalgrid vs OpenCV, error vs β,
real optics."""

from __future__ import annotations

import math
from pathlib import Path

from .config import GOAL_COVERAGE, GOAL_LENS_ERROR_PCT

#: savefig options of every figure.
_SAVE = dict(dpi=90, bbox_inches="tight")


def fig_lens(lens: dict | None, out_dir: Path) -> list[str]:
    """``fig_lens_error.png``: each camera's error with its 95 % interval."""
    import matplotlib.pyplot as plt
    import numpy as np

    rows = [r for r in (lens or {}).get("rows", []) if "f" in r]
    if not rows:
        return []
    fig, ax = plt.subplots(figsize=(7, 3.6))
    x = np.arange(len(rows))
    err = [r["error_pct"] for r in rows]
    sig = [
        100 * (r["ci95"][1] - r["ci95"][0]) / 2 / r["f_true"]
        if r.get("ci95")
        else 100 * 1.96 * r["sigma"] / r["f_true"]
        for r in rows
    ]
    ax.errorbar(x, err, yerr=sig, fmt="o", capsize=4, label="error ± 95 % interval")
    ax.axhline(0, color="k", lw=0.8)
    for s in (-GOAL_LENS_ERROR_PCT, GOAL_LENS_ERROR_PCT):
        ax.axhline(s, color="r", ls="--", lw=0.8)
    ax.set_xticks(x, [r["label"] for r in rows], rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("focal length error (%)")
    ax.set_title("Lens sweep: recovered f − true f (dashed: ±0.05 % goal)")
    ax.legend(fontsize=8)
    fig.savefig(out_dir / "fig_lens_error.png", **_SAVE)
    plt.close(fig)
    return ["fig_lens_error.png"]


def fig_coverage(noise: dict, out_dir: Path) -> list[str]:
    """``fig_coverage.png``: coverage per condition, RMS error vs mean σ."""
    import matplotlib.pyplot as plt
    import numpy as np

    rows = noise["conditions"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    x = np.arange(len(rows))
    cov = [r["focalgrid"].get("coverage", np.nan) for r in rows]
    ci = np.array([r["focalgrid"].get("coverage_ci95", [np.nan, np.nan]) for r in rows])
    a1.errorbar(
        x,
        cov,
        yerr=np.clip([np.array(cov) - ci[:, 0], ci[:, 1] - np.array(cov)], 0, None),
        fmt="o",
        capsize=3,
    )
    a1.axhspan(*GOAL_COVERAGE, color="g", alpha=0.15, label="goal 90-98 %")
    a1.axhline(0.95, color="k", lw=0.8)
    a1.set_ylim(0, 1.02)
    a1.set_ylabel("coverage of the 95 % interval")
    a1.set_xticks(
        x, [r["condition"] for r in rows], rotation=45, ha="right", fontsize=7
    )
    a1.legend(fontsize=8)
    a1.set_title(f"Coverage ({noise['trials']} trials each)")
    rms = [r["focalgrid"].get("rms_px", np.nan) for r in rows]
    sig = [r["focalgrid"].get("mean_sigma_px", np.nan) for r in rows]
    a2.plot(x, rms, "o-", label="RMS error")
    a2.plot(x, sig, "s--", label="mean predicted σ")
    a2.set_xticks(
        x, [r["condition"] for r in rows], rotation=45, ha="right", fontsize=7
    )
    a2.set_ylabel("px")
    a2.legend(fontsize=8)
    a2.set_title("RMS error vs predicted σ")
    fig.tight_layout()
    fig.savefig(out_dir / "fig_coverage.png", **_SAVE)
    plt.close(fig)
    return ["fig_coverage.png"]


def fig_opencv(noise: dict, out_dir: Path) -> list[str]:
    """``fig_opencv.png``: focalgrid's and OpenCV's RMS error and time, side by
    side per condition."""
    import matplotlib.pyplot as plt
    import numpy as np

    rows_o = [r for r in noise["conditions"] if "opencv" in r]
    if not rows_o:
        return []
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    x = np.arange(len(rows_o))
    w = 0.38

    def side_by_side(ax, key, scale, ylabel, opencv_label, title):
        for dx, method, label in (
            (-w / 2, "focalgrid", "focalgrid"),
            (w / 2, "opencv", opencv_label),
        ):
            ax.bar(
                x + dx,
                [scale * r[method].get(key, np.nan) for r in rows_o],
                w,
                label=label,
            )
        ax.set_ylabel(ylabel)
        ax.set_xticks(
            x, [r["condition"] for r in rows_o], rotation=45, ha="right", fontsize=7
        )
        ax.legend(fontsize=8)
        ax.set_title(title)

    side_by_side(
        a1,
        "rms_px",
        1.0,
        "RMS error of f (px)",
        "OpenCV checkerboard",
        "Accuracy, one view each",
    )
    side_by_side(
        a2, "seconds_per_image", 1e3, "time per image (ms, median)", "OpenCV", "Time"
    )
    fig.tight_layout()
    fig.savefig(out_dir / "fig_opencv.png", **_SAVE)
    plt.close(fig)
    return ["fig_opencv.png"]


def _eq31_curve(ax, b, fx: list[dict], beta_star_deg: float) -> None:
    """eq. 31's σ(β) for the fixed pattern, scaled to its measured std at β*."""
    import numpy as np

    from ..calib.estimate import ALPHA_STAR, theta_for_beta, variance_eq31

    ref = [r for r in fx if abs(r["beta_deg"] - beta_star_deg) < 1e-3]
    if not ref:
        return
    bb = np.linspace(min(b), max(b), 100)
    v = [
        variance_eq31(t, t, ALPHA_STAR)
        for t in (theta_for_beta(ALPHA_STAR, math.radians(x)) for x in bb)
    ]
    ax.plot(
        bb,
        ref[0]["std_px"] * np.sqrt(np.array(v) / ref[0]["theory_var_eq31"]),
        ":",
        color="k",
        label="eq. 31 (fixed r, d, l), scaled at β*",
    )


def fig_beta(beta: dict, out_dir: Path) -> list[str]:
    """``fig_beta.png``: measured std, RMS and mean σ against β, both sweeps."""
    import matplotlib.pyplot as plt
    import numpy as np

    rows = [r for r in beta["rows"] if r.get("n")]
    if not rows:
        return []
    fig, ax = plt.subplots(figsize=(6, 3.8))
    b = np.array([r["beta_deg"] for r in rows])
    ax.plot(b, [r["std_px"] for r in rows], "o-", label="redesigned: measured std")
    ax.plot(b, [r["rms_px"] for r in rows], "^:", label="measured RMS error")
    ax.plot(b, [r["mean_sigma_px"] for r in rows], "s--", label="mean predicted σ")
    fx = [r for r in beta.get("fixed_pattern_rows", []) if r.get("n")]
    if fx:
        ax.plot(
            [r["beta_deg"] for r in fx],
            [r["std_px"] for r in fx],
            "D-",
            color="k",
            label="one pattern turned to β: measured std",
        )
        _eq31_curve(ax, b, fx, beta["beta_star_deg"])
    ax.axvline(beta["beta_star_deg"], color="r", lw=0.8, label="β* = 49.1°")
    ax.set_xlabel("plate inclination β (deg)")
    ax.set_ylabel("px")
    ax.set_title(f"Optimal grid vs β ({beta['noise']}, {beta['trials']} trials)")
    ax.legend(fontsize=8)
    fig.savefig(out_dir / "fig_beta.png", **_SAVE)
    plt.close(fig)
    return ["fig_beta.png"]


def fig_optics(optics: dict, out_dir: Path) -> list[str]:
    """``fig_optics.png``: per condition the clean render's error with its 95 %
    interval and the trials' coverage with its Wilson interval."""
    import matplotlib.pyplot as plt
    import numpy as np

    rows = [r for r in optics["rows"] if "f" in r["clean"]]
    if not rows:
        return []
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    x = np.arange(len(rows))
    names = [r["condition"] for r in rows]
    err = [r["clean"]["error_pct"] for r in rows]
    half = [
        100 * (r["clean"]["ci95"][1] - r["clean"]["ci95"][0]) / 2 / r["clean"]["f_true"]
        for r in rows
    ]
    a1.errorbar(x, err, yerr=half, fmt="o", capsize=4, label="error ± 95 % interval")
    a1.axhline(0, color="k", lw=0.8)
    for s in (-GOAL_LENS_ERROR_PCT, GOAL_LENS_ERROR_PCT):
        a1.axhline(s, color="r", ls="--", lw=0.8)
    a1.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    a1.set_ylabel("focal length error (%)")
    a1.set_title("Clean render through the lens (dashed: ±0.05 %)")
    a1.legend(fontsize=8)
    cov = np.array([r["focalgrid"].get("coverage", np.nan) for r in rows])
    ci = np.array([r["focalgrid"].get("coverage_ci95", [np.nan, np.nan]) for r in rows])
    a2.errorbar(
        x,
        cov,
        yerr=np.clip([cov - ci[:, 0], ci[:, 1] - cov], 0, None),
        fmt="o",
        capsize=3,
    )
    a2.axhspan(*GOAL_COVERAGE, color="g", alpha=0.15, label="goal 90-98 %")
    a2.axhline(0.95, color="k", lw=0.8)
    a2.set_ylim(0, 1.02)
    a2.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    a2.set_ylabel("coverage of the 95 % interval")
    a2.set_title(f"Coverage ({optics['trials']} trials of {optics['noise']} each)")
    a2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "fig_optics.png", **_SAVE)
    plt.close(fig)
    return ["fig_optics.png"]


def fig_asmade(asmade: dict, out_dir: Path) -> list[str]:
    """``fig_asmade.png``: each mis-made print's measured shift of f (± 2σ)
    against the budget's prediction, with the ±10 % band."""
    import matplotlib.pyplot as plt
    import numpy as np

    rows = [r for r in asmade["rows"] if r["ok"] and r["predicted_pct"] is not None]
    if not rows:
        return []
    fig, ax = plt.subplots(figsize=(6, 4.2))
    p = np.array([r["predicted_pct"] for r in rows])
    m = np.array([r["measured_pct"] for r in rows])
    s = np.array([r["sigma_pct"] for r in rows])
    lim = 1.15 * max(np.abs(p).max(), np.abs(m).max(), 0.1)
    x = np.linspace(-lim, lim, 3)
    rel = asmade["rel_tolerance"]
    ax.fill_between(x, x * (1 - rel), x * (1 + rel), color="g", alpha=0.15,
                    label=f"±{100 * rel:g} % of the prediction")  # fmt: skip
    ax.plot(x, x, color="k", lw=0.8)
    for checked, mark, lab in ((True, "o", "checked (≥ 5σ)"), (False, "x", "under 5σ")):
        k = np.array([r["checked"] == checked for r in rows])
        if k.any():
            ax.errorbar(p[k], m[k], yerr=2 * s[k], fmt=mark, capsize=3, label=lab)
    for r, pi, mi in zip(rows, p, m, strict=True):
        pose = "" if r["tilt_deg"] is None else f" @{r['tilt_deg']:g}°"
        ax.annotate(r["label"] + pose, (pi, mi), fontsize=6, xytext=(3, -8),
                    textcoords="offset points")  # fmt: skip
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("predicted shift of f (% of f, the design's tolerances)")
    ax.set_ylabel("measured shift of f (% of f, ± 2σ)")
    ax.set_title("Mis-made prints: measured against predicted")
    ax.legend(fontsize=8, loc="upper left")
    fig.savefig(out_dir / "fig_asmade.png", **_SAVE)
    plt.close(fig)
    return ["fig_asmade.png"]


def fig_camera(camera: dict, out_dir: Path) -> list[str]:
    """``fig_camera.png``: per condition of the camera pipeline stage, green's
    and luma's mean z (± its standard error) and coverage."""
    import matplotlib.pyplot as plt

    rows = [r for r in camera["conditions"] if r["g"].get("n")]
    if not rows:
        return []
    y = list(range(len(rows)))
    fig, (a1, a2) = plt.subplots(
        1, 2, figsize=(11, 0.45 * len(rows) + 1.8), sharey=True
    )
    for off, m, colour in ((-0.15, "g", "tab:green"), (0.15, "luma", "tab:grey")):
        z = [r[m].get("mean_z", float("nan")) for r in rows]
        se = [r[m].get("mean_z_se") or 0.0 for r in rows]
        a1.errorbar(z, [v + off for v in y], xerr=se, fmt="o", color=colour, label=m)
        cov = [100 * r[m].get("coverage", float("nan")) for r in rows]
        a2.plot(cov, [v + off for v in y], "o", color=colour, label=m)
    a1.axvline(0, color="k", lw=0.8)
    a1.axvspan(-0.7, 0.7, color="tab:green", alpha=0.08)
    a1.set_xscale("symlog", linthresh=2)
    a1.set_yticks(y, [r["condition"] for r in rows], fontsize=8)
    a1.invert_yaxis()
    a1.set_xlabel("mean z (error / σ)")
    a1.legend(fontsize=8)
    a2.axvspan(90, 98, color="tab:green", alpha=0.1)
    a2.set_xlabel("coverage of the 95 % interval (%)")
    a2.set_xlim(0, 102)
    fig.suptitle(f"Camera pipeline ({camera['trials']} trials per condition)")
    fig.tight_layout()
    fig.savefig(out_dir / "fig_camera.png", **_SAVE)
    plt.close(fig)
    return ["fig_camera.png"]


def write_figures(report: dict, out_dir: Path) -> list[str]:
    """The six figures (PNG): error vs lens, coverage vs noise, focalgrid vs
    OpenCV, error vs β, real optics, the pattern as made, for the sections the
    report has.

    Args:
        report (dict): the report (report.json's content).
        out_dir (Path): where they go.

    Returns:
        list[str]: the file names written.
    """
    import matplotlib

    matplotlib.use("Agg")
    names = fig_lens(report.get("lens"), out_dir)
    noise = report.get("noise")
    if noise and noise.get("conditions"):
        names += fig_coverage(noise, out_dir)
        names += fig_opencv(noise, out_dir)
    beta = report.get("beta")
    if beta and beta.get("rows"):
        names += fig_beta(beta, out_dir)
    optics = report.get("optics")
    if optics and optics.get("rows"):
        names += fig_optics(optics, out_dir)
    asmade = report.get("asmade")
    if asmade and asmade.get("rows"):
        names += fig_asmade(asmade, out_dir)
    camera = report.get("camera")
    if camera and camera.get("conditions"):
        names += fig_camera(camera, out_dir)
    return names
