"""``focalgrid calibrate VIDEO``: a rendered video of 12 frames with sensor noise
through one lens (each frame inside its interval in >= 90 % of frames, the joint
sigma sigma_single / sqrt(n) within 20 %, the joint interval holds the truth, a
blank frame reported lost, the --per-frame table), and a zoom 35 -> 50 mm with
the plate fixed (per-frame f inside its interval in >= 90 % of frames,
--constant-focal says the frames disagree)."""

from __future__ import annotations

import csv
import json
import math

import cv2
import numpy as np
import pytest

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy
from focalgrid.calib.video import CSV_HEADER
from focalgrid.cli import main

W, H = 640, 360
N = 12


def _design():
    return design_pattern(
        DesignParams(camera=Camera(35.0 / 36.0 * W, W, H), stroke_width_px=3.0)
    )


def test_constant_lens_video(tmp_path, capsys):
    design = _design()
    f_true = design.camera.focal_length_px
    video = tmp_path / "clip.avi"
    out = cv2.VideoWriter(
        str(video), cv2.VideoWriter_fourcc(*"FFV1"), 24, (W, H), False
    )
    assert out.isOpened()
    for k in range(N + 1):
        if k == 5:  # the pattern lost (e.g. occluded)
            out.write(np.full((H, W), 90, np.uint8))
            continue
        si = sy.render_design(
            design, noise=0.02, blur_px=0.5, rng=np.random.default_rng(300 + k)
        )
        out.write(si.image)
    out.release()
    table = tmp_path / "frames.csv"
    rc = main(
        [
            "calibrate",
            str(video),
            "--no-estimate-distortion",
            "--as-built",  # renders: the print is the design
            "exact",
            "--per-frame",
            str(table),
            "--json",
        ]
    )
    got = capsys.readouterr()
    assert rc == 0, got.err
    assert "13/13 frames, 1 lost" in got.err  # the progress bar
    d = json.loads(got.out)
    assert d["lost"] == [5]
    found = [f for f in d["frames"] if "error" not in f]
    assert len(found) == N
    inside = [lo <= f_true <= hi for lo, hi in (f["ci95_px"] for f in found)]
    assert np.mean(inside) >= 0.9
    j = d["joint"]
    assert j["n_views"] == N
    single = np.median([f["std_px"] for f in found])
    assert j["std_px"] == pytest.approx(single / math.sqrt(N), rel=0.2)
    lo, hi = j["ci95_px"]
    assert lo <= f_true <= hi
    rows = list(csv.reader(table.read_text().splitlines()))
    assert ",".join(rows[0]) == CSV_HEADER
    assert len(rows) == N + 2
    assert rows[6][0] == "5" and rows[6][2:] == [""] * 5
    assert float(rows[1][1]) == 0.0 and float(rows[2][1]) == pytest.approx(
        1 / 24, abs=1e-6
    )
    assert float(rows[1][2]) == pytest.approx(found[0]["focal_length_px"], rel=1e-6)


@pytest.mark.slow
def test_zoom_sequence_frames_disagree(tmp_path, capsys):
    design = _design()
    lenses = np.linspace(35.0, 50.0, N)
    truth = []
    for k, lens in enumerate(lenses):
        cam = Camera(lens / 36.0 * W, W, H)
        truth.append(cam.focal_length_px)
        si = sy.render_design(
            design, camera=cam, noise=0.02, blur_px=0.5, rng=np.random.default_rng(k)
        )
        cv2.imwrite(str(tmp_path / f"zoom_{k:04d}.png"), si.image)
    pattern = str(tmp_path / "zoom_%04d.png")
    table = tmp_path / "zoom.csv"
    argv = ["calibrate", pattern, "--no-estimate-distortion", "--fps", "25"]
    argv += ["--as-built", "exact"]  # renders: the print is the design
    rc = main([*argv, "--per-frame", str(table)])
    assert rc == 0
    capsys.readouterr()
    rows = list(csv.DictReader(table.read_text().splitlines()))
    assert len(rows) == N
    inside = [
        float(r["lo_px"]) <= t <= float(r["hi_px"])
        for r, t in zip(rows, truth, strict=True)
    ]
    assert np.mean(inside) >= 0.9
    assert float(rows[1]["time_s"]) == pytest.approx(0.04)
    rc = main([*argv, "--constant-focal"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "frame     0" not in out  # the fused answer alone
    assert "the frames DISAGREE" in out


def test_stream_sequence(tmp_path, capsys):
    """``--stream`` on a 6-frame zoom (35 -> 40 mm): every frame found, inside its
    interval in >= 4 of 6 (if each 95 % interval holds, fewer has probability
    0.2 %), within 0.1 sigma of the single-image f; a note when it cannot apply
    (distortion estimated)."""
    design = _design()
    truth = []
    for k, lens in enumerate(np.linspace(35.0, 40.0, 6)):
        cam = Camera(lens / 36.0 * W, W, H)
        truth.append(cam.focal_length_px)
        si = sy.render_design(
            design, camera=cam, noise=0.02, blur_px=0.5, rng=np.random.default_rng(k)
        )
        cv2.imwrite(str(tmp_path / f"s_{k:04d}.png"), si.image)
    pattern = str(tmp_path / "s_%04d.png")
    tables = {}
    for mode in ("single", "stream"):
        tables[mode] = tmp_path / f"{mode}.csv"
        extra = ["--stream"] if mode == "stream" else []
        argv = ["calibrate", pattern, "--no-estimate-distortion", *extra]
        argv += ["--as-built", "exact"]  # renders: the print is the design
        assert main([*argv, "--per-frame", str(tables[mode])]) == 0
        got = capsys.readouterr()
        assert "note: --stream" not in got.err
    single, stream = (
        list(csv.DictReader(tables[m].read_text().splitlines()))
        for m in ("single", "stream")
    )
    assert len(stream) == 6 and all(r["focal_length_px"] for r in stream)
    inside = [
        float(r["lo_px"]) <= t <= float(r["hi_px"])
        for r, t in zip(stream, truth, strict=True)
    ]
    assert sum(inside) >= 4
    for a, b in zip(single, stream, strict=True):
        dev = (float(b["focal_length_px"]) - float(a["focal_length_px"])) / float(
            a["std_px"]
        )
        assert abs(dev) <= 0.1
    assert main(["calibrate", pattern, "--stream", "--constant-focal"]) == 0
    assert "note: --stream applies" in capsys.readouterr().err
