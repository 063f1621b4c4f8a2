"""cli.common: the allocator policy of a command-line run."""

from __future__ import annotations

import platform

import pytest

from focalgrid import cli
from focalgrid.cli import common


@pytest.mark.skipif(
    platform.system() != "Linux" or platform.libc_ver()[0] != "glibc",
    reason="mallopt is glibc's",
)
def test_keep_freed_memory_is_set_on_glibc():
    assert common.keep_freed_memory() is True


def test_keep_freed_memory_changes_nothing_off_glibc(monkeypatch):
    monkeypatch.setattr(platform, "system", lambda: "Windows")
    assert common.keep_freed_memory() is False
    monkeypatch.setattr(platform, "system", lambda: "Linux")
    monkeypatch.setattr(platform, "libc_ver", lambda *a, **k: ("musl", "1.2"))
    assert common.keep_freed_memory() is False


def test_every_command_line_run_sets_it(monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(common, "keep_freed_memory", lambda: calls.append(1) or True)
    assert cli.main(["theory"]) == 0
    capsys.readouterr()
    assert calls == [1]
