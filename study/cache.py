"""The study's cache and provenance: configuration keys, the calibrator's
fingerprint, the git commit, the machine, and when cached trials were run.

Renders are cached under ``<cache>/<config_key(spec)>/`` and each Monte Carlo
condition's trials in ``<cache>/mc-<config_key(spec)>.json``; bump
:data:`CACHE_VERSION` to invalidate them all.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

from ..calib.core import write_json_atomic

#: Bump to invalidate every cached render and Monte Carlo result.
CACHE_VERSION = 1

#: The package root (the folder holding ``calib/``).
ROOT = Path(__file__).resolve().parents[1]

#: Modules of ``calib/`` (paths below it) that are not the calibrator:
#: degradations, figures, the photo set-up, the overlay drawing, the
#: synthetic-data generators of tests and benchmarks, the camera-file readers and
#: the multi-view lens calibration (not used by the study).
FINGERPRINT_EXCLUDED = (
    "synth/degrade.py",
    "pattern/plots.py",
    "photo.py",
    "overlay.py",
    "synth/synthetic.py",
    "camera/readers.py",
    "checkerboard/lens_calibration.py",
)

#: Provenance (``made``) of the Monte Carlo results taken from the cache by
#: :func:`study.trials.run_trials`, collected per stage by :func:`study.run_study`.
CACHED_TRIALS: list[dict] = []


def config_key(spec: dict) -> str:
    """A short hash of a JSON-able configuration.

    Args:
        spec (dict): the configuration (keys sorted; non-JSON values by ``str``).

    Returns:
        str: 16 hex digits, :data:`CACHE_VERSION` included.
    """
    text = json.dumps({"v": CACHE_VERSION, **spec}, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def fingerprint_sources(root: Path) -> str:
    """A hash of the ``*.py`` files in ``root`` and every folder below it, but
    :data:`FINGERPRINT_EXCLUDED` (paths relative to ``root``).

    Args:
        root (Path): the folder (``calib/``).

    Returns:
        str: 12 hex digits.
    """
    h = hashlib.sha1()
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root).as_posix()
        if rel not in FINGERPRINT_EXCLUDED and "__pycache__" not in p.parts:
            h.update(rel.encode() + p.read_bytes())
    return h.hexdigest()[:12]


@functools.cache
def calibrator_fingerprint() -> str:
    """A hash of the calibrator's source (the modules of ``calib/`` but
    :data:`FINGERPRINT_EXCLUDED`), part of the key of cached calibrations: a
    changed calibrator recalibrates, a changed renderer does not re-render (bump
    :data:`CACHE_VERSION` for that).

    Computed once per process (first called when the calibrator is imported), so
    that it describes the code this process runs even if the files change later.
    """
    return fingerprint_sources(ROOT / "calib")


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` to ``path`` atomically (indent 2, no trailing newline)."""
    write_json_atomic(path, data, indent=2, trailing_newline=False)


def git_commit() -> str | None:
    """The checkout's short commit, marked when ``calib/`` has uncommitted
    changes (None outside a git checkout)."""
    import subprocess

    try:
        commit = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(ROOT), "status", "--porcelain", "--", "calib"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "", ""
    if commit and dirty:
        commit += " (calib/ with uncommitted changes)"
    return commit or None


def utc_now() -> str:
    """The time now, UTC, as ``YYYY-mm-dd HH:MM:SS``."""
    return time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())


def machine_info(*, blender: str | None) -> dict:
    """Where and with what the study ran.

    Args:
        blender (str | None): the renderer's Blender version.

    Returns:
        dict: date, commit, calibrator fingerprint, host, CPU, versions.
    """
    import cv2
    import numpy as np

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        n_cpu = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        n_cpu = os.cpu_count()
    return {
        "date_utc": utc_now(),
        "git_commit": git_commit(),
        "calibrator_fingerprint": calibrator_fingerprint(),
        "host": platform.node(),
        "cpu": cpu,
        "cpus_available": n_cpu,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "blender": blender,
        "opencv": cv2.__version__,
        "numpy": np.__version__,
    }


def stage_run(machine: dict, seconds: float | None) -> dict:
    """A stage's provenance (``stage_runs`` entry) from a machine record."""
    return {
        "date_utc": machine.get("date_utc"),
        "git_commit": machine.get("git_commit"),
        "calibrator_fingerprint": machine.get("calibrator_fingerprint"),
        "seconds": seconds,
    }


def cache_provenance(entries: list[dict]) -> dict | None:
    """When and at which commits the cached trials of a stage were run.

    Args:
        entries (list[dict]): the ``made`` records of the cached conditions.

    Returns:
        dict | None: ``conditions``, ``first_utc``, ``last_utc``, ``commits``,
        ``seconds`` and ``unknown`` (records without a date); None if empty.
    """
    if not entries:
        return None
    dates = sorted(e["date_utc"] for e in entries if e.get("date_utc"))
    return {
        "conditions": len(entries),
        "first_utc": dates[0] if dates else None,
        "last_utc": dates[-1] if dates else None,
        "commits": sorted({e["git_commit"] for e in entries if e.get("git_commit")}),
        "seconds": round(sum(e.get("seconds") or 0 for e in entries), 1),
        "unknown": sum(1 for e in entries if not e.get("date_utc")),
    }
