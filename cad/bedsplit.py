"""Splitting the 3D-printed light box into parts that fit a print bed.

The box is cut by vertical surfaces (along z) into a grid of cells in plan view
(world x, y). Each cut is a straight line with dovetail tabs: a cell has tabs on
its +x and +y edges and the matching notches on its −x and −y edges, so
neighbours share the same zig-zag and the cells partition the plane exactly.
Because every cut surface is a prism along z, a part slides onto its neighbour
from above and the dovetails then lock it in x and y; the tabs run through every
wall the cut crosses (the bottom, the top and its rim). Each cell's outline is
moved inward by half the joint clearance, so the joint has that clearance in
all, and the parts' union is the unsplit box less a thin gap.

The planning (:func:`plan_split`) is numpy only; :func:`split_box` uses build123d.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..calib.core import InputError
from .poly import offset_right

#: Dovetail: width at the cut line (neck), at its end (head), and its depth (mm).
DOVETAIL_NECK_MM = 10.0
DOVETAIL_HEAD_MM = 14.0
DOVETAIL_DEPTH_MM = 6.0
#: One dovetail for about every this many mm of cut.
DOVETAIL_PITCH_MM = 60.0
#: Total clearance of a joint (mm): each side's outline moves in by half of it.
JOINT_CLEARANCE_MM = 0.2
#: How far the outer cells reach beyond the box (mm), to hold all of it.
_REACH_MM = 50.0
#: At most this many parts along one axis.
MAX_PARTS_PER_AXIS = 12


@dataclass(frozen=True)
class SplitPlan:
    """How the box's footprint is cut (world mm).

    Attributes:
        bed_mm (tuple[float, float]): the bed (width, depth).
        x_cuts (tuple[float, ...]): world x of the cuts (a tab on the +x side).
        y_cuts (tuple[float, ...]): world y of the cuts.
        cells (tuple[ndarray, ...]): each part's plan outline (CCW), before the
            clearance, row by row (front row first), left to right.
        names (tuple[str, ...]): "part 1", "part 2", ...
    """

    bed_mm: tuple[float, float]
    x_cuts: tuple[float, ...]
    y_cuts: tuple[float, ...]
    cells: tuple[np.ndarray, ...]
    names: tuple[str, ...]


def _count(length: float, bed: float, tab: float) -> int | None:
    for n in range(1, MAX_PARTS_PER_AXIS + 1):
        if length / n + (tab if n > 1 else 0.0) <= bed + 1e-9:
            return n
    return None


def _edge(a, b, centres, depth: float) -> list[np.ndarray]:
    """Points from ``a`` toward ``b`` (excluding b) with a dovetail at every
    centre (distance from a), offset ``depth`` along the outward normal (right
    of a→b; negative: a notch)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = (b - a) / np.linalg.norm(b - a)
    n = np.array([d[1], -d[0]])
    pts = [a]
    hn, hh = DOVETAIL_NECK_MM / 2, DOVETAIL_HEAD_MM / 2
    for c in sorted(centres):
        for s, o in ((c - hn, 0.0), (c - hh, depth), (c + hh, depth), (c + hn, 0.0)):
            pts.append(a + s * d + o * n)
    return pts


def _centres(lo: float, hi: float) -> list[float]:
    """Dovetail positions along a cut from lo to hi (absolute coordinate)."""
    length = hi - lo
    k = max(1, round(length / DOVETAIL_PITCH_MM))
    return [lo + (i + 0.5) * length / k for i in range(k)]


def plan_split(
    footprint: tuple[float, float, float, float], bed_mm: tuple[float, float]
) -> SplitPlan:
    """Cut the footprint (x0, x1, y0, y1) into the fewest cells that fit the bed
    (either way round), each cell's plan with its tabs within the bed.

    Raises:
        InputError: if no split into at most MAX_PARTS_PER_AXIS per axis fits.
    """
    x0, x1, y0, y1 = map(float, footprint)
    best = None
    for bw, bh in (bed_mm, bed_mm[::-1]):
        nx = _count(x1 - x0, bw, DOVETAIL_DEPTH_MM)
        ny = _count(y1 - y0, bh, DOVETAIL_DEPTH_MM)
        if nx is None or ny is None:
            continue
        if best is None or nx * ny < best[0] * best[1]:
            best = (nx, ny)
    if best is None:
        raise InputError(
            f"the printed light box ({x1 - x0:.0f} x {y1 - y0:.0f} mm) cannot be "
            f"split to fit a {bed_mm[0]:g} x {bed_mm[1]:g} mm bed"
        )
    nx, ny = best
    xs = np.linspace(x0, x1, nx + 1)
    ys = np.linspace(y0, y1, ny + 1)
    for n, step in ((nx, xs[1] - xs[0]), (ny, ys[1] - ys[0])):
        if n > 1 and step < 2 * DOVETAIL_DEPTH_MM + 2:
            raise InputError("the bed is too small to split the light box on")
    R = _REACH_MM
    ex = [x0 - R, *xs[1:-1], x1 + R]
    ey = [y0 - R, *ys[1:-1], y1 + R]
    cells, names = [], []
    D = DOVETAIL_DEPTH_MM
    for j in range(ny):
        for i in range(nx):
            xa, xb, ya, yb = ex[i], ex[i + 1], ey[j], ey[j + 1]
            # tab positions use the box's own extent of the cell's edges
            cy = _centres(max(ya, y0), min(yb, y1))
            cx = _centres(max(xa, x0), min(xb, x1))
            pts: list[np.ndarray] = []
            # bottom (y = ya, +x): notches of the cell in front (its tabs, +y)
            pts += _edge((xa, ya), (xb, ya), [c - xa for c in cx] if j > 0 else [], -D)
            # right (x = xb, +y): tabs
            pts += _edge(
                (xb, ya), (xb, yb), [c - ya for c in cy] if i < nx - 1 else [], D
            )
            # top (y = yb, −x): tabs
            pts += _edge(
                (xb, yb), (xa, yb), [xb - c for c in cx] if j < ny - 1 else [], D
            )
            # left (x = xa, −y): notches of the cell on the left
            pts += _edge((xa, yb), (xa, ya), [yb - c for c in cy] if i > 0 else [], -D)
            cells.append(np.array(pts))
            names.append(f"part {len(names) + 1}")
    return SplitPlan(
        tuple(map(float, bed_mm)),
        tuple(map(float, xs[1:-1])),
        tuple(map(float, ys[1:-1])),
        tuple(cells),
        tuple(names),
    )


def fits_bed(size_xy: tuple[float, float], bed_mm: tuple[float, float]) -> bool:
    """Whether a footprint fits the bed, either way round."""
    w, d = size_xy
    bw, bh = bed_mm
    return (w <= bw + 1e-6 and d <= bh + 1e-6) or (w <= bh + 1e-6 and d <= bw + 1e-6)


def split_box(box, bed_mm: tuple[float, float], clearance_mm: float | None = None):
    """The printed box cut into parts that fit the bed (world frame, mm).

    Args:
        box (Part): the one-piece printed box (:func:`solids.printable_box`).
        bed_mm (tuple[float, float]): the bed.
        clearance_mm (float | None): the joints' total clearance. Defaults to
            JOINT_CLEARANCE_MM.

    Returns:
        tuple[SplitPlan, list[Part]]: the plan and the parts, labelled
        "lightbox_part1", ... (one part, the box itself, when it fits).

    Raises:
        InputError: if the box cannot be split to fit, or a part does not fit.
    """
    from build123d import Face, Part, Vector, Wire, extrude

    c = JOINT_CLEARANCE_MM if clearance_mm is None else float(clearance_mm)
    bb = box.bounding_box()
    plan = plan_split((bb.min.X, bb.max.X, bb.min.Y, bb.max.Y), bed_mm)
    if len(plan.cells) == 1:
        part = Part(box.wrapped)
        part.label = "lightbox_part1"
        part.color = box.color
        return plan, [part]
    z0, z1 = bb.min.Z - 1.0, bb.max.Z + 1.0
    parts = []
    for k, cell in enumerate(plan.cells):
        poly = offset_right(cell, -c / 2) if c > 0 else cell
        face = Face(
            Wire.make_polygon([Vector(float(x), float(y), z0) for x, y in poly], True)
        )
        prism = extrude(face, amount=z1 - z0, dir=(0, 0, 1))
        piece = box & prism
        piece = Part(piece.wrapped) if not isinstance(piece, Part) else piece
        piece.label = f"lightbox_part{k + 1}"
        piece.color = box.color
        pb = piece.bounding_box()
        if not fits_bed((pb.size.X, pb.size.Y), bed_mm):  # pragma: no cover
            raise InputError(
                f"{piece.label} ({pb.size.X:.1f} x {pb.size.Y:.1f} mm) does not fit "
                f"the {bed_mm[0]:g} x {bed_mm[1]:g} mm bed"
            )
        parts.append(piece)
    return plan, parts


def dovetail_angle_deg() -> float:
    """The dovetail's flank angle to the cut's normal (degrees)."""
    return math.degrees(
        math.atan2((DOVETAIL_HEAD_MM - DOVETAIL_NECK_MM) / 2, DOVETAIL_DEPTH_MM)
    )
