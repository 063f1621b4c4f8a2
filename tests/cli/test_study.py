"""``focalgrid study``'s command line (the study itself runs in tests/study): its
options become the study's configuration, the forwarded command line parses back
to the same options, and bad counts or stages are one line and exit 2 before
anything runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from focalgrid.calib.core.errors import InputError
from focalgrid.cli import build_parser, main
from focalgrid.cli import study as cli_study
from focalgrid.cli.common import BLENDER_ENTRY
from focalgrid.study import STAGES, make_config

FULL = [
    "--quick",
    "--out",
    "o",
    "--stages",
    "lens,claim",
    "--trials",
    "3",
    "--optics-trials",
    "2",
    "--samples",
    "8",
    "--render-seeds",
    "1",
    "--seed",
    "7",
    "--no-opencv",
    "--cache",
    "c",
]


def _args(*argv: str):
    return build_parser().parse_args(["study", *argv])


def test_the_options_become_the_configuration():
    cfg = cli_study.config_from_args(_args(*FULL))
    quick = make_config("o", quick=True)
    assert cfg.quick and cfg.out_dir == Path("o") and cfg.cache == Path("c")
    assert cfg.stages == ("lens", "claim")
    assert (cfg.trials, cfg.optics_trials, cfg.samples) == (3, 2, 8)
    assert (cfg.render_seeds, cfg.seed, cfg.opencv) == (1, 7, False)
    assert cfg.cameras == quick.cameras  # what was not given is the quick mode's


def test_the_defaults():
    cfg = cli_study.config_from_args(_args())
    assert cfg == make_config("renders/verify")
    assert cfg.stages == STAGES
    assert cli_study.config_from_args(_args("--quick")).out_dir == Path(
        "renders/verify/quick"
    )


def test_the_forwarded_command_line_parses_back():
    args = _args(*FULL)
    again = _args(*cli_study.script_argv(args))
    assert vars(again) == vars(args)
    cmd = cli_study.command(_args(*FULL, "--blender", "/opt/blender"))
    assert cmd[:5] == ["/opt/blender", "-b", "-P", str(BLENDER_ENTRY), "--"]
    assert vars(_args(*cmd[6:])) == vars(args) and cmd[5] == "study"


def test_an_unknown_stage():
    with pytest.raises(InputError, match=r"unknown stage\(s\) \['x'\]"):
        cli_study.config_from_args(_args("--stages", "lens,x"))


@pytest.mark.parametrize(
    "option", ["--trials", "--optics-trials", "--samples", "--render-seeds"]
)
def test_counts_below_one_are_refused_before_anything_runs(option, capsys, tmp_path):
    out = tmp_path / "out"
    assert main(["study", option, "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"{option} must be at least 1, got 0" in err
    assert len(err.splitlines()) == 1 and not out.exists()
    # also on the way to a Blender binary: nothing is started
    with pytest.raises(InputError, match="at least 1"):
        cli_study.command(_args(option, "0", "--blender", "/nonexistent/blender"))
