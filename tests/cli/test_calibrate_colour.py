"""Colour photos on the command line: ``--channel``, and f per channel with the
lateral CA in ``--json`` for one view, several views, a video and ``focalgrid
lens`` (docs/colour.md)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import CameraPipeline, camera_image, design_radiance
from focalgrid.calib.synth import synthetic as sy
from focalgrid.cli import main

A_R, A_B = 0.0015, -0.0010
CAM = Camera(35.0 / 36.0 * 640, 640, 360)
ROLLS = [0.0, 12.0, -15.0]


def _camera(seed: int, order: str) -> CameraPipeline:
    return CameraPipeline(
        bayer=order, demosaic="ea", full_well_e=20000.0, read_noise_e=3.0
    )


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    """Three colour photos of the pattern (exact lateral CA, a Bayer mosaic)."""
    folder = tmp_path_factory.mktemp("colour")
    design = design_pattern(DesignParams(camera=CAM, stroke_width_px=3.0))
    paths = []
    for k, roll in enumerate(ROLLS):
        rgb = design_radiance(design, ca_red=A_R, ca_blue=A_B, roll_deg=roll)
        bgr = camera_image(
            rgb,
            _camera(k, ("RGGB", "GBRG", "BGGR")[k]),
            np.random.default_rng(k),
            pp=CAM.principal_point_px,
        )
        path = folder / f"view{k}.png"
        cv2.imwrite(str(path), bgr)
        paths.append(path)
    return paths


def _json(capsys, argv):
    rc = main(["calibrate", *map(str, argv), "--json", "--no-estimate-distortion"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    return json.loads(out.out)


def _check_channels(d: dict, f_g: float) -> None:
    by, sd = d["focal_length_px_by_channel"], d["std_px_by_channel"]
    assert by["g"] == pytest.approx(f_g)
    for c, a in (("r", A_R), ("b", A_B)):
        assert abs(by[c] / by["g"] - 1 - a) <= 0.1 * abs(a), (c, by)
        assert sd[c] > 0
        assert d["lateral_ca"][c]["scale"] == pytest.approx(
            by[c] / by["g"] - 1, abs=1e-7
        )


def test_one_view(views, capsys):
    d = _json(capsys, [views[0]])
    assert d["channel"] == "g"
    assert d["colour"]["green_sites"]["orders"] == ["RGGB", "BGGR"]
    _check_channels(d, d["focal_length_px"])
    assert abs(d["focal_length_px"] - CAM.focal_length_px) <= 4 * d["std_px"]
    rc = main(["calibrate", str(views[0]), "--no-estimate-distortion"])
    out = capsys.readouterr().out
    assert rc == 0 and "channel        green channel; lateral CA vs green" in out
    assert "f by channel   r " in out


@pytest.mark.parametrize("channel", ["r", "b", "luma"])
def test_channel_picks_the_plane(views, capsys, channel):
    d = _json(capsys, [views[0], "--channel", channel])
    g = _json(capsys, [views[0]])
    assert d["channel"] == channel
    truth = {"r": 1 + A_R, "b": 1 + A_B, "luma": 1 + 0.299 * A_R + 0.114 * A_B}
    f = CAM.focal_length_px * truth[channel]
    assert abs(d["focal_length_px"] - f) <= 4 * d["std_px"], (d["focal_length_px"], f)
    assert d["focal_length_px"] != g["focal_length_px"]


def test_several_views_fuse_the_channels(views, capsys):
    d = _json(capsys, views)
    assert all(v["channel"] == "g" for v in d["views"])
    j = d["joint"]
    _check_channels(
        {
            **j,
            "lateral_ca": {
                c: {"scale": j["lateral_ca"][c]["scale"]} for c in ("r", "b")
            },
        },
        j["focal_length_px"],
    )
    assert j["lateral_ca"]["r"]["n_views"] == 3


def test_a_video(views, tmp_path, capsys):
    video = tmp_path / "colour.avi"
    frames = [cv2.imread(str(p)) for p in views]
    vw = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10, (640, 360))
    for f in frames:
        vw.write(f)
    vw.release()
    d = _json(capsys, [video, "--per-frame", tmp_path / "f.csv"])
    assert [fr["channel"] for fr in d["frames"]] == ["g"] * 3
    assert all("r" in fr["focal_length_px_by_channel"] for fr in d["frames"])
    assert set(d["joint"]["focal_length_px_by_channel"]) == {"r", "g", "b"}


def _board_views(folder):
    """Six colour photos of a 10x7-square board with lateral CA (each plane
    rendered through a camera scaled by 1 + a about the principal point)."""
    f0 = 600.0
    poses = [
        (20, 10, 0, 420),
        (35, -15, 5, 450),
        (45, 25, -8, 480),
        (30, 40, 12, 430),
        (50, -30, -5, 520),
        (15, -5, 20, 400),
    ]
    out = []
    for i, (beta, yaw, roll, dist) in enumerate(poses):
        planes = []
        for a in (A_R, 0.0, A_B):
            cam = Camera(f0 * (1 + a), 640, 480)
            planes.append(
                sy.render_checkerboard(
                    cam,
                    rows=7,
                    cols=10,
                    square_mm=25.0,
                    beta_deg=beta,
                    board_yaw_deg=yaw,
                    roll_deg=roll,
                    distance_mm=dist,
                    bit_depth=16,
                ).image.astype(np.float32)
                / 65535
            )
        bgr = camera_image(
            np.stack(planes, axis=-1),
            CameraPipeline(full_well_e=30000.0, read_noise_e=2.0),
            np.random.default_rng(i),
            pp=(319.5, 239.5),
        )
        path = folder / f"board{i}.png"
        cv2.imwrite(str(path), bgr)
        out.append(str(path))
    return out


def test_lens_on_colour_photos(tmp_path, capsys):
    photos = _board_views(tmp_path)
    rc = main(["lens", *photos, "--board", "9x6", "--json", "--quiet"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    d = json.loads(out.out)
    assert d["channel"] == "g"
    by = d["focal_length_px_by_channel"]
    assert by["g"] == pytest.approx(d["camera_matrix"][0][0])
    for c, a in (("r", A_R), ("b", A_B)):
        ca = d["lateral_ca"][c]
        assert abs(ca["scale"] - a) <= 0.2 * abs(a) + 4 * ca["std"], (c, ca)
    rc = main(["lens", *photos, "--board", "9x6", "--quiet"])
    text = capsys.readouterr().out
    assert rc == 0 and "lateral CA     vs green: r +0.1" in text
