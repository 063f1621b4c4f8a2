"""``focalgrid calibrate IMAGE``: focal length with a confidence interval from one
image of the grid pattern (or a checkerboard)."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass

__all__ = [
    "DistortionOptions",
    "add_arguments",
    "add_distortion_arguments",
    "distortion_options",
    "photo_setup",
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
        type=float,
        default=ALPHA_STAR_DEG,
        metavar="DEG",
        help="angle between the two line families on the plate "
        f"(default alpha* = {ALPHA_STAR_DEG:.8f}; 90 for a chessboard)",
    )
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
    from ..calib.pipeline import calibrate

    images = expand_images(args.image)
    if len(images) > 1 or args.principal_point == "estimate" or _frames(args):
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
        cal, camera_uncertainty=options.camera_uncertainty
    )
    return write_exports(model, exports)


def _photo_size(image, setup) -> tuple[int, int] | None:
    """(W, H) of the photo when a camera file is given (to check the file's image
    size against), else None."""
    if setup.camera_file is None:
        return None
    from ..calib.core import load_image

    h, w = load_image(image).shape[:2]
    return (int(w), int(h))


def _frames(args: argparse.Namespace) -> bool:
    """Whether the input is taken as a video's or a sequence's frames."""
    from ..calib.video import is_video

    return bool(
        getattr(args, "per_frame", None)
        or getattr(args, "constant_focal", False)
        or getattr(args, "stream", False)
        or (len(args.image) == 1 and is_video(args.image[0]))
    )


def expand_images(patterns: list[str] | str) -> list[str]:
    """The image paths: each argument as given if it names a file, else its
    glob matches (sorted; a printf pattern ``frame_%04d.png`` is a glob too).

    Raises:
        InputError: a pattern that matches nothing.
    """
    import glob
    import os
    import re

    from ..calib.core import InputError

    if isinstance(patterns, str):
        patterns = [patterns]
    out: list[str] = []
    for p in patterns:
        numbered = re.sub(r"%0?\d*d", "*", p)  # frame_%04d.png
        if not os.path.exists(p) and (glob.has_magic(p) or numbered != p):
            hits = sorted(glob.glob(numbered))
            if not hits:
                raise InputError(f"no file matches {p!r}")
            out.extend(hits)
        else:
            out.append(p)
    return out


def view_options(args: argparse.Namespace, image=None):
    """The :class:`~..pipeline.CalibrationOptions` of one view, and the report's
    labels: (options, principal point source, distortion option, camera
    uncertainty)."""
    from ..calib.photo import photo_options
    from ..calib.pipeline import CalibrationOptions

    setup, distortion_option = photo_setup(args, estimate_by_default=True)
    pp_source = "the image centre (default)"
    if setup.camera_file is not None:
        pp_source = f"--camera-file {args.camera_file}"
    if args.principal_point is not None:
        pp_source = f"--principal-point {args.principal_point}"
    base = CalibrationOptions(
        angle_deg=args.angle,
        target=args.target,
        confidence=args.confidence,
        kappa_method=args.kappa,
        sensor_width_mm=args.sensor_width,
        board=args.board,
        cell=getattr(args, "cell", None),
    )
    size = None if image is None else _photo_size(image, setup)
    options = photo_options(setup, base, image_size=size)
    if setup.camera_file is not None:
        distortion_option = _camera_file_label(args.camera_file, options)
    unc = options.camera_uncertainty
    return options, pp_source, distortion_option, unc


def view_json(cal, pp_source: str, distortion_option: str, unc) -> dict:
    """One view's ``--json`` object."""
    out = cal.to_dict()
    out["principal_point_source"] = pp_source
    out["distortion_option"] = distortion_option
    out["camera_uncertainty"] = None if unc is None else unc.method or "given"
    return out


def print_view(cal, pp_source: str, unc) -> None:
    """One view's text report."""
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
    if cal.board:
        print(f"method         {cal.method}")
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


# --------------------------------------------------- the photo set-up's options
@dataclass(frozen=True)
class DistortionOptions:
    """What the distortion options asked for (see :func:`distortion_options`).

    Attributes:
        distortion (Distortion | None): known distortion (``--distortion`` or
            ``--camera-file``), None if none.
        estimate (DistortionModel | None): estimate from the image
            (``--estimate-distortion``), None if not.
        principal_point (tuple[float, float] | None): from ``--camera-file`` (the
            file's cx, cy), None if not given there.
        source (str): one line for the report, e.g. "given (--distortion)".
        uncertainty (CameraUncertainty | None): ``--camera-file``'s covariance of
            f, the principal point and the distortion, if it has one (and
            ``--no-camera-uncertainty`` is not given).
    """

    distortion: object | None
    estimate: object | None
    principal_point: tuple[float, float] | None
    source: str
    uncertainty: object | None = None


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


def photo_setup(args: argparse.Namespace, *, estimate_by_default: bool = False):
    """The :class:`~..photo.PhotoSetup` the options describe, and the report's
    line for the distortion option (a camera file's is settled once it is read,
    :func:`_camera_file_label`).

    Args:
        args (argparse.Namespace): parsed arguments (:func:`add_arguments` or
            :func:`add_distortion_arguments`).
        estimate_by_default (bool): estimate k1 when nothing else is asked for
            (recommended for photos; off for renders). Defaults to False.

    Returns:
        tuple[PhotoSetup, str]: the set-up and the line.

    Raises:
        InputError: conflicting options, or an unreadable value.
    """
    from ..calib.camera import Distortion, DistortionModel
    from ..calib.core import InputError
    from ..calib.photo import DistortionSetup, PhotoSetup

    text = getattr(args, "distortion", None)
    cam_file = getattr(args, "camera_file", None)
    est = getattr(args, "estimate_distortion", None)
    off = bool(getattr(args, "no_estimate_distortion", False))
    given = [n for n, v in (("--distortion", text), ("--camera-file", cam_file)) if v]
    if len(given) > 1:
        raise InputError("give --distortion or --camera-file, not both")
    if given and est:
        raise InputError(f"{given[0]} and --estimate-distortion exclude each other")
    if off and (given or est):
        raise InputError(
            "--no-estimate-distortion excludes the other distortion options"
        )
    min_tilt = getattr(args, "min_tilt", None)
    common = {
        "principal_point": getattr(args, "principal_point", None),
        "min_tilt_deg": None if min_tilt is None else float(min_tilt),
        "camera_uncertainty": not getattr(args, "no_camera_uncertainty", False),
    }
    if cam_file:
        setup = PhotoSetup(DistortionSetup.CAMERA_FILE, camera_file=cam_file, **common)
        return setup, f"given ({cam_file})"
    if text:
        setup = PhotoSetup(
            DistortionSetup.GIVEN, coefficients=Distortion.parse(text), **common
        )
        return setup, "given (--distortion)"
    if est:
        model = DistortionModel(est)
        return PhotoSetup(DistortionSetup.ESTIMATED, model=model, **common), (
            f"estimated ({est})"
        )
    if estimate_by_default and not off:
        setup = PhotoSetup(
            DistortionSetup.ESTIMATED,
            model=DistortionModel.K1,
            distortion_required=False,
            **common,
        )
        return setup, "estimated (k1, default)"
    return PhotoSetup(**common), "none (pinhole)"


def _camera_file_label(cam_file, options) -> str:
    return (
        f"none in {cam_file}" if options.distortion is None else f"given ({cam_file})"
    )


def distortion_options(
    args: argparse.Namespace, *, estimate_by_default: bool = False
) -> DistortionOptions:
    """The distortion options resolved (:func:`~..photo.photo_options`; the
    principal point only from ``--camera-file``).

    Args:
        args (argparse.Namespace): parsed arguments.
        estimate_by_default (bool): see :func:`photo_setup`. Defaults to False.

    Returns:
        DistortionOptions: the distortion or the estimate to use.

    Raises:
        InputError: conflicting options, or an unreadable file / value.
    """
    from dataclasses import replace

    from ..calib.photo import photo_options

    setup, source = photo_setup(args, estimate_by_default=estimate_by_default)
    o = photo_options(replace(setup, principal_point=None))
    if setup.camera_file is not None:
        source = _camera_file_label(setup.camera_file, o)
    return DistortionOptions(
        o.distortion,
        o.estimate_distortion,
        o.principal_point,
        source,
        o.camera_uncertainty,
    )
