"""``blender -c focalgrid ...``: the extension root's register() registers the
command line with bpy.utils.register_cli_command (Blender 4.2+), and its handler is
``focalgrid.cli.main``: the same output and exit status. The bpy module has no
``-c``, so the callback Blender would call is recorded and called here; the
installed zip's command is driven by
tests/scripts/test_check_extension_install.py (slow).
"""

from __future__ import annotations

import contextlib
import io

import pytest

pytestmark = pytest.mark.blender


@pytest.fixture
def registered(monkeypatch):
    """The extension root registered (add-on and CLI command); the recorded
    ``{id: callback}``."""
    import bpy

    import focalgrid

    commands = {}
    real = bpy.utils.register_cli_command

    def recording(cmd_id, execute):
        commands[cmd_id] = execute
        return real(cmd_id, execute)

    monkeypatch.setattr(bpy.utils, "register_cli_command", recording)
    focalgrid.register()
    try:
        yield commands
    finally:
        focalgrid.unregister()
    assert focalgrid._cli_handle is None


def _run(fn, argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = fn(argv)
    return rc, buf.getvalue()


def test_registers_one_command_named_focalgrid(registered):
    import focalgrid

    assert list(registered) == [focalgrid.CLI_COMMAND] == ["focalgrid"]
    assert registered["focalgrid"] is focalgrid.cli_command


def test_same_output_and_exit_status_as_focalgrid(registered, tmp_path):
    from focalgrid.cli import main

    run = registered["focalgrid"]
    rc, text = _run(run, ["--help"])
    assert rc == 0 and text.startswith("usage: focalgrid")
    # a user error: exit 2, as `focalgrid` gives
    missing = str(tmp_path / "missing.png")
    assert _run(run, ["calibrate", missing])[0] == 2 == main(["calibrate", missing])
    assert _run(run, ["no-such-command"])[0] == 2
    # the same text for the same command
    assert _run(run, ["theory"]) == _run(main, ["theory"])
