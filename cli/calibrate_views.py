"""``focalgrid calibrate A.png B.png ...``: each view's result as for one image,
then one joint f from all the views' vanishing points (:mod:`..calib.multiview`),
optionally with the principal point (``--principal-point estimate``).

Not a subcommand of its own: :func:`.calibrate.run` hands several images here.
Views without the pattern (or where f is not observable) are reported and left
out; the others are fused.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from copy import copy

from .views import print_view, view_json, view_options, wants_frames

__all__ = ["calibrate_views", "print_joint", "run_frames", "run_views"]


def calibrate_views(args: argparse.Namespace, images: list[str]):
    """Calibrate each image with the options of ``args``.

    Returns:
        tuple: (list of (path, Calibration), list of (path, reason) left out,
        (pp source, distortion option, camera uncertainty) labels).
    """
    from ..calib import calibrate
    from ..calib.core import NotObservableError, PatternNotFoundError

    one = copy(args)
    if args.principal_point == "estimate":
        one.principal_point = None
    options, pp_source, distortion_option, unc = view_options(one)
    if args.principal_point == "estimate":
        pp_source += ", the start of the joint estimate"
    done, left_out = [], []
    for k, path in enumerate(images):
        print(f"view {k + 1}/{len(images)}: {path}", file=sys.stderr, flush=True)
        try:
            done.append((path, calibrate(path, options)))
        except (PatternNotFoundError, NotObservableError) as exc:
            left_out.append((path, str(exc)))
    return done, left_out, (pp_source, distortion_option, unc)


def run_views(args: argparse.Namespace, images: list[str]) -> int:
    """Each view's result, then the joint one (text, or one ``--json`` object
    ``{"views": [...], "excluded": [...], "joint": {...}}``)."""
    from ..calib.core import InputError, NotObservableError, PatternNotFoundError
    from ..calib.estimate import ViewObservation, fuse_views

    if args.overlay:
        raise InputError("--overlay takes one image")
    if wants_frames(args):
        return run_frames(args, images)
    estimate = args.principal_point == "estimate"
    done, left_out, (pp_source, distortion_option, unc) = calibrate_views(args, images)
    if not done:
        raise PatternNotFoundError(
            "no view gave an answer: "
            + "; ".join(f"{path}: {why}" for path, why in left_out)
        )
    obs = [ViewObservation.from_calibration(cal, label=path) for path, cal in done]
    try:
        joint = fuse_views(
            obs,
            estimate_principal_point=estimate,
            confidence=args.confidence,
            estimate_angle=getattr(args, "angle", None) == "estimate",
        )
    except NotObservableError as exc:
        if not left_out:
            raise
        raise NotObservableError(
            f"{exc} (left out: "
            + "; ".join(f"{path}: {why}" for path, why in left_out)
            + ")"
        ) from exc
    if args.json:
        views = []
        for path, cal in done:
            out = view_json(cal, pp_source, distortion_option, unc)
            out["image"] = path
            views.append(out)
        print(
            json.dumps(
                {
                    "views": views,
                    "excluded": [{"image": p, "error": w} for p, w in left_out],
                    "joint": joint.to_dict(),
                }
            )
        )
        return 0
    for k, (path, cal) in enumerate(done):
        print(f"== view {k + 1}: {path}")
        print_view(cal, pp_source, unc)
        print()
    for path, why in left_out:
        print(f"== left out: {path}: {why}")
    if left_out:
        print()
    print_joint(joint)
    return 0


def print_joint(joint, *, per_view: bool = True, noun: str = "view") -> None:
    """The joint result's text report (``per_view``: each view's f too;
    ``noun``: "view" or "frame")."""
    print(f"== joint: {joint.n_views} {noun}{'s' if joint.n_views != 1 else ''}")
    lo, hi = joint.ci_px
    print(
        f"focal length   {joint.focal_length_px:.3f} px  (sigma {joint.std_px:.3f} px)"
    )
    how = (
        f"Student t, {joint.dof:.0f} degrees of freedom"
        if math.isfinite(joint.dof) and joint.dof < 1e6
        else "normal"
    )
    print(f"{joint.confidence:.0%} interval   [{lo:.3f}, {hi:.3f}] px  ({how})")
    if joint.principal_point_estimated:
        (cx, cy), (sx, sy) = joint.principal_point_px, joint.principal_point_std_px
        print(
            f"principal pt   ({cx:.2f}, {cy:.2f}) px  (sigma {sx:.2f}, {sy:.2f} px; "
            "estimated)"
        )
    else:
        print(f"               f is conditional on each {noun}'s principal point")
    _print_joint_pattern(joint, noun)
    if joint.chi2_dof > 0:
        agree = (
            f"the {noun}s agree with one f"
            if joint.p_value >= 0.01
            else f"the {noun}s DISAGREE beyond their uncertainty: the interval "
            "is too narrow"
        )
        print(
            f"chi2           {joint.chi2:.2f} on {joint.chi2_dof} dof "
            f"(p = {joint.p_value:.3g}): {agree}"
        )
        if joint.birge_ratio > 1 and joint.p_value < 0.01:
            slo, shi = joint.ci95_scaled_px
            print(
                f"               scaled by the scatter (x{joint.birge_ratio:.2f}): "
                f"95% interval [{slo:.3f}, {shi:.3f}] px"
            )
        if joint.flagged:
            for i in joint.flagged:
                print(
                    f"flagged        {joint.labels[i]} (deleted residual "
                    f"{joint.residuals[i]:+.1f} sigma)"
                )
        else:
            print("flagged        none")
    if not per_view:
        return
    for label, f, s in zip(
        joint.labels, joint.view_focal_px, joint.view_std_px, strict=True
    ):
        print(f"  view         {f:.3f} +- {s:.3f} px  {label}")


def _print_joint_pattern(joint, noun: str) -> None:
    """The print's angle (a board's cell) in the joint estimate, and the
    pattern's part of its sigma."""
    pat = joint.pattern
    if not pat.shared:
        return
    lo, hi = joint.angle_ci_deg
    how = (
        f"estimated from the {noun}s"
        if pat.estimated
        else f"shared by the {noun}s, its tolerance the prior"
    )
    print(
        f"angle          {pat.angle_deg:.4f} deg  (sigma {pat.angle_std_deg:.4f}; "
        f"{joint.confidence:.0%} [{lo:.4f}, {hi:.4f}]; {how})"
    )
    if pat.cell_mismatch is not None:
        print(
            f"cell           x/y mismatch {100 * pat.cell_mismatch:+.3f} +- "
            f"{100 * pat.cell_mismatch_std:.3f} %, skew {pat.cell_skew_deg:+.3f} +- "
            f"{pat.cell_skew_std_deg:.3f} deg"
        )
    if pat.estimated:
        print(
            f"               f and the angle from the {noun}s alone (correlation "
            f"{pat.focal_correlation:+.3f}); f's sigma carries the angle's"
        )
        return
    share = 100 * joint.std_pattern_px / joint.focal_length_px
    print(
        f"sigma parts    pattern {joint.std_pattern_px:.3f} px ({share:.3f} % of f; "
        f"one print's error, shared by every {noun}, not reduced by fusing)"
    )


def run_frames(args: argparse.Namespace, images: list[str]) -> int:
    """A video (one file) or an image sequence (several): each frame's f (the
    ``--per-frame`` table), the frames fused into one f and whether they agree
    with it; ``--constant-focal`` reports the fused f alone."""
    from ..calib.core import InputError, PatternNotFoundError, write_text_atomic
    from ..calib.estimate import ViewObservation, fuse_views
    from ..calib.video import calibrate_frames, per_frame_csv, streamable

    if args.principal_point == "estimate":
        raise InputError("--principal-point estimate takes still views, not frames")
    options = view_options(args)[0]
    frames, total, labels = _frame_source(args, images)
    stream = bool(getattr(args, "stream", False))
    if stream and not streamable(options):
        print(
            "note: --stream applies to the stroke grid without lens distortion "
            "(--no-estimate-distortion); every frame is detected from scratch",
            file=sys.stderr,
        )
    results = calibrate_frames(
        frames, options, progress=_frame_progress(total), labels=labels, stream=stream
    )
    print(file=sys.stderr)
    if not results:
        raise InputError(f"no frames in {images[0]}")
    if args.per_frame:
        write_text_atomic(args.per_frame, per_frame_csv(results))
    found = [r for r in results if r.calibration is not None]
    if not found:
        raise PatternNotFoundError(
            f"the pattern was found in none of the {len(results)} frames"
        )
    joint = fuse_views(
        [ViewObservation.from_calibration(r.calibration, r.label) for r in found],
        confidence=args.confidence,
        estimate_angle=getattr(args, "angle", None) == "estimate",
    )
    if args.json:
        print(json.dumps(_frames_json(results, joint, args.constant_focal)))
    else:
        _print_frames(results, joint, args.constant_focal)
    return 0


def _frame_source(args: argparse.Namespace, images: list[str]):
    """The frames to read (an iterable of (frame, time_s, image)), their count
    (None when a video does not say) and their labels (None for a video)."""
    from ..calib.core import InputError
    from ..calib.video import is_video, read_video, video_frame_count

    fps = args.fps
    if fps is not None and not (math.isfinite(fps) and fps > 0):
        raise InputError(f"--fps must be positive, got {fps}")
    if len(images) == 1 and is_video(images[0]):
        return read_video(images[0]), video_frame_count(images[0]), None
    frames = (
        (k, None if fps is None else k / fps, path) for k, path in enumerate(images)
    )
    return frames, len(images), images.__getitem__


def _frame_progress(total: int | None):
    """A progress callback (frames done, the frame's result) that draws a bar on
    stderr with the frames lost so far."""
    lost = [0]

    def progress(done: int, res) -> None:
        lost[0] += res.calibration is None
        n = total or done
        width = 30
        fill = min(width, round(width * done / n)) if n else width
        bar = "#" * fill + "." * (width - fill)
        print(
            f"\r[{bar}] {done}/{total or '?'} frames, {lost[0]} lost",
            end="",
            file=sys.stderr,
            flush=True,
        )

    return progress


def _frames_json(results, joint, constant_focal: bool) -> dict:
    """The ``--json`` object of a video or a sequence."""
    frames_out = []
    for r in results:
        item = {"frame": r.frame, "time_s": r.time_s, "image": r.label}
        if r.calibration is None:
            item["error"] = r.error
        else:
            cal = r.calibration
            item.update(
                focal_length_px=float(cal.focal_length_px),
                std_px=float(cal.std_px),
                ci95_px=[float(v) for v in cal.ci95_px],
                n_lines=int(sum(cal.n_lines)),
            )
        frames_out.append(item)
    out = {"joint": joint.to_dict()}
    if not constant_focal:
        out = {"frames": frames_out, **out}
    out["lost"] = [r.frame for r in results if r.calibration is None]
    return out


def _print_frames(results, joint, constant_focal: bool) -> None:
    """The text report of a video or a sequence: a line a frame (unless
    ``--constant-focal``), the frames found and lost, and the joint f."""
    if not constant_focal:
        for r in results:
            t = "" if r.time_s is None else f"  t {r.time_s:8.3f} s"
            if r.calibration is None:
                print(f"frame {r.frame:5d}{t}  lost: {r.error}")
                continue
            cal = r.calibration
            lo, hi = cal.ci95_px
            print(
                f"frame {r.frame:5d}{t}  f {cal.focal_length_px:10.3f} px  "
                f"(sigma {cal.std_px:.3f})  [{lo:.3f}, {hi:.3f}]  "
                f"{sum(cal.n_lines)} lines"
            )
        print()
    n_found = sum(r.calibration is not None for r in results)
    n_lost = len(results) - n_found
    print(f"frames         {len(results)}: {n_found} with the pattern, {n_lost} lost")
    if n_lost:
        print(
            "lost           "
            + ", ".join(str(r.frame) for r in results if r.calibration is None)
        )
    print_joint(joint, per_view=False, noun="frame")
