"""Generate → render → calibrate → compare, in Blender or headless.

:func:`run_verification` is the whole pipeline for one camera, callable repeatedly
in one process (a study calls it many times), and :func:`render_and_calibrate` is
the part the ``render_verify`` operator shares with it. A calibrator that is not
there is a clear error (the render is still written).

The command line is ``focalgrid verify`` (:mod:`focalgrid.cli.verify`); inside a
Blender binary, ``blender -b -P cli/blender_entry.py -- verify ...``.

Nothing but the standard library is imported at module level; the package's
modules are imported where they are used.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

#: ``progress(fraction in [0, 1], message)``.
Progress = Callable[[float, str], None]


def _no_progress(fraction: float, message: str) -> None:
    pass


@dataclass(frozen=True)
class VerifyParams:
    """One verification run.

    Args:
        lens_mm (float): Blender camera lens. Defaults to 35.
        sensor_width_mm (float): sensor width. Defaults to 36.
        resolution (tuple[int, int]): render resolution (W, H) before the
            percentage. Defaults to (1920, 1080).
        percentage (int): render resolution percentage. Defaults to 100.
        shift_x (float): camera lens shift x. Defaults to 0.
        shift_y (float): camera lens shift y. Defaults to 0.
        samples (int): Cycles samples. Defaults to 32.
        lines_per_family (int | None): N. Defaults to the design's automatic N.
        stroke_width_px (float): stroke width in the image. Defaults to 4.
        alpha_deg (float | None): angle between the families. Defaults to α*.
        beta_deg (float | None): plate inclination. Defaults to the optimum for α.
        out_dir (Path): where render, overlay, design and result JSON go.
            Defaults to ``renders/verify``.
        engine (str): render engine (``CYCLES``, ``BLENDER_EEVEE``,
            ``BLENDER_WORKBENCH``). Defaults to Cycles.
        seed (int): Cycles sampling seed. Defaults to 0.
        confidence (float): confidence level of the interval. Defaults to 0.95.
        light_box (bool): build the light box. Defaults to True.
    """

    lens_mm: float = 35.0
    sensor_width_mm: float = 36.0
    resolution: tuple[int, int] = (1920, 1080)
    percentage: int = 100
    shift_x: float = 0.0
    shift_y: float = 0.0
    samples: int = 32
    lines_per_family: int | None = None
    stroke_width_px: float = 4.0
    alpha_deg: float | None = None
    beta_deg: float | None = None
    out_dir: Path = field(default_factory=lambda: Path("renders/verify"))
    engine: str = "CYCLES"
    seed: int = 0
    confidence: float = 0.95
    light_box: bool = True


# --- the calibrator, found at run time ----------------------------------------


def calibrator_status() -> tuple[Any, Any, str]:
    """The calibrator's ``calibrate`` and ``write_overlay`` functions, if present.

    Returns:
        tuple: (calibrate or None, write_overlay or None, message). ``message``
        says what is missing ("" when both are there).
    """
    import importlib

    pkg = __package__.rsplit(".", 1)[0]  # focalgrid (or bl_ext.<repo>.focalgrid)
    found = []
    for mod, name in (
        (".calib.calibrate", "calibrate"),
        (".calib.overlay", "write_overlay"),
    ):
        try:
            found.append(getattr(importlib.import_module(mod, pkg), name, None))
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.startswith(pkg + mod.rsplit(".", 1)[0]):
                found.append(None)
            else:
                raise
    calibrate, write_overlay = found
    if calibrate is None:
        msg = "the calibrator (focalgrid.calib.calibrate) is not available yet"
    elif write_overlay is None:
        msg = "the overlay writer (focalgrid.calib.overlay) is not available yet"
    else:
        msg = ""
    return calibrate, write_overlay, msg


def _calibrator_error():
    from ..calib.errors import FocalgridError

    class CalibratorUnavailableError(FocalgridError):
        """The calibrator module is not part of this build yet."""

    return CalibratorUnavailableError


# --- scene set-up -------------------------------------------------------------------


def setup_scene(params: VerifyParams, *, reset: bool = True):
    """Start from an empty file (``reset``) with one camera set up as ``params``.

    Returns:
        bpy.types.Scene: the scene.
    """
    import bpy

    from ..calib.errors import InputError
    from . import scene as rig

    if reset:
        bpy.ops.wm.read_homefile(use_empty=True)
    sc = bpy.context.scene
    cam = rig.ensure_camera(sc)
    try:
        w, h = (int(v) for v in params.resolution)
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"resolution must be two integers, got {params.resolution}"
        ) from exc
    if w < 16 or h < 16:
        raise InputError(f"resolution must be at least 16x16, got {w}x{h}")
    if not 1 <= int(params.percentage) <= 100:
        raise InputError(f"percentage must be in 1..100, got {params.percentage}")
    if params.lens_mm <= 0 or params.sensor_width_mm <= 0:
        raise InputError("lens and sensor width must be positive")
    cam.data.type = "PERSP"
    cam.data.lens_unit = "MILLIMETERS"
    cam.data.lens = float(params.lens_mm)
    cam.data.sensor_width = float(params.sensor_width_mm)
    cam.data.sensor_fit = "AUTO"
    cam.data.shift_x = float(params.shift_x)
    cam.data.shift_y = float(params.shift_y)
    r = sc.render
    r.resolution_x, r.resolution_y = w, h
    r.resolution_percentage = int(params.percentage)
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    return sc


# --- render + calibrate + compare ----------------------------------------------------


def _hide_others(scene, keep: set) -> list:
    hidden = []
    for obj in scene.objects:
        if obj.name not in keep and not obj.hide_render:
            obj.hide_render = True
            hidden.append(obj)
    return hidden


def render_and_calibrate(
    scene,
    design,
    out_dir: str | Path,
    *,
    render_params=None,
    confidence: float = 0.95,
    isolate: bool = True,
    progress: Progress = _no_progress,
) -> dict:
    """Render ``scene`` from its camera, calibrate the render, compare with the
    camera's true focal length; write render, overlay, design and result JSON.

    The principal point given to the calibrator is the one of the Blender camera
    (lens shift included), from :func:`calib.camera.blender_intrinsics`.

    Args:
        scene: the scene (its camera and render settings are the truth).
        design (calib.design.Design): the design the rig was built from (its α is
            the angle given to the calibrator).
        out_dir (str | Path): output folder (created).
        render_params (render.RenderParams | None): engine, samples, seed.
            Defaults to Cycles, 32 samples.
        confidence (float): interval confidence. Defaults to 0.95.
        isolate (bool): render only the rig (other objects are hidden from the
            render meanwhile). Defaults to True.
        progress (Progress): called with (fraction, message).

    Returns:
        dict: the result (also written as ``result.json``): true and recovered
        focal length (px), σ, interval, ``inside``, recovered lens (mm), paths.

    Raises:
        FocalgridError: no camera, no calibrator, or the calibrator failed.
    """
    from ..calib.camera import lens_mm_from_focal_px
    from . import render as rnd
    from . import scene as rig

    calibrate, write_overlay, missing = calibrator_status()
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    cam = rig.scene_camera(scene)
    intr = rig.scene_intrinsics(scene, cam)
    truth = intr.camera()
    params = render_params or rnd.RenderParams()

    progress(0.05, "rendering")
    rnd.configure_render(scene, params)
    keep = {cam.name}
    coll = rig.rig_collection(scene)
    if coll is not None:
        keep |= {o.name for o in coll.all_objects}
    hidden = _hide_others(scene, keep) if isolate else []
    t0 = time.perf_counter()
    try:
        render_path = rnd.render_to_file(scene, out / "render.png")
    finally:
        for obj in hidden:
            obj.hide_render = False
    t_render = time.perf_counter() - t0
    design_path = design.save(out / "design.json")

    result: dict[str, Any] = {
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
        "design": str(design_path),
        "render_seconds": round(t_render, 3),
    }
    if calibrate is None:
        result["message"] = missing
        (out / "result.json").write_text(json.dumps(result, indent=2))
        raise _calibrator_error()(missing + f"; the render is in {render_path}")

    progress(0.6, "calibrating")
    t0 = time.perf_counter()
    cal = calibrate(
        str(render_path),
        angle_deg=float(design.alpha_deg),
        principal_point=truth.principal_point_px,
        target="grid",
        confidence=confidence,
    )
    t_cal = time.perf_counter() - t0
    f = float(cal.focal_length_px)
    # The interval at the requested confidence (``ci95_px`` is always 95 %).
    lo, hi = (float(v) for v in getattr(cal, "ci_px", cal.ci95_px))
    f_true = truth.focal_length_px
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
            "calibrate_seconds": round(t_cal, 3),
            "calibration": cal.to_dict(),
        }
    )
    if write_overlay is not None:
        progress(0.9, "writing the overlay")
        overlay_path = out / "overlay.png"
        write_overlay(str(render_path), cal, str(overlay_path))
        result["overlay"] = str(overlay_path)
    result["message"] = (
        f"f = {f:.2f} px (true {f_true:.2f}), {100 * confidence:g} % "
        f"[{lo:.2f}, {hi:.2f}]: " + ("truth inside" if inside else "truth OUTSIDE")
    )
    result_path = out / "result.json"
    result["result"] = str(result_path)
    from ..calib.fileio import json_default

    result_path.write_text(json.dumps(result, indent=2, default=json_default))
    progress(1.0, "done")
    return result


def run_verification(
    params: VerifyParams, *, progress: Progress = _no_progress
) -> dict:
    """The whole pipeline for one camera: a fresh scene with that camera, the
    optimal design, the rig, a render, the calibration and the comparison.

    Callable repeatedly in one process (each call starts from an empty file).

    Returns:
        dict: see :func:`render_and_calibrate`, plus ``design_seconds`` and
        ``params``.
    """
    from ..calib.design import design_pattern
    from . import render as rnd
    from . import scene as rig

    progress(0.0, "setting up the scene")
    sc = setup_scene(params)
    t0 = time.perf_counter()
    design = design_pattern(
        rig.design_params_for_scene(
            sc,
            alpha_deg=params.alpha_deg,
            beta_deg=params.beta_deg,
            lines_per_family=params.lines_per_family,
            stroke_width_px=params.stroke_width_px,
        )
    )
    rig.build_rig(sc, design, light_box=params.light_box)
    t_design = time.perf_counter() - t0
    rp = rnd.RenderParams(
        engine=rnd.Engine(params.engine), samples=params.samples, seed=params.seed
    )

    def sub(fraction: float, message: str) -> None:
        progress(0.1 + 0.9 * fraction, message)

    result = render_and_calibrate(
        sc,
        design,
        params.out_dir,
        render_params=rp,
        confidence=params.confidence,
        progress=sub,
    )
    result["design_seconds"] = round(t_design, 3)
    result["params"] = {
        k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(params).items()
    }
    from ..calib.fileio import json_default

    Path(result["result"]).write_text(
        json.dumps(result, indent=2, default=json_default)
    )
    return result


def calibrate_photo(
    path: str | Path,
    *,
    alpha_deg: float,
    confidence: float = 0.95,
    distortion=None,
    estimate_distortion: str | None = None,
    min_tilt_deg: float = 0.0,
    camera_file: str | Path | None = None,
) -> dict:
    """Calibrate a photo of the pattern (principal point at the image centre, or
    the camera file's).

    Args:
        path (str | Path): the photo.
        alpha_deg (float): angle between the families (degrees).
        confidence (float): interval level. Defaults to 0.95.
        distortion (Distortion | None): known lens distortion. Defaults to None.
        estimate_distortion (str | None): ``"k1"`` / ``"k1k2"``: estimate it from the
            photo (plumb-line; a pinhole if the lines do not determine it).
            Defaults to None.
        min_tilt_deg (float): refuse views closer to fronto-parallel. Defaults to 0.
        camera_file (str | Path | None): a previous calibration (as
            ``--camera-file``; e.g. from ``focalgrid lens``): its principal point
            and distortion, and its covariance propagated into the interval.
            Excludes ``distortion`` and ``estimate_distortion``. Defaults to None.

    Returns:
        dict: ``focal_length_px``, ``std_px``, ``ci95_px``, ``width_px``,
        ``height_px``, ``principal_point_px``, ``calibration``, ``message``.
    """
    import cv2

    from ..calib.camera import image_centre
    from ..calib.errors import InputError

    calibrate, _overlay, missing = calibrator_status()
    if calibrate is None:
        raise _calibrator_error()(missing)
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(f"cannot read an image from {path}")
    h, w = img.shape[:2]
    pp = image_centre(w, h)
    lens = {}
    if camera_file is not None:
        from ..calib.distortion import Distortion
        from ..calib.intrinsics_io import read_camera_file

        if distortion is not None or estimate_distortion is not None:
            raise InputError("a camera file excludes other distortion options")
        cf = read_camera_file(camera_file)
        if cf.image_size is not None and tuple(cf.image_size) != (w, h):
            raise InputError(
                f"the camera file is for {cf.image_size[0]}x{cf.image_size[1]} px "
                f"images, the photo is {w}x{h}"
            )
        pp = cf.principal_point
        if cf.dist is not None:
            distortion = Distortion.from_coefficients(
                cf.dist, reference_focal_px=float(cf.K[0, 0])
            )
        if cf.uncertainty is not None and not cf.uncertainty.is_zero:
            lens["camera_uncertainty"] = cf.uncertainty
    if distortion is not None:
        lens["distortion"] = distortion
    if estimate_distortion is not None:
        lens["estimate_distortion"] = estimate_distortion
        lens["distortion_required"] = False
    if min_tilt_deg:
        lens["min_tilt_deg"] = float(min_tilt_deg)
    cal = calibrate(
        str(path),
        angle_deg=float(alpha_deg),
        principal_point=pp,
        target="grid",
        confidence=confidence,
        **lens,
    )
    lo, hi = (float(v) for v in getattr(cal, "ci_px", cal.ci95_px))
    f = float(cal.focal_length_px)
    lens_note = ""
    d = getattr(cal, "distortion", None)
    if d is not None and hasattr(d, "with_reference_focal"):
        k1 = d.with_reference_focal(f)
        lens_note = f"; k1 {k1.k1:+.4f} ({getattr(cal, 'distortion_source', '')})"
    elif estimate_distortion is not None:
        lens_note = f"; distortion {getattr(cal, 'distortion_source', 'none')}"
    return {
        "image": str(path),
        "width_px": w,
        "height_px": h,
        "principal_point_px": list(pp),
        "alpha_deg": float(alpha_deg),
        "focal_length_px": f,
        "std_px": float(cal.std_px),
        "confidence": float(confidence),
        "ci_px": [lo, hi],
        "ci95_px": [float(v) for v in cal.ci95_px],
        "calibration": cal.to_dict(),
        "message": (
            f"f = {f:.2f} px ± {float(cal.std_px):.2f}, {100 * confidence:g} % "
            f"[{lo:.2f}, {hi:.2f}]{lens_note}; conditional on the principal point "
            f"({pp[0]:.1f}, {pp[1]:.1f})"
        ),
    }
