"""Synthetic views of the optimal grid through a camera with lens shift, the plate
rolled differently in each (the principal point tests of several views)."""

from __future__ import annotations

import numpy as np

from focalgrid.calib.camera.model import Camera, blender_intrinsics
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy


def shifted_renders(rolls, *, seed: int) -> tuple[Camera, list[np.ndarray]]:
    """The camera (35 mm on 36 mm, 640x480, shift (0.05, -0.03)) and one image per
    roll (degrees), view k drawn with seed ``seed + k``; the design is made for the
    centred camera, as a user who does not know the shift would."""
    cam = blender_intrinsics(35.0, 36.0, 640, 480, shift_x=0.05, shift_y=-0.03).camera()
    design = design_pattern(
        DesignParams(camera=Camera(cam.focal_length_px, 640, 480), stroke_width_px=3.0)
    )
    images = [
        sy.render_design(
            design,
            roll_deg=roll,
            camera=cam,
            noise=0.02,
            blur_px=0.5,
            rng=np.random.default_rng(seed + k),
        ).image
        for k, roll in enumerate(rolls)
    ]
    return cam, images
