"""The figures of docs/vfx.md (the VFX workflow with Blender's motion tracker), made
headless with the bpy module (a Movie Clip Editor cannot be screenshotted without a
window, so these are figures of what it does):

- ``plate.png``: a frame of the pattern shot through a barrel lens whose principal
  point is off-centre (what Calibrate Clip reads);
- ``undistorted_dots.png``: dots drawn through OpenCV's model, before and after
  Blender's Movie Distortion node with the tracking camera Calibrate Clip set,
  against their grid (residuals magnified);
- ``principal_point.png``: OpenCV's and Blender's principal point conventions;
- ``node_tree.png``: the compositor nodes *Distortion Nodes* builds, drawn from
  Blender's own tree;
- ``division_fit.png``: how far Blender's DIVISION (k1, k2) is from focalgrid's
  division model, fitted and by Taylor's first terms.

Usage: ``./.venv/bin/python scripts/vfx_figures.py [--out docs/img/vfx]`` (about
15 s). The frames are 640x480, as in tests/addon/test_clip.py.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # clipdots: the tests' dots and renders

W, H, F = 640, 480, 520.0
PP = (367.8, 198.1)
DPI = 100


def _lens():
    from focalgrid.calib.camera import Distortion

    return Distortion(-0.12, 0.025, 0.0035, -0.0025, -0.004, reference_focal_px=F)


def make_clip(tmp: Path):
    """The plate (frame 1) and the dots (frame 2) as one clip, calibrated by
    Calibrate Clip with the lens given: (clip, ideal points, distorted points)."""
    import bpy
    from clipdots import dots_frame, load_clip, pattern_frame, write_png

    bpy.ops.wm.read_homefile(app_template="")
    dist = _lens()
    write_png(tmp / "plate_0001.png", pattern_frame((W, H), F, PP, dist, seed=1))
    img, ideal, distorted = dots_frame((W, H), F, PP, dist)
    write_png(tmp / "plate_0002.png", img)
    clip = load_clip(tmp / "plate_0001.png")
    coef = ",".join(f"{v:.17g}" for v in dist.coefficients)
    bpy.ops.focalgrid.calibrate_clip(
        clip=clip.name, frame=1, lens_distortion="GIVEN",
        distortion_coefficients=f"{coef}@{F}", principal_point=f"{PP[0]},{PP[1]}",
        pattern_process="EXACT",
    )  # fmt: skip
    return clip, ideal, distorted


def fig_plate(tmp: Path, out: Path) -> None:
    from clipdots import read_grey

    fig, ax = plt.subplots(figsize=(4.8, 3.6), dpi=DPI)
    ax.imshow(read_grey(tmp / "plate_0001.png"), cmap="gray", vmin=0, vmax=1)
    ax.plot(*PP, "r+", ms=12)
    ax.set_title("a frame of the clip: the pattern through the lens", fontsize=9)
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(out / "plate.png")
    plt.close(fig)


def fig_dots(clip, ideal, distorted, tmp: Path, out: Path) -> str:
    from clipdots import dot_residuals, movie_distortion_render, read_grey

    before = read_grey(tmp / "plate_0002.png")
    after = movie_distortion_render(clip, 2, tmp / "undistorted.png")
    res = dot_residuals(after, ideal)
    from clipdots import centroids

    got = centroids(after, ideal + res.shift_px) - res.shift_px
    fig, axes = plt.subplots(1, 2, figsize=(9.6, 3.8), dpi=DPI)
    for ax, img, title in (
        (axes[0], before, "as shot: the dots where the lens put them"),
        (axes[1], after, "Blender's Movie Distortion (Undistort)"),
    ):
        ax.imshow(img, cmap="gray", vmin=0, vmax=0.6)
        ax.plot(*ideal.T, "+", color="tab:orange", ms=5, mew=0.8)
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    axes[0].quiver(*distorted.T, *(ideal - distorted).T, color="tab:red",
                   angles="xy", scale_units="xy", scale=1, width=0.003)  # fmt: skip
    d = got - ideal
    axes[1].quiver(*ideal.T, *(200 * d).T, color="tab:red", angles="xy",
                   scale_units="xy", scale=1, width=0.003)  # fmt: skip
    axes[1].set_xlabel("")
    axes[1].text(8, H - 10, f"residuals x200: max {res.max_px:.3f} px, "
                 f"rms {res.rms_px:.3f} px", color="w", fontsize=8)  # fmt: skip
    fig.tight_layout()
    fig.savefig(out / "undistorted_dots.png")
    plt.close(fig)
    return str(res)


def fig_principal_point(out: Path) -> None:
    w, h = 16, 12  # a tiny frame, pixels drawn
    cx, cy = 10.0, 4.0
    fig, ax = plt.subplots(figsize=(5.6, 4.2), dpi=DPI)
    for x in range(w + 1):
        ax.plot([x, x], [0, h], color="0.85", lw=0.5)
    for y in range(h + 1):
        ax.plot([0, w], [y, y], color="0.85", lw=0.5)
    # drawn with y up (Blender's); OpenCV's (x, y) is at (x + 0.5, h - y - 0.5)
    ax.plot(cx + 0.5, h - cy - 0.5, "ro", ms=7)
    ax.annotate("", (3, h - 0.5), (0.5, h - 0.5), arrowprops={"arrowstyle": "->"})
    ax.annotate("", (0.5, h - 3), (0.5, h - 0.5), arrowprops={"arrowstyle": "->"})
    ax.text(0.7, h - 0.3, "OpenCV (0, 0): the top-left pixel's centre, y down",
            fontsize=8, va="bottom")  # fmt: skip
    ax.annotate("", (3, 0), (0, 0), arrowprops={"arrowstyle": "->", "color": "b"})
    ax.annotate("", (0, 3), (0, 0), arrowprops={"arrowstyle": "->", "color": "b"})
    ax.text(0.2, -0.7, "Blender (0, 0): the bottom-left corner, y up", color="b",
            fontsize=8)  # fmt: skip
    ax.text(cx + 1.0, h - cy - 0.5,
            f"OpenCV ({cx:g}, {cy:g})\nBlender ({cx + 0.5:g}, {h - cy - 0.5:g})"
            "\n= (x + 0.5, H - y - 0.5)", fontsize=8, va="center")  # fmt: skip
    ax.set_xlim(-0.5, w + 0.5)
    ax.set_ylim(-1.2, h + 1)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(f"principal point of a {w}x{h} frame (H = {h})", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "principal_point.png")
    plt.close(fig)


def fig_node_tree(clip, out: Path) -> None:
    import bpy

    from focalgrid.addon.clip import build_distortion_nodes

    scene = bpy.context.scene
    build_distortion_nodes(scene, clip)
    if bpy.app.version >= (5, 0, 0):
        tree = scene.compositing_node_group
    else:
        tree = scene.node_tree
    nodes = [n for n in tree.nodes if n.name.startswith("focalgrid") or
             n.bl_idname in ("NodeGroupOutput", "CompositorNodeComposite")]  # fmt: skip
    pos = {}
    order = {"plate": (0, 1), "render": (0, 0), "distort render": (1, 0),
             "distort shift": (2, 0), "render over plate": (3, 0.5),
             "undistort plate": (1, 2), "undistort shift": (2, 2),
             "undistorted plate": (3, 2)}  # fmt: skip
    for n in nodes:
        key = n.name.removeprefix("focalgrid ").strip()
        pos[n.name] = order.get(key, (4, 0.5))
    fig, ax = plt.subplots(figsize=(9.6, 3.6), dpi=DPI)
    for link in tree.links:
        a, b = link.from_node.name, link.to_node.name
        if a in pos and b in pos:
            (x0, y0), (x1, y1) = pos[a], pos[b]
            ax.annotate("", (x1 - 0.38, y1), (x0 + 0.38, y0),
                        arrowprops={"arrowstyle": "->", "color": "0.3"})  # fmt: skip
    for n in nodes:
        x, y = pos[n.name]
        kind = n.bl_idname.removeprefix("CompositorNode").removeprefix("Node")
        label = n.label or n.name
        box = {"boxstyle": "round", "fc": "0.93"}
        text = f"{label.removeprefix('focalgrid ')}\n[{kind}]"
        ax.text(x, y, text, ha="center", va="center", fontsize=7.5, bbox=box)
    ax.set_xlim(-0.6, 4.6)
    ax.set_ylim(-0.5, 2.5)
    ax.invert_yaxis()
    ax.axis("off")
    ax.set_title(f"Distortion Nodes (Blender {bpy.app.version_string})", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "node_tree.png")
    plt.close(fig)


def fig_division(out: Path) -> None:
    from focalgrid.calib.camera.tracking import blender_division

    lam = -0.09
    fit = blender_division(lam, F, PP, (W, H))
    rd = np.linspace(1e-6, fit.radius_px / F, 400)
    ru = rd / (1 + lam * rd**2)

    def err(k1, k2):
        return (ru / (1 + k1 * ru**2 + k2 * ru**4) - rd) * F

    fig, ax = plt.subplots(figsize=(5.6, 3.4), dpi=DPI)
    ax.plot(rd * F, err(-lam, 0), label="k1 = -lambda")
    ax.plot(rd * F, err(-lam, -(lam**2)), label="k1 = -lambda, k2 = -lambda^2 (Taylor)")
    ax.plot(rd * F, err(*fit.coefficients),
            label=f"least squares ({fit.coefficients[0]:.5f}, "
            f"{fit.coefficients[1]:.5f})")  # fmt: skip
    ax.axhline(0, color="0.7", lw=0.5)
    ax.set_xlabel("distorted radius (px) from the principal point to the far corner")
    ax.set_ylabel("Blender's r_d - focalgrid's (px)")
    ax.set_title(f"DIVISION for lambda = {lam} (f = {F:g} px, {W}x{H})", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "division_fit.png")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "vfx")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    import focalgrid.addon

    focalgrid.addon.register()
    # unregistered whatever happens: bpy 4.5 does not exit with it registered
    try:
        with tempfile.TemporaryDirectory() as t:
            tmp = Path(t)
            clip, ideal, distorted = make_clip(tmp)
            fig_plate(tmp, args.out)
            print("undistorted dots:", fig_dots(clip, ideal, distorted, tmp, args.out))
            fig_node_tree(clip, args.out)
    finally:
        focalgrid.addon.unregister()
    fig_principal_point(args.out)
    fig_division(args.out)
    print(f"vfx_figures: wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
