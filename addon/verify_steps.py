"""The steps of Render and Verify after the render: the result's header (the
truth from the Blender camera), the calibration of the render (through a lens
model first when the camera has one) and the result written beside the render.

Both the blocking :func:`.verify.render_and_calibrate` and the modal
:class:`.verify_job.VerifyJob` run them; they sit below both.

Nothing but the standard library is imported at module level.
"""

from __future__ import annotations

import json
import time
from pathlib import Path


def result_header(scene, design, render_path, params, confidence: float) -> dict:
    """The verification result's settings part: the camera's truth (lens, sensor,
    principal point, true f), the design's angles and the render's settings."""
    from . import scene as rig

    cam = rig.scene_camera(scene)
    intr = rig.scene_intrinsics(scene, cam)
    truth = intr.camera()
    return {
        "schema": "focalgrid.verify/1",
        "package": __package__.rsplit(".", 1)[0],
        "lens_mm": float(cam.data.lens),
        "sensor_width_mm": float(cam.data.sensor_width),
        "sensor_fit": intr.sensor_fit.value,
        "resolution_px": [truth.width_px, truth.height_px],
        "principal_point_px": list(truth.principal_point_px),
        "shift": [float(cam.data.shift_x), float(cam.data.shift_y)],
        "alpha_deg": float(design.alpha_deg),
        "beta_deg": float(design.beta_deg),
        "lines_per_family": int(design.lines_per_family),
        "engine": str(params.engine),
        "samples": int(params.samples),
        "seed": int(params.seed),
        "confidence": float(confidence),
        "true_focal_length_px": float(truth.focal_length_px),
        "render": str(render_path),
    }


def calibrate_render(result: dict):
    """Calibrate the render of ``result`` (:func:`result_header`) with the true
    principal point and the design's angle (and, rendered through a lens, its
    k1, k2 estimated): the pure part (no ``bpy``), safe to run off Blender's
    main thread.

    Returns:
        calib.pipeline.Calibration: the calibration.
    """
    from ..calib import CalibrationOptions, DetectionOptions, LensOptions, calibrate

    lens = result.get("lens_distortion")
    return calibrate(
        result["render"],
        CalibrationOptions(
            angle_deg=float(result["alpha_deg"]),
            principal_point=tuple(result["principal_point_px"]),
            confidence=float(result["confidence"]),
            detection=DetectionOptions(target="grid"),
            lens=LensOptions(estimate=None if lens is None else lens["estimate"]),
        ),
    )


def apply_lens_to_render(result: dict) -> None:
    """With a lens (``result["lens_distortion"]``), the wide pinhole render
    remapped through it into ``result["render"]`` (pure, no ``bpy``; timed in
    ``lens_seconds``)."""
    from ..calib.synth import LensModel, SourceFrame, render_through_lens

    lens = result.get("lens_distortion")
    if lens is None:
        return
    t0 = time.perf_counter()
    src = lens["source"]
    render_through_lens(
        lens["wide_render"],
        result["render"],
        tuple(result["resolution_px"]),
        result["true_focal_length_px"],
        result["principal_point_px"],
        LensModel(lens["k1"], lens["k2"], supersample=lens["supersample"]),
        SourceFrame(
            *src["resolution"],
            src["focal_length_px"],
            tuple(src["principal_point_px"]),
            src["supersample"],
        ),
    )
    lens["lens_seconds"] = round(time.perf_counter() - t0, 3)


def apply_camera_to_render(result: dict) -> None:
    """With a camera pipeline (``result["camera_pipeline"]``), the render put
    through a colour camera's lens, sensor and ISP (pure, no ``bpy``): written as
    ``render_camera.png`` beside it, which becomes ``result["render"]`` (the grey
    render is kept as ``render_grey``); timed in ``camera_seconds``. Green is
    never resampled, so the truth stays the Blender camera's f."""
    import cv2
    import numpy as np

    from ..calib.core import InputError
    from ..calib.synth import CameraPipeline, camera_from_render

    cam = result.get("camera_pipeline")
    if cam is None:
        return
    t0 = time.perf_counter()
    render = Path(result["render"])
    img = cv2.imread(str(render), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(f"cannot read the render {render}")
    bgr = camera_from_render(
        img,
        CameraPipeline.from_dict(cam["pipeline"]),
        np.random.default_rng(int(cam["seed"])),
        pp=tuple(result["principal_point_px"]),
        f_px=float(result["true_focal_length_px"]),
    )
    out = render.with_name("render_camera.png")
    if not cv2.imwrite(str(out), bgr):
        raise InputError(f"cannot write {out}")
    result["render_grey"] = str(render)
    result["render"] = str(out)
    cam["seconds"] = round(time.perf_counter() - t0, 3)


def lens_and_calibrate(result: dict):
    """:func:`apply_lens_to_render`, :func:`apply_camera_to_render`, then
    :func:`calibrate_render` (the job's calibrate step; pure)."""
    apply_lens_to_render(result)
    apply_camera_to_render(result)
    return calibrate_render(result)


def compare_lens(lens: dict, cal, f_true: float) -> None:
    """The estimated k1, k2 (normalised by the true f) against the lens's, into
    ``lens`` (``k1_estimated``, ``k1_std``, ``k1_error_pct``, ``k2_estimated``,
    ``k2_std``)."""
    d = getattr(cal, "distortion", None)
    lens["distortion_source"] = str(getattr(cal, "distortion_source", "none"))
    if d is None:
        return
    k = d.with_reference_focal(f_true)
    std = k.std or (0.0,) * 5
    lens.update(
        {
            "k1_estimated": k.k1,
            "k1_std": std[0],
            "k1_error_pct": 100 * (k.k1 - lens["k1"]) / lens["k1"]
            if lens["k1"]
            else None,
            "k2_estimated": k.k2,
            "k2_std": std[1],
        }
    )


def compare_colour(cam: dict, cal) -> None:
    """The lateral CA measured on a camera pipeline's render against the one it
    was made with, into ``cam`` (``ca_true`` and, from the calibration's colour
    report, ``ca_measured`` and a one-line ``measured``)."""
    p = cam["pipeline"]
    cam["ca_true"] = {"r": float(p["ca_red"]), "b": float(p["ca_blue"])}
    report = getattr(cal, "colour", None)
    if report is None:
        return
    cam["channel"] = report.channel
    cam["ca_measured"] = {
        c: None if m is None else {"scale": m.scale, "std": m.std}
        for c, m in report.lateral_ca.items()
    }
    cam["measured"] = report.summary() + (
        f" (true red {100 * cam['ca_true']['r']:+.4f} %, blue "
        f"{100 * cam['ca_true']['b']:+.4f} %)"
    )


def finish_result(result: dict, cal, scene, out: Path) -> dict:
    """``result`` completed with the calibration ``cal`` and its comparison with
    the truth; the overlay and ``result.json`` written to ``out``."""
    from ..calib.camera import lens_mm_from_focal_px
    from ..calib.core import json_default
    from ..calib.overlay import write_overlay
    from . import scene as rig

    cam = rig.scene_camera(scene)
    confidence = result["confidence"]
    f = float(cal.focal_length_px)
    # The interval at the requested confidence (``ci95_px`` is always 95 %).
    lo, hi = (float(v) for v in getattr(cal, "ci_px", cal.ci95_px))
    f_true = result["true_focal_length_px"]
    inside = lo <= f_true <= hi
    r = scene.render
    result.update(
        {
            "focal_length_px": f,
            "std_px": float(cal.std_px),
            "ci_px": [lo, hi],
            "ci95_px": [float(v) for v in cal.ci95_px],
            "inside": bool(inside),
            "error_px": f - f_true,
            "error_sigmas": (f - f_true) / float(cal.std_px) if cal.std_px else None,
            "lens_mm_recovered": lens_mm_from_focal_px(
                f,
                cam.data.sensor_width,
                r.resolution_x,
                r.resolution_y,
                sensor_height_mm=cam.data.sensor_height,
                sensor_fit=cam.data.sensor_fit,
                resolution_percentage=r.resolution_percentage,
            ),
            "calibration": cal.to_dict(),
        }
    )
    if "lens_distortion" in result:
        compare_lens(result["lens_distortion"], cal, f_true)
    if "camera_pipeline" in result:
        compare_colour(result["camera_pipeline"], cal)
    overlay_path = out / "overlay.png"
    write_overlay(result["render"], cal, str(overlay_path))
    result["overlay"] = str(overlay_path)
    result["message"] = (
        f"f = {f:.2f} px (true {f_true:.2f}), {100 * confidence:g} % "
        f"[{lo:.2f}, {hi:.2f}]: " + ("truth inside" if inside else "truth OUTSIDE")
    )
    colour = (result.get("camera_pipeline") or {}).get("measured")
    if colour:
        result["message"] += f"; {colour}"
    lens = result.get("lens_distortion") or {}
    if lens.get("k1_estimated") is not None:
        result["message"] += (
            f"; k1 = {lens['k1_estimated']:+.4f} ± {lens['k1_std']:.4f} "
            f"(true {lens['k1']:+.4f})"
        )
    result_path = out / "result.json"
    result["result"] = str(result_path)
    result_path.write_text(json.dumps(result, indent=2, default=json_default))
    return result
