"""``focalgrid verify --k1 --k2 --lens-supersample``: parsed onto VerifyParams,
and bad coefficients are a one-line error (exit 2) before anything is rendered
or written."""

from __future__ import annotations

import argparse

import pytest


def _args(*argv):
    from focalgrid.cli import verify as cmd

    p = argparse.ArgumentParser()
    cmd.add_arguments(p)
    return p.parse_args(list(argv))


def test_flags_map_onto_the_lens():
    from focalgrid.cli.verify import params_from_args

    params = params_from_args(_args("--k1", "-0.2", "--k2", "0.05"))
    lens = params.lens()
    assert (lens.k1, lens.k2, lens.supersample) == (-0.2, 0.05, 2)
    assert params_from_args(_args()).lens() is None  # a pinhole by default
    three = params_from_args(_args("--k1", "0.1", "--lens-supersample", "3"))
    assert three.lens().supersample == 3
    with pytest.raises(SystemExit):
        _args("--k1", "0.1", "--lens-supersample", "5")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--k2", "0.1"], "--k2 needs --k1"),
        (["--k1", "2"], "k1 must be a number in [-1, 1]"),
        (["--k1", "nan"], "argument --k1: needs a finite number"),  # (the parser)
    ],
)
def test_bad_lens_is_a_user_error_and_writes_nothing(tmp_path, capsys, argv, message):
    from focalgrid.cli import main

    out = tmp_path / "out"
    assert main(["verify", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()
