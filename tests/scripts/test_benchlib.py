"""scripts/benchlib.py, what the benchmark scripts share: the timing in this
process (medians of wall and CPU time, calls interleaved), the trees before and
after (the exported commit is that commit's files), the worker processes (their
environment, the package they import, the JSON protocol), the synthetic frames,
and OpenCV's one-view baseline (exact on exactly projected corners, OpenCV's own
sigma with noise)."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import time
from pathlib import Path

import benchlib
import cv2
import numpy as np
import pytest
from mcstats import mean_bound, std_ratio_bounds, within

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.checkerboard.board import board_points
from focalgrid.calib.pattern import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy

SCRIPTS = Path(benchlib.__file__).resolve().parent


def test_time_median_calls_and_clocks():
    calls = []

    def nap():
        calls.append(1)
        time.sleep(0.02)
        return len(calls)

    wall, cpu, out = benchlib.time_median(nap, 3)
    assert len(calls) == 4 and out == 4  # a warm-up, then the three timed
    assert wall >= 0.02  # the wall clock sees the sleep, the CPU clock does not
    assert 0 <= cpu < 0.01


def test_time_alternately_interleaves():
    order = []
    fns = [lambda: order.append("a") or "A", lambda: order.append("b") or "B"]
    res = benchlib.time_alternately(fns, 2)
    assert order == ["a", "b"] * 3  # warm-up round, then two timed rounds
    assert [r[2] for r in res] == ["A", "B"]
    assert all(w >= 0 and c >= 0 for w, c, _ in res)


def test_git_and_the_trees(tmp_path):
    head = benchlib.git("rev-parse", "HEAD")
    assert len(head) == 40 and benchlib.git("cat-file", "-t", head) == "commit"
    before = benchlib.export_tree(head, tmp_path)
    assert before == tmp_path / "before"
    for rel in ("calib/__init__.py", "cli/__init__.py", "pyproject.toml"):
        shown = subprocess.run(
            ["git", "show", f"{head}:{rel}"],
            cwd=benchlib.ROOT,
            capture_output=True,
            check=True,
        ).stdout
        assert (before / "focalgrid" / rel).read_bytes() == shown
    after = benchlib.this_tree(tmp_path)
    assert (after / "focalgrid").resolve() == benchlib.ROOT


#: A benchmark script in miniature: its worker answers what it imported and saw.
TOY = """
import os, sys
sys.path.insert(0, {scripts!r})
import benchlib

def _worker():
    import focalgrid
    seen = {{k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS",
                                            "BENCH_DROP", "BENCH_ADD")}}
    def handle(job):
        return {{"double": 2 * job["x"], "package": focalgrid.__file__, **seen}}
    return handle

if benchlib.is_worker():
    benchlib.serve(_worker)
"""


def test_a_worker_imports_its_tree_single_threaded(tmp_path, monkeypatch):
    script = tmp_path / "toy.py"
    script.write_text(TOY.format(scripts=str(SCRIPTS)))
    monkeypatch.setenv("BENCH_DROP", "x")
    after = benchlib.this_tree(tmp_path)
    w = benchlib.Worker(script, after, env={"BENCH_DROP": None, "BENCH_ADD": "1"})
    try:
        first, second = w({"x": 2}), w({"x": 21})
    finally:
        w.close()
    assert (first["double"], second["double"]) == (4, 42)
    assert Path(first["package"]).parent == after / "focalgrid"  # not the venv's
    assert first["OMP_NUM_THREADS"] == first["MKL_NUM_THREADS"] == "1"
    assert first["BENCH_DROP"] is None and first["BENCH_ADD"] == "1"
    assert w.p.returncode == 0


def test_serve_answers_each_line(monkeypatch):
    made = []

    def make():
        made.append(1)
        return lambda job: {"n": job["n"] + 1}

    monkeypatch.setattr(sys, "stdin", io.StringIO('{"n": 1}\n{"n": 5}\n'))
    out = io.StringIO()
    monkeypatch.setattr(sys, "stdout", out)
    benchlib.serve(make)
    assert made == [1]
    assert [json.loads(x) for x in out.getvalue().splitlines()] == [{"n": 2}, {"n": 6}]
    assert benchlib.is_worker([benchlib.SERVE]) and not benchlib.is_worker([])


def test_image_cache_reads_once(tmp_path, monkeypatch):
    img = np.arange(12, dtype=np.uint8).reshape(3, 4)
    cv2.imwrite(str(tmp_path / "a.png"), img)
    np.save(tmp_path / "b.npy", img.astype(np.float32) / 255)
    reads = []
    real = cv2.imread
    monkeypatch.setattr(cv2, "imread", lambda *a: reads.append(a) or real(*a))
    cache = benchlib.ImageCache()
    for _ in range(3):
        np.testing.assert_array_equal(cache(str(tmp_path / "a.png")), img)
    assert len(reads) == 1 and reads[0][1] == cv2.IMREAD_UNCHANGED
    assert cache(str(tmp_path / "b.npy")).dtype == np.float32


def test_sharp_frames(tmp_path):
    paths, alpha = benchlib.sharp_frames(tmp_path, (480, 270), 3, prefix="s_")
    assert [Path(p).name for p in paths] == [f"s_480x270_{k:03d}.png" for k in range(3)]
    design = design_pattern(DesignParams(camera=Camera(35 / 36 * 480, 480, 270)))
    assert alpha == design.alpha_deg
    # frame 2: the lens at 35.4 mm, drawn with default_rng(2)
    want = sy.render_design(
        design,
        camera=Camera(35.4 / 36 * 480, 480, 270),
        noise=0.02,
        blur_px=0.5,
        rng=np.random.default_rng(2),
    ).image
    np.testing.assert_array_equal(cv2.imread(paths[2], cv2.IMREAD_UNCHANGED), want)


POSE_R, _ = cv2.Rodrigues(np.array([0.5, 0.3, 0.1]))
POSE_T = np.array([-100.0, -60.0, 600.0])


def _corners(K, dist=None, noise=0.0, seed=0):
    obj = board_points((9, 6), (25.0, 25.0)).astype(np.float32)
    px, _ = cv2.projectPoints(obj, cv2.Rodrigues(POSE_R)[0], POSE_T, K, dist)
    px = px.reshape(-1, 1, 2)
    px += np.random.default_rng(seed).normal(0, noise, px.shape)
    return obj, px.astype(np.float32)


K_TRUE = np.array([[1200.0, 0, 640.0], [0, 1200.0, 360.0], [0, 0, 1]])


def test_opencv_one_view_is_exact_on_projected_corners():
    obj, px = _corners(K_TRUE)
    f, std, rms = benchlib.opencv_one_view(obj, px, (1280, 720), 900.0, (640, 360))
    assert f == pytest.approx(1200.0, rel=1e-6) and rms < 1e-3 and std is None
    # with the lens's distortion given (and held), the distorted corners too
    dist = np.array([-0.2, 0.05, 0.001, -0.0005, 0.0])
    obj, px = _corners(K_TRUE, dist)
    f, _, _ = benchlib.opencv_one_view(obj, px, (1280, 720), 900.0, (640, 360), dist)
    assert f == pytest.approx(1200.0, rel=1e-6)
    # and without it, another f: the distortion is what the corners say
    f_pinhole, _, rms = benchlib.opencv_one_view(
        obj, px, (1280, 720), 900.0, (640, 360)
    )
    assert abs(f_pinhole - 1200.0) > 1.0 and rms > 0.1


def test_opencv_one_views_sigma_matches_its_scatter():
    """40 seeded views with 0.2 px corner noise: f scatters about the truth by
    OpenCV's own sigma (the same f with or without computing it)."""
    fs, stds = [], []
    for seed in range(40):
        obj, px = _corners(K_TRUE, noise=0.2, seed=seed)
        f, std, _ = benchlib.opencv_one_view(
            obj, px, (1280, 720), 900.0, (640, 360), with_std=True
        )
        assert f == benchlib.opencv_one_view(obj, px, (1280, 720), 900.0, (640, 360))[0]
        fs.append(f)
        stds.append(std)
    sigma = float(np.mean(stds))
    assert abs(np.mean(fs) - 1200.0) < mean_bound(40, sigma)
    # both sides, from the trial count; 10 % for sigma being first-order
    assert within(np.std(fs, ddof=1) / sigma, std_ratio_bounds(40), allowance=0.1)


def test_run_and_report(tmp_path, capsys):
    from types import SimpleNamespace

    args = SimpleNamespace(out=tmp_path / "bench.json", n=3)

    def run(a):
        return {"n": a.n}

    def write_outputs(report, path):
        path.write_text(json.dumps(report))
        path.with_suffix(".md").write_text(f"| n | {report['n']} |\n")

    assert benchlib.run_and_report(args, run, write_outputs) == 0
    assert json.loads(args.out.read_text()) == {"n": 3}
    assert capsys.readouterr().out == "| n | 3 |\n\n"


def test_write_report_writes_json_and_markdown_and_prints_it(tmp_path, capsys):
    out = tmp_path / "deeper" / "bench.json"
    benchlib.write_report(out, {"f": np.float64(1.5), "n": 3}, ["# t", "| a |"])
    assert json.loads(out.read_text()) == {"f": 1.5, "n": 3}
    assert out.with_suffix(".md").read_text() == "# t\n| a |\n"
    assert capsys.readouterr().out == "# t\n| a |\n"
