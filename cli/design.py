"""``focalgrid design``: the optimal pattern for a camera, as a design JSON."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from .common import (
    add_camera_arguments,
    add_process_arguments,
    camera_from_args,
    commit_outputs,
    limits_from_args,
    positive_float,
)

HELP = "design the optimal pattern for a camera and write its design JSON"

#: Under this side (mm) the summary suggests a wider border (calib.pattern.asmade).
SMALL_SQUARE_MM = 100.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``focalgrid design``."""
    add_camera_arguments(p)
    g = p.add_argument_group("pattern")
    size = g.add_mutually_exclusive_group()
    size.add_argument(
        "--distance-mm",
        type=positive_float,
        metavar="MM",
        help="camera to pattern centre along the optical axis",
    )
    size.add_argument(
        "--plate-width-mm",
        type=positive_float,
        metavar="MM",
        help="width of the whole plate (default 300 mm)",
    )
    g.add_argument(
        "--lines",
        type=int,
        metavar="N",
        help="lines per family (default: as many as fit, odd)",
    )
    g.add_argument(
        "--alpha",
        type=float,
        metavar="DEG",
        help="angle between the families (default α* = 66.42°)",
    )
    g.add_argument(
        "--beta",
        type=float,
        metavar="DEG",
        help="plate inclination (default: optimal for α)",
    )
    g.add_argument(
        "--stroke-width-px",
        type=positive_float,
        default=4.0,
        metavar="PX",
        help="stroke width in the image. Default 4",
    )
    g.add_argument(
        "--margin",
        type=float,
        default=0.05,
        metavar="FRAC",
        help="free margin, fraction of the shorter frame side. Default 0.05",
    )
    g.add_argument(
        "--border-mm",
        type=positive_float,
        default=10.0,
        metavar="MM",
        help="plate border around the grid. Default 10",
    )
    g.add_argument(
        "--kappa",
        type=positive_float,
        default=0.05,
        metavar="PX2",
        help="assumed image resolution κ = ε²/ρ for the predicted σ of f "
        "(default 0.05: ε ≈ 0.3 px on a clean render)",
    )
    add_optics_arguments(p)
    add_process_arguments(p)
    p.add_argument("--out", type=Path, metavar="FILE", help="write the design JSON")
    p.add_argument(
        "--plot",
        type=Path,
        metavar="FILE",
        help="draw the plate pattern and its image side by side",
    )
    p.add_argument("--json", action="store_true", help="print the design JSON")


def add_optics_arguments(p: argparse.ArgumentParser) -> None:
    """The lens in front of the pattern: depth of field and diffraction."""
    g = p.add_argument_group(
        "optics (depth of field and diffraction; the design's optics block)"
    )
    g.add_argument(
        "--f-number",
        type=positive_float,
        metavar="N",
        help="the lens's f-number: report the blur at the pattern's near and far "
        "edges, diffraction and the f-numbers that keep the strokes apart",
    )
    g.add_argument(
        "--focus-mm",
        type=positive_float,
        metavar="MM",
        help="focus distance (default: the one that balances the near and far blur)",
    )
    g.add_argument(
        "--pixel-pitch-um",
        type=positive_float,
        metavar="UM",
        help="pixel pitch (default: sensor width / frame width)",
    )
    g.add_argument(
        "--wavelength-nm",
        type=positive_float,
        default=550.0,
        metavar="NM",
        help="wavelength for diffraction. Default 550",
    )
    g.add_argument(
        "--optimize-for-optics",
        action="store_true",
        help="with --f-number: widen the strokes to the blur spread and use as many "
        "lines as keep them apart (at most the default number, or --lines); the "
        "design JSON records what changed",
    )


def optics_params(args: argparse.Namespace):
    """The :class:`calib.optics.OpticsParams` of ``--f-number`` and its options,
    checked, or None without ``--f-number`` (the other optics options need it)."""
    from ..calib.core import InputError
    from ..calib.pattern import OpticsParams

    if args.f_number is None:
        given = [
            o
            for o in ("focus_mm", "pixel_pitch_um", "optimize_for_optics")
            if getattr(args, o, None)
        ]
        if given:
            raise InputError(
                f"--{given[0].replace('_', '-')} needs --f-number (the aperture)"
            )
        return None
    return OpticsParams(
        f_number=args.f_number,
        focus_distance_mm=args.focus_mm,
        pixel_pitch_um=args.pixel_pitch_um,
        wavelength_nm=args.wavelength_nm,
    ).check()


def optics_of(design, args: argparse.Namespace):
    """The design's :class:`calib.optics.OpticsReport` for ``--f-number``, or None
    (the optics options need ``--f-number``)."""
    from ..calib.pattern import optics_report

    params = optics_params(args)
    return None if params is None else optics_report(design, params)


def predicted_std(design, kappa: float) -> float | None:
    """√V[f] (px) of the design's ideal image lines for an assumed κ, or None if the
    calibrator's estimator is not available."""
    try:
        from ..calib.estimate import predict_focal_std
    except ImportError:
        return None
    cam = design.camera
    return float(
        predict_focal_std(
            design.image_segments_px(),
            focal_length_px=cam.focal_length_px,
            principal_point=cam.principal_point_px,
            angle_deg=design.alpha_deg,
            kappa=kappa,
        )
    )


def summary_lines(design, kappa: float | None = None) -> list[str]:
    """A readable summary of a design."""
    from ..calib.pattern import plate_to_image

    cam, pl, box = design.camera, design.plate, design.light_box
    rg = design.region_mm
    lines = [
        f"camera      f = {cam.focal_length_px:.2f} px, {cam.width_px}x{cam.height_px}"
        f", principal point ({cam.cx:.1f}, {cam.cy:.1f})"
        + (
            f", lens {design.lens_mm:g} mm on {design.sensor_width_mm:g} mm"
            if design.lens_mm
            else ""
        ),
        f"angles      α = {design.alpha_deg:.4f}°  β = {design.beta_deg:.4f}°",
        f"pose        distance to the pattern centre {design.distance_mm:.1f} mm; "
        f"camera {box.camera_distance_mm:.1f} mm in front of the box, "
        f"{box.camera_height_mm:.1f} mm above the table, optical axis horizontal",
        f"plate       {pl.width_mm:.1f} x {pl.length_mm:.1f} x {pl.thickness_mm:g} mm "
        f"(border {pl.border_mm:g} mm)",
        f"grid region near edge {rg[1, 0] - rg[0, 0]:.1f} mm, far edge "
        f"{rg[2, 0] - rg[3, 0]:.1f} mm, {rg[2, 1] - rg[1, 1]:.1f} mm along the slope",
    ]
    widths = [
        w
        for f in design.families
        for s in f.strokes
        for w in (s.width0_mm, s.width1_mm)
    ]
    n = [len(f.strokes) for f in design.families]
    c = plate_to_image(cam, design.T_cam_plate, design.crossings_mm)
    lines += [
        f"strokes     {design.lines_per_family} per family ({n[0]} + {n[1]} drawn), "
        f"{design.stroke_width_px:g} px in the image = {min(widths):.3f} mm (near) to "
        f"{max(widths):.3f} mm (far); crossings {abs(c[1, 1] - c[0, 1]):.1f} px apart",
        f"light box   {box.width_mm:.1f} wide x {box.depth_mm:.1f} deep, "
        f"front {box.front_height_mm:.1f} mm, back {box.back_height_mm:.1f} mm high, "
        f"top inclined {box.incline_deg:.2f}° to the front",
    ]
    fab = design.extra.get("fabrication")
    if fab:
        line = (
            f"process     {fab['process']}: narrowest stroke "
            f"{fab['narrowest_stroke_mm']:.3f} mm, smallest feature "
            f"{fab['min_feature_mm']:.3f} mm"
        )
        if fab.get("adapted") == "plate":
            line += (
                f"; adapted: plate enlarged (narrowest stroke was "
                f"{fab['narrowest_before_mm']:.3f} mm)"
            )
        elif fab.get("adapted") == "strokes":
            line += (
                f"; adapted: strokes widened to {design.stroke_width_px:g} px "
                f"(narrowest stroke was {fab['narrowest_before_mm']:.3f} mm)"
            )
        lines.append(line)
    vp = design.vanishing_points_px() - [cam.cx, cam.cy]
    lines.append(
        f"vanishing   ({vp[0, 0]:.1f}, {vp[0, 1]:.1f}) and ({vp[1, 0]:.1f}, "
        f"{vp[1, 1]:.1f}) px from the principal point"
    )
    if kappa is not None:
        s = predicted_std(design, kappa)
        if s is not None:
            lines.append(
                f"predicted   σ_f = {s:.3f} px ({100 * s / cam.focal_length_px:.4f} %) "
                f"for κ = {kappa:g} px² (σ scales with √κ)"
            )
    return lines + print_lines(design)


def print_lines(design) -> list[str]:
    """The reference square and the fabrication error budget, as text."""
    from ..calib.pattern import tolerance_lines

    sq = design.reference_square
    if sq is None:
        lines = ["square      no room on the plate for a reference square"]
    else:
        a = sq.corners_mm[0]
        lines = [
            f"square      {sq.description()}; A (lower-left seen from the camera) "
            f"at ({a[0]:.1f}, {a[1]:.1f}) mm on the plate"
        ]
        if min(sq.side_x_mm, sq.side_y_mm) < SMALL_SQUARE_MM:
            lines.append(
                f"            the square is under {SMALL_SQUARE_MM:g} mm: a wider "
                "--border-mm or a larger plate measures the print better"
            )
    return lines + tolerance_lines(design.tolerances)


def run(args: argparse.Namespace) -> int:
    """Design, print the summary, write the JSON and plot."""
    from ..calib.estimate import ALPHA_STAR_DEG
    from ..calib.pattern import DesignParams, design_pattern

    cam, lens, sensor = camera_from_args(args)
    params = DesignParams(
        camera=cam,
        alpha_deg=ALPHA_STAR_DEG if args.alpha is None else args.alpha,
        beta_deg=args.beta,
        lines_per_family=args.lines,
        stroke_width_px=args.stroke_width_px,
        margin_frac=args.margin,
        distance_mm=args.distance_mm,
        plate_width_mm=args.plate_width_mm,
        border_mm=args.border_mm,
        lens_mm=lens,
        sensor_width_mm=sensor,
        limits=limits_from_args(args),
        adapt=args.adapt,
    )
    if getattr(args, "optimize_for_optics", False):
        from ..calib.pattern import optimize_for_optics

        design = optimize_for_optics(params, optics_params(args))
    else:
        design = design_pattern(params)
    optics = optics_of(design, args)
    if optics is None:
        text = design.to_json()
    else:
        text = json.dumps({**design.to_dict(), "optics": optics.to_dict()}, indent=2)
    if args.json:
        print(text)
    else:
        lines = summary_lines(design, args.kappa)
        if optics is not None:
            from ..calib.pattern import optimization_lines
            from ..calib.pattern import summary_lines as optics_lines

            lines += optics_lines(optics) + optimization_lines(design)
        print("\n".join(lines))
    outputs = [] if args.out is None else [(args.out, text)]
    if args.plot is not None:
        from ..calib.pattern import design_figure, plot_format

        outputs.append((args.plot, design_figure(design, plot_format(args.plot))))
    commit_outputs(outputs, make_parents=True)  # all or nothing, after the report
    if not args.json:
        for path, _ in outputs:
            print(f"wrote {path}")
    if not math.isfinite(design.distance_mm):
        return 1
    return 0
