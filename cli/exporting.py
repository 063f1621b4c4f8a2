"""``--export FORMAT=PATH`` (repeatable), shared by ``focalgrid calibrate`` and
``focalgrid lens``: the camera written in the formats of
:mod:`focalgrid.calib.camera.writers`.

Every value is checked before the work starts (format, folder, writability), and
all files are written together after it, so a bad value writes nothing.
"""

from __future__ import annotations

import argparse

#: The formats (kept here so that building the parser imports no numpy or OpenCV;
#: ``tests/cli/test_exporting.py`` checks it equals ``calib.camera.writers.FORMATS``).
FORMATS = ("opencv", "ros", "colmap", "kalibr", "json", "blender")


def add_export_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--export FORMAT=PATH`` (repeatable)."""
    parser.add_argument(
        "--export",
        action="append",
        default=None,
        metavar="FORMAT=PATH",
        help="also write the camera (K, distortion, image size, f's sigma and "
        f"interval) as FORMAT, one of {', '.join(FORMATS)} (opencv: FileStorage "
        "YAML; ros: camera_info YAML; colmap: cameras.txt; kalibr: camchain YAML; "
        "json: focalgrid.camera/1 with the covariance; blender: the camera "
        "settings the extension imports); repeatable; read back by --camera-file",
    )


def check_exports(args: argparse.Namespace) -> list:
    """The ``--export`` values parsed and checked (nothing written yet).

    Raises:
        InputError: an unknown format, a missing or unwritable folder, or a path
            given twice.
    """
    values = getattr(args, "export", None)
    if not values:
        return []
    from ..calib.camera import check_exports as check

    return check(values)


def write_exports(model, exports: list) -> list[str]:
    """Write ``model`` to every export; the lines to report.

    Raises:
        InputError: a format cannot hold this camera, or a file cannot be
            written (then none is).
    """
    if not exports:
        return []
    from ..calib.camera import write_exports as write

    write(model, exports)
    return [f"exported       {e.format}: {e.path}" for e in exports]
