"""The laser-cut light box: a wedge of flat panels with finger joints (pure numpy).

The box is the design's ``light_box`` (see docs/conventions.md), in the world frame
(mm): x right, y forward (away from the camera), z up; the front face is the plane
y = 0, the bottom z = 0, the width spans x ∈ [−W/2, W/2], and the top face is the
plane of the plate's underside, inclined at β to the front face. Every panel is a
flat part of thickness ``t`` drawn in its own 2-D frame (a, b); ``T_world_panel``
maps (a, b, w) to the world, the material filling 0 ≤ w ≤ t.

Panels: the two sides (trapezoids, outermost in x), the bottom, front and back (all
between the sides) and the top (which carries the plate). Finger joints join the
bottom to all four walls, the front and back to the sides and the top to the sides;
the top rests on the front and back edges (their dihedral angles are not 90°, so
they meet without fingers). A joint's edge is split into an odd number of fingers;
panel A has the even ones (both ends), panel B the odd ones. Kerf compensation
offsets every outline by half the kerf away from the material, so a tab is drawn
``kerf`` wider and its slot ``kerf`` narrower than nominal: the laser, removing
``kerf`` of material along every cut, leaves both at the nominal width (a press fit).

The side panels carry a slot, parallel to the top, through which a diffuser sheet
slides in; the back panel a hole for the LED strip's cable; the top a window the
shape of the grid region. A plain strip, the lip, is glued on the outside of the
front panel, flush with the top face's front edge, where it catches the plate's near
bottom edge so the plate cannot slide down the slope.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..calib.core import InputError
from .poly import ccw, clip_convex, cw, offset_right, signed_area, simplify

#: Finger width aimed at, as a multiple of the material thickness.
FINGER_WIDTH_RATIO = 3.0
#: Smallest finger width, as a multiple of the material thickness.
MIN_FINGER_RATIO = 1.5
#: Gap between the top panel's underside and the diffuser sheet (mm).
DIFFUSER_GAP_MM = 8.0
#: Nominal diffuser sheet thickness (mm) and the slot's clearance over it.
DIFFUSER_MM = 2.0
DIFFUSER_CLEARANCE_MM = 0.2
#: Height of the lip glued on the front face to stop the plate sliding (mm).
LIP_HEIGHT_MM = 20.0
#: LED cable hole diameter (mm) and its centre's height above the bottom panel.
CABLE_HOLE_MM = 8.0
CABLE_HOLE_HEIGHT_MM = 12.0


@dataclass(frozen=True)
class Circle:
    """A round hole: centre (a, b) and radius in panel mm."""

    centre: tuple[float, float]
    radius: float


@dataclass
class Panel:
    """One flat part.

    Attributes:
        name (str): label engraved on it, e.g. "SIDE L".
        outline (ndarray (N, 2)): nominal outer outline (CCW, panel mm).
        holes (list[ndarray (M, 2)]): nominal polygonal holes (CW).
        circles (list[Circle]): nominal round holes.
        T_world_panel (ndarray (4, 4)): panel (a, b, w) → world (mm).
        base (ndarray (K, 2)): the convex outline before the joints were cut.
    """

    name: str
    outline: np.ndarray
    holes: list[np.ndarray]
    circles: list[Circle]
    T_world_panel: np.ndarray
    base: np.ndarray

    def compensated(self, kerf_mm: float) -> Panel:
        """The panel with kerf compensation: outlines moved kerf/2 off the material."""
        h = kerf_mm / 2.0
        return Panel(
            self.name,
            offset_right(self.outline, h),
            [offset_right(p, h) for p in self.holes],
            [Circle(c.centre, c.radius - h) for c in self.circles],
            self.T_world_panel,
            self.base,
        )

    def contains(self, pts_world: np.ndarray, thickness: float) -> np.ndarray:
        """Whether world points (K, 3) lie inside the (nominal) material; bool (K,)."""
        from .poly import point_in_polygon

        T = np.linalg.inv(self.T_world_panel)
        p = np.asarray(pts_world, dtype=float)
        loc = p @ T[:3, :3].T + T[:3, 3]
        inside = (loc[:, 2] > 0) & (loc[:, 2] < thickness)
        inside &= point_in_polygon(loc[:, :2], self.outline)
        for hole in self.holes:
            inside &= ~point_in_polygon(loc[:, :2], hole)
        for c in self.circles:
            inside &= np.hypot(loc[:, 0] - c.centre[0], loc[:, 1] - c.centre[1]) > (
                c.radius
            )
        return inside


@dataclass(frozen=True)
class Segment:
    """One finger of a joint: world parameter range along the joint and owner."""

    start: float
    end: float
    owner: str  # panel name that has the tab


@dataclass(frozen=True)
class Joint:
    """A finger joint along a box edge.

    Attributes:
        a, b (str): the two panels' names (``a`` has the end fingers).
        origin (ndarray (3,)): a point on the box edge (world mm).
        direction (ndarray (3,)): unit vector along it.
        segments (tuple[Segment, ...]): the fingers, in order along ``direction``.
        cross (tuple[ndarray (3,), ndarray (3,)]): the two sides (length t) of the
            joint's t × t cross-section: its points are origin + along·direction +
            u·cross[0] + v·cross[1] for u, v in [0, 1].
    """

    a: str
    b: str
    origin: np.ndarray
    direction: np.ndarray
    segments: tuple[Segment, ...]
    cross: tuple[np.ndarray, np.ndarray]


@dataclass
class LightBoxGeometry:
    """The whole laser-cut box (nominal, before kerf compensation).

    Attributes:
        panels (dict[str, Panel]): by name.
        joints (list[Joint]): the finger joints.
        material_mm (float): panel thickness.
        beta_deg (float): the top's inclination to the front face.
        diffuser_mm (tuple[float, float]): the diffuser sheet to cut (width along x,
            length along the slope), mm.
        info (dict): dimensions for the manifest.
    """

    panels: dict[str, Panel]
    joints: list[Joint]
    material_mm: float
    beta_deg: float
    diffuser_mm: tuple[float, float]
    info: dict = field(default_factory=dict)


def _frame(ex, ey, origin) -> np.ndarray:
    ex, ey = np.asarray(ex, float), np.asarray(ey, float)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = ex, ey, np.cross(ex, ey)
    T[:3, 3] = origin
    return T


def _to_world(T: np.ndarray, ab: np.ndarray, w: float = 0.0) -> np.ndarray:
    ab = np.atleast_2d(ab)
    loc = np.column_stack([ab, np.full(len(ab), w)])
    return loc @ T[:3, :3].T + T[:3, 3]


def _finger_count(length: float, t: float, what: str) -> int:
    n = max(3, round(length / (FINGER_WIDTH_RATIO * t)))
    if n % 2 == 0:
        n -= 1
    if n < 3 or length / n < MIN_FINGER_RATIO * t:
        raise InputError(
            f"{t:g} mm material is too thick for the {what} joint: its "
            f"{length:.1f} mm edge cannot take 3 fingers of at least "
            f"{MIN_FINGER_RATIO * t:.1f} mm (use thinner material or a larger box)"
        )
    return n


class _EdgeCuts:
    """Inset intervals of every edge of every panel, collected joint by joint."""

    def __init__(self) -> None:
        self.cuts: dict[tuple[str, int], list[tuple[float, float]]] = {}

    def add(self, panel: str, edge: int, s0: float, s1: float) -> None:
        if s1 - s0 > 1e-9:
            self.cuts.setdefault((panel, edge), []).append((s0, s1))

    def of(self, panel: str) -> dict[int, list[tuple[float, float]]]:
        """The panel's intervals, by edge."""
        return {e: iv for (p, e), iv in self.cuts.items() if p == panel}


def _edge_param(T, base, edge, origin, direction):
    """Map for panel edge ``edge``: world param p ↦ edge param s, and its length."""
    v0, v1 = base[edge], base[(edge + 1) % len(base)]
    w0, w1 = _to_world(T, np.array([v0, v1]))
    length = float(np.linalg.norm(v1 - v0))
    p0 = float(np.dot(w0 - origin, direction))
    p1 = float(np.dot(w1 - origin, direction))
    if abs(abs(p1 - p0) - length) > 1e-6:
        raise AssertionError("edge not parallel to its joint")  # a bug, not input
    sign = 1.0 if p1 > p0 else -1.0
    return (lambda p: (p - p0) * sign), length


def _walk(base: np.ndarray, cuts: dict[int, list[tuple[float, float]]], t: float):
    """Outline of a convex CCW base polygon with the inset intervals cut (depth t)."""
    n = len(base)
    pieces = []  # per edge: list of (s0, s1, offset)
    for i in range(n):
        v0, v1 = base[i], base[(i + 1) % n]
        length = float(np.linalg.norm(v1 - v0))
        ivs = sorted(cuts.get(i, []))
        merged: list[list[float]] = []
        for s0, s1 in ivs:
            s0, s1 = max(0.0, s0), min(length, s1)
            if s1 - s0 <= 1e-9:
                continue
            if merged and s0 <= merged[-1][1] + 1e-9:
                merged[-1][1] = max(merged[-1][1], s1)
            else:
                merged.append([s0, s1])
        ps, cur = [], 0.0
        for s0, s1 in merged:
            if s0 > cur + 1e-9:
                ps.append((cur, s0, 0.0))
            ps.append((s0, s1, t))
            cur = s1
        if cur < length - 1e-9:
            ps.append((cur, length, 0.0))
        pieces.append(ps)
    dirs, inward = [], []
    for i in range(n):
        d = base[(i + 1) % n] - base[i]
        d = d / np.linalg.norm(d)
        dirs.append(d)
        inward.append(np.array([-d[1], d[0]]))  # left of travel (CCW → inside)

    def pt(i, s, off):
        return base[i] + s * dirs[i] + off * inward[i]

    def corner(i):  # between edge i and i + 1
        j = (i + 1) % n
        o1, o2 = pieces[i][-1][2], pieces[j][0][2]
        p = base[j] + o1 * inward[i]
        q = base[j] + o2 * inward[j]
        m = np.array([[dirs[i][0], -dirs[j][0]], [dirs[i][1], -dirs[j][1]]])
        lam = np.linalg.solve(m, q - p)[0]
        return p + lam * dirs[i]

    out = []
    for i in range(n):
        ps = pieces[i]
        for k, (s0, s1, off) in enumerate(ps):
            out.append(corner(i - 1) if k == 0 else pt(i, s0, off))
            out.append(corner(i) if k == len(ps) - 1 else pt(i, s1, off))
    return ccw(simplify(np.array(out)))


def build_light_box(
    design,
    *,
    material_mm: float = 3.0,
    kerf_mm: float = 0.15,
    diffuser_mm: float = DIFFUSER_MM,
) -> LightBoxGeometry:
    """Lay out the laser-cut light box of ``design`` (nominal panels and joints).

    Args:
        design (Design): the pattern design (its ``light_box``, ``plate``,
            ``region_mm`` and ``T_world_plate`` are used).
        material_mm (float): sheet thickness. Defaults to 3.
        kerf_mm (float): width the laser removes (checked here against the
            fingers; applied later by :meth:`Panel.compensated`). Defaults to 0.15.
        diffuser_mm (float): diffuser sheet thickness. Defaults to 2.

    Returns:
        LightBoxGeometry: panels in their nominal size, joints, dimensions.

    Raises:
        InputError: on a thickness the joints or the box cannot take, a bad kerf,
            or an inconsistent light box.
    """
    box = _BoxSize.of(design, material_mm, kerf_mm)
    frames = _panel_frames(box)
    joints, cuts = _finger_joints(box, frames)
    panels = {
        name: Panel(name, _walk(base, cuts.of(name), box.t), [], [], T, base)
        for name, (T, base) in frames.items()
    }
    _cut_window(panels["TOP"], design, box, frames["TOP"][0])
    slot = _cut_diffuser_slot(panels, box, diffuser_mm)
    zc = _cut_cable_hole(panels["BACK"], box)
    panels["LIP"] = _lip(box)
    return LightBoxGeometry(
        panels=panels,
        joints=joints,
        material_mm=box.t,
        beta_deg=math.degrees(box.beta),
        diffuser_mm=(box.W, float(slot[3] - slot[2] - 1.0)),
        info=_info(box, slot, zc, joints),
    )


def _rect(a0: float, a1: float, b0: float, b1: float) -> np.ndarray:
    """The rectangle [a0, a1] x [b0, b1] (CCW)."""
    return np.array([[a0, b0], [a1, b0], [a1, b1], [a0, b1]], dtype=float)


@dataclass(frozen=True)
class _BoxSize:
    """The box's checked dimensions (mm) and what follows from them.

    Attributes:
        t, k: material thickness and kerf.
        W, D, Hf, Hb: outer width, depth, front and back height.
        beta, sb, cb: the top's incline (radians), its sine and cosine.
        u, nrm: up the slope and the top's normal (toward the camera and up).
        L_top: the top panel's length along the slope (it ends where its
            underside meets y = D).
        h_front, h_back: the front and back panels' heights.
        top0: the top panel's origin (underside, front edge).
    """

    t: float
    k: float
    W: float
    D: float
    Hf: float
    Hb: float
    beta: float
    sb: float
    cb: float
    u: np.ndarray
    nrm: np.ndarray
    L_top: float
    h_front: float
    h_back: float
    top0: np.ndarray

    @property
    def half(self) -> float:
        return self.W / 2.0

    @classmethod
    def of(cls, design, material_mm: float, kerf_mm: float) -> _BoxSize:
        """The design's light box in ``material_mm`` sheet, checked."""
        t, k = _check_material(material_mm, kerf_mm)
        lb = design.light_box
        W, D = float(lb.width_mm), float(lb.depth_mm)
        Hf, Hb = float(lb.front_height_mm), float(lb.back_height_mm)
        beta = math.radians(float(lb.incline_deg))
        if not (W > 0 and D > 0 and Hf > 0 and Hb > Hf and 0 < beta < math.pi / 2):
            raise InputError("the design's light box has impossible dimensions")
        if abs((Hb - Hf) - D / math.tan(beta)) > 1e-3 * max(1.0, Hb):
            raise InputError(
                "the design's light box is inconsistent: back − front height must "
                "be depth × cot(incline)"
            )
        sb, cb = math.sin(beta), math.cos(beta)
        if min(W, D, Hf) < 8 * t:
            raise InputError(
                f"{t:g} mm material is too thick for a {W:.0f} × {D:.0f} × "
                f"{Hf:.0f} mm box"
            )
        nrm = np.array([0.0, -cb, sb])
        L = D / sb  # slope length of the top face
        top0 = np.array([0.0, 0.0, Hf]) - t * nrm
        return cls(
            t, k, W, D, Hf, Hb, beta, sb, cb,
            u=np.array([0.0, sb, cb]),
            nrm=nrm,
            L_top=L - t * cb / sb,
            h_front=Hf - t * sb,  # the top panel's front underside edge rests on it
            h_back=float(top0[2] + (D - t - top0[1]) / sb * cb),  # at y = D − t
            top0=top0,
        )  # fmt: skip


def _check_material(material_mm: float, kerf_mm: float) -> tuple[float, float]:
    """(t, k) as floats: a positive thickness, a kerf below half of it."""
    t = float(material_mm)
    k = float(kerf_mm)
    if not (math.isfinite(t) and t > 0):
        raise InputError(f"material thickness must be positive, got {t:g} mm")
    if not (math.isfinite(k) and 0 <= k < t / 2):
        raise InputError(
            f"kerf must be at least 0 and below half the material thickness "
            f"({t / 2:g} mm for {t:g} mm material), got {k:g} mm"
        )
    return t, k


def _panel_frames(box: _BoxSize) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every jointed panel's frame (T_world_panel) and convex base outline."""
    t, D, half = box.t, box.D, box.half
    trap = np.array([[0.0, 0.0], [D, 0.0], [D, box.Hb], [0.0, box.Hf]])
    return {
        "BOTTOM": (_frame([1, 0, 0], [0, 1, 0], [0, 0, 0]), _rect(-half, half, 0, D)),
        "FRONT": (
            _frame([1, 0, 0], [0, 0, 1], [0, t, 0]),
            _rect(-half, half, 0, box.h_front),
        ),
        "BACK": (
            _frame([-1, 0, 0], [0, 0, 1], [0, D - t, 0]),
            _rect(-half, half, 0, box.h_back),
        ),
        "SIDE L": (_frame([0, 1, 0], [0, 0, 1], [-half, 0, 0]), trap),
        "SIDE R": (_frame([0, 1, 0], [0, 0, 1], [half - t, 0, 0]), trap),
        "TOP": (_frame([1, 0, 0], box.u, box.top0), _rect(-half, half, 0, box.L_top)),
    }


def _joint_specs(box: _BoxSize) -> list[tuple]:
    """Per joint: a, edge of a, b, edge of b, origin, direction, range, end
    owners, cross."""
    t, W, D, Hf, half = box.t, box.W, box.D, box.Hf, box.half
    hf, hb, u, nrm, top = box.h_front, box.h_back, box.u, box.nrm, box.L_top
    ex, ey, ez = np.eye(3)
    return [
        ("BOTTOM", 0, "FRONT", 0, [-half, 0, 0], ex, (t, W - t), ("", ""), (ey, ez)),
        ("BOTTOM", 2, "BACK", 0, [-half, D, 0], ex, (t, W - t), ("", ""), (-ey, ez)),
        ("BOTTOM", 3, "SIDE L", 0, [-half, 0, 0], ey, (t, D - t), ("", ""), (ex, ez)),
        ("BOTTOM", 1, "SIDE R", 0, [half, 0, 0], ey, (t, D - t), ("", ""), (-ex, ez)),
        ("SIDE L", 3, "FRONT", 3, [-half, 0, 0], ez, (t, hf), ("", "A"), (ex, ey)),
        ("SIDE R", 3, "FRONT", 1, [half, 0, 0], ez, (t, hf), ("", "A"), (-ex, ey)),
        ("SIDE L", 1, "BACK", 1, [-half, D, 0], ez, (t, hb), ("", "A"), (ex, -ey)),
        ("SIDE R", 1, "BACK", 3, [half, D, 0], ez, (t, hb), ("", "A"), (-ex, -ey)),
        ("SIDE L", 2, "TOP", 3, [-half, 0, Hf], u, (2 * t, top - 2 * t), ("A", "A"),
         (ex, -nrm)),
        ("SIDE R", 2, "TOP", 1, [half, 0, Hf], u, (2 * t, top - 2 * t), ("A", "A"),
         (-ex, -nrm)),
    ]  # fmt: skip


def _finger_joints(box: _BoxSize, frames) -> tuple[list[Joint], _EdgeCuts]:
    """Every finger joint, and the inset intervals they cut into the panels'
    edges."""
    cuts = _EdgeCuts()
    joints = [_finger_joint(spec, box, frames, cuts) for spec in _joint_specs(box)]
    return joints, cuts


def _finger_joint(spec, box: _BoxSize, frames, cuts: _EdgeCuts) -> Joint:
    """One joint's fingers; the other panel's fingers (and the edge beyond the
    range, unless the panel owns that end) cut from each panel's edge."""
    a, ea, b, eb, origin, direction, (r0, r1), owners, cross = spec
    t = box.t
    origin = np.asarray(origin, dtype=float)
    what = f"{a.lower()}-{b.lower()}"
    n = _finger_count(r1 - r0, t, what)
    # No "kerf too wide for the fingers" check here: it could never fire. A kerf
    # must leave a compensated slot (finger − kerf) open, i.e. k < finger / 2;
    # _finger_count guarantees finger ≥ MIN_FINGER_RATIO·t = 1.5 t and
    # _check_material refuses k ≥ t/2 < 0.75 t ≤ finger / 2. So the real limit
    # is _check_material's (kerf below half the material), stated there.
    edges = np.linspace(r0, r1, n + 1)
    segs = tuple(
        Segment(float(edges[i]), float(edges[i + 1]), a if i % 2 == 0 else b)
        for i in range(n)
    )
    for name, e, other in ((a, ea, b), (b, eb, a)):
        T, base = frames[name]
        to_s, length = _edge_param(T, base, e, origin, direction)
        for seg in segs:
            if seg.owner == other:
                s0, s1 = sorted((to_s(seg.start), to_s(seg.end)))
                cuts.add(name, e, s0, s1)
        # the edge outside the range: cut away unless this panel owns it
        for end, (lo, hi) in enumerate(((-1e9, r0), (r1, 1e9))):
            owner = owners[end]
            mine = (owner == "A" and name == a) or (owner == "B" and name == b)
            if not mine:
                s0, s1 = sorted((to_s(lo), to_s(hi)))
                cuts.add(name, e, max(s0, 0.0), min(s1, length))
    return Joint(
        a,
        b,
        origin,
        np.asarray(direction, float),
        segs,
        (np.asarray(cross[0], float) * t, np.asarray(cross[1], float) * t),
    )


def _cut_window(top: Panel, design, box: _BoxSize, T_top: np.ndarray) -> None:
    """The top panel's window: the grid region under the plate, kept clear of
    the side fingers (depth t) with a rim at either end."""
    t, half = box.t, box.half
    T_wp = np.asarray(design.T_world_plate, dtype=float)
    thk = float(design.plate.thickness_mm)
    region = np.asarray(design.region_mm, dtype=float)
    under = np.column_stack([region, np.full(len(region), -thk), np.ones(len(region))])
    world = (under @ T_wp.T)[:, :3]
    loc = (world - T_top[:3, 3]) @ T_top[:3, :3]  # rows: (a, b, w)
    safe = _rect(-half + 2 * t, half - 2 * t, t + 1.0, box.L_top - t - 1.0)
    window = clip_convex(ccw(loc[:, :2]), safe)
    if len(window) < 3 or signed_area(window) < 0.25 * signed_area(ccw(loc[:, :2])):
        raise InputError(
            "the grid region does not fit in the light box's top panel "
            "(is the design's light box the plate's?)"
        )
    top.holes.append(cw(simplify(window)))


def _cut_diffuser_slot(panels, box: _BoxSize, diffuser_mm: float) -> tuple:
    """The diffuser slot in both sides: depth d1..d2 below the top face, parallel
    to it, from s_a to s_b along the slope; returns (d1, d2, s_a, s_b)."""
    t, sb, cb, Hf = box.t, box.sb, box.cb, box.Hf
    d1 = t + DIFFUSER_GAP_MM
    d2 = d1 + diffuser_mm + DIFFUSER_CLEARANCE_MM
    lo = 2 * t + 2.0  # keep clear of the front/back/bottom fingers
    s_a = max((lo - d1 * cb) / sb, (lo + d2 * sb - Hf) / cb, 2 * t)
    s_b = min((box.D - lo - d2 * cb) / sb, box.L_top - 2 * t)
    if s_b - s_a < 20.0:
        raise InputError("the light box is too small for the diffuser slot")
    top_line0 = np.array([0.0, Hf])  # side panel coords (a = y, b = z)
    u2, n2 = np.array([sb, cb]), np.array([-cb, sb])
    slot = np.array(
        [
            top_line0 + s * u2 - d * n2
            for s, d in ((s_a, d2), (s_b, d2), (s_b, d1), (s_a, d1))
        ]
    )
    for side in ("SIDE L", "SIDE R"):
        panels[side].holes.append(cw(slot))
    return d1, d2, s_a, s_b


def _cut_cable_hole(back: Panel, box: _BoxSize) -> float:
    """The LED cable's hole in the back panel; returns its centre's height."""
    r = CABLE_HOLE_MM / 2.0
    zc = box.t + CABLE_HOLE_HEIGHT_MM
    if zc + r > box.h_back - 2 * box.t:
        raise InputError("the back panel is too low for the cable hole")
    back.circles.append(Circle((0.0, zc), r))
    return zc


def _lip(box: _BoxSize) -> Panel:
    """A lip glued on the front face, flush with the top face's front edge: it
    stops the plate's near bottom edge from sliding down the slope. (Any higher
    and it would cut into the plate: the plate's end face leans over the front
    face.)"""
    half = box.half
    return Panel(
        "LIP",
        _rect(-half, half, 0.0, LIP_HEIGHT_MM),
        [],
        [],
        _frame([1, 0, 0], [0, 0, 1], [0.0, 0.0, box.Hf - LIP_HEIGHT_MM]),
        _rect(-half, half, 0.0, LIP_HEIGHT_MM),
    )


def _info(box: _BoxSize, slot: tuple, zc: float, joints: list[Joint]) -> dict:
    """The box's dimensions for the manifest."""
    d1, d2, s_a, s_b = slot
    return {
        "outer_mm": {
            "width": box.W,
            "depth": box.D,
            "front_height": box.Hf,
            "back_height": box.Hb,
        },
        "material_mm": box.t,
        "kerf_mm": box.k,
        "incline_deg": math.degrees(box.beta),
        "top_panel_length_mm": box.L_top,
        "front_panel_height_mm": box.h_front,
        "back_panel_height_mm": box.h_back,
        "diffuser_slot": {
            "below_top_face_mm": [d1, d2],
            "along_slope_mm": [s_a, s_b],
        },
        "cable_hole_mm": {"diameter": CABLE_HOLE_MM, "centre_height": zc},
        "lip_top_mm": box.Hf,
        "fingers": {f"{j.a}-{j.b}": len(j.segments) for j in joints},
    }


def diffuser_panel(geom: LightBoxGeometry) -> Panel:
    """The diffuser sheet as a part to cut (from its own material, e.g. 2 mm opal
    acrylic): a rectangle that slides through the side slots, flush outside."""
    w, length = geom.diffuser_mm
    r = np.array([[0.0, 0.0], [w, 0.0], [w, length], [0.0, length]])
    return Panel("DIFFUSER", r, [], [], np.eye(4), r.copy())


# ------------------------------------------------------------------ nesting
@dataclass(frozen=True)
class Placement:
    """Where a panel goes on the sheets.

    Attributes:
        sheet (int): sheet index (0-based).
        name (str): the panel.
        rotated (bool): turned 90° counter-clockwise, (a, b) → (−b, a).
        offset (tuple[float, float]): then shifted by this (sheet mm).
    """

    sheet: int
    name: str
    rotated: bool
    offset: tuple[float, float]

    def apply(self, pts: np.ndarray) -> np.ndarray:
        """Panel (a, b) points (..., 2) → sheet (x, y) points."""
        p = np.asarray(pts, dtype=float)
        if self.rotated:
            p = np.stack([-p[..., 1], p[..., 0]], axis=-1)
        return p + np.asarray(self.offset)


def nest(
    panels: list[Panel],
    sheet_mm: tuple[float, float],
    *,
    margin_mm: float = 5.0,
    gap_mm: float = 4.0,
) -> list[Placement]:
    """Shelf-pack the panels' bounding boxes onto as many sheets as needed.

    Args:
        panels (list[Panel]): kerf-compensated panels.
        sheet_mm (tuple[float, float]): sheet (width, height).
        margin_mm (float): free border of the sheet. Defaults to 5.
        gap_mm (float): space between parts. Defaults to 4.

    Returns:
        list[Placement]: one per panel.

    Raises:
        InputError: if a panel is larger than the sheet.
    """
    sw, sh = sheet_mm
    usable = (sw - 2 * margin_mm, sh - 2 * margin_mm)
    items = []
    for p in panels:
        pts = np.vstack([p.outline, *p.holes]) if p.holes else p.outline
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        w, h = hi - lo
        fits = [
            rot
            for rot, (a, b) in ((False, (w, h)), (True, (h, w)))
            if a <= usable[0] and b <= usable[1]
        ]
        if not fits:
            raise InputError(
                f"the {p.name} panel ({w:.0f} × {h:.0f} mm) does not fit on the "
                f"{sw:g} × {sh:g} mm sheet (margins {margin_mm:g} mm): use a larger "
                "--sheet"
            )
        items.append((p, lo, hi, fits))

    # first fit, decreasing height: try every open shelf (either orientation),
    # then a new shelf on the last sheet, then a new sheet
    def low(it):  # height of the lowest orientation that fits
        ext = it[2] - it[1]
        return min(ext[0] if r else ext[1] for r in it[3])

    items.sort(key=lambda it: -low(it))
    top = sh - margin_mm + 1e-9
    right = sw - margin_mm + 1e-9
    shelves: list[list[float]] = []  # [sheet, y, height, x cursor]
    out = []
    for p, lo, hi, fits in items:
        ext = hi - lo

        def size(rot, ext=ext):
            return (ext[1], ext[0]) if rot else (ext[0], ext[1])

        spot = None
        for shelf in shelves:
            for rot in sorted(fits, key=lambda r: -size(r)[1]):  # tallest that fits
                w, h = size(rot)
                if h <= shelf[2] + 1e-9 and shelf[3] + w <= right:
                    spot = (shelf, rot)
                    break
            if spot:
                break
        if spot is None:
            rot = min(fits, key=lambda r: size(r)[1])  # new shelf: lowest
            w, h = size(rot)
            last = shelves[-1] if shelves else None
            y = last[1] + last[2] + gap_mm if last else margin_mm
            sheet = last[0] if last else 0
            if y + h > top:
                sheet, y = (sheet + 1 if last else 0), margin_mm
            shelves.append([sheet, y, h, margin_mm])
            spot = (shelves[-1], rot)
        shelf, rot = spot
        w, h = size(rot)
        # the rotated bounding box's lower left is (−hi_b, lo_a)
        ll = np.array([-hi[1], lo[0]]) if rot else lo
        x, y = shelf[3], shelf[1]
        out.append(
            Placement(int(shelf[0]), p.name, rot, (float(x - ll[0]), float(y - ll[1])))
        )
        shelf[3] += w + gap_mm
    return out


# ------------------------------------------------- the sheets' reference square
#: The sheets' reference square: at most this side (mm), none under the least.
SHEET_SQUARE_MM = 200.0
SHEET_SQUARE_MIN_MM = 100.0
#: The room its crosses and letters need around it (mm).
SHEET_SQUARE_PAD_MM = 10.0


@dataclass(frozen=True)
class SheetSquare:
    """A reference square engraved on a cut sheet (sheet mm).

    Attributes:
        side_mm (float): its side.
        corners_mm (tuple): A (lower-left), B, C, D as (x, y).
    """

    side_mm: float
    corners_mm: tuple[tuple[float, float], ...]

    @property
    def diagonal_mm(self) -> float:
        """The nominal diagonals AC and BD."""
        return self.side_mm * 2**0.5

    def to_dict(self) -> dict:
        """For ``fabrication.json``."""
        return {
            "side_mm": self.side_mm,
            "diagonal_mm": self.diagonal_mm,
            "corners_mm": {
                k: list(c) for k, c in zip("ABCD", self.corners_mm, strict=True)
            },
        }


def occupied_boxes(panels: dict[str, Panel], placements: list[Placement], sheet: int):
    """The placed parts' bounding boxes (lo, hi) on one sheet (sheet mm)."""
    out = []
    for pl in placements:
        if pl.sheet != sheet:
            continue
        p = panels[pl.name]
        q = pl.apply(np.vstack([p.outline, *p.holes]) if p.holes else p.outline)
        out.append((q.min(axis=0), q.max(axis=0)))
    return out


def largest_free_square(
    boxes, sheet_mm: tuple[float, float], *, margin_mm: float = 5.0, gap_mm: float = 4.0
) -> tuple[float, float, float]:
    """The largest axis-aligned square (x, y, side) inside the sheet less its
    margin that keeps ``gap_mm`` from every box; its lower-left corner is tried at
    the margin and beyond every box's right and top edges."""
    sw, sh = sheet_mm
    grown = [(np.asarray(lo) - gap_mm, np.asarray(hi) + gap_mm) for lo, hi in boxes]
    xs = {margin_mm, *(float(hi[0]) for _, hi in grown)}
    ys = {margin_mm, *(float(hi[1]) for _, hi in grown)}
    best = (margin_mm, margin_mm, 0.0)
    for x in sorted(xs):
        for y in sorted(ys):
            side = min(sw - margin_mm - x, sh - margin_mm - y)
            for lo, hi in grown:
                if hi[0] <= x or hi[1] <= y:
                    continue  # behind the corner
                side = min(side, max(lo[0] - x, lo[1] - y))
            if side > best[2]:
                best = (x, y, side)
    return best


def sheet_square(boxes, sheet_mm: tuple[float, float]) -> SheetSquare | None:
    """The reference square of a sheet: the largest that fits its free room (with
    :data:`SHEET_SQUARE_PAD_MM` around it for the crosses and letters), at most
    :data:`SHEET_SQUARE_MM`, a multiple of 5 mm; None under
    :data:`SHEET_SQUARE_MIN_MM`."""
    x, y, room = largest_free_square(boxes, sheet_mm)
    side = min(
        SHEET_SQUARE_MM, 5.0 * int((room - 2 * SHEET_SQUARE_PAD_MM) / 5.0 + 1e-9)
    )
    if side < SHEET_SQUARE_MIN_MM:
        return None
    x0 = x + (room - side) / 2.0
    y0 = y + (room - side) / 2.0
    c = ((x0, y0), (x0 + side, y0), (x0 + side, y0 + side), (x0, y0 + side))
    return SheetSquare(float(side), tuple((float(a), float(b)) for a, b in c))
