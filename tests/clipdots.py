"""Test images for the Movie Clip's tracking camera, and Blender's own undistortion
of them (issue 26 part 2).

- :func:`pattern_frame`: the optimal pattern seen through a lens (any
  :class:`Distortion`: OpenCV's radial and tangential terms, or the division
  model), by the project's lens render (``calib.synth.lensrender``: a wider,
  supersampled pinhole render remapped through the model's exact inverse).
- :func:`dots_frame`: Gaussian dots drawn where the lens puts the nodes of a grid
  through the principal point (OpenCV's model, ``Distortion.distort_points``).
- :func:`movie_distortion_render` (bpy): the clip through Blender's Movie
  Distortion node, rendered headless (Cycles, 1 sample: the tree has no Render
  Layers node, so nothing is rendered but the compositor), 16-bit, values as
  they are.
- :func:`dot_residuals`: where the dots landed against where they should.

**Blender's constant output shift.** Blender moves the Movie Distortion node's
output as a whole: 5.x by 0 or ±0.5 px per axis, 4.5 by several pixels (its node
makes a larger canvas, which the Composite crops centred; the shift depends on the
lens and the principal point). The grid has a dot at the principal point, which
every one of Blender's models leaves in place, so that dot's displacement *is*
the shift: it is measured there and taken off every dot. A shift cannot hide a
wrong principal point or a wrong coefficient: those move dots by different
amounts across the frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from focalgrid.calib.camera import Camera, Distortion
from focalgrid.calib.pattern import DesignParams, design_pattern
from focalgrid.calib.synth.lensrender import apply_lens, source_frame
from focalgrid.calib.synth.synthetic import render_design

#: Dots' Gaussian sigma (px).
SIGMA_PX = 1.1
#: Grid spacing (px) and the margin kept free at the frame's edges (px).
SPACING_PX = 40.0
MARGIN_PX = 24.0


@dataclass(frozen=True)
class AnyLens:
    """``calib.synth.lensrender``'s lens, with any :class:`Distortion` (its
    ``LensModel`` holds k1, k2 only)."""

    dist: Distortion
    supersample: int = 2
    k1: float = 0.0
    k2: float = 0.0

    def distortion(self, focal_length_px: float) -> Distortion:
        return self.dist


def pattern_frame(
    size: tuple[int, int],
    f: float,
    pp: tuple[float, float],
    dist: Distortion,
    *,
    roll_deg: float = 0.0,
    noise: float = 0.01,
    seed: int = 0,
) -> np.ndarray:
    """The default optimal pattern for the camera (f, pp), rolled, seen through
    ``dist`` (normalised by f), with Gaussian noise; 16-bit grey."""
    w, h = size
    design = design_pattern(DesignParams(camera=Camera(f, w, h, pp)))
    lens = AnyLens(dist)
    src = source_frame(size, f, pp, lens)
    wide_cam = Camera(
        src.focal_length_px, src.width_px, src.height_px, src.principal_point_px
    )
    wide = render_design(
        design, camera=wide_cam, roll_deg=roll_deg, supersample=2, bit_depth=16
    ).image
    out = apply_lens(wide, size, f, pp, lens, src, linear=False).astype(np.float32)
    rng = np.random.default_rng(seed)
    out = out / 65535 + rng.normal(0, noise, out.shape).astype(np.float32)
    return np.round(np.clip(out, 0, 1) * 65535).astype(np.uint16)


def grid_points(size: tuple[int, int], pp: tuple[float, float]) -> np.ndarray:
    """The nodes of a square grid through the principal point, inside the
    frame's margin. The first row is the principal point itself, whose eight
    neighbours are left out: it is the one dot with none within two spacings,
    so that it is found whatever Blender's shift (up to a spacing)."""
    i = np.arange(-40, 41)
    nodes = np.array([(a, b) for b in i for a in i])
    pts = np.asarray(pp) + SPACING_PX * nodes
    keep = inside(pts, size) & (np.abs(nodes).max(axis=1) != 1)
    centre = np.flatnonzero(keep & (np.abs(nodes).max(axis=1) == 0))
    rest = np.flatnonzero(keep & (np.abs(nodes).max(axis=1) > 1))
    return pts[np.concatenate([centre, rest])]


def inside(pts: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    w, h = size
    return (
        (pts[:, 0] >= MARGIN_PX)
        & (pts[:, 0] <= w - 1 - MARGIN_PX)
        & (pts[:, 1] >= MARGIN_PX)
        & (pts[:, 1] <= h - 1 - MARGIN_PX)
    )


def draw_dots(pts: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Gaussian dots sampled at pixel centres (OpenCV's pixel convention); 16-bit."""
    w, h = size
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    img = np.full((h, w), 0.05)
    for x, y in pts:
        x0, y0 = round(x), round(y)
        sl = np.s_[max(y0 - 6, 0) : y0 + 7, max(x0 - 6, 0) : x0 + 7]
        d2 = (xx[sl] - x) ** 2 + (yy[sl] - y) ** 2
        img[sl] += 0.8 * np.exp(-d2 / (2 * SIGMA_PX**2))
    return np.round(np.clip(img, 0, 1) * 65535).astype(np.uint16)


def dots_frame(
    size: tuple[int, int], f: float, pp: tuple[float, float], dist: Distortion
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(image, ideal points, distorted points): the grid's nodes drawn where
    ``dist`` puts them; nodes that leave the margin either way are dropped."""
    ideal = grid_points(size, pp)
    distorted = dist.distort_points(ideal, f, pp)
    keep = inside(distorted, size)
    keep[0] = True  # the principal point stays where it is
    return draw_dots(distorted[keep], size), ideal[keep], distorted[keep]


def centroids(img: np.ndarray, guesses: np.ndarray, r: int = 4) -> np.ndarray:
    """Background-subtracted intensity centroids (pixel centres, y down), each
    refined three times from its guess; NaN near the border."""
    h, w = img.shape
    out = []
    for gx, gy in guesses:
        cx, cy = float(gx), float(gy)
        for _ in range(3):
            x0, y0 = round(cx), round(cy)
            if not (r <= x0 < w - r and r <= y0 < h - r):
                cx = cy = np.nan
                break
            win = img[y0 - r : y0 + r + 1, x0 - r : x0 + r + 1].astype(float)
            ring = np.concatenate([win[0], win[-1], win[:, 0], win[:, -1]])
            wgt = np.clip(win - np.median(ring), 0, None)
            if wgt.sum() <= 0:
                cx = cy = np.nan
                break
            ys, xs = np.mgrid[y0 - r : y0 + r + 1, x0 - r : x0 + r + 1]
            cx = float((wgt * xs).sum() / wgt.sum())
            cy = float((wgt * ys).sum() / wgt.sum())
        out.append((cx, cy))
    return np.array(out)


def find_dot(img: np.ndarray, near: tuple[float, float], radius: int = 60):
    """The centroid of the brightest dot within ``radius`` of ``near``."""
    import cv2

    x0, y0 = round(near[0]), round(near[1])
    h, w = img.shape
    xa, xb = max(x0 - radius, 0), min(x0 + radius + 1, w)
    ya, yb = max(y0 - radius, 0), min(y0 + radius + 1, h)
    win = cv2.GaussianBlur(img[ya:yb, xa:xb].astype(np.float32), (0, 0), 1.0)
    iy, ix = np.unravel_index(np.argmax(win), win.shape)
    return centroids(img, np.array([[xa + ix, ya + iy]], float))[0]


@dataclass(frozen=True)
class DotResiduals:
    """Where the dots landed against where they should, Blender's shift removed."""

    shift_px: tuple[float, float]
    max_px: float
    rms_px: float
    found: int
    total: int

    def __str__(self) -> str:
        return (
            f"shift ({self.shift_px[0]:+.3f}, {self.shift_px[1]:+.3f}) px, "
            f"max {self.max_px:.4f} px, rms {self.rms_px:.4f} px, "
            f"{self.found}/{self.total} dots"
        )


def dot_residuals(img: np.ndarray, expected: np.ndarray) -> DotResiduals:
    """Measure each dot near ``expected`` (the first is the principal point's,
    which gives Blender's shift) and the residuals once that shift is off."""
    img = img.astype(float)
    pp = expected[0]
    shift = find_dot(img, tuple(pp)) - pp
    got = centroids(img, expected + shift)
    ok = ~np.isnan(got).any(axis=1)
    res = got[ok] - expected[ok] - shift
    d = np.hypot(*res.T)
    return DotResiduals(
        (float(shift[0]), float(shift[1])),
        float(d.max()),
        float(np.sqrt(np.mean(d**2))),
        int(ok.sum()),
        len(expected),
    )


def write_png(path: Path, img: np.ndarray) -> Path:
    import cv2

    assert cv2.imwrite(str(path), img)
    return path


# ---------------------------------------------------------------- Blender
def load_clip(path: Path):
    """A clip of an image (sequence), its values as they are (Non-Color)."""
    import bpy

    clip = bpy.data.movieclips.load(str(path))
    clip.colorspace_settings.name = "Non-Color"
    return clip


def movie_distortion_render(
    clip, frame: int, out: Path, *, undistort: bool = True, image=None
) -> np.ndarray:
    """Scene frame ``frame`` of ``clip`` (or the Blender ``image``) through a
    Movie Distortion node of the clip's tracking camera, rendered at the clip's
    size to ``out`` (16-bit PNG, Raw view); returns it as float grey."""
    import bpy

    scene = bpy.context.scene
    w, h = clip.size
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = w, h, 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.engine = "CYCLES"
    scene.cycles.samples = 1
    scene.cycles.device = "CPU"
    r.use_compositing = True
    if hasattr(r, "compositor_device"):
        r.compositor_device = "CPU"
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "BW"
    r.image_settings.color_depth = "16"
    scene.view_settings.view_transform = "Raw"
    scene.view_settings.look = "None"
    if scene.camera is None:
        cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
        scene.collection.objects.link(cam)
        scene.camera = cam
    scene.frame_current = frame
    if bpy.app.version >= (5, 0, 0):
        tree = bpy.data.node_groups.new("dots", "CompositorNodeTree")
        tree.interface.new_socket(
            "Image", in_out="OUTPUT", socket_type="NodeSocketColor"
        )
        scene.compositing_node_group = tree
        output = tree.nodes.new("NodeGroupOutput")
    else:
        scene.use_nodes = True
        tree = scene.node_tree
        tree.nodes.clear()
        output = tree.nodes.new("CompositorNodeComposite")
    if image is None:
        src = tree.nodes.new("CompositorNodeMovieClip")
        src.clip = clip
    else:
        src = tree.nodes.new("CompositorNodeImage")
        src.image = image
    node = tree.nodes.new("CompositorNodeMovieDistortion")
    node.clip = clip
    if hasattr(node, "distortion_type"):
        node.distortion_type = "UNDISTORT" if undistort else "DISTORT"
    else:
        node.inputs["Type"].default_value = "Undistort" if undistort else "Distort"
    tree.links.new(src.outputs["Image"], node.inputs["Image"])
    tree.links.new(node.outputs["Image"], output.inputs[0])
    r.filepath = str(out)
    r.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    return read_grey(out)


def read_grey(path: Path) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img.ndim == 3:
        img = img[..., 0]
    return img.astype(float) / 65535
