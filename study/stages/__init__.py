"""The study's stages: each takes the configuration and a renderer and returns a
typed result whose ``to_dict()`` is its section of ``report.json``."""

from .asmade import AsmadeResult, stage_asmade
from .beta import BetaResult, stage_beta
from .camera import CameraResult, stage_camera
from .claim import ClaimResult, stage_claim
from .lens_sweep import LensResult, stage_lens
from .noise import NoiseResult, stage_noise
from .optics import OpticsResult, stage_optics

__all__ = [
    "AsmadeResult",
    "BetaResult",
    "CameraResult",
    "ClaimResult",
    "LensResult",
    "NoiseResult",
    "OpticsResult",
    "stage_asmade",
    "stage_beta",
    "stage_camera",
    "stage_claim",
    "stage_lens",
    "stage_noise",
    "stage_optics",
]
