"""Noise-free renders of mis-made prints for the tests (issue 23): the design's
strokes moved by :func:`calib.pattern.asmade.print_points` (affine and bow), drawn
with calib/synth's analytic edge model.

A bowed stroke is curved, so each is split into ``pieces`` quadrilaterals along its
length. Painting them one after another (``paint_polygons_analytic``) would leave a
light seam where two pieces meet; here the pieces' coverages are *added* first
(adjacent pieces' edge terms then sum to one across their shared edge), clipped to
one and composited once per stroke.
"""

from __future__ import annotations

import numpy as np

from focalgrid.calib.pattern.asmade import PrintError, print_points
from focalgrid.calib.synth.synthetic import polygon_coverage


def _coverage(quads_px, shape, sigma_px: float):
    """The flat pixel indices and coverages of convex quads (pixels), one array
    of each per quad (calib.synth.synthetic.polygon_coverage)."""
    W = shape[1]
    idx, cov = [], []
    for poly in quads_px:
        hit = polygon_coverage(poly, shape, sigma_px)
        if hit is not None:
            yy, xx, c = hit
            idx.append(yy * W + xx)
            cov.append(c)
    return idx, cov


def _paint(trans, quads_px, sigma_px):
    idx, cov = _coverage(quads_px, trans.shape, sigma_px)
    if not idx:
        return
    flat = np.concatenate(idx)
    uniq, inv = np.unique(flat, return_inverse=True)
    tot = np.zeros(len(uniq))
    np.add.at(tot, inv, np.concatenate(cov))
    yy, xx = np.divmod(uniq, trans.shape[1])
    trans[yy, xx] *= (1.0 - np.minimum(tot, 1.0)).astype(np.float32)


def render_print(
    design,
    error: PrintError | None = None,
    *,
    T: np.ndarray | None = None,
    pieces: int | None = None,
    extra_polys_mm=(),
    plate: float = 0.92,
    stroke: float = 0.06,
    background: float = 0.12,
    edge_sigma_px: float = 0.6,
) -> np.ndarray:
    """An 8-bit grey render of ``design``'s print with ``error`` at pose ``T``
    (default the design's), the grey levels of ``calib.synth.render_design``.

    Args:
        design (Design): the design.
        error (PrintError | None): the print's error. Defaults to exact.
        T (ndarray (4, 4) | None): T_cam_plate. Defaults to the design's.
        pieces (int | None): quads per stroke. Defaults to 1 (24 with a bow).
        extra_polys_mm: more dark convex plate polygons (e.g. the reference
            square's marks), moved by the same print.
    """
    from focalgrid.calib.synth.synthetic import render_polygons

    err = error or PrintError()
    cam = design.camera
    T = np.asarray(design.T_cam_plate if T is None else T, dtype=float)
    n = pieces or (24 if err.has_bow else 1)

    def to_px(p2):
        q = print_points(design.plate, err, p2)
        return cam.project(q @ T[:3, :3].T + T[:3, 3])

    base = (
        render_polygons(
            cam,
            T,
            [(plate, [design.plate.corners()])],
            background=background,
            bit_depth=16,
        ).astype(np.float32)
        / 65535.0
    )
    trans = np.ones_like(base)
    for fam in design.families:
        for s in fam.strokes:
            p0, p1 = np.array(s.p0_mm), np.array(s.p1_mm)
            d = (p1 - p0) / np.linalg.norm(p1 - p0)
            nu = np.array([-d[1], d[0]])
            u = np.linspace(0.0, 1.0, n + 1)
            cen = p0 + u[:, None] * (p1 - p0)
            hw = 0.5 * (s.width0_mm + u * (s.width1_mm - s.width0_mm))
            left, right = to_px(cen - hw[:, None] * nu), to_px(cen + hw[:, None] * nu)
            quads = [
                np.array([left[k], left[k + 1], right[k + 1], right[k]])
                for k in range(n)
            ]
            _paint(trans, quads, edge_sigma_px)
    for poly in extra_polys_mm:
        _paint(trans, [to_px(np.asarray(poly, float))], edge_sigma_px)
    img = base * trans + (1.0 - trans) * stroke
    return np.round(np.clip(img, 0, 1) * 255).astype(np.uint8)


def calibrate_print(image, design, *, angle_deg: float | None = None):
    """The calibrator on a render, with the designed angle and the true principal
    point (a pinhole)."""
    from focalgrid.calib import CalibrationOptions, calibrate

    return calibrate(
        image,
        CalibrationOptions(
            angle_deg=design.alpha_deg if angle_deg is None else angle_deg,
            principal_point=design.camera.principal_point_px,
        ),
    )


def shift_pct(cal, design) -> float:
    """The calibration's f against the design's, in % of f."""
    f = design.camera.focal_length_px
    return 100.0 * (float(cal.focal_length_px) - f) / f


__all__ = ["calibrate_print", "render_print", "shift_pct"]
