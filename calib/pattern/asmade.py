"""The pattern as made: a print's error model and the reference square that measures it.

A print is never the design. Its machine (a paper printer, an FDM printer, a laser
gantry) scales its two axes a little differently and may not hold them at exactly
90°, and the plate it lands on may bow. :class:`PrintError` is that model and
:func:`print_points` applies it: designed plate points (x, y) in mm go to the printed
points (x', y', z') on the real plate, in plate coordinates (docs/conventions.md: x
along the tilt axis, y up the slope, z toward the camera).

* **Affine part** (about the plate's centre). The machine scales its x axis by
  ``scale_x`` and its y axis by ``scale_y``, and its y axis leans toward +x by
  ``skew_deg`` (the printed axes meet at 90° − skew, acute at the lower-left corner).
  In machine coordinates A_m = [[sx, sy sin σ], [0, sy cos σ]]. The plate's x axis
  lies at ``bed_angle_deg`` (φ, counter-clockwise seen from the printed face) from
  the machine's x axis, so in plate coordinates A = R(φ)ᵀ A_m R(φ).
* **Bow** (along the plate normal, + toward the camera), over the plate rectangle of
  width W and length L about its centre (x_c, y_c):
  w = bow_x (1 − (2(x′ − x_c)/W)²) + bow_y (1 − (2(y′ − y_c)/L)²). ``bow_x_mm`` is the
  sagitta of a bow across the width (the plate curls about an axis along y; its
  side edges at 0, its centre line at bow_x), ``bow_y_mm`` the same along the slope.
  The in-plane stretch of a bow (of order h²/W, 1e-5 for 1 mm) is left out.

:func:`reference_square` is the square every fabricated output carries so that the
print can be measured (issue 23): four corner crosses A (lower-left as the camera sees
it), B (lower-right), C (upper-right), D (upper-left) in the plate's near and far
border strips, where the detector never takes them for strokes, with the letters
beside them. Its sides run along the plate's axes: X = AB along x, Y = AD along y,
D1 = AC and D2 = BD the diagonals.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..core import InputError

#: The reference square's largest side (mm): its 283 mm diagonals fit a 300 mm rule.
MAX_SQUARE_MM = 200.0
#: Its side is rounded down to this (mm), so that the nominal lengths are round.
SQUARE_STEP_MM = 5.0
#: A square smaller than this measures the print poorly (the summary says so).
SMALL_SQUARE_MM = 100.0
#: Half the length of a corner cross's arms (mm), at most; and the gap between a
#: cross and its letter.
CROSS_ARM_MM = 2.0
LETTER_GAP_MM = 1.0
#: Letter height (mm), at most.
LETTER_MM = 2.5

#: A stroke font for the corner letters: segments on a cell 0.6 wide and 1 high.
_FONT = {
    "A": [((0, 0), (0.3, 1)), ((0.3, 1), (0.6, 0)), ((0.12, 0.4), (0.48, 0.4))],
    "B": [
        ((0, 0), (0, 1)),
        ((0, 1), (0.4, 1)),
        ((0.4, 1), (0.52, 0.88)),
        ((0.52, 0.88), (0.52, 0.62)),
        ((0.52, 0.62), (0.4, 0.5)),
        ((0.4, 0.5), (0, 0.5)),
        ((0.4, 0.5), (0.6, 0.36)),
        ((0.6, 0.36), (0.6, 0.14)),
        ((0.6, 0.14), (0.45, 0)),
        ((0.45, 0), (0, 0)),
    ],
    "C": [
        ((0.6, 0.85), (0.45, 1)),
        ((0.45, 1), (0.15, 1)),
        ((0.15, 1), (0, 0.85)),
        ((0, 0.85), (0, 0.15)),
        ((0, 0.15), (0.15, 0)),
        ((0.15, 0), (0.45, 0)),
        ((0.45, 0), (0.6, 0.15)),
    ],
    "D": [
        ((0, 0), (0, 1)),
        ((0, 1), (0.35, 1)),
        ((0.35, 1), (0.6, 0.75)),
        ((0.6, 0.75), (0.6, 0.25)),
        ((0.6, 0.25), (0.35, 0)),
        ((0.35, 0), (0, 0)),
    ],
}
_FONT_WIDTH = 0.6


# ------------------------------------------------------------------ the error model
@dataclass(frozen=True)
class PrintError:
    """How a print differs from its design (see the module's docstring).

    Args:
        scale_x (float): the machine's x scale (1.002: 0.2 % long). Defaults to 1.
        scale_y (float): the machine's y scale. Defaults to 1.
        skew_deg (float): the machine's y axis leans toward +x by this (its axes meet
            at 90° − skew; > 0: acute at the lower-left corner A, so D1 > D2).
            Defaults to 0.
        bow_x_mm (float): sagitta of a bow across the plate's width (+ toward the
            camera). Defaults to 0.
        bow_y_mm (float): sagitta of a bow along the slope. Defaults to 0.
        bed_angle_deg (float): the plate's x axis from the machine's x axis
            (counter-clockwise seen from the printed face). Defaults to 0 (aligned).
    """

    scale_x: float = 1.0
    scale_y: float = 1.0
    skew_deg: float = 0.0
    bow_x_mm: float = 0.0
    bow_y_mm: float = 0.0
    bed_angle_deg: float = 0.0

    def __post_init__(self) -> None:
        for name, v in asdict(self).items():
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise InputError(f"print error {name} must be a finite number")
            object.__setattr__(self, name, float(v))
        if not (self.scale_x > 0 and self.scale_y > 0):
            raise InputError("a print's scales must be positive")
        if abs(self.skew_deg) >= 45.0:
            raise InputError("a print's skew must be under 45°")

    @property
    def is_exact(self) -> bool:
        """Whether the print is the design (no error at all)."""
        return self.affine_is_identity and not self.has_bow

    @property
    def affine_is_identity(self) -> bool:
        """Whether the in-plane part is the identity."""
        return self.scale_x == 1.0 and self.scale_y == 1.0 and self.skew_deg == 0.0

    @property
    def has_bow(self) -> bool:
        """Whether the plate bows."""
        return self.bow_x_mm != 0.0 or self.bow_y_mm != 0.0

    def affine(self) -> np.ndarray:
        """A (2, 2): the in-plane map in plate coordinates (about the plate centre)."""
        s = math.radians(self.skew_deg)
        Am = np.array(
            [
                [self.scale_x, self.scale_y * math.sin(s)],
                [0.0, self.scale_y * math.cos(s)],
            ]
        )
        p = math.radians(self.bed_angle_deg)
        c, n = math.cos(p), math.sin(p)
        R = np.array([[c, -n], [n, c]])
        return R.T @ Am @ R

    def to_dict(self) -> dict:
        """The fields as a JSON object."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict | None) -> PrintError:
        """From :meth:`to_dict` (None or {} : the exact print)."""
        if not d:
            return cls()
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise InputError(f"unknown print error fields: {sorted(unknown)}")
        return cls(**d)

    def label(self) -> str:
        """A short name, e.g. ``sx1.002_sy0.998_skew0.1@45``."""
        if self.is_exact:
            return "exact"
        parts = []
        if self.scale_x != 1.0:
            parts.append(f"sx{self.scale_x:g}")
        if self.scale_y != 1.0:
            parts.append(f"sy{self.scale_y:g}")
        if self.skew_deg:
            parts.append(f"skew{self.skew_deg:g}")
        if self.bow_x_mm:
            parts.append(f"bowx{self.bow_x_mm:g}")
        if self.bow_y_mm:
            parts.append(f"bowy{self.bow_y_mm:g}")
        tail = f"@{self.bed_angle_deg:g}" if self.bed_angle_deg else ""
        return "_".join(parts) + tail


def plate_centre(plate) -> np.ndarray:
    """(x_c, y_c) of a :class:`~.design.Plate` (mm)."""
    return np.array(
        [
            0.5 * (plate.x_min_mm + plate.x_max_mm),
            0.5 * (plate.y_min_mm + plate.y_max_mm),
        ]
    )


def print_points(plate, error: PrintError, pts) -> np.ndarray:
    """Designed plate points to the printed points on the real plate.

    Args:
        plate (Plate): the design's plate (its centre, width and length).
        error (PrintError): the print's error.
        pts (array-like (..., 2)): designed plate points (mm).

    Returns:
        ndarray (..., 3): (x', y', z') in plate coordinates (mm); z' along the
        plate normal, + toward the camera.
    """
    p = np.asarray(pts, dtype=float)
    return print_points_many(plate, [error], p[None])[0]


def print_points_many(plate, errors, pts) -> np.ndarray:
    """:func:`print_points` for several prints at once.

    Args:
        plate (Plate): the design's plate.
        errors (Sequence[PrintError]): B prints.
        pts (array-like (B, ..., 2)): each print's designed plate points (mm).

    Returns:
        ndarray (B, ..., 3): the printed points.
    """
    p = np.asarray(pts, dtype=float)
    B = len(errors)
    extra = (1,) * (p.ndim - 2)
    # q = p + (A - I)(p - c): exactly p where the print has no affine error
    A = np.stack([e.affine() for e in errors]) - np.eye(2)
    a = [A[:, i, j].reshape(B, *extra) for i in range(2) for j in range(2)]
    bx = np.array([e.bow_x_mm for e in errors]).reshape(B, *extra)
    by = np.array([e.bow_y_mm for e in errors]).reshape(B, *extra)
    c = plate_centre(plate)
    x, y = p[..., 0] - c[0], p[..., 1] - c[1]
    qx = p[..., 0] + (a[0] * x + a[1] * y)
    qy = p[..., 1] + (a[2] * x + a[3] * y)
    u = 2.0 * (qx - c[0]) / plate.width_mm
    v = 2.0 * (qy - c[1]) / plate.length_mm
    z = bx * (1.0 - u * u) + by * (1.0 - v * v)
    return np.stack(np.broadcast_arrays(qx, qy, z), axis=-1)


# -------------------------------------------------------------- the reference square
@dataclass(frozen=True)
class ReferenceSquare:
    """The reference square of a design (plate mm): a square, or a rectangle where
    the border strips are more than :data:`MAX_SQUARE_MM` apart (its y side is
    their spacing, its x side at most 200 mm).

    Attributes:
        side_x_mm (float): its side along x (AB nominal).
        side_y_mm (float): its side along y (AD nominal).
        corners_mm (ndarray (4, 2)): A (lower-left as the camera sees it, near-left),
            B (near-right), C (far-right), D (far-left).
        line_width_mm (float): the marks' line width.
        arm_mm (float): half the length of a cross's arms.
        letter_mm (float): the letters' height.
    """

    side_x_mm: float
    side_y_mm: float
    corners_mm: np.ndarray
    line_width_mm: float
    arm_mm: float
    letter_mm: float

    @property
    def is_square(self) -> bool:
        """Whether both sides are equal."""
        return self.side_x_mm == self.side_y_mm

    @property
    def side_mm(self) -> float | None:
        """The side of a square (None for a rectangle)."""
        return self.side_x_mm if self.is_square else None

    @property
    def diagonal_mm(self) -> float:
        """The nominal diagonals D1 = AC and D2 = BD."""
        return math.hypot(self.side_x_mm, self.side_y_mm)

    @property
    def name(self) -> str:
        """ "square" or "rectangle"."""
        return "square" if self.is_square else "rectangle"

    def nominal_spec(self) -> str:
        """The nominal size as ``--as-built ...@N`` takes it: ``185`` or
        ``200,250`` (NX,NY)."""
        if self.is_square:
            return f"{self.side_x_mm:g}"
        return f"{self.side_x_mm:g},{self.side_y_mm:g}"

    def nominal_readings(self) -> tuple[float, float, float, float]:
        """(X, Y, D1, D2) of the design: AB, AD, AC, BD."""
        return self.readings(PrintError())

    def readings(self, error: PrintError) -> tuple[float, float, float, float]:
        """(X, Y, D1, D2) = (AB, AD, AC, BD) of a print with ``error`` (its affine
        part; the square is measured in the plate, a bow's stretch is left out)."""
        A = error.affine()
        q = self.corners_mm @ A.T
        a, b, c, d = q
        return (
            float(np.linalg.norm(b - a)),
            float(np.linalg.norm(d - a)),
            float(np.linalg.norm(c - a)),
            float(np.linalg.norm(d - b)),
        )

    def cross_polygons(self) -> list[np.ndarray]:
        """Each corner's cross as two thin rectangles (4, 2), A's first."""
        out = []
        h, r = self.line_width_mm / 2.0, self.arm_mm
        for x, y in self.corners_mm:
            out.append(
                np.array(
                    [[x - r, y - h], [x + r, y - h], [x + r, y + h], [x - r, y + h]]
                )
            )
            out.append(
                np.array(
                    [[x - h, y - r], [x + h, y - r], [x + h, y + r], [x - h, y + r]]
                )
            )
        return out

    def letter_polygons(self) -> list[tuple[str, list[np.ndarray]]]:
        """Each corner's letter (A-D) as thin rectangles (4, 2), outward of its
        cross along x (away from the grid), readable from the camera's side."""
        out = []
        size = self.letter_mm
        w = _FONT_WIDTH * size
        for name, (x, y), side in zip(
            "ABCD", self.corners_mm, (-1, 1, 1, -1), strict=True
        ):
            cx = x + side * (self.arm_mm + LETTER_GAP_MM + w / 2.0)
            origin = np.array([cx - w / 2.0, y - size / 2.0])
            segs = [
                _segment_polygon(
                    origin + size * np.array(a),
                    origin + size * np.array(b),
                    self.line_width_mm,
                )
                for a, b in _FONT[name]
            ]
            out.append((name, segs))
        return out

    def polygons(self) -> list[np.ndarray]:
        """Every mark (crosses and letters) as convex polygons (4, 2), plate mm."""
        return self.cross_polygons() + [
            p for _, segs in self.letter_polygons() for p in segs
        ]

    def extent_mm(self) -> np.ndarray:
        """(2, 2): the marks' bounding box [[x_min, y_min], [x_max, y_max]]."""
        pts = np.vstack(self.polygons())
        return np.array([pts.min(axis=0), pts.max(axis=0)])

    def lengths_text(self) -> str:
        """The nominal lengths: "X = AB = Y = AD = 185.0 mm, D1 = AC = D2 = BD =
        261.6 mm" (a rectangle: X and Y apart)."""
        nx, ny, dg = self.side_x_mm, self.side_y_mm, self.diagonal_mm
        sides = (
            f"X = AB = Y = AD = {nx:.1f} mm"
            if self.is_square
            else f"X = AB = {nx:.1f} mm, Y = AD = {ny:.1f} mm"
        )
        return f"{sides}, D1 = AC = D2 = BD = {dg:.1f} mm"

    def description(self) -> str:
        """One line: the nominal lengths and how to measure them."""
        size = (
            f"{self.side_x_mm:.1f} mm"
            if self.is_square
            else f"{self.side_x_mm:.1f} x {self.side_y_mm:.1f} mm"
        )
        return (
            f"reference {self.name} {size}: {self.lengths_text()}, cross centre to "
            "cross centre"
        )

    def to_dict(self) -> dict:
        """The design JSON's ``reference_square`` block."""
        return {
            "side_mm": self.side_mm,
            "side_x_mm": self.side_x_mm,
            "side_y_mm": self.side_y_mm,
            "corners_mm": {
                k: [float(v) for v in p]
                for k, p in zip("ABCD", self.corners_mm, strict=True)
            },
            "diagonal_mm": self.diagonal_mm,
            "line_width_mm": self.line_width_mm,
        }


def _segment_polygon(a, b, width: float) -> np.ndarray:
    """A segment a-b of ``width`` with square caps, as a rectangle (4, 2)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    d = d / np.linalg.norm(d)
    n = np.array([-d[1], d[0]]) * (width / 2.0)
    a, b = a - d * width / 2.0, b + d * width / 2.0
    return np.array([a - n, b - n, b + n, a + n])


def reference_square(design, line_width_mm: float | None = None) -> ReferenceSquare:
    """The reference square: its corners in the middle of the plate's near and far
    border strips (their spacing rounded down to :data:`SQUARE_STEP_MM` is its y
    side), centred on the plate, its sides along the plate's axes; a square when
    that spacing is at most :data:`MAX_SQUARE_MM` and the plate is wide enough,
    else a rectangle with an x side of at most :data:`MAX_SQUARE_MM` (the strips
    are the only place the detector never takes the marks for strokes).

    Args:
        design (Design): the design (its plate and border).
        line_width_mm (float | None): the marks' line width. Defaults to the
            design's narrowest stroke (which its process holds).

    Returns:
        ReferenceSquare: the square and its marks.

    Raises:
        InputError: the plate has no room for a square of at least 10 mm.
    """
    pl = design.plate
    border = float(pl.border_mm)
    if line_width_mm is None:
        lw = min(
            min(s.width0_mm, s.width1_mm) for f in design.families for s in f.strokes
        )
    else:
        lw = float(line_width_mm)
    arm = max(0.75, min(CROSS_ARM_MM, border / 2.0 - 1.5))
    letter = max(1.0, min(LETTER_MM, border - 4.0))
    y_near = pl.y_min_mm + border / 2.0
    y_far = pl.y_max_mm - border / 2.0
    span_y = y_far - y_near
    side_room = arm + LETTER_GAP_MM + _FONT_WIDTH * letter + lw + border / 2.0
    span_x = pl.width_mm - 2.0 * side_room
    step = SQUARE_STEP_MM
    ny = math.floor(span_y / step + 1e-9) * step
    nx = math.floor(min(ny, span_x, MAX_SQUARE_MM) / step + 1e-9) * step
    if min(nx, ny) < 10.0:
        raise InputError("the plate has no room for a reference square")
    y0 = y_near + (span_y - ny) / 2.0
    region = np.asarray(design.region_mm, dtype=float)
    gap = min(region[:, 1].min() - y0, y0 + ny - region[:, 1].max())
    arm = max(0.75, min(arm, gap - 1.0))  # the arms stay 1 mm clear of the grid
    xc = plate_centre(pl)[0]
    h = nx / 2.0
    corners = np.array(
        [[xc - h, y0], [xc + h, y0], [xc + h, y0 + ny], [xc - h, y0 + ny]]
    )
    return ReferenceSquare(float(nx), float(ny), corners, lw, arm, letter)


__all__ = [
    "PrintError",
    "ReferenceSquare",
    "plate_centre",
    "print_points",
    "print_points_many",
    "reference_square",
]
