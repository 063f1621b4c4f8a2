"""Figures (matplotlib, imported lazily): the paper's figure 8 and design drawings.

Every figure is drawn into memory first and written atomically (beside its path,
then renamed): a figure that cannot be drawn or written leaves nothing, and a
file it was to replace stays as it was.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..core import InputError
from ..estimate import (
    ALPHA_STAR,
    ALPHA_STAR_DEG,
    THETA_STAR_DEG,
    inverse_variance_grid,
    normalised_variance,
    variance_curve,
)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: The file endings a figure can be written as (matplotlib's formats;
#: ``tests/calib/pattern/test_plots.py`` checks they are matplotlib's).
PLOT_FORMATS = (
    "eps",
    "jpeg",
    "jpg",
    "pdf",
    "pgf",
    "png",
    "ps",
    "raw",
    "rgba",
    "svg",
    "svgz",
    "tif",
    "tiff",
    "webp",
)


def plot_format(path: str | Path) -> str:
    """The figure format of ``path``'s ending.

    Raises:
        InputError: an ending matplotlib cannot write, naming those it can.
    """
    ext = Path(path).suffix.lower().lstrip(".")
    if ext not in PLOT_FORMATS:
        raise InputError(
            f"cannot draw a figure as {Path(path).name!r}: end the name with one of "
            f".{', .'.join(PLOT_FORMATS)}"
        )
    return ext


def _figure_bytes(fig, fmt: str) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt)
    return buf.getvalue()


def _out_dir(out_dir: str | Path) -> Path:
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out} exists and is not a folder")
    return out


def plot_theory_figures(out_dir: str | Path) -> list[Path]:
    """Write figure 8a (V(α)) and 8b (contours of 1/V(θ, θ', α*)) as PNG and SVG.

    Args:
        out_dir (str | Path): folder to write into (created if needed; when the
            figures cannot be written, none is and a folder made is removed).

    Returns:
        list[Path]: the four files written.
    """
    from ..core import write_files_atomic

    out = _out_dir(out_dir)
    files = [(out / name, data) for name, data in theory_figure_files()]
    return write_files_atomic(files, make_parents=True)


def theory_figure_files() -> list[tuple[str, bytes]]:
    """Figures 8a and 8b as PNG and SVG, in memory: (file name, bytes)."""
    plt = _pyplot()
    written = []

    alphas = np.radians(np.linspace(5.0, 175.0, 341))
    v = variance_curve(alphas)
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    ax.plot(np.degrees(alphas), v, color="C0", lw=2)
    ax.axhline(1.0, color="0.6", lw=0.8, ls=":")
    ax.plot(
        [ALPHA_STAR_DEG],
        [normalised_variance(ALPHA_STAR)],
        "o",
        color="C3",
        label=f"α* = {ALPHA_STAR_DEG:.2f}°, V = {normalised_variance(ALPHA_STAR):.4f}",
    )
    ax.plot([90.0], [1.0], "s", color="0.3", label="square grid, V = 1")
    ax.set_ylim(0, 4)
    ax.set_xlim(0, 180)
    ax.set_xlabel("angle α between the two families of lines (degrees)")
    ax.set_ylabel("V(α) = min over θ, θ' of V[f]  (V(90°) = 1)")
    ax.set_title("Figure 8a: variance of f at the optimal pose")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    for ext in ("png", "svg"):
        written.append((f"fig8a_variance_vs_alpha.{ext}", _figure_bytes(fig, ext)))
    plt.close(fig)

    th = np.radians(np.linspace(1.0, 89.0, 177))
    grid = inverse_variance_grid(th, th, ALPHA_STAR)
    fig, ax = plt.subplots(figsize=(5.6, 5.0), dpi=120)
    levels = np.linspace(0.1, 1.0, 10)
    cs = ax.contour(np.degrees(th), np.degrees(th), grid, levels=levels, cmap="viridis")
    ax.clabel(cs, fmt="%.1f", fontsize=8)
    ax.plot([THETA_STAR_DEG], [THETA_STAR_DEG], "+", color="C3", ms=12)
    ax.annotate(
        f"θ = θ' = {THETA_STAR_DEG:.2f}°",
        (THETA_STAR_DEG, THETA_STAR_DEG),
        textcoords="offset points",
        xytext=(-40, -60),
        color="C3",
        bbox={"fc": "white", "ec": "none", "alpha": 0.8},
    )
    ax.set_xlabel("θ (degrees)")
    ax.set_ylabel("θ' (degrees)")
    ax.set_title(f"Figure 8b: 1/V(θ, θ', α*) (max = 1), α* = {ALPHA_STAR_DEG:.2f}°")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    for ext in ("png", "svg"):
        name = f"fig8b_inverse_variance_contours.{ext}"
        written.append((name, _figure_bytes(fig, ext)))
    plt.close(fig)
    return written


def plot_design(design, path: str | Path) -> Path:
    """Draw the plate pattern (mm) and its image (px) side by side.

    Args:
        design (Design): the design.
        path (str | Path): output image (PNG, SVG, PDF, ... by its ending,
            :data:`PLOT_FORMATS`); its folder is created if needed.

    Returns:
        Path: the file written.
    """
    from ..core import write_bytes_atomic

    return write_bytes_atomic(path, design_figure(design, plot_format(path)))


def design_figure(design, fmt: str = "png") -> bytes:
    """:func:`plot_design`'s figure in memory, as ``fmt`` (:data:`PLOT_FORMATS`)."""
    from matplotlib.patches import Polygon

    plt = _pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 5.2), dpi=80)
    colours = ("C0", "C3")
    plate = design.plate.corners()
    a1.add_patch(Polygon(plate, closed=True, fc="0.97", ec="0.5"))
    a1.add_patch(Polygon(design.region_mm, closed=True, fc="none", ec="0.3", ls="--"))
    for polys, c in zip(design.stroke_polygons(), colours, strict=True):
        for q in polys:
            a1.add_patch(Polygon(q, closed=True, fc=c, ec="none"))
    a1.plot(*design.crossings_mm.T, ".", color="k", ms=3)
    a1.set_xlim(plate[:, 0].min() - 10, plate[:, 0].max() + 10)
    a1.set_ylim(plate[:, 1].min() - 10, plate[:, 1].max() + 10)
    a1.set_aspect("equal")
    a1.set_xlabel("plate x (mm, along the tilt axis)")
    a1.set_ylabel("plate y (mm, up the slope)")
    a1.set_title(
        f"Plate {design.plate.width_mm:.0f} × {design.plate.length_mm:.0f} mm, "
        f"{design.lines_per_family} lines per family"
    )
    cam = design.camera
    a2.add_patch(
        Polygon(cam.frame_corners(0.0), closed=True, fc="0.15", ec="k", label="frame")
    )
    a2.add_patch(Polygon(design.to_image(plate), closed=True, fc="0.95", ec="0.5"))
    for polys, c in zip(design.stroke_polygons(), colours, strict=True):
        for q in polys:
            a2.add_patch(Polygon(design.to_image(q), closed=True, fc=c, ec="none"))
    a2.plot([cam.cx], [cam.cy], "+", color="y", ms=10)
    a2.set_xlim(-0.5, cam.width_px - 0.5)
    a2.set_ylim(cam.height_px - 0.5, -0.5)
    a2.set_aspect("equal")
    a2.set_xlabel("image x (px)")
    a2.set_ylabel("image y (px, down)")
    vp = design.vanishing_points_px() - [cam.cx, cam.cy]
    a2.set_title(
        f"Image: f = {cam.focal_length_px:.1f} px, α = {design.alpha_deg:.2f}°, "
        f"β = {design.beta_deg:.2f}°; VPs at ({vp[0, 0]:.0f}, {vp[0, 1]:.0f}), "
        f"({vp[1, 0]:.0f}, {vp[1, 1]:.0f})",
        fontsize=9,
    )
    fig.tight_layout()
    data = _figure_bytes(fig, fmt)
    plt.close(fig)
    return data
