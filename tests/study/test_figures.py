"""study/figures.py: which figures a report gets."""

from __future__ import annotations

import json
from pathlib import Path

from focalgrid.study.figures import write_figures

DATA = Path(__file__).with_name("data")


def test_every_figure_of_the_quick_report(tmp_path):
    report = json.loads((DATA / "quick_report.json").read_text())
    names = write_figures(report, tmp_path)
    assert names == report["figures"]  # as the study named them before
    assert names == [
        "fig_lens_error.png",
        "fig_coverage.png",
        "fig_opencv.png",
        "fig_beta.png",
    ]
    for n in names:
        assert (tmp_path / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (tmp_path / n).stat().st_size > 1000


def test_figures_only_for_the_sections_present(tmp_path):
    report = json.loads((DATA / "quick_report.json").read_text())
    for c in report["noise"]["conditions"]:
        c.pop("opencv")
    del report["beta"], report["lens"]
    assert write_figures(report, tmp_path) == ["fig_coverage.png"]
    assert write_figures({}, tmp_path) == []
