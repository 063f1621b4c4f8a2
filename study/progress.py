"""Progress bars on stderr."""

from __future__ import annotations

import sys


def bar(total: int, desc: str):
    """A tqdm bar of ``total`` steps on stderr, left on screen when done; shown
    only when stderr is a terminal, or when ``FOCALGRID_PROGRESS=1`` (the
    command line's ``--progress``)."""
    import os

    from tqdm import tqdm

    forced = os.environ.get("FOCALGRID_PROGRESS") == "1"
    return tqdm(
        total=total,
        desc=desc,
        file=sys.stderr,
        leave=True,
        dynamic_ncols=True,
        disable=False if forced else None,  # None: off unless a terminal
    )
