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
        engine (str): render engine (``CYCLES``, ``EEVEE``, ``WORKBENCH`` or the
            ids ``BLENDER_EEVEE``, ``BLENDER_EEVEE_NEXT``, ``BLENDER_WORKBENCH``;
            ``render.engine_id`` gives the running Blender's). Defaults to Cycles.
        seed (int): Cycles sampling seed. Defaults to 0.
        confidence (float): confidence level of the interval. Defaults to 0.95.
        light_box (bool): build the light box. Defaults to True.
        f_number (float | None): render with the depth of field of a lens at this
            f-number. Defaults to None (pinhole-sharp).
        focus_mm (float | None): its focus distance. Defaults to the distance that
            balances the blur at the pattern's near and far edges.
        k1 (float | None): render through a radial lens with OpenCV's k1
            (normalised by the camera's f) and estimate k1, k2 with f. Defaults
            to None (a pinhole).
        k2 (float): its k2 (with ``k1``). Defaults to 0.
        lens_supersample (int): wide-render pixels per output pixel side for
            the lens. Defaults to 2.
        camera_pipeline (str | None): put the render through a colour camera's
            pipeline before calibrating it: a preset and ``key=value`` overrides
            (:func:`calib.synth.parse_camera`, e.g. ``"default"`` or
            ``"phone,demosaic=vng"``). Defaults to None (the render as it is).
        camera_seed (int): the pipeline's random seed. Defaults to 0.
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
    f_number: float | None = None
    focus_mm: float | None = None
    k1: float | None = None
    k2: float = 0.0
    lens_supersample: int = 2
    camera_pipeline: str | None = None
    camera_seed: int = 0

    def camera(self):
        """The :class:`calib.synth.CameraPipeline` to put the render through (None:
        the render as it is).

        Raises:
            InputError: an unknown preset, parameter or value.
        """
        from ..calib.synth import parse_camera

        return (
            None if self.camera_pipeline is None else parse_camera(self.camera_pipeline)
        )

    def lens(self):
        """The :class:`calib.lensrender.LensModel` to render through (None: a
        pinhole).

        Raises:
            InputError: k2 without k1, or a coefficient out of range.
        """
        from ..calib.core import InputError
        from ..calib.synth import LensModel

        if self.k1 is None:
            if self.k2:
                raise InputError("--k2 needs --k1")
            return None
        return LensModel(self.k1, self.k2, supersample=self.lens_supersample)


# --- scene set-up -------------------------------------------------------------------


def setup_scene(params: VerifyParams, *, reset: bool = True):
    """Start from an empty file (``reset``) with one camera set up as ``params``.

    Returns:
        bpy.types.Scene: the scene.
    """
    import bpy

    from ..calib.core import InputError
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


def render_and_calibrate(
    scene,
    design,
    out_dir: str | Path,
    *,
    render_params=None,
    confidence: float = 0.95,
    isolate: bool = True,
    lens=None,
    camera=None,
    camera_seed: int = 0,
    progress: Progress = _no_progress,
) -> dict:
    """Render ``scene`` from its camera, calibrate the render, compare with the
    camera's true focal length; write render, overlay, design and result JSON.

    The principal point given to the calibrator is the one of the Blender camera
    (lens shift included), from :func:`calib.camera.blender_intrinsics`. This is
    the blocking form of :class:`.verify_job.VerifyJob` (the Render and Verify
    operator's modal form runs the same steps from a timer).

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
        lens (calib.lensrender.LensModel | None): render through this lens and
            estimate its k1, k2 (see :class:`.verify_job.VerifyJob`). Defaults
            to None.
        camera (calib.synth.CameraPipeline | None): put the render through this
            colour camera first (seeded by ``camera_seed``). Defaults to None.
        camera_seed (int): its seed. Defaults to 0.
        progress (Progress): called with (fraction, message).

    Returns:
        dict: the result (also written as ``result.json``): true and recovered
        focal length (px), σ, interval, ``inside``, recovered lens (mm), paths.

    Raises:
        FocalgridError: no camera, no calibrator, or the calibrator failed.
    """
    from .verify_job import VerifyJob

    job = VerifyJob(
        scene,
        design,
        out_dir,
        render_params=render_params,
        confidence=confidence,
        isolate=isolate,
        lens=lens,
        restore_settings=False,
        camera=camera,
        camera_seed=camera_seed,
    )
    return job.run(progress=progress)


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
    from ..calib.pattern import design_pattern
    from . import render as rnd
    from . import scene as rig

    lens = params.lens()  # bad coefficients: an error before anything changes
    camera = params.camera()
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
    optics = rig.set_depth_of_field(sc.camera, design, params.f_number, params.focus_mm)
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
        lens=lens,
        camera=camera,
        camera_seed=params.camera_seed,
        progress=sub,
    )
    result["design_seconds"] = round(t_design, 3)
    result["params"] = {
        k: (str(v) if isinstance(v, Path) else v)
        for k, v in asdict(params).items()
        if (v is not None or k not in ("f_number", "focus_mm", "k1"))
        # (a render without a camera pipeline: the params as they always were)
        and (params.camera_pipeline is not None or not k.startswith("camera_"))
    }
    if optics is not None:
        result["optics"] = optics
    from ..calib.core import json_default

    Path(result["result"]).write_text(
        json.dumps(result, indent=2, default=json_default)
    )
    return result
