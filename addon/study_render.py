"""The verification study's renderer in Blender (:class:`study.Renderer`).

The only part of the study that needs ``bpy``: it builds the scenes from the
add-on's own pieces (:func:`addon.verify.setup_scene`,
:func:`addon.verify.run_verification`, :func:`addon.scene.build_rig`,
:func:`addon.checkerboard.build_checkerboard`, :func:`addon.render.render_to_file`)
and renders them; the study (``focalgrid.study``) decides what to render, caches
the results and measures them::

    from focalgrid.study import make_config, run_study
    from focalgrid.addon.study_render import BlenderRenderer

    run_study(make_config("renders/verify/quick", quick=True),
              renderer=BlenderRenderer())
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

from ..study.checkerboard import CheckerboardParams
from ..study.config import CameraSpec
from .verify import VerifyParams


@contextlib.contextmanager
def quiet_stdout(enabled: bool = True):
    """Silence Blender's render log (C-level stdout) meanwhile."""
    if not enabled:
        yield
        return
    sys.stdout.flush()
    fd = sys.stdout.fileno()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


def verify_params(
    cam: CameraSpec, out_dir: Path, *, samples: int, seed: int = 0
) -> VerifyParams:
    """The :class:`addon.verify.VerifyParams` of a study camera.

    Args:
        cam (CameraSpec): the camera.
        out_dir (Path): the output folder.
        samples (int): Cycles samples.
        seed (int): Cycles seed. Defaults to 0.
    """
    return VerifyParams(
        lens_mm=cam.lens_mm,
        sensor_width_mm=cam.sensor_width_mm,
        resolution=tuple(cam.resolution),
        shift_x=cam.shift_x,
        shift_y=cam.shift_y,
        samples=samples,
        out_dir=out_dir,
        seed=seed,
    )


class BlenderRenderer:
    """Renders the study's scenes with Cycles (bpy), one fresh file per render."""

    def version(self) -> str | None:
        """Blender's version string."""
        try:
            import bpy
        except ImportError:  # pragma: no cover
            return None
        return bpy.app.version_string

    def verify_camera(self, cam: CameraSpec, out_dir: Path, *, samples: int) -> dict:
        """:func:`addon.verify.run_verification` for one camera (its render log
        silenced)."""
        from .verify import run_verification

        with quiet_stdout():
            return run_verification(verify_params(cam, out_dir, samples=samples))

    def verify_optics(
        self,
        cam: CameraSpec,
        out_dir: Path,
        *,
        samples: int,
        f_number: float | None,
        k1: float | None,
        k2: float,
    ) -> dict:
        """:func:`addon.verify.run_verification` through a real lens (see
        :meth:`study.Renderer.verify_optics`; the focus is the design's balanced
        one)."""
        from .verify import run_verification

        params = replace(
            verify_params(cam, out_dir, samples=samples),
            f_number=f_number,
            k1=k1,
            k2=k2 if k1 is not None else 0.0,
        )
        with quiet_stdout():
            return run_verification(params)

    def render_grid(
        self,
        cam: CameraSpec,
        out_dir: Path,
        *,
        samples: int,
        seed: int,
        alpha_deg: float | None,
        beta_deg: float | None,
        lines_per_family: int | None,
        distance_mm: float | None,
        tilt_deg: float | None,
        print_error: dict | None = None,
    ) -> dict:
        """The focalgrid rig for one camera and pattern (see
        :meth:`study.Renderer.render_grid`), of a mis-made print with
        ``print_error``."""
        from ..calib.pattern import PrintError, design_pattern, pose_matrix
        from . import render as rnd
        from . import scene as rig
        from .verify import setup_scene

        sc = setup_scene(verify_params(cam, out_dir, samples=samples, seed=seed))
        design = design_pattern(
            rig.design_params_for_scene(
                sc,
                alpha_deg=alpha_deg,
                beta_deg=beta_deg,
                lines_per_family=lines_per_family,
                distance_mm=distance_mm,
            )
        )
        if tilt_deg is not None:
            design = replace(
                design,
                beta_deg=float(tilt_deg),
                T_cam_plate=pose_matrix(math.radians(tilt_deg), design.distance_mm),
            )  # T_world_plate kept: the camera moves around the plate
        error = None if print_error is None else PrintError.from_dict(print_error)
        rig.build_rig(sc, design, light_box=tilt_deg is None, print_error=error)
        truth = rig.scene_intrinsics(sc).camera()
        rnd.configure_render(sc, rnd.RenderParams(samples=samples, seed=seed))
        t0 = time.perf_counter()
        with quiet_stdout():
            path = rnd.render_to_file(sc, out_dir / "render.png")
        return {
            "render": str(path),
            "design": str(design.save(out_dir / "design.json")),
            "f_true": truth.focal_length_px,
            "principal_point": list(truth.principal_point_px),
            "resolution": [truth.width_px, truth.height_px],
            "alpha_deg": design.alpha_deg,
            "beta_deg": design.beta_deg,
            "lines_per_family": design.lines_per_family,
            "distance_mm": design.distance_mm,
            "plate_mm": [design.plate.width_mm, design.plate.length_mm],
            **({} if error is None else {"print_error": error.to_dict()}),
            "render_seconds": round(time.perf_counter() - t0, 2),
        }

    def render_checkerboard(
        self, cam: CameraSpec, out_dir: Path, *, samples: int, board: CheckerboardParams
    ) -> dict:
        """The OpenCV baseline's checkerboard (see
        :meth:`study.Renderer.render_checkerboard`)."""
        from . import render as rnd
        from . import scene as rig
        from .checkerboard import build_checkerboard
        from .verify import setup_scene

        sc = setup_scene(verify_params(cam, out_dir, samples=samples))
        truth = rig.scene_intrinsics(sc).camera()
        geo = build_checkerboard(sc, truth, board)
        rnd.configure_render(sc, rnd.RenderParams(samples=samples))
        t0 = time.perf_counter()
        with quiet_stdout():
            path = rnd.render_to_file(sc, out_dir / "render.png")
        return {
            "render": str(path),
            "f_true": truth.focal_length_px,
            "principal_point": list(truth.principal_point_px),
            "square_mm": geo.square_mm,
            "distance_mm": geo.distance_mm,
            "board": board.to_dict(),
            "render_seconds": round(time.perf_counter() - t0, 2),
        }
