"""``focalgrid lens --fix-k3``: k3 held at 0, so ``--export kalibr`` (radtan, no k3)
writes a camchain that reads back as the camera file says; without the flag the
kalibr export is refused before the work, in one line that names the flag."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from clirun import run_cli

from focalgrid.calib.camera.camerafile import PARAMETERS
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.camera.readers import read_camera_file
from focalgrid.calib.synth import synthetic as sy
from focalgrid.cli import main

F_TRUE = 600.0
#: (tilt, in-plane yaw, roll, distance mm) of six views of a 9x6-corner board
POSES = [
    (20, 10, 0, 420),
    (35, -15, 5, 450),
    (45, 25, -8, 480),
    (30, 40, 12, 430),
    (50, -30, -5, 520),
    (15, -5, 20, 400),
]


@pytest.fixture(scope="module")
def views(tmp_path_factory) -> list[str]:
    """Six synthetic photos of a 10x7-square board (640x480, f = 600 px, a
    pinhole), as PNG files."""
    folder = tmp_path_factory.mktemp("board")
    cam = Camera(F_TRUE, 640, 480)
    out = []
    for i, (beta, yaw, roll, dist) in enumerate(POSES):
        img = sy.render_checkerboard(
            cam,
            rows=7,
            cols=10,
            square_mm=25.0,
            beta_deg=beta,
            board_yaw_deg=yaw,
            roll_deg=roll,
            distance_mm=dist,
            noise=0.01,
            rng=np.random.default_rng(i),
        ).image
        path = folder / f"view{i}.png"
        cv2.imwrite(str(path), img)
        out.append(str(path))
    return out


def test_fix_k3_exports_a_kalibr_camchain_that_reads_back(views, tmp_path, capsys):
    lens, chain = tmp_path / "lens.json", tmp_path / "camchain.yaml"
    args = ["lens", *views, "--fix-k3", "--quiet", "-o", str(lens)]
    assert main([*args, "--export", f"kalibr={chain}"]) == 0
    out = capsys.readouterr().out
    k3_row = next(ln for ln in out.splitlines() if ln.startswith("k3"))
    assert k3_row.split()[1:] == ["0.00000", "fixed", "fixed"]
    assert f"exported       kalibr: {chain}" in out
    ref = read_camera_file(lens)  # what focalgrid lens wrote, with its covariance
    k = PARAMETERS.index("k3")
    assert ref.dist[4] == 0.0
    assert not np.any(ref.uncertainty.cov[k]) and not np.any(ref.uncertainty.cov[:, k])
    assert json.loads(lens.read_text())["fixed"] == ["k3"]
    # the camchain read back: the same K, the four radtan coefficients and k3 = 0
    cf = read_camera_file(chain)
    np.testing.assert_allclose(cf.K, ref.K, rtol=1e-12, atol=0)
    np.testing.assert_allclose(cf.dist, ref.dist, rtol=1e-12, atol=0)
    assert cf.image_size == ref.image_size == (640, 480)
    # and it is the lens: f within four of its jackknife standard deviations
    assert abs(cf.K[0, 0] - F_TRUE) < 4 * ref.uncertainty.std()[0]


def test_kalibr_without_fix_k3_exits_2_before_the_work(views, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    chain, cam = out / "camchain.yaml", out / "camera.json"
    code = main(
        ["lens", *views, "--export", f"json={cam}", "--export", f"kalibr={chain}"]
    )
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err  # one line, and no progress: refused before the work
    assert "no k3" in err[0] and "--fix-k3" in err[0]
    assert list(out.iterdir()) == []


def test_help_names_fix_k3():
    res = run_cli("lens", "--help")
    assert res.returncode == 0
    text = " ".join(res.stdout.split())
    assert "--fix-k3" in text and "CALIB_FIX_K3" in text and "kalibr" in text
