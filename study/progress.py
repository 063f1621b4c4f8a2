"""Progress bars on stderr."""

from __future__ import annotations

import sys


def bar(total: int, desc: str):
    """A tqdm bar of ``total`` steps on stderr, left on screen when done."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, leave=True, dynamic_ncols=True)
