"""What the study needs from a renderer: a :class:`Renderer` is passed to
:func:`study.run_study`.

The study's own code never renders: it decides what to render, caches it and
measures it. The Blender implementation is ``addon.study_render.BlenderRenderer``
(the only code that needs ``bpy``); tests can pass a fake.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

from .checkerboard import CheckerboardParams
from .config import CameraSpec


class Renderer(Protocol):
    """Renders the study's scenes into folders (no caching: the study caches)."""

    def version(self) -> str | None:
        """The renderer's version (the report's ``machine.blender``)."""
        ...

    def verify_camera(self, cam: CameraSpec, out_dir: Path, *, samples: int) -> dict:
        """The whole ``focalgrid verify`` pipeline for one camera: the optimal
        design, its render and calibration (``addon.verify.run_verification``).

        Args:
            cam (CameraSpec): the camera.
            out_dir (Path): the folder of render, overlay, design and
                ``result.json``.
            samples (int): Cycles samples.

        Returns:
            dict: the verification result (``render``, ``true_focal_length_px``,
            ``principal_point_px``, ``alpha_deg``, ``lines_per_family``, and once
            calibrated ``focal_length_px``, ``std_px``, ``ci95_px``, ``inside``).

        Raises:
            FocalgridError: the calibrator is missing or failed (``result.json``
                may still hold the render).
        """
        ...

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
        """``focalgrid verify``'s pipeline through a real lens: depth of field at
        ``f_number`` (None: pinhole-sharp), focused at the design's balanced
        focus, and radial distortion (k1, k2; None: none) rendered through the
        lens and estimated by the calibrator.

        Returns:
            dict: the verification result (as :meth:`verify_camera`; with
            ``optics`` for depth of field and ``lens_distortion`` for k1, k2).
        """
        ...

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
        """Render the focalgrid rig designed for (α, β, N, distance) (None: the
        design's defaults); with ``tilt_deg`` that pattern is turned about its tilt
        axis to ``tilt_deg`` and the light box is left out. With ``print_error``
        (``calib.pattern.PrintError.to_dict()``; the study passes it only when it
        renders a mis-made print) the strokes are those of that print: moved by
        ``calib.pattern.print_points``, the plate bowed with them.

        Returns:
            dict: ``render`` (path of ``out_dir/render.png``), ``design`` (path of
            ``out_dir/design.json``), ``f_true`` (px), ``principal_point`` (px),
            ``resolution``, ``alpha_deg``, ``beta_deg``, ``lines_per_family``,
            ``distance_mm``, ``plate_mm`` (width, length), ``render_seconds``.
        """
        ...

    def render_checkerboard(
        self, cam: CameraSpec, out_dir: Path, *, samples: int, board: CheckerboardParams
    ) -> dict:
        """Render the OpenCV baseline's checkerboard filling the frame.

        Returns:
            dict: ``render``, ``f_true``, ``principal_point``, ``square_mm``,
            ``distance_mm``, ``board`` (``board.to_dict()``), ``render_seconds``.
        """
        ...
