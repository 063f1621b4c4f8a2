"""study/progress.py: a progress bar on stderr (stdout stays the command's
output), counting to its total and left on screen when done."""

from __future__ import annotations

from focalgrid.study.progress import bar


def test_the_bar_counts_on_stderr(capsys):
    with bar(4, "renders") as b:
        for _ in range(4):
            b.update(1)
        assert b.n == b.total == 4
    out, err = capsys.readouterr()
    assert out == ""
    final = err.replace("\r", "\n").strip().splitlines()[-1]
    assert final.startswith("renders") and "4/4" in final and "100%" in final
    assert b.leave
