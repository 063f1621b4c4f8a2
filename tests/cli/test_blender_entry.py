"""``cli/blender_entry.py``, the script a Blender binary runs (``blender -b -P
cli/blender_entry.py -- COMMAND ...``), and the ``--blender`` / ``--use-installed``
routes of ``focalgrid verify`` and ``focalgrid study``.

A stand-in "Blender" runs the entry script with this Python (bpy module), so the
routes are checked without a Blender binary; the commands fail on purpose before
anything is rendered.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ENTRY = ROOT / "cli" / "blender_entry.py"


@pytest.fixture
def fake_blender(tmp_path) -> Path:
    """An executable taking Blender's ``-b -P SCRIPT -- ...`` and running SCRIPT
    with this Python (its arguments as Blender would leave them in sys.argv)."""
    exe = tmp_path / "blender"
    exe.write_text(
        f'#!/bin/sh\necho "blender $*" >&2\nexec "{sys.executable}" "$3" "$@"\n'
    )
    exe.chmod(0o755)
    return exe


def _focalgrid(*argv: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "focalgrid.cli", *argv],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONUTF8": "1", **(env or {})},
    )


def test_script_argv():
    from focalgrid.cli.blender_entry import script_argv

    assert script_argv(["blender", "-b", "-P", "e.py", "--", "study", "--quick"]) == [
        "study",
        "--quick",
    ]
    assert script_argv(["blender", "-b", "--python", "e.py"]) == []
    assert script_argv(["e.py", "theory", "--json"]) == ["theory", "--json"]


def test_study_in_blender_runs_the_entry_script(fake_blender):
    run = _focalgrid("study", "--blender", str(fake_blender), "--stages", "lens,x")
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert lines[0] == f"blender -b -P {ENTRY} -- study --stages lens,x"
    assert lines[-1].startswith("focalgrid study: error: unknown stage(s) ['x']")
    assert "Traceback" not in run.stderr


@pytest.mark.blender
def test_verify_in_blender_runs_the_entry_script(fake_blender, tmp_path):
    out = tmp_path / "v"
    run = _focalgrid(
        "verify", "--blender", str(fake_blender), "--percentage", "0", "--out", str(out)
    )
    assert run.returncode == 2, run.stderr
    first = run.stderr.strip().splitlines()[0]
    assert first.startswith(f"blender -b -P {ENTRY} -- verify --lens 35.0 ")
    assert "--blender" not in first
    assert "focalgrid verify: error: percentage must be in 1..100, got 0" in run.stderr


@pytest.mark.blender
def test_no_package_is_one_line_and_exit_2(tmp_path):
    """A Blender whose Python has no focalgrid and no installed extension."""
    code = textwrap.dedent(
        f"""
        import runpy, sys
        sys.modules["focalgrid"] = None  # `import focalgrid` fails
        sys.argv = ["blender", "-b", "-P", {str(ENTRY)!r}, "--", "theory"]
        runpy.run_path({str(ENTRY)!r}, run_name="__main__")
        """
    )
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp_path / "user")}
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env
    )
    assert run.returncode == 2
    err = run.stderr.strip().splitlines()
    assert err[-1].startswith("focalgrid: error: no focalgrid package in this Python")
    assert "Traceback" not in run.stderr and run.stdout == ""


@pytest.mark.blender
def test_use_installed_without_an_installed_extension(tmp_path):
    run = _focalgrid(
        "verify",
        "--use-installed",
        "--out",
        str(tmp_path / "v"),
        env={"BLENDER_USER_RESOURCES": str(tmp_path / "user")},
    )
    assert run.returncode == 1
    assert run.stderr.strip().splitlines()[-1] == (
        "focalgrid verify: error: no installed bl_ext.*.focalgrid"
    )
    assert not (tmp_path / "v").exists()
