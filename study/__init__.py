"""The verification study without Blender: configuration, cache, Monte Carlo
trials, statistics, figures and the report. Rendering is injected
(:class:`Renderer`; the Blender one is ``addon.study_render.BlenderRenderer``).

Imports only ``calib/``, numpy, OpenCV, matplotlib, scipy, tqdm and the standard
library; never ``bpy``, ``addon/`` or the command line.
"""

from .config import STAGES, CameraSpec, StudyConfig, make_config
from .renderer import Renderer
from .run import run_study

__all__ = [
    "STAGES",
    "CameraSpec",
    "Renderer",
    "StudyConfig",
    "make_config",
    "run_study",
]
