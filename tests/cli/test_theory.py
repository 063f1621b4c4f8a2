"""``focalgrid theory``: the paper's optimum as a user sees it. The JSON's angles
are Theorem 2's (alpha* = 66.42182152, theta* = 50.76847951 degrees) and satisfy
the pose relation cos theta = cos(alpha / 2) sin beta; the text shows the same
numbers; ``--plot`` writes the four figures; a folder that cannot be made is one
line on stderr and exit 2."""

from __future__ import annotations

import json
import math

import pytest
from clirun import run_cli

from focalgrid.cli import main


@pytest.fixture(scope="module")
def summary():
    r = run_cli("theory", "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_the_optimum(summary):
    s = summary
    assert s["alpha_deg"] == pytest.approx(66.42182152, abs=1e-7)
    assert s["theta_deg"] == pytest.approx(50.76847951, abs=1e-7)
    a, t, b = (math.radians(s[k]) for k in ("alpha_deg", "theta_deg", "beta_deg"))
    assert math.cos(t) == pytest.approx(math.cos(a / 2) * math.sin(b), rel=1e-12)
    # the square grid at its own optimum: both families at theta, alpha = 90
    ts, bs = math.radians(s["square_theta_deg"]), math.radians(s["square_beta_deg"])
    assert math.cos(ts) == pytest.approx(math.cos(math.pi / 4) * math.sin(bs))
    assert 0 < s["min_variance_ratio"] < 1
    assert s["std_ratio"] == pytest.approx(math.sqrt(s["min_variance_ratio"]))


def test_the_text_shows_the_same_numbers(summary, capsys):
    assert main(["theory"]) == 0
    out = capsys.readouterr().out
    assert f"α* = {summary['alpha_deg']:.8f}°" in out
    assert f"θ* = {summary['theta_deg']:.8f}°" in out
    assert f"β* = {summary['beta_deg']:.7f}°" in out
    assert f"{summary['min_variance_ratio']:.8f}" in out


def test_plot_writes_the_figures(tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["theory", "--plot", str(out)]) == 0
    printed = [ln for ln in capsys.readouterr().out.splitlines() if ln[:6] == "wrote "]
    assert sorted(printed) == sorted(f"wrote {p}" for p in out.iterdir())
    assert len(printed) == 4
    # with --json, stdout stays one JSON object
    assert main(["theory", "--json", "--plot", str(out)]) == 0
    json.loads(capsys.readouterr().out)


def test_an_unusable_plot_folder_is_one_line(tmp_path):
    (tmp_path / "file").write_text("x")
    r = run_cli("theory", "--plot", str(tmp_path / "file" / "figs"))
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "cannot create" in r.stderr
