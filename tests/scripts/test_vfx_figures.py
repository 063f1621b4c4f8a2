"""scripts/vfx_figures.py (docs/vfx.md's figures) under the bpy module: it runs
headless, writes its five PNGs, and the dots it draws come back from Blender's
undistortion within the clip tests' 0.1 px."""

from __future__ import annotations

import re

import cv2
import pytest

pytestmark = pytest.mark.blender

FIGURES = ("plate", "undistorted_dots", "principal_point", "node_tree", "division_fit")


def test_the_figures(tmp_path, capsys):
    import vfx_figures

    assert vfx_figures.main(["--out", str(tmp_path)]) == 0
    for name in FIGURES:
        img = cv2.imread(str(tmp_path / f"{name}.png"))
        assert img is not None and min(img.shape[:2]) > 200, name
    out = capsys.readouterr().out
    m = re.search(r"undistorted dots: .* max ([0-9.]+) px, .* (\d+)/(\d+) dots", out)
    assert m, out
    assert float(m.group(1)) < 0.1 and m.group(2) == m.group(3)
