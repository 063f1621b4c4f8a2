"""The hostile cases where the process matters (issue 25), each in a subprocess
of its own: a closed pipe, a full device or a closed descriptor as stdout, a
full disk (a file-size limit, ``RLIMIT_FSIZE`` with SIGXFSZ ignored, so that
write() fails with EFBIG as on a full disk), a read-only folder, SIGTERM in the
middle of ``fabricate``, and eight runs writing one overlay at once. Each
failure exits with status 2 (143 for SIGTERM) and one stderr line, and leaves
nothing behind."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from hostile import snapshot, write_grid

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.synth import synthetic as sy

W, H = 640, 480
CLI = [sys.executable, "-m", "focalgrid.cli"]
pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="Linux processes")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    a = tmp_path_factory.mktemp("hostile-process")
    img = write_grid(a)
    video = cv2.VideoWriter(
        str(a / "clip.avi"), cv2.VideoWriter_fourcc(*"FFV1"), 24, (W, H), False
    )
    for _ in range(2):
        video.write(img)
    video.release()
    board = Camera(600.0, W, H)
    for i, (beta, yaw, dist) in enumerate(
        [(20, 10, 420), (35, -15, 450), (45, 25, 480), (30, 40, 430), (50, -30, 520)]
    ):
        view = sy.render_checkerboard(
            board,
            rows=7,
            cols=10,
            square_mm=25.0,
            beta_deg=beta,
            board_yaw_deg=yaw,
            distance_mm=dist,
            noise=0.01,
            rng=np.random.default_rng(i),
        ).image
        cv2.imwrite(str(a / f"board{i}.png"), view)
    return a


def _run(argv, *, stdout=subprocess.DEVNULL, preexec_fn=None, timeout=300):
    return subprocess.run(
        [*CLI, *argv],
        stdout=stdout,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=preexec_fn,
        timeout=timeout,
    )


def _one_line(proc, command: str, status: int = 2) -> str:
    lines = proc.stderr.splitlines()
    assert proc.returncode == status, proc.stderr
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert lines[0].startswith(f"focalgrid {command}: "), lines[0]
    return lines[0]


# ------------------------------------------------------------------ stdout
def test_a_closed_pipe_is_one_line_and_writes_nothing(tmp_path):
    """``focalgrid design --out d.json | head -c0``: the reader is gone before
    the report is written; the design file is not written either."""
    read, write = os.pipe()
    os.close(read)
    try:
        proc = _run(["design", "--out", str(tmp_path / "d.json")], stdout=write)
    finally:
        os.close(write)
    assert "Broken pipe" in _one_line(proc, "design")
    assert not (tmp_path / "d.json").exists()


def test_a_full_stdout_is_one_line():
    with open("/dev/full", "w") as full:
        proc = _run(["theory", "--json"], stdout=full)
    assert "No space left" in _one_line(proc, "theory")


def test_a_closed_stdout_is_one_line():
    proc = _run(["theory"], preexec_fn=lambda: os.close(1))
    assert "closed" in _one_line(proc, "theory")


# ------------------------------------------------------------- a full disk
def _file_size_limit(limit: int):
    def set_limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return set_limit


@pytest.mark.parametrize(
    ("argv", "command", "limit"),
    [
        (["design", "--out", "{T}/old.json", "--plot", "{T}/p.png"], "design", 4096),
        (["theory", "--plot", "{T}/figures"], "theory", 16384),
        (
            ["calibrate", "{A}/grid.png", "--overlay", "{T}/o.png", "--json"],
            "calibrate",
            32768,
        ),
        (
            [
                "calibrate",
                "{A}/clip.avi",
                "--no-estimate-distortion",
                "--per-frame",
                "{T}/frames.csv",
            ],
            "calibrate",
            64,
        ),
        (
            [
                "lens",
                *(f"{{A}}/board{i}.png" for i in range(5)),
                "--quiet",
                "-o",
                "{T}/lens.json",
                "--export",
                "opencv={T}/lens.yml",
            ],
            "lens",
            512,
        ),
    ],
    ids=["design", "theory-plot", "calibrate-overlay", "per-frame", "lens"],
)
def test_a_full_disk_leaves_nothing(inputs, tmp_path, argv, command, limit):
    (tmp_path / "old.json").write_text('{"keep": "me"}\n')
    before = snapshot(tmp_path)
    argv = [a.replace("{A}", str(inputs)).replace("{T}", str(tmp_path)) for a in argv]
    proc = _run(argv, preexec_fn=_file_size_limit(limit))
    line = _one_line(proc, command)
    assert "too large" in line or "No space" in line, line
    assert snapshot(tmp_path) == before


@pytest.mark.slow
def test_fabricate_on_a_full_disk_leaves_no_staging(inputs, tmp_path):
    """The disk fills after several seconds of work (the plate built, its STEP
    written): no staging folder, no output folder."""
    out = tmp_path / "fab"
    proc = _run(
        ["fabricate", "--design", str(inputs / "design.json"), "--out", str(out)],
        preexec_fn=_file_size_limit(256 * 1024),
    )
    _one_line(proc, "fabricate")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------ a read-only folder
def _read_only():
    """A child that cannot write into a folder without write permission, even
    as root: its bounding set loses DAC_OVERRIDE, DAC_READ_SEARCH and FOWNER
    (prctl PR_CAPBSET_DROP), which exec keeps."""
    if os.geteuid() != 0:
        return None

    def drop():
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        for cap in (1, 2, 3):
            if libc.prctl(24, cap, 0, 0, 0) != 0:
                raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")

    return drop


@pytest.mark.parametrize(
    ("argv", "command"),
    [
        (["design", "--out", "{R}/d.json"], "design"),
        (["theory", "--plot", "{R}/figures"], "theory"),
        (["calibrate", "{A}/grid.png", "--overlay", "{R}/o.png"], "calibrate"),
    ],
    ids=["design", "theory-plot", "calibrate-overlay"],
)
def test_a_read_only_folder_is_one_line(inputs, tmp_path, argv, command):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        argv = [a.replace("{A}", str(inputs)).replace("{R}", str(ro)) for a in argv]
        proc = _run(argv, preexec_fn=_read_only())
        line = _one_line(proc, command)
        assert "ermission denied" in line or "read-only" in line, line
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


# ---------------------------------------------------------------- signals
@pytest.mark.slow
def test_sigterm_mid_fabricate_cleans_up(inputs, tmp_path):
    """SIGTERM while fabricate works: its staging folder is removed as on
    Ctrl-C, no output folder is left, status 143 and one line."""
    out = tmp_path / "fab"
    child = subprocess.Popen(
        [*CLI, "fabricate", "--design", str(inputs / "design.json"), "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".focalgrid-fabricate-*")):
        assert child.poll() is None, child.stderr.read()
        assert time.monotonic() < deadline, "no staging folder appeared"
        time.sleep(0.05)
    time.sleep(1.0)  # into the work
    child.send_signal(signal.SIGTERM)
    _, err = child.communicate(timeout=120)
    lines = err.splitlines()
    assert child.returncode == 143, err
    assert lines == ["focalgrid fabricate: terminated"], err
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------- concurrency
def test_eight_runs_writing_one_overlay(inputs, tmp_path):
    """Eight ``calibrate --overlay SAME.png`` at once: a reader polling the path
    meanwhile and the file afterwards always decode (each writer renames a
    whole file into place), and no temporary file is left."""
    same = tmp_path / "same.png"
    argv = [*CLI, "calibrate", str(inputs / "grid.png"), "--overlay", str(same)]
    argv += ["--no-estimate-distortion", "--json"]
    runs = [
        subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        for _ in range(8)
    ]
    reads = 0
    while any(r.poll() is None for r in runs):
        if same.exists():
            data = np.fromfile(same, np.uint8)
            assert cv2.imdecode(data, cv2.IMREAD_COLOR) is not None, "a torn overlay"
            reads += 1
        time.sleep(0.01)
    for r in runs:
        out, err = r.communicate()
        assert r.returncode == 0, err
        json.loads(out)
    assert cv2.imread(str(same)) is not None
    assert [p.name for p in tmp_path.iterdir()] == ["same.png"]
    assert reads > 0
