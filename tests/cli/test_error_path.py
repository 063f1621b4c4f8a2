"""cli.common's error path (issue 25): one line and status 2 for what a user or
the machine causes, a traceback for a bug, progress only on a terminal or with
--progress and never a half-drawn bar before the error line, notes after a
success only."""

from __future__ import annotations

import argparse
import io
import sys

import pytest

from focalgrid import cli
from focalgrid.calib.core import InputError
from focalgrid.cli import common


def _args(run, **kw) -> argparse.Namespace:
    return argparse.Namespace(command="theory", _run=run, **kw)


def test_a_bug_keeps_its_traceback():
    def buggy(args):
        return 1 / 0

    with pytest.raises(ZeroDivisionError):
        common.run_command(_args(buggy))


def test_a_user_error_is_one_line(capsys):
    def bad(args):
        raise InputError("the thing\nis wrong")

    assert common.run_command(_args(bad)) == 2
    assert capsys.readouterr().err == "focalgrid theory: error: the thing is wrong\n"


def test_an_os_error_is_one_line_and_memory_too(capsys):
    def full(args):
        raise OSError(28, "No space left on device", "/x/y.json")

    def huge(args):
        raise MemoryError

    assert common.run_command(_args(full)) == 2
    err = capsys.readouterr().err
    assert err.startswith("focalgrid theory: error: /x/y.json: No space left")
    assert err.count("\n") == 1
    assert common.run_command(_args(huge)) == 2
    assert "out of memory" in capsys.readouterr().err


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_only_on_a_terminal_or_when_asked(monkeypatch, capsys):
    assert not common.Progress(argparse.Namespace()).on  # (capsys: not a tty)
    assert common.Progress(argparse.Namespace(progress=True)).on
    assert not common.Progress(argparse.Namespace(progress=True, quiet=True)).on
    monkeypatch.setattr(sys, "stderr", _Tty())
    assert common.Progress(argparse.Namespace()).on
    assert not common.Progress(argparse.Namespace(quiet=True)).on


def test_an_error_after_a_bar_starts_its_own_line(monkeypatch):
    tty = _Tty()
    monkeypatch.setattr(sys, "stderr", tty)

    def fails_mid_bar(args):
        bar = common.Progress(args)
        bar.bar("[3/9] photo3.png")
        raise InputError("photo4.png is empty")

    assert common.run_command(_args(fails_mid_bar)) == 2
    # on a terminal the bar is erased, then the one line
    assert tty.getvalue() == (
        "\r[3/9] photo3.png\r\x1b[Kfocalgrid theory: error: photo4.png is empty\n"
    )
    piped = io.StringIO()
    monkeypatch.setattr(sys, "stderr", piped)
    assert common.run_command(_args(fails_mid_bar, progress=True)) == 2
    # off a terminal (--progress) the bar's line is ended
    assert piped.getvalue().splitlines()[-1] == (
        "focalgrid theory: error: photo4.png is empty"
    )


def test_notes_follow_a_success_and_an_error_drops_them(capsys):
    def noted(args):
        common.note("--stream does not apply")
        return 0

    def noted_then_fails(args):
        common.note("--stream does not apply")
        raise InputError("no frames")

    assert common.run_command(_args(noted)) == 0
    assert (
        capsys.readouterr().err == "focalgrid theory: note: --stream does not apply\n"
    )
    assert common.run_command(_args(noted_then_fails)) == 2
    assert capsys.readouterr().err == "focalgrid theory: error: no frames\n"


def test_help_is_not_an_error(capsys):
    assert cli.main(["design", "--help"]) == 0
    assert "usage: focalgrid design" in capsys.readouterr().out


def test_argparse_errors_are_one_line_without_the_usage(capsys):
    assert cli.main(["design", "--resolution", "0x0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "usage" not in err
    assert err.startswith("focalgrid design: error: argument --resolution")
