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
        (["--k1", "nan"], "k1 must be a number in [-1, 1]"),
    ],
)
def test_bad_lens_is_a_user_error_and_writes_nothing(tmp_path, capsys, argv, message):
    from focalgrid.cli import main

    out = tmp_path / "out"
    assert main(["verify", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()


def test_format_result_shows_the_lens():
    from focalgrid.cli.verify import format_result

    r = {
        "lens_mm": 35.0, "sensor_width_mm": 36.0, "resolution_px": [960, 540],
        "principal_point_px": [479.5, 269.5], "alpha_deg": 66.42, "beta_deg": 49.1,
        "lines_per_family": 9, "engine": "CYCLES", "samples": 8,
        "render_seconds": 1.0, "render": "r.png", "true_focal_length_px": 933.33,
        "lens_distortion": {
            "k1": -0.2, "k2": 0.05, "supersample": 2,
            "source": {"resolution": [2079, 1173]},
            "k1_estimated": -0.19992, "k1_std": 0.00024,
            "k2_estimated": 0.0497, "k2_std": 0.0009,
        },
    }  # fmt: skip
    text = format_result(r)
    assert "k1 = -0.2000, k2 = +0.0500" in text and "2079x1173" in text
    assert "estimated k1 = -0.1999 ± 0.0002" in text
