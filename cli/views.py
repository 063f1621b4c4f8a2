"""One view of ``focalgrid calibrate``: the images the arguments name, the
options of one view (its photo set-up, principal point and distortion) and its
report, in text and as JSON. Shared by the one-image command (:mod:`.calibrate`)
and the several views, videos and sequences (:mod:`.calibrate_views`), which sit
above it.
"""

from __future__ import annotations

import argparse
import math

__all__ = [
    "camera_file_label",
    "expand_images",
    "pattern_setup",
    "photo_setup",
    "print_view",
    "view_json",
    "view_options",
    "wants_frames",
]


def _photo_size(image, setup) -> tuple[int, int] | None:
    """(W, H) of the photo when a camera file is given (to check the file's image
    size against), else None."""
    if setup.camera_file is None:
        return None
    from ..calib.core import load_image

    h, w = load_image(image).shape[:2]
    return (int(w), int(h))


def wants_frames(args: argparse.Namespace) -> bool:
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
    from ..calib import CalibrationOptions, DetectionOptions, FocalOptions
    from ..calib.photo import photo_options

    setup, distortion_option = photo_setup(args, estimate_by_default=True)
    pp_source = "the image centre (default)"
    if setup.camera_file is not None:
        pp_source = f"--camera-file {args.camera_file}"
    if args.principal_point is not None:
        pp_source = f"--principal-point {args.principal_point}"
    angle_deg, pattern = pattern_setup(args)
    base = CalibrationOptions(
        angle_deg=angle_deg,
        pattern=pattern,
        confidence=args.confidence,
        sensor_width_mm=args.sensor_width,
        detection=DetectionOptions(
            target=args.target, board=args.board, cell=getattr(args, "cell", None)
        ),
        focal=FocalOptions(kappa_method=args.kappa),
    )
    size = None if image is None else _photo_size(image, setup)
    options = photo_options(setup, base, image_size=size)
    if setup.camera_file is not None:
        distortion_option = camera_file_label(args.camera_file, options)
    unc = options.lens.camera_uncertainty
    return options, pp_source, distortion_option, unc


def pattern_setup(args: argparse.Namespace):
    """The designed angle and the :class:`~..calib.PatternOptions` of
    ``--angle``, ``--design``, ``--as-built``, ``--as-built-sigma`` and
    ``--process``: the readings, ``exact``, or (nothing measured) the process's
    default tolerance, the process being ``--process``, else the design's, else
    print.

    Raises:
        InputError: conflicting flags, an unreadable design, bad readings.
    """
    from ..calib import PatternOptions
    from ..calib.core import InputError
    from ..calib.pattern import DEFAULT_READING_SIGMA_MM

    angle = getattr(args, "angle", None)
    text = getattr(args, "as_built", None)
    sigma = getattr(args, "as_built_sigma", None)
    readings = text is not None and text.strip().lower() != "exact"
    if sigma is not None and not readings:
        raise InputError(
            "--as-built-sigma is the readings' accuracy: give the readings with "
            "--as-built X,Y,D1,D2@N"
        )
    if angle == "estimate" and text is not None:
        raise InputError(
            "--angle estimate measures the print's angle from the views and "
            "--as-built gives it: give one (with --as-built, several views refine "
            "the angle with the readings as its prior)"
        )
    if readings and getattr(args, "cell", None) is not None:
        raise InputError(
            "give the cells' shape by --cell or by --as-built readings, not both"
        )
    angle_deg, directions, design_process = _design_angle(args, angle)
    if text is None:
        process = getattr(args, "process", None) or design_process or "print"
        return angle_deg, PatternOptions.process_default(process, directions)
    s = DEFAULT_READING_SIGMA_MM if sigma is None else float(sigma)
    return angle_deg, PatternOptions.from_readings(text, s, directions)


def _design_angle(args: argparse.Namespace, angle):
    """(the designed angle, the families' directions or None, the design's
    process or None) from ``--design`` and ``--angle``."""
    from ..calib.core import InputError
    from ..calib.estimate import ALPHA_STAR_DEG

    path = getattr(args, "design", None)
    if not path:
        designed = float(angle) if isinstance(angle, float) else ALPHA_STAR_DEG
        return designed, None, None
    if getattr(args, "board", None) or getattr(args, "target", "grid") != "grid":
        raise InputError(
            "--design describes the stroke grid; for a checkerboard give its "
            "readings with --as-built alone"
        )
    from ..calib.pattern import Design

    design = Design.load(path)
    if isinstance(angle, float) and abs(angle - design.alpha_deg) > 1e-6:
        raise InputError(
            f"--angle {angle:g} differs from the design's {design.alpha_deg:g} "
            "degrees: give --angle or --design"
        )
    directions = tuple(float(f.direction_deg) for f in design.families)
    process = (design.extra.get("fabrication") or {}).get("process")
    return float(design.alpha_deg), directions, process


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
        if math.isfinite(cal.dof) and cal.dof < 1e6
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
    pattern = getattr(cal, "pattern", None)
    if pattern is not None:
        print(f"pattern        {pattern.describe()}")
    if cal.distortion is not None or unc is not None or cal.std_pattern_px > 0:
        parts = f"sigma parts    lines {cal.std_lines_px:.3f} px"
        if cal.distortion is not None or unc is not None:
            parts += f", distortion {cal.std_distortion_px:.3f} px"
        if unc is not None:
            why = f" ({unc.method})" if unc.method else ""
            parts += f", camera file {cal.std_camera_px:.3f} px{why}"
        parts += f", pattern {cal.std_pattern_px:.3f} px"
        print(parts)
    if pattern is not None and pattern.source != "exact":
        print(_pattern_line(cal, pattern))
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


def _pattern_line(cal, pattern) -> str:
    """The printed angle (a board's cell) and the pattern's share of f."""
    share = 100 * cal.std_pattern_px / cal.focal_length_px
    if cal.board:
        return (
            f"               the pattern's part is {share:.3f} % of f (the printed "
            "cell's aspect and skew)"
        )
    return (
        f"               the printed angle {pattern.angle_deg:.4f} +- "
        f"{pattern.angle_std_deg:.4f} deg (designed {pattern.designed_angle_deg:.4f}); "
        f"df/dalpha {100 * pattern.focal_per_degree:+.2f} % of f per degree; the "
        f"pattern's part is {share:.3f} % of f"
    )


def photo_setup(args: argparse.Namespace, *, estimate_by_default: bool = False):
    """The :class:`~..photo.PhotoSetup` the options describe, and the report's
    line for the distortion option (a camera file's is settled once it is read,
    :func:`camera_file_label`).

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


def camera_file_label(cam_file, options) -> str:
    return (
        f"none in {cam_file}"
        if options.lens.distortion is None
        else f"given ({cam_file})"
    )
