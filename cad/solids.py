"""build123d solids: the pattern plate, the 3D-printable light box and the rig (mm).

Imported only when fabricating (it imports build123d).

* Plate frame (docs/conventions.md): the pattern is the plane z = 0, the plate body
  fills −thickness ≤ z ≤ 0. The strokes are a separate body, inlaid flush from
  z = −stroke depth to 0, and the plate body is the rectangle minus the strokes,
  so a two-material printer prints black strokes in a white plate. The reference
  square's corner crosses and letters (:func:`calib.pattern.reference_square`) are
  inlaid in the strokes body the same way, in the plate's border strips.
* The printable light box is in the world frame: the design's wedge grown by a wall
  around the plate, with a rim up to the plate's top face, a pocket that holds the
  diffuser sheet and the plate (the plate then sits exactly at ``T_world_plate``),
  a window the shape of the grid region, a closed cavity and a cable hole.
"""

from __future__ import annotations

import math

import numpy as np
from build123d import (
    Box,
    Color,
    Compound,
    Cylinder,
    Face,
    Location,
    Part,
    Plane,
    Vector,
    Wire,
    extrude,
)

from ..calib.core import InputError
from .poly import ccw, offset_right

#: Colours written to STEP and 3MF: white plate, black strokes, grey box.
PLATE_RGB = (0.95, 0.95, 0.92)
STROKES_RGB = (0.0, 0.0, 0.0)
BOX_RGB = (0.55, 0.6, 0.68)
DIFFUSER_RGBA = (1.0, 1.0, 1.0, 0.5)
#: Depth of the inlaid strokes (mm), at most half the plate thickness.
STROKE_DEPTH_MM = 1.0
#: Wall thickness of the printable light box (mm).
WALL_MM = 3.0
#: Clearance of the plate pocket around the plate (mm, each side).
POCKET_CLEARANCE_MM = 0.2
#: Diffuser sheet thickness under the plate in the printable box (mm).
PRINT_DIFFUSER_MM = 2.0


def stroke_depth(design) -> float:
    """Depth (mm) of the inlaid strokes: STROKE_DEPTH_MM, at most half the plate."""
    return min(STROKE_DEPTH_MM, 0.5 * float(design.plate.thickness_mm))


def _face(poly: np.ndarray, z: float = 0.0) -> Face:
    pts = [Vector(float(x), float(y), z) for x, y in ccw(poly)]
    return Face(Wire.make_polygon(pts, close=True))


def _location(T: np.ndarray) -> Location:
    """A build123d Location from a rigid 4×4 transform (mm)."""
    T = np.asarray(T, dtype=float)
    plane = Plane(origin=tuple(T[:3, 3]), x_dir=tuple(T[:3, 0]), z_dir=tuple(T[:3, 2]))
    return plane.location


def mark_polygons(design) -> list[np.ndarray]:
    """The reference square's marks (convex polygons, plate mm), inlaid with the
    strokes; none when the plate has no room for a square."""
    sq = design.reference_square
    return [] if sq is None else sq.polygons()


def plate_parts(design) -> tuple[Part, Part]:
    """The plate body and the strokes body, in the plate frame (mm).

    Args:
        design (Design): the pattern design.

    Returns:
        tuple[Part, Part]: (plate body with the stroke grooves, strokes inlay),
        labelled "plate" and "strokes".
    """
    pl = design.plate
    thk = float(pl.thickness_mm)
    depth = stroke_depth(design)
    polys = [p for fam in design.stroke_polygons() for p in fam]
    polys += mark_polygons(design)
    faces = [_face(p) for p in polys]
    union = faces[0].fuse(*faces[1:]).clean() if len(faces) > 1 else faces[0]
    strokes = extrude(union, amount=depth, dir=(0, 0, -1))
    rect = Box(
        pl.x_max_mm - pl.x_min_mm,
        pl.y_max_mm - pl.y_min_mm,
        thk,
    ).moved(
        Location(
            (
                0.5 * (pl.x_min_mm + pl.x_max_mm),
                0.5 * (pl.y_min_mm + pl.y_max_mm),
                -thk / 2,
            )
        )
    )
    body = rect - strokes
    body = Part(body.wrapped) if not isinstance(body, Part) else body
    body.label, strokes.label = "plate", "strokes"
    body.color, strokes.color = Color(*PLATE_RGB), Color(*STROKES_RGB)
    return body, strokes


def _box_profile(design, grow: float) -> tuple[np.ndarray, dict]:
    """Side profile (y, z) of the printable wedge and its key numbers."""
    T = np.asarray(design.T_world_plate, dtype=float)
    pl = design.plate
    thk = float(pl.thickness_mm)
    beta = math.radians(float(design.beta_deg))
    sb, cb = math.sin(beta), math.cos(beta)

    def world(x, y, z):
        return T[:3, :3] @ np.array([x, y, z]) + T[:3, 3]

    near = world(0.0, pl.y_min_mm - grow, -thk)  # top face, near edge (x ignored)
    far = world(0.0, pl.y_max_mm + grow, -thk)
    if near[2] <= 4 * WALL_MM:
        raise InputError("the light box is too low for the printable frame")
    nrm = np.array([-cb, sb])  # (y, z) top normal
    rim = thk  # rim rises to the plate's top face
    prof = np.array(
        [
            [near[1], 0.0],
            [far[1], 0.0],
            [far[1], far[2]],
            [far[1] + rim * nrm[0], far[2] + rim * nrm[1]],
            [near[1] + rim * nrm[0], near[2] + rim * nrm[1]],
            [near[1], near[2]],
        ]
    )
    return prof, {"near": near, "far": far}


def printable_box(design) -> Part:
    """The 3D-printable light box in the world frame (mm), labelled "light_box".

    Raises:
        InputError: if the box is too small for its walls.
    """
    pl = design.plate
    T = np.asarray(design.T_world_plate, dtype=float)
    thk = float(pl.thickness_mm)
    w = WALL_MM
    grow = w + POCKET_CLEARANCE_MM
    prof, key = _box_profile(design, grow)
    x0 = float(T[0, 3] + pl.x_min_mm - grow)
    x1 = float(T[0, 3] + pl.x_max_mm + grow)
    side = Plane(origin=(x0, 0, 0), x_dir=(0, 1, 0), z_dir=(1, 0, 0))
    outer = extrude(
        Face(
            Wire.make_polygon([side.from_local_coords((y, z)) for y, z in prof], True)
        ),
        amount=x1 - x0,
        dir=(1, 0, 0),
    )
    # cavity: walls w at bottom/front/back, and w + diffuser below the top face
    wedge = prof[[0, 1, 2, 5]]  # bottom-front, bottom-back, top-back, top-front
    inset = -np.array([w, w, w + PRINT_DIFFUSER_MM, w])
    cav = offset_right(ccw(wedge), inset)
    from .poly import is_simple, signed_area

    if signed_area(cav) <= 0 or not is_simple(cav) or cav[:, 1].min() < w - 1e-6:
        raise InputError("the light box is too small for the printable frame")
    side_in = Plane(origin=(x0 + w, 0, 0), x_dir=(0, 1, 0), z_dir=(1, 0, 0))
    cavity = extrude(
        Face(
            Wire.make_polygon([side_in.from_local_coords(tuple(p)) for p in cav], True)
        ),
        amount=x1 - x0 - 2 * w,
        dir=(1, 0, 0),
    )
    loc = _location(T)
    c = POCKET_CLEARANCE_MM
    pw = pl.x_max_mm - pl.x_min_mm + 2 * c
    ph = pl.y_max_mm - pl.y_min_mm + 2 * c
    depth = thk + PRINT_DIFFUSER_MM
    pocket = loc * Box(pw, ph, depth + 1.0).moved(
        Location(
            (
                0.5 * (pl.x_min_mm + pl.x_max_mm),
                0.5 * (pl.y_min_mm + pl.y_max_mm),
                -depth + (depth + 1.0) / 2,
            )
        )
    )
    region = np.asarray(design.region_mm, dtype=float)
    window = loc * extrude(
        _face(region, z=-depth + 0.01), amount=w + PRINT_DIFFUSER_MM + 5, dir=(0, 0, -1)
    )
    hole_z = w + 6.0 + 4.0
    cable = Cylinder(4.0, 3 * w, rotation=(90, 0, 0)).moved(
        Location((float(T[0, 3]), float(key["far"][1]) - w / 2, hole_z))
    )
    box = outer - cavity - pocket - window - cable
    box = Part(box.wrapped) if not isinstance(box, Part) else box
    box.label = "light_box"
    box.color = Color(*BOX_RGB)
    return box


def diffuser_sheet(design) -> Part:
    """The diffuser sheet under the plate in the printable box (world frame)."""
    pl = design.plate
    thk = float(pl.thickness_mm)
    sheet = Box(
        pl.x_max_mm - pl.x_min_mm, pl.y_max_mm - pl.y_min_mm, PRINT_DIFFUSER_MM
    ).moved(
        Location(
            (
                0.5 * (pl.x_min_mm + pl.x_max_mm),
                0.5 * (pl.y_min_mm + pl.y_max_mm),
                -thk - PRINT_DIFFUSER_MM / 2,
            )
        )
    )
    part = _location(design.T_world_plate) * sheet
    part = Part(part.wrapped) if not isinstance(part, Part) else part
    part.label = "diffuser"
    part.color = Color(*DIFFUSER_RGBA)
    return part


def rig(design, plate: Part, strokes: Part, box: Part) -> Compound:
    """The assembled rig in the world frame: box, diffuser, plate and strokes."""
    loc = _location(design.T_world_plate)
    p = loc * plate
    s = loc * strokes
    b = box.moved(Location())  # a copy: a child gets a parent, which export_step
    p.label, s.label, b.label = "plate", "strokes", "light_box"  # dislikes
    p.color, s.color, b.color = plate.color, strokes.color, box.color
    return Compound(children=[b, diffuser_sheet(design), p, s], label="rig")


def plate_assembly(plate: Part, strokes: Part) -> Compound:
    """The pattern plate as a STEP assembly of its two named bodies."""
    return Compound(children=[plate, strokes], label="pattern_plate")


__all__ = [
    "diffuser_sheet",
    "mark_polygons",
    "plate_assembly",
    "plate_parts",
    "printable_box",
    "rig",
    "stroke_depth",
]
