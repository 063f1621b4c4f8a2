"""focalgrid.calib: the paper's maths and the calibrator, pure numpy/OpenCV (no bpy).

The public API (imported lazily, so that ``import focalgrid.calib`` stays light)::

    from focalgrid.calib import calibrate, CalibrationOptions

    cal = calibrate("photo.png", CalibrationOptions(angle_deg=66.42))
    print(cal.focal_length_px, cal.ci95_px)

- :func:`calibrate` — focal length with a confidence interval from one image of
  the pattern or a checkerboard (:mod:`.pipeline`);
- :class:`CalibrationOptions` — its settings, one options object per stage:
  :class:`DetectionOptions`, :class:`LensOptions`, :class:`FocalOptions`,
  :class:`PatternOptions` (the pattern as made: exact by default, the reference
  square's readings, or a process's default tolerance) (:mod:`.options`);
  :class:`Target` says what the image shows;
- :class:`Calibration` — the result: f, sigma and its parts, the interval, the
  vanishing points and lines, ``to_dict()`` for JSON (:mod:`.result`);
- :class:`PhotoSetup`, :func:`photo_options`, :func:`calibrate_photo` and
  :class:`PhotoCalibration` — a photo's distortion, principal point and camera
  file resolved into the options (:mod:`.photo`);
- the errors a caller should catch: :class:`FocalgridError` (the base),
  :class:`InputError` (bad input: an unreadable image, a bad option),
  :class:`PatternNotFoundError` (no pattern in the image) and
  :class:`NotObservableError` (f is not determined by this view).

The rooms below hold the rest, each behind its own door (``__init__``): ``core``
(errors, file and image I/O), ``camera`` (the camera model, distortion, camera
files), ``grid`` (line detection and fitting), ``checkerboard``, ``estimate``
(the paper's estimators), ``pattern`` (the design and its optics) and ``synth``
(synthetic images). See ``docs/architecture.md``.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "calibrate": ".pipeline",
    "Calibration": ".result",
    "CalibrationOptions": ".options",
    "DetectionOptions": ".options",
    "FocalOptions": ".options",
    "LensOptions": ".options",
    "PatternOptions": ".options",
    "Target": ".options",
    "PhotoSetup": ".photo",
    "PhotoCalibration": ".photo",
    "calibrate_photo": ".photo",
    "photo_options": ".photo",
    "FocalgridError": ".core",
    "InputError": ".core",
    "NotObservableError": ".core",
    "PatternNotFoundError": ".core",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        module = importlib.import_module(_EXPORTS[name], __name__)
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
