"""``focalgrid calibrate IMAGE``: focal length with a confidence interval from one
image of the grid pattern (or a checkerboard)."""

from __future__ import annotations

import argparse
import json
import math

#: --min-tilt's default when a lens distortion is removed (degrees).
MIN_TILT_WITH_DISTORTION_DEG = 20.0

HELP = "recover the focal length (with a confidence interval) from one image"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the subcommand's options."""
    from ..distortion import add_distortion_arguments
    from ..theory import ALPHA_STAR_DEG

    parser.add_argument("image", help="image file (PNG, JPEG, TIFF, EXR, ...)")
    parser.add_argument(
        "--angle",
        type=float,
        default=ALPHA_STAR_DEG,
        metavar="DEG",
        help="angle between the two line families on the plate "
        f"(default alpha* = {ALPHA_STAR_DEG:.8f}; 90 for a chessboard)",
    )
    parser.add_argument(
        "--principal-point",
        default=None,
        metavar="X,Y|FILE",
        help="principal point in pixels, or a previous calibration's file (OpenCV "
        "YAML/XML/JSON camera matrix) to take it from (default: the image centre, "
        "or --camera-file's); f is conditional on it",
    )
    parser.add_argument(
        "--target",
        choices=["grid", "checkerboard"],
        default="grid",
        help="the stroke grid pattern (default) or a checkerboard",
    )
    parser.add_argument(
        "--board",
        default=None,
        metavar="COLSxROWS",
        help="checkerboard inner corners (e.g. 9x6): use OpenCV's corner detector "
        "and the corner rows/columns as the two families (implies --target "
        "checkerboard)",
    )
    parser.add_argument(
        "--min-tilt",
        type=float,
        default=None,
        metavar="DEG",
        help="refuse views whose plate is closer than DEG to fronto-parallel "
        "(default: 20 when a lens distortion is removed, whose model and principal "
        "point errors the interval does not carry; 0 for a pinhole)",
    )
    add_distortion_arguments(parser)
    parser.add_argument(
        "--sensor-width",
        type=float,
        default=None,
        metavar="MM",
        help="sensor width in mm, to report the focal length in mm too",
    )
    parser.add_argument(
        "--confidence",
        type=float,
        default=0.95,
        help="confidence level of the interval (default 0.95)",
    )
    parser.add_argument(
        "--kappa",
        choices=["renormalization", "residual", "half-width"],
        default="renormalization",
        help="how the image resolution kappa is estimated (default: "
        "renormalization = the ridge residuals' kappa rescaled per family by the "
        "lines' scatter about their vanishing point, with a Student t interval; "
        "residual = the ridge residuals alone; half-width is the paper's "
        "pessimistic rule)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object instead of text"
    )
    parser.add_argument(
        "--overlay",
        metavar="OUT.png",
        default=None,
        help="write the image with the fitted lines and vanishing directions",
    )


def run(args: argparse.Namespace) -> int:
    """Run the calibration and print the result."""
    from ..distortion import distortion_options
    from ..intrinsics_io import parse_principal_point, principal_point_uncertainty
    from ..pipeline import CalibrationOptions, calibrate

    opts = distortion_options(args, estimate_by_default=True)
    pp, pp_source = None, "the image centre (default)"
    unc = opts.uncertainty
    if opts.principal_point is not None:
        pp, pp_source = opts.principal_point, f"--camera-file {args.camera_file}"
    if args.principal_point is not None:
        pp = parse_principal_point(args.principal_point)
        pp_source = f"--principal-point {args.principal_point}"
        # the principal point's uncertainty is now that of --principal-point
        if unc is not None:
            unc = unc.restricted(("f", "k1", "k2", "p1", "p2", "k3"))
        pp_unc = (
            None
            if args.no_camera_uncertainty
            else principal_point_uncertainty(args.principal_point)
        )
        unc = pp_unc.combined(unc) if pp_unc is not None else unc
    if unc is not None and unc.is_zero:
        unc = None
    removed = opts.distortion is not None or opts.estimate is not None
    min_tilt = args.min_tilt
    if min_tilt is None:
        min_tilt = MIN_TILT_WITH_DISTORTION_DEG if removed else 0.0
    explicit = getattr(args, "estimate_distortion", None) is not None
    options = CalibrationOptions(
        angle_deg=args.angle,
        principal_point=pp,
        target=args.target,
        confidence=args.confidence,
        kappa_method=args.kappa,
        sensor_width_mm=args.sensor_width,
        distortion=opts.distortion,
        estimate_distortion=opts.estimate,
        distortion_required=explicit,
        board=args.board,
        min_tilt_deg=min_tilt,
        camera_uncertainty=unc,
    )
    cal = calibrate(args.image, options)
    if args.overlay:
        from ..overlay import write_overlay

        write_overlay(args.image, cal, args.overlay)
    if args.json:
        out = cal.to_dict()
        out["principal_point_source"] = pp_source
        out["distortion_option"] = opts.source
        out["camera_uncertainty"] = None if unc is None else unc.method or "given"
        print(json.dumps(out))
        return 0
    lo, hi = cal.ci_px
    print(f"focal length   {cal.focal_length_px:.3f} px  (sigma {cal.std_px:.3f} px)")
    how = (
        f"Student t, {cal.dof:.0f} degrees of freedom"
        if math.isfinite(cal.dof)
        else "normal"
    )
    print(f"{cal.confidence:.0%} interval   [{lo:.3f}, {hi:.3f}] px  ({how})")
    if cal.focal_length_mm is not None:
        scale = cal.focal_length_mm / cal.focal_length_px
        print(
            f"               {cal.focal_length_mm:.4f} mm  "
            f"[{lo * scale:.4f}, {hi * scale:.4f}] mm"
        )
    print(
        "               f is conditional on the principal point "
        "({:.2f}, {:.2f}) px from {}".format(*cal.principal_point_px, pp_source)
    )
    if cal.distortion is not None:
        print(f"distortion     {cal.distortion_source}: ", end="")
        d = cal.distortion
        given_ref = getattr(d, "reference_focal_px", None) and not d.estimated
        print(d.describe(None if given_ref else cal.focal_length_px))
    else:
        print(f"distortion     {cal.distortion_source} (pinhole)")
    if cal.distortion is not None or unc is not None:
        parts = (
            f"sigma parts    lines {cal.std_lines_px:.3f} px, distortion "
            f"{cal.std_distortion_px:.3f} px"
        )
        if unc is not None:
            why = f" ({unc.method})" if unc.method else ""
            parts += f", camera file {cal.std_camera_px:.3f} px{why}"
        print(parts)
    src = "corners" if cal.board else "lines"
    print(
        f"{src:<15}{cal.n_lines[0]} + {cal.n_lines[1]} used, "
        f"{len(cal.rejected_segments)} rejected"
    )
    print(
        f"kappa          {cal.kappa:.4g} ({cal.kappa_method}), "
        f"epsilon {cal.epsilon_px:.4f} px"
    )
    print(f"tilt           {cal.tilt_deg:.1f} deg from fronto-parallel")
    for k, (x, y) in enumerate(cal.vanishing_points_px):
        print(f"vanishing pt {k + 1} ({x:.1f}, {y:.1f}) px")
    print("principal pt   ({:.2f}, {:.2f}) px".format(*cal.principal_point_px))
    return 0
