"""Read a binary STL independently of the exporter (tests of cad/; importable from
every test: pytest's pythonpath has tests/)."""

from __future__ import annotations

import numpy as np


def stl_triangles(path) -> np.ndarray:
    """The triangles (n, 3, 3) of a binary STL (mm, float)."""
    data = path.read_bytes()
    n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    assert len(data) == 84 + n * rec.itemsize, "not a binary STL"
    return np.frombuffer(data, dtype=rec, count=n, offset=84)["v"].astype(float)
