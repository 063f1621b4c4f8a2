"""The assembly sheet (``assembly.pdf``): the parts, the order of assembly and the
camera's position, with dimensions, and how to measure the print (matplotlib's PDF
backend, A4 landscape).

Page 1 lists every part with its size and file; page 2 draws the rig from the side
and from above with its dimensions and the camera in place, and gives the order of
assembly; page 3 draws the plate with its reference square A-D as the camera sees it
and says how to take the four readings ``calibrate --as-built`` wants, which way to
read a mirrored (backlit, seen-from-behind) print, and how flat the plate must be.
All lengths are mm, from the design and the solids that are exported.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

PAGE_MM = (297.0, 210.0)  # A4 landscape
TEXT_PT = 8.5


def _size(p: np.ndarray) -> tuple[float, float]:
    p = np.asarray(p, dtype=float)
    return float(np.ptp(p[:, 0])), float(np.ptp(p[:, 1]))


def part_rows(design, panels=None, diffuser_mm=None, split=None) -> list[list[str]]:
    """The parts table: [part, size (mm), made from / file]."""
    pl, lb = design.plate, design.light_box
    rows = [
        [
            "pattern plate",
            f"{pl.width_mm:.1f} x {pl.length_mm:.1f} x {pl.thickness_mm:g}",
            "plate.3mf / plate.step (white body + black 'strokes' inlay)",
        ],
        [
            "pattern film (alternative)",
            f"{pl.width_mm:.1f} x {pl.length_mm:.1f}",
            "pattern.pdf / pattern.svg at 100 %, on a plain translucent plate",
        ],
    ]
    if diffuser_mm is not None:
        rows.append(
            [
                "diffuser",
                f"{diffuser_mm[0]:.1f} x {diffuser_mm[1]:.1f} x 2",
                "2 mm opal acrylic (lightbox_diffuser.svg / .dxf)",
            ]
        )
    if split is not None:
        plan, pieces = split
        for name, part in zip(plan.names, pieces, strict=True):
            bb = part.bounding_box()
            rows.append(
                [
                    f"printed box {name}",
                    f"{bb.size.X:.1f} x {bb.size.Y:.1f} x {bb.size.Z:.1f}",
                    f"lightbox_{name.replace(' ', '')}.stl / .step "
                    f"(fits the {plan.bed_mm[0]:g} x {plan.bed_mm[1]:g} bed)",
                ]
            )
    else:
        rows.append(
            [
                "printed box (one piece)",
                f"{lb.width_mm + 6.4:.1f} x {lb.depth_mm:.1f} x "
                f"{lb.back_height_mm:.1f} (about)",
                "lightbox_printed.stl / .step",
            ]
        )
    if panels is not None:
        t = panels.material_mm
        for name, p in panels.panels.items():
            w, h = _size(p.outline)
            rows.append(
                [f"laser panel {name}", f"{w:.1f} x {h:.1f} x {t:g}", "lightbox_sheet*"]
            )
    rows.append(["LED strip", f"about {lb.width_mm:.0f} long", "white, with cable"])
    return rows


ASSEMBLY_STEPS_PRINTED = [
    "Print the box part(s) upright, bottom on the bed (no supports in the cavity).",
    "Join the parts: lower each part onto its neighbour from above so the "
    "dovetails slide in; glue the joints.",
    "Lay the LED strip on the cavity floor through the window; cable out of the "
    "hole in the back.",
    "Put the diffuser in the pocket, then the pattern plate on it, pattern up, "
    "its near edge (the narrowest strokes) at the front.",
]
ASSEMBLY_STEPS_LASER = [
    "Laser box: glue BOTTOM to FRONT, BACK, SIDE L and SIDE R (finger joints).",
    "Slide the diffuser through the slots in the sides; lay the LED strip under it.",
    "Put TOP on the sides (it rests on FRONT and BACK); glue the LIP on the front.",
    "Lay the pattern plate on TOP against the lip, pattern up.",
]


def measuring_steps(design) -> list[str]:
    """How to measure the print (page 3), with this design's numbers."""
    sq = design.reference_square
    tol = design.tolerances
    h = tol.hold[0]
    flat = "–" if h.bow_x_mm is None else f"{h.bow_x_mm:.2f}"
    return [
        "Measure the print as it will be used: the film or plate mounted, flat, at "
        "room temperature. Measure one sheet: a square measured across taped tiles "
        "measures the taping.",
        "Read on the printed face as the camera sees it. A is the cross at the "
        "lower left seen from the camera (the near edge, where the strokes are "
        "narrowest, at the bottom), B lower right, C upper right, D upper left.",
        f"With a steel rule or a caliper, cross centre to cross centre: X = AB "
        f"(along the plate's x, the tilt axis), Y = AD (up the slope), D1 = AC "
        f"(lower left to upper right), D2 = BD (lower right to upper left). "
        f"Nominal: {sq.lengths_text()}.",
        "Read to the finest graduation and type every decimal you read (185.3, "
        "not 185; 185.30 if the caliper shows it): the calibrator takes the "
        "resolution of a reading from its decimals.",
        "A backlit print seen from behind is mirrored. If the letters read "
        "mirrored from the camera (a film lying ink side down, seen through the "
        "film), the camera's lower left is B: enter X = AB, Y = BC, D1 = BD, "
        "D2 = AC (the diagonals swapped). For this pattern (families symmetric "
        "about the plate's y axis) the swap changes nothing; for a checkerboard or "
        "an asymmetric design it does.",
        f"Then: focalgrid calibrate IMAGE --as-built X,Y,D1,D2@{sq.nominal_spec()} "
        "[--as-built-sigma S] (S: one reading's 1 sigma in mm; 0.2 for a steel "
        "rule).",
        "The square cannot see a bow. Lay a straightedge across the plate's width: "
        f"a gap of {flat} mm in the middle moves f by 0.1 % (the design JSON's "
        "tolerances block gives the whole budget).",
        "The laser-cut sheets carry a reference square of their own: engrave and "
        "measure it first, and if its sides differ by more than 0.2 mm calibrate "
        "the laser's steps per mm. The readings above are the plate's, not the "
        "sheet's.",
    ]


def write_assembly_pdf(
    design, path: Path, *, panels=None, diffuser_mm=None, split=None
) -> None:
    """Write the two-page assembly sheet of ``design``.

    Args:
        design (Design): the design.
        path (Path): the PDF to write.
        panels (LightBoxGeometry | None): the laser-cut box, to list its panels.
        diffuser_mm (tuple[float, float] | None): the diffuser sheet's size.
        split (tuple[SplitPlan, list[Part]] | None): the printed box's parts.
    """
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure

    W, H = PAGE_MM
    with PdfPages(path, metadata={"Title": "focalgrid assembly sheet"}) as pdf:
        # ---------------------------------------------------------- page 1: parts
        fig = Figure(figsize=(W / 25.4, H / 25.4))
        fig.text(
            0.04, 0.94, "focalgrid rig: parts (all mm)", fontsize=14, weight="bold"
        )
        rows = part_rows(design, panels, diffuser_mm, split)
        ax = fig.add_axes((0.04, 0.08, 0.92, 0.82))
        ax.set_axis_off()
        table = ax.table(
            cellText=rows,
            colLabels=["part", "size (mm)", "made from / file"],
            colWidths=[0.25, 0.2, 0.55],
            loc="upper left",
            cellLoc="left",
        )
        table.auto_set_font_size(False)
        table.set_fontsize(TEXT_PT)
        table.scale(1, 1.25)
        pdf.savefig(fig)

        # ---------------------------------------- page 2: views, camera, order
        fig = Figure(figsize=(W / 25.4, H / 25.4))
        fig.text(
            0.04,
            0.94,
            "focalgrid rig: camera position and order of assembly (mm)",
            fontsize=14,
            weight="bold",
        )
        _side_view(fig.add_axes((0.04, 0.36, 0.5, 0.55)), design)
        _top_view(fig.add_axes((0.58, 0.36, 0.38, 0.55)), design)
        steps = ASSEMBLY_STEPS_PRINTED if split is not None else ASSEMBLY_STEPS_LASER
        lb = design.light_box
        steps = [
            *steps,
            f"Camera: optical axis horizontal, {lb.camera_distance_mm:.1f} in front "
            f"of the front face, {lb.camera_height_mm:.1f} above the table, centred "
            f"on the box; the pattern centre is {design.distance_mm:.1f} along the "
            "axis. Check the frame against the design's image.",
        ]
        y = 0.3
        fig.text(0.04, y, "Order of assembly", fontsize=10, weight="bold")
        _numbered(fig, steps, y, 140)
        pdf.savefig(fig)
        if design.reference_square is not None:
            pdf.savefig(_measure_page(design))


def _numbered(fig, steps: list[str], y: float, width: int, x: float = 0.05) -> None:
    """Numbered, wrapped steps from ``y`` down (figure fractions)."""
    for i, s in enumerate(steps):
        for k, line in enumerate(textwrap.wrap(f"{i + 1}. {s}", width)):
            y -= 0.04 if k == 0 else 0.028
            fig.text(x if k == 0 else x + 0.015, y, line, fontsize=TEXT_PT)


def _measure_page(design):
    """Page 3: the plate as the camera sees it, its square and the readings."""
    from matplotlib.figure import Figure

    W, H = PAGE_MM
    fig = Figure(figsize=(W / 25.4, H / 25.4))
    fig.text(
        0.04, 0.94, "focalgrid: measure the print (all mm)", fontsize=14, weight="bold"
    )
    _square_view(fig.add_axes((0.03, 0.08, 0.42, 0.8)), design)
    fig.text(0.48, 0.88, "The four readings", fontsize=10, weight="bold")
    _numbered(fig, measuring_steps(design), 0.885, 78, x=0.48)
    return fig


def _square_view(ax, design) -> None:
    """The plate seen from the camera: its outline, the grid region, the square's
    crosses A-D and the four lengths."""
    sq = design.reference_square
    pl = design.plate
    ax.fill(*np.vstack([pl.corners(), pl.corners()[:1]]).T, color="0.97", ec="black")
    rg = np.asarray(design.region_mm)
    ax.fill(*np.vstack([rg, rg[:1]]).T, color="0.85", ec="0.6", lw=0.5)
    ax.text(*rg.mean(axis=0), "pattern", ha="center", va="center", fontsize=TEXT_PT)
    c = sq.corners_mm
    r = 4 * sq.arm_mm
    for name, (x, y), side in zip("ABCD", c, (-1, 1, 1, -1), strict=True):
        ax.plot([x - r, x + r], [y, y], color="black", lw=1.0)
        ax.plot([x, x], [y - r, y + r], color="black", lw=1.0)
        ax.text(x + side * 2.2 * r, y, name, ha="center", va="center", fontsize=11)
    a, b, cc, d = c
    for p, q, label, off in (
        (a, b, f"X = AB = {sq.side_x_mm:.1f}", (0, -14)),
        (a, d, f"Y = AD = {sq.side_y_mm:.1f}", (-14, 0)),
    ):
        _dim(ax, p, q, label, off)
    for p, q, label, t in ((a, cc, "D1 = AC", 0.7), (b, d, "D2 = BD", 0.3)):
        ax.annotate(
            "", q, p, arrowprops={"arrowstyle": "<->", "lw": 0.6, "color": "0.3"}
        )
        m = np.asarray(p) + t * (np.asarray(q) - np.asarray(p))
        ax.text(*m, label, fontsize=TEXT_PT, ha="center", backgroundcolor="w")
    ax.text(
        0.5 * (pl.x_min_mm + pl.x_max_mm),
        pl.y_min_mm - 30,
        "near edge (bottom of the image); the camera looks from here",
        ha="center",
        fontsize=TEXT_PT,
    )
    ax.set_title("the plate as the camera sees it (far edge up)", fontsize=10)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.margins(0.12)


def _dim(ax, p0, p1, text, off, **kw) -> None:
    """A dimension line from p0 to p1, moved by ``off`` (mm), labelled."""
    p0, p1, off = np.asarray(p0), np.asarray(p1), np.asarray(off)
    a, b = p0 + off, p1 + off
    ax.annotate(
        "",
        a,
        b,
        arrowprops={"arrowstyle": "<->", "lw": 0.6, "shrinkA": 0, "shrinkB": 0},
    )
    for p, q in ((p0, a), (p1, b)):
        ax.plot(*np.array([p, q]).T, color="0.5", lw=0.4)
    m = (a + b) / 2
    ax.text(
        *m, text, fontsize=TEXT_PT, ha="center", va="center", backgroundcolor="w", **kw
    )


def _side_view(ax, design) -> None:
    lb = design.light_box
    beta = math.radians(lb.incline_deg)
    D, hf, hb = lb.depth_mm, lb.front_height_mm, lb.back_height_mm
    cam = np.array([-lb.camera_distance_mm, lb.camera_height_mm])
    box = np.array([[0, 0], [D, 0], [D, hb], [0, hf], [0, 0]])
    ax.fill(*box.T, color="0.85", ec="black", lw=0.8)
    # plate on the top face (thickness drawn along the normal)
    t = design.plate.thickness_mm
    nrm = np.array([-math.cos(beta), math.sin(beta)])
    top = np.array([[0, hf], [D, hb]])
    plate = np.vstack([top, top[::-1] + t * nrm])
    ax.fill(*plate.T, color="white", ec="black", lw=0.8)
    # the camera and its axis to the pattern centre
    T = np.asarray(design.T_world_plate)
    centre = T[:3, 3] + T[:3, :2] @ np.array([0.0, 0.0])
    target = np.array([centre[1], cam[1]])
    ax.plot(*np.array([cam, target]).T, color="tab:red", lw=0.7, ls="--")
    from matplotlib.patches import Rectangle

    ax.add_patch(
        Rectangle((cam[0] - 25, cam[1] - 12), 25, 24, color="tab:red", alpha=0.6)
    )
    ax.text(cam[0] - 12, cam[1] + 16, "camera", ha="center", fontsize=TEXT_PT)
    ax.plot([cam[0] - 40, D + 20], [0, 0], color="black", lw=1.2)  # the table
    _dim(ax, (cam[0], 0), cam, f"{lb.camera_height_mm:.1f}", (-30, 0))
    _dim(ax, cam, (0, cam[1]), f"{lb.camera_distance_mm:.1f}", (0, 30))
    _dim(ax, (0, 0), (0, hf), f"{hf:.1f}", (-10, 0))
    _dim(ax, (D, 0), (D, hb), f"{hb:.1f}", (12, 0))
    _dim(ax, (0, 0), (D, 0), f"{D:.1f}", (0, -14))
    ax.text(
        D * 0.35,
        hf + (hb - hf) * 0.35 + 14,
        f"plate at {lb.incline_deg:.2f} deg\nto the front face",
        fontsize=TEXT_PT,
        rotation=90 - lb.incline_deg,
        ha="center",
    )
    ax.set_title("side view", fontsize=10)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.margins(0.08)


def _top_view(ax, design) -> None:
    lb = design.light_box
    W, D = lb.width_mm, lb.depth_mm
    box = np.array([[-W / 2, 0], [W / 2, 0], [W / 2, D], [-W / 2, D], [-W / 2, 0]])
    ax.fill(*box.T, color="0.85", ec="black", lw=0.8)
    cam_y = -lb.camera_distance_mm
    ax.plot([0, 0], [cam_y, D], color="tab:red", lw=0.7, ls="--")
    from matplotlib.patches import Rectangle

    ax.add_patch(Rectangle((-12, cam_y - 25), 24, 25, color="tab:red", alpha=0.6))
    ax.text(16, cam_y - 12, "camera (centred)", fontsize=TEXT_PT, va="center")
    _dim(ax, (-W / 2, D), (W / 2, D), f"{W:.1f}", (0, 14))
    _dim(ax, (W / 2, 0), (W / 2, D), f"{D:.1f}", (14, 0))
    _dim(ax, (-W / 2, cam_y), (-W / 2, 0), f"{lb.camera_distance_mm:.1f}", (-14, 0))
    ax.set_title("top view (front face at the bottom)", fontsize=10)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.margins(0.1)
