"""What the verification study runs: its cameras, sizes, noise conditions and goals.

Pure configuration (no rendering, no calibration): :func:`make_config` gives the
full study or the ``--quick`` smoke test, with overrides.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

#: The goals of the issue.
GOAL_LENS_ERROR_PCT = 0.05
GOAL_COVERAGE = (0.90, 0.98)
GOAL_RMS_OVER_SIGMA = 0.25
GOAL_PREDICTED_STD_RATIO = 0.8843
GOAL_OPENCV_RMS_RATIO = 0.5
GOAL_OPENCV_TIME_RATIO = 0.2

#: The stages, in the order they run.
STAGES = ("lens", "noise", "claim", "beta", "optics", "asmade", "camera")

#: The as-made stage's goal: the measured shift of f within this fraction of the
#: predicted one wherever the prediction is at least ASMADE_MIN_Z σ (issue 23).
GOAL_ASMADE_REL = 0.10
ASMADE_MIN_Z = 5.0

#: The mis-made prints of the as-made stage: (tilt in degrees or None for the
#: design's pose, calib.pattern.PrintError's fields). Scale, skew and bow of the
#: sizes printers make (0.2-0.5 % between the axes, 0.1-0.2° of skew, half a mm of
#: bow), a bow along the slope at 0.5 mm (from 0.75 mm on, the robust solver drops
#: the most curved lines: docs/tolerances.md), and an aligned skew whose effect is
#: of second order (too small to check: it shows the zero).
ASMADE_PRINTS: tuple = (
    (None, {"scale_x": 1.002, "scale_y": 0.998}),
    (None, {"scale_x": 1.002, "scale_y": 0.998, "bed_angle_deg": 90.0}),
    (None, {"skew_deg": 0.2, "bed_angle_deg": 45.0}),
    (None, {"skew_deg": 0.2}),
    (None, {"scale_x": 1.003, "scale_y": 0.998, "skew_deg": 0.1}),
    (None, {"bow_x_mm": 0.5}),
    (None, {"bow_x_mm": -0.5}),
    (None, {"bow_y_mm": 0.5}),
    (35.0, {"scale_x": 1.002, "scale_y": 0.998}),
    (60.0, {"scale_x": 1.002, "scale_y": 0.998}),
    (60.0, {"bow_x_mm": 0.5}),
)
#: Its quick subset (CI).
ASMADE_QUICK: tuple = (
    (None, {"scale_x": 1.002, "scale_y": 0.998}),
    (None, {"skew_deg": 0.2, "bed_angle_deg": 45.0}),
    (None, {"bow_x_mm": 0.5}),
    (60.0, {"scale_x": 1.002, "scale_y": 0.998}),
)


@dataclass(frozen=True)
class CameraSpec:
    """One camera of the lens sweep (a Blender camera and render size).

    Args:
        label (str): the name in the report.
        lens_mm (float): lens focal length (mm).
        resolution (tuple[int, int]): render size (W, H) in pixels.
        sensor_width_mm (float): sensor width (mm). Defaults to 36.
        shift_x (float): lens shift x (fraction of the larger frame side).
            Defaults to 0.
        shift_y (float): lens shift y. Defaults to 0.
    """

    label: str
    lens_mm: float
    resolution: tuple[int, int]
    sensor_width_mm: float = 36.0
    shift_x: float = 0.0
    shift_y: float = 0.0


@dataclass(frozen=True)
class StudyConfig:
    """What the study runs.

    Args:
        out_dir (Path): outputs (report, figures) and ``cache/``.
        quick (bool): the smoke-test sizes.
        stages (tuple[str, ...]): which stages to run.
        cameras (tuple[CameraSpec, ...]): the lens sweep; the first one is the
            camera of the noise, claim and β stages.
        samples (int): Cycles samples per render.
        trials (int): Monte Carlo trials per noise condition.
        claim_trials (int): trials per pattern in the claim stage.
        beta_trials (int): trials per β.
        betas_deg (tuple[float, ...]): the β sweep.
        tilts_deg (tuple[float, ...]): checkerboard tilts of the OpenCV pre-study.
        tilt_trials (int): trials per tilt in the pre-study.
        claim_noise (float): the sensor noise of the claim and β stages.
        render_seeds (int): renders of the noise study's camera, with Cycles seeds
            0, 1, ...; trial k degrades render k mod render_seeds, so that the
            renders' own sampling noise (as large as 1 % sensor noise near the
            strokes) varies between trials as it does between real images.
        lens_seeds (int): Cycles seeds per lens-sweep camera (the table's row is
            seed 0; the others give the coverage of the interval on clean renders,
            where one render's sampling noise is the whole error).
        seed (int): the Monte Carlo seed.
        opencv (bool): run the OpenCV baseline in the noise stage.
        f_numbers (tuple[float, ...]): the optics stage's f-number sweep (depth of
            field on, focused at the design's balanced focus).
        distortions (tuple[tuple[float, float], ...]): its lenses (k1, k2),
            rendered through the lens and estimated.
        optics_trials (int): Monte Carlo trials per optics condition.
        optics_noise (float): their sensor noise (fraction of full scale).
        asmade_prints (tuple): the as-made stage's prints (:data:`ASMADE_PRINTS`).
        camera_trials (int): Monte Carlo trials per condition of the camera
            pipeline stage.
        cache (Path | None): the cache folder. Defaults to ``out_dir / "cache"``.
    """

    out_dir: Path
    quick: bool = False
    stages: tuple[str, ...] = STAGES
    cameras: tuple[CameraSpec, ...] = ()
    samples: int = 64
    trials: int = 100
    claim_trials: int = 200
    beta_trials: int = 100
    betas_deg: tuple[float, ...] = (37.0, 43.0, 49.1066053, 55.0, 61.0)
    tilts_deg: tuple[float, ...] = (35.0, 45.0, 55.0, 65.0)
    tilt_trials: int = 30
    claim_noise: float = 0.02
    render_seeds: int = 10
    lens_seeds: int = 4
    seed: int = 2026
    opencv: bool = True
    f_numbers: tuple[float, ...] = (2.8, 5.6, 11.0, 22.0)
    distortions: tuple[tuple[float, float], ...] = (
        (-0.2, 0.05),
        (-0.1, 0.025),
        (0.1, -0.025),
    )
    optics_trials: int = 40
    optics_noise: float = 0.01
    asmade_prints: tuple = ASMADE_PRINTS
    camera_trials: int = 32
    cache: Path | None = None

    @property
    def cache_dir(self) -> Path:
        """Where renders and Monte Carlo trials are cached (``<out>/cache`` unless
        ``cache`` is given)."""
        return Path(self.cache) if self.cache is not None else self.out_dir / "cache"


def full_cameras() -> tuple[CameraSpec, ...]:
    """The full lens sweep (35 mm first: it is the noise study's camera)."""
    hd = (1920, 1080)
    cams = [CameraSpec(f"{lens:g} mm", lens, hd) for lens in (35, 18, 24, 50, 85, 135)]
    cams += [
        CameraSpec("35 mm, 4:3 (1440×1080)", 35.0, (1440, 1080)),
        CameraSpec("35 mm, portrait (1080×1920)", 35.0, (1080, 1920)),
        CameraSpec("35 mm, shift (0.1, 0.05)", 35.0, hd, shift_x=0.1, shift_y=0.05),
    ]
    return tuple(cams)


def quick_cameras() -> tuple[CameraSpec, ...]:
    """The smoke test's two lenses on a small frame."""
    return (
        CameraSpec("35 mm", 35.0, (640, 360)),
        CameraSpec("85 mm", 85.0, (640, 360)),
    )


def make_config(
    out_dir: str | Path, *, quick: bool = False, **overrides: Any
) -> StudyConfig:
    """The full or quick configuration, with ``overrides``.

    Args:
        out_dir (str | Path): the output folder.
        quick (bool): the smoke test's sizes. Defaults to False.
        **overrides: StudyConfig fields; None values are ignored (the mode's
            default is kept).

    Returns:
        StudyConfig: the configuration.
    """
    if quick:
        cfg = StudyConfig(
            out_dir=Path(out_dir),
            quick=True,
            cameras=quick_cameras(),
            samples=16,
            trials=8,
            claim_trials=8,
            beta_trials=6,
            betas_deg=(40.0, 49.1066053, 58.0),
            tilts_deg=(40.0, 50.0),
            tilt_trials=3,
            render_seeds=2,
            lens_seeds=2,
            f_numbers=(2.8, 22.0),
            distortions=((-0.2, 0.05),),
            optics_trials=4,
            asmade_prints=ASMADE_QUICK,
            camera_trials=3,
        )
    else:
        cfg = StudyConfig(out_dir=Path(out_dir), cameras=full_cameras())
    return replace(cfg, **{k: v for k, v in overrides.items() if v is not None})


def noise_conditions(quick: bool) -> list:
    """The noise study's conditions (:class:`calib.degrade.Degradation`).

    Blur, JPEG and the gradient are deterministic by themselves, so each comes
    with 1 % sensor noise (the trials' randomness); the gradient's direction is
    random per trial.

    Args:
        quick (bool): the smoke test's four conditions instead of eleven.

    Returns:
        list[Degradation]: the conditions, in the report's order.
    """
    from ..calib.synth import Degradation as D

    if quick:
        return [
            D(noise_frac=0.02),
            D(blur_px=1.0, noise_frac=0.01),
            D(jpeg_quality=75, noise_frac=0.01),
            D(gradient_frac=0.3, noise_frac=0.01),
        ]
    return [
        D(noise_frac=0.01),
        D(noise_frac=0.02),
        D(noise_frac=0.03),
        D(noise_frac=0.05),
        D(blur_px=0.5, noise_frac=0.01),
        D(blur_px=1.0, noise_frac=0.01),
        D(blur_px=2.0, noise_frac=0.01),
        D(jpeg_quality=95, noise_frac=0.01),
        D(jpeg_quality=80, noise_frac=0.01),
        D(jpeg_quality=60, noise_frac=0.01),
        D(gradient_frac=0.3, noise_frac=0.01),
    ]
