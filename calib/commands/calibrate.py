"""``focalgrid calibrate IMAGE``: focal length with a confidence interval from one
image of the grid pattern (or a checkerboard)."""

from __future__ import annotations

import argparse
import json
import math

HELP = "recover the focal length (with a confidence interval) from one image"


def _principal_point(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"expected X,Y in pixels, got {text!r}"
        ) from exc
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"expected finite X,Y, got {text!r}")
    return (x, y)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the subcommand's options."""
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
        type=_principal_point,
        default=None,
        metavar="X,Y",
        help="principal point in pixels (default: the image centre)",
    )
    parser.add_argument(
        "--target",
        choices=["grid", "checkerboard"],
        default="grid",
        help="the stroke grid pattern (default) or a checkerboard",
    )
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
        choices=["residual", "half-width"],
        default="residual",
        help="how the image resolution kappa is estimated (default: residual; "
        "half-width is the paper's pessimistic rule)",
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
    from ..calibrate import calibrate

    cal = calibrate(
        args.image,
        angle_deg=args.angle,
        principal_point=args.principal_point,
        target=args.target,
        confidence=args.confidence,
        kappa_method=args.kappa,
        sensor_width_mm=args.sensor_width,
    )
    if args.overlay:
        from ..overlay import write_overlay

        write_overlay(args.image, cal, args.overlay)
    if args.json:
        print(json.dumps(cal.to_dict()))
        return 0
    lo, hi = cal.ci_px
    print(f"focal length   {cal.focal_length_px:.3f} px  (sigma {cal.std_px:.3f} px)")
    print(f"{cal.confidence:.0%} interval   [{lo:.3f}, {hi:.3f}] px")
    if cal.focal_length_mm is not None:
        scale = cal.focal_length_mm / cal.focal_length_px
        print(
            f"               {cal.focal_length_mm:.4f} mm  "
            f"[{lo * scale:.4f}, {hi * scale:.4f}] mm"
        )
    print(
        f"lines          {cal.n_lines[0]} + {cal.n_lines[1]} used, "
        f"{len(cal.rejected_segments)} rejected"
    )
    print(
        f"kappa          {cal.kappa:.4g} ({cal.kappa_method}), "
        f"epsilon {cal.epsilon_px:.4f} px"
    )
    for k, (x, y) in enumerate(cal.vanishing_points_px):
        print(f"vanishing pt {k + 1} ({x:.1f}, {y:.1f}) px")
    print("principal pt   ({:.2f}, {:.2f}) px".format(*cal.principal_point_px))
    return 0
