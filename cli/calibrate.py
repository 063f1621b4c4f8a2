"""``focalgrid calibrate IMAGE``: focal length with a confidence interval from one
image of the grid pattern (or a checkerboard)."""

from __future__ import annotations

import argparse
import json

from .views import expand_images, print_view, view_json, view_options, wants_frames

__all__ = [
    "add_arguments",
    "add_distortion_arguments",
    "add_pattern_arguments",
    "angle_arg",
    "run",
]

HELP = (
    "recover the focal length (with a confidence interval) from one image, or "
    "jointly from several"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the subcommand's options."""
    from ..calib.estimate import ALPHA_STAR_DEG

    parser.add_argument(
        "image",
        nargs="+",
        metavar="IMAGE",
        help="image file (PNG, JPEG, TIFF, EXR, ...); several files or a glob "
        "pattern (quoted): each view's result and one joint f from all of them; a "
        "video (.mp4, .mov, .avi, ...) or, with --per-frame/--constant-focal, an "
        "image sequence (frame_%%04d.png or a glob): f per frame and fused",
    )
    parser.add_argument(
        "--angle",
        type=angle_arg,
        default=None,
        metavar="DEG|estimate",
        help="angle between the two line families on the plate as designed "
        f"(default: --design's, else alpha* = {ALPHA_STAR_DEG:.8f}; 90 for a "
        "checkerboard); 'estimate': estimate the print's angle (a board's cell "
        "aspect and skew) jointly with f from 2 or more (3 recommended) views of "
        "one print at different tilts, e.g. 35, 49 and 60 degrees",
    )
    add_pattern_arguments(parser)
    parser.add_argument(
        "--principal-point",
        default=None,
        metavar="X,Y|FILE|estimate",
        help="principal point in pixels, or a previous calibration's file (OpenCV "
        "YAML/XML/JSON camera matrix) to take it from (default: the image centre, "
        "or --camera-file's); f is conditional on it; 'estimate': estimate it "
        "jointly with f from 3 or more views whose plate orientations differ",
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
    add_board_arguments(parser)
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
    from .exporting import add_export_argument

    add_export_argument(parser)
    add_video_arguments(parser)


def angle_arg(text: str) -> float | str:
    """``--angle``: degrees, or "estimate"."""
    t = str(text).strip().lower()
    if t == "estimate":
        return t
    try:
        return float(t)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"the angle must be degrees or 'estimate', got {text!r}"
        ) from None


def add_pattern_arguments(parser: argparse.ArgumentParser) -> None:
    """``--design``, ``--as-built``, ``--as-built-sigma`` and ``--process``: the
    pattern as made (docs/as-built.md)."""
    from ..calib.pattern import DEFAULT_READING_SIGMA_MM, PROCESS_TOLERANCES

    parser.add_argument(
        "--design",
        default=None,
        metavar="FILE",
        help="the pattern's design JSON (focalgrid design --out): its angle, its "
        "families' directions on the plate (for the as-built angle) and its "
        "process",
    )
    parser.add_argument(
        "--as-built",
        default=None,
        metavar="X,Y,D1,D2@N|exact",
        help="the print's reference square as measured (mm, on the printed face as "
        "the camera sees it: X = AB along plate x, Y = AD up the plate, D1 = AC "
        "lower-left to upper-right, D2 = BD lower-right to upper-left; N the "
        "square's nominal side, or @NX,NY): the as-built angle and its own part of "
        "sigma; type every decimal read (the resolution is taken from them). "
        "'exact': the geometry is trusted (renders, glass, metrology targets). "
        "Default: the process's default tolerance (--process)",
    )
    parser.add_argument(
        "--as-built-sigma",
        type=float,
        default=None,
        metavar="MM",
        help="one reading's standard deviation, the rule's accuracy (default "
        f"{DEFAULT_READING_SIGMA_MM:g} mm, a steel rule; the typed resolution is "
        "added to it)",
    )
    parser.add_argument(
        "--process",
        choices=sorted(PROCESS_TOLERANCES),
        default=None,
        help="how the pattern was made, for its default tolerance when nothing is "
        "measured (default: --design's process, else print); a documented "
        "assumption, not a measurement: see docs/as-built.md",
    )


def add_video_arguments(parser: argparse.ArgumentParser) -> None:
    """``--per-frame``, ``--constant-focal``, ``--stream`` and ``--fps`` (a video, or
    several images taken as the frames of a sequence)."""
    parser.add_argument(
        "--per-frame",
        metavar="OUT.csv",
        default=None,
        help="a video (.mp4/.mov/.avi, ...) or an image sequence: write one row per "
        "frame (frame,time_s,focal_length_px,std_px,lo_px,hi_px,n_lines; empty "
        "values for a frame without the pattern)",
    )
    parser.add_argument(
        "--constant-focal",
        action="store_true",
        help="a video or an image sequence: report only the frames fused into one "
        "f (and whether they agree with one f)",
    )
    parser.add_argument(
        "--stream",
        action="store_true",
        help="a video or an image sequence: track the strokes from the previous "
        "frame and refine only there (no Hough search; a frame that loses a line "
        "is detected from scratch). The stroke grid without lens distortion only "
        "(e.g. with --no-estimate-distortion); otherwise ignored, with a note",
    )
    parser.add_argument(
        "--fps",
        type=float,
        default=None,
        help="frame rate of an image sequence, for time_s (a video's own rate is "
        "read from the file)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the calibration and print the result (several images: each view's
    and the joint one, :mod:`.calibrate_views`)."""
    from ..calib import calibrate

    images = expand_images(args.image)
    if getattr(args, "angle", None) == "estimate" and not (
        len(images) > 1 or wants_frames(args)
    ):
        from ..calib.core import InputError

        raise InputError(
            "--angle estimate takes two or more views of one print (three "
            "recommended, at tilts such as 35, 49 and 60 degrees)"
        )
    if len(images) > 1 or args.principal_point == "estimate" or wants_frames(args):
        from .calibrate_views import run_views

        if getattr(args, "export", None):
            from ..calib.core import InputError

            raise InputError("--export writes one image's camera; give one image")

        return run_views(args, images)
    image = images[0]
    exports = _check_exports(args)
    options, pp_source, distortion_option, unc = view_options(args, image)
    cal = calibrate(image, options)
    if args.overlay:
        from ..calib.overlay import write_overlay

        write_overlay(image, cal, args.overlay)
    exported = _write_exports(exports, cal, options)
    if args.json:
        out = view_json(cal, pp_source, distortion_option, unc)
        if exports:
            out["exported"] = [
                {"format": e.format, "path": str(e.path)} for e in exports
            ]
        print(json.dumps(out))
        return 0
    print_view(cal, pp_source, unc)
    for line in exported:
        print(line)
    return 0


# ------------------------------------------------------- camera files in and out
def _check_exports(args: argparse.Namespace) -> list:
    """``--export`` checked before the calibration (see :mod:`.exporting`)."""
    from .exporting import check_exports

    return check_exports(args)


def _write_exports(exports: list, cal, options) -> list[str]:
    """Write the calibrated camera to every ``--export``; the report's lines."""
    if not exports:
        return []
    from ..calib.camera import CameraModel
    from .exporting import write_exports

    model = CameraModel.from_calibration(
        cal, camera_uncertainty=options.lens.camera_uncertainty
    )
    return write_exports(model, exports)


def add_board_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--cell`` (a checkerboard's cell width and height)."""
    parser.add_argument(
        "--cell",
        default=None,
        metavar="W,H",
        help="checkerboard cell width and height (e.g. mm; only their ratio "
        "matters; default: square cells); with --board, or a board whose size is "
        "found in the image (--target checkerboard --angle 90)",
    )


def add_distortion_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--distortion``, ``--camera-file``, ``--no-camera-uncertainty`` and
    ``--estimate-distortion`` / ``--no-estimate-distortion`` to a parser."""
    from ..calib.camera import DistortionModel

    parser.add_argument(
        "--distortion",
        metavar="K1,K2,P1,P2,K3[@F]",
        default=None,
        help="known lens distortion, OpenCV's model about the principal point "
        "(1-5 coefficients); @F: the focal length in px they were calibrated with "
        "(default: normalise by the focal length being estimated); "
        "--distortion -0.27,... and --distortion=-0.27,... both work",
    )
    parser.add_argument(
        "--camera-file",
        metavar="FILE",
        default=None,
        help="a previous calibration (OpenCV YAML/XML/JSON, ROS camera_info, "
        "COLMAP cameras.txt, Kalibr camchain, JSON camera_matrix/dist_coeffs e.g. "
        "from `focalgrid lens`, or any --export file): its distortion and "
        "principal point, and their covariance if it has one (propagated into the "
        "interval); its image size must be the photo's",
    )
    parser.add_argument(
        "--no-camera-uncertainty",
        action="store_true",
        help="take --camera-file's (and --principal-point FILE's) values as exact, "
        "ignoring the covariance they carry",
    )
    parser.add_argument(
        "--estimate-distortion",
        nargs="?",
        const="k1",
        default=None,
        choices=[m.value for m in DistortionModel],
        help="estimate radial distortion (OpenCV's k1, or k1k2, or the one-parameter "
        "division model) from the straightness of the pattern's lines in this "
        "image (plumb-line)",
    )
    parser.add_argument(
        "--no-estimate-distortion",
        action="store_true",
        help="treat the camera as a pinhole (no distortion)",
    )
