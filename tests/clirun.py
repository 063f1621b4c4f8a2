"""Run the ``focalgrid`` command line in a subprocess, as a user would."""

from __future__ import annotations

import subprocess
import sys


def run_cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """``python -m focalgrid.cli ARGS`` with this interpreter; output captured."""
    return subprocess.run(
        [sys.executable, "-m", "focalgrid.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
