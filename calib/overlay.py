"""Overlay of a calibration on its image (like the paper's fig. 12b): each family's
fitted lines in its own colour, rejected lines grey, and the directions to both
vanishing points from the principal point."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .core import InputError, load_image

#: BGR colours of the two families, the rejects and the principal point.
FAMILY_COLOURS = ((40, 40, 230), (230, 120, 20))
REJECTED_COLOUR = (150, 150, 150)
CENTRE_COLOUR = (40, 200, 40)


def draw_overlay(image, calibration) -> np.ndarray:
    """Draw a :class:`~focalgrid.calib.pipeline.Calibration` on its image.

    Args:
        image (str | PathLike | ndarray): the calibrated image.
        calibration (Calibration): the result of ``calibrate`` on it.

    Returns:
        ndarray (H, W, 3) uint8: BGR picture.
    """
    import cv2

    grey = load_image(image)
    out = cv2.cvtColor((grey * 255).round().astype(np.uint8), cv2.COLOR_GRAY2BGR)
    out = (out * 0.6 + 60).astype(np.uint8)  # dim the picture under the lines
    H, W = grey.shape
    thick = max(1, round(max(W, H) / 800))
    shift = 4

    def pt(p):
        return tuple(round(v * (1 << shift)) for v in p)

    for seg in np.asarray(calibration.rejected_segments).reshape(-1, 2, 2):
        cv2.line(
            out, pt(seg[0]), pt(seg[1]), REJECTED_COLOUR, thick, cv2.LINE_AA, shift
        )
    tracks = getattr(calibration, "tracks", None)
    if getattr(calibration, "distortion", None) is not None and tracks:
        # the lens bends the lines: draw each through its own image points
        for k, fam in enumerate(tracks):
            for tr in fam:
                poly = np.round(np.asarray(tr) * (1 << shift)).astype(np.int32)
                cv2.polylines(
                    out, [poly], False, FAMILY_COLOURS[k], thick, cv2.LINE_AA, shift
                )
    else:
        for k, segs in enumerate(calibration.segments):
            for seg in np.asarray(segs).reshape(-1, 2, 2):
                cv2.line(
                    out,
                    pt(seg[0]),
                    pt(seg[1]),
                    FAMILY_COLOURS[k],
                    thick,
                    cv2.LINE_AA,
                    shift,
                )
    pp = np.asarray(calibration.principal_point_px, dtype=float)
    radius = 0.25 * min(W, H)
    for k, vp in enumerate(np.asarray(calibration.vanishing_points_px, dtype=float)):
        d = vp - pp
        if not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-9:
            continue
        d /= np.linalg.norm(d)
        end = pp + radius * d
        cv2.arrowedLine(
            out, pt(pp), pt(end), FAMILY_COLOURS[k], 2 * thick, cv2.LINE_AA, shift, 0.08
        )
    cv2.drawMarker(
        out,
        (round(pp[0]), round(pp[1])),
        CENTRE_COLOUR,
        cv2.MARKER_CROSS,
        max(12, int(0.03 * min(W, H))),
        thick,
    )
    lo, hi = calibration.ci95_px
    text = (
        f"f = {calibration.focal_length_px:.2f} px  +/- {(hi - lo) / 2:.2f} px (95 %)"
    )
    n_rej = len(np.asarray(calibration.rejected_segments).reshape(-1, 2, 2))
    text += f"  rejected (grey): {n_rej}"
    dist = getattr(calibration, "distortion", None)
    if dist is not None and hasattr(dist, "with_reference_focal"):
        k1 = dist.with_reference_focal(calibration.focal_length_px).k1
        text += f"  k1 = {k1:+.4f}"
    scale = max(0.45, min(W, H) / 1000)
    thick_txt = max(1, round(2 * scale))
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thick_txt)
    org = (int(10 * scale), int(10 * scale) + th)
    cv2.rectangle(
        out,
        (org[0] - 6, org[1] - th - 6),
        (org[0] + tw + 6, org[1] + base + 6),
        (0, 0, 0),
        -1,
    )
    cv2.putText(
        out,
        text,
        org,
        cv2.FONT_HERSHEY_SIMPLEX,
        scale,
        (255, 255, 255),
        thick_txt,
        cv2.LINE_AA,
    )
    return out


def overlay_format(path: str | os.PathLike) -> str:
    """The image ending of an overlay path (``.png``), checked before any work.

    Raises:
        InputError: an ending OpenCV cannot write.
    """
    import cv2

    suffix = Path(path).suffix.lower()
    try:
        ok = bool(suffix) and cv2.haveImageWriter("overlay" + suffix)
    except cv2.error:
        ok = False
    if not ok:
        raise InputError(
            f"cannot write the overlay as {Path(path).name!r}: end the name with an "
            "image format OpenCV writes (.png, .jpg, .tif, .bmp, .webp)"
        )
    return suffix


def encode_overlay(image, calibration, path: str | os.PathLike) -> bytes:
    """:func:`draw_overlay` encoded in the format of ``path``'s ending, in memory.

    Raises:
        InputError: an ending OpenCV cannot write.
    """
    import cv2

    suffix = overlay_format(path)
    pic = draw_overlay(image, calibration)
    try:
        ok, buf = cv2.imencode(suffix, pic)
    except cv2.error as exc:
        raise InputError(f"cannot encode the overlay as {suffix}: {exc}") from exc
    if not ok:
        raise InputError(f"cannot encode the overlay as {suffix}")
    return buf.tobytes()


def write_overlay(image, calibration, path: str | os.PathLike) -> None:
    """Write :func:`draw_overlay` to ``path`` (format from the extension),
    atomically: beside it, then renamed, so that a reader (or a concurrent
    writer of the same path) never sees a torn file.

    Raises:
        InputError: an ending OpenCV cannot write, or the file cannot be written.
    """
    from .core import write_bytes_atomic

    write_bytes_atomic(path, encode_overlay(image, calibration, path))
