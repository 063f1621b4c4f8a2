"""focalgrid.calib: the paper's maths and the calibrator, pure numpy/OpenCV (no bpy).

Public entry points (imported lazily, so ``import focalgrid.calib`` stays light):

- :func:`calibrate` / :class:`CalibrationOptions` / :class:`Calibration` — focal
  length with a confidence interval from one image of the pattern
  (``calib.pipeline``; its stages: ``calib.detection``, ``calib.solver``,
  ``calib.budget``).
- :class:`PhotoSetup` / :func:`calibrate_photo` — a photo's distortion and
  principal-point set-up, resolved into the options (``calib.photo``).
- :func:`design_pattern` / :class:`DesignParams` / :class:`Design` — the optimal
  pattern for a camera (``calib.design``).
- :class:`Camera`, :func:`blender_intrinsics` — intrinsics (``calib.camera``).
- :mod:`theory` — eqs. 31-59 (Theorems 1 and 2).
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "calibrate": ".pipeline",
    "Calibration": ".pipeline",
    "CalibrationOptions": ".pipeline",
    "Target": ".pipeline",
    "PhotoSetup": ".photo",
    "calibrate_photo": ".photo",
    "design_pattern": ".design",
    "DesignParams": ".design",
    "Design": ".design",
    "Camera": ".camera",
    "blender_intrinsics": ".camera",
    "FocalgridError": ".errors",
    "InputError": ".errors",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        module = importlib.import_module(_EXPORTS[name], __name__)
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
