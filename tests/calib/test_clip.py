"""A Movie Clip's frames calibrated into a tracking camera (calib/clip.py), without
Blender: the clip's frame numbering (image sequences and movies), the frames
option, one frame with a camera file, several frames fused, frames without the
pattern, and the one-line errors. The tracking camera itself is checked by
Blender's undistortion in tests/addon/test_clip.py.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from clipdots import pattern_frame, write_png

from focalgrid.calib.camera import CameraModel, Distortion
from focalgrid.calib.camera.writers import format_camera
from focalgrid.calib.clip import (
    ClipSource,
    calibrate_clip,
    parse_frames,
    probe_image,
    probe_shift,
    read_frames,
)
from focalgrid.calib.core import InputError, PatternNotFoundError
from focalgrid.calib.estimate import ALPHA_STAR_DEG
from focalgrid.calib.options import PatternOptions
from focalgrid.calib.photo import DistortionSetup, PhotoSetup

W, H, F = 640, 480, 520.0
PP = ((W - 1) / 2 + 48.3, (H - 1) / 2 - 41.4)


def test_parse_frames():
    assert parse_frames("1,40,80") == [1, 40, 80]
    assert parse_frames(" 3 5-7 ") == [3, 5, 6, 7]
    assert parse_frames("-2--1") == [-2, -1]
    for bad, why in (("1,x", "not a frame"), ("5-3", "empty"), ("1,1", "twice")):
        with pytest.raises(InputError, match=why):
            parse_frames(bad)


def test_a_sequences_frames_follow_blenders_numbering(tmp_path):
    for n in (7, 8, 9):
        write_png(tmp_path / f"shot.{n:04d}.png", np.full((4, 6), n, np.uint8))
    src = ClipSource(tmp_path / "shot.0007.png", frame_start=10, frame_duration=3)
    assert src.frame_path(10).name == "shot.0007.png"
    assert src.frame_path(12).name == "shot.0009.png"
    off = ClipSource(tmp_path / "shot.0007.png", frame_start=1, frame_offset=1)
    assert off.frame_path(1).name == "shot.0008.png"
    with pytest.raises(InputError, match="frame 13 is not in the clip"):
        src.frame_path(13)
    with pytest.raises(InputError, match="frame 9 is not in the clip"):
        src.frame_path(9)
    with pytest.raises(InputError, match="no such file"):
        off.frame_path(3)
    frames = read_frames(src, [12, 10])
    assert [label for label, _ in frames] == ["frame 12", "frame 10"]
    assert [int(img[0, 0]) for _, img in frames] == [9, 7]
    still = ClipSource(write_png(tmp_path / "still.png", np.zeros((4, 6), np.uint8)))
    assert still.frame_path(5).name == "still.png"


def test_a_movies_frames(tmp_path):
    path = tmp_path / "clip.avi"
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 24, (64, 48))
    for n in range(5):
        out.write(np.full((48, 64, 3), 40 * n, np.uint8))
    out.release()
    src = ClipSource(path, "MOVIE", frame_start=1, frame_duration=5)
    frames = read_frames(src, [4, 2])
    assert [label for label, _ in frames] == ["frame 4", "frame 2"]
    assert [round(float(img.mean()) / 40) for _, img in frames] == [3, 1]
    with pytest.raises(InputError, match="has no frame 7"):
        read_frames(ClipSource(path, "MOVIE"), [7])
    with pytest.raises(InputError, match="SEQUENCE or a MOVIE"):
        read_frames(ClipSource(path, "MASK"), [1])


@pytest.fixture(scope="module")
def lens_clip(tmp_path_factory):
    """Three frames of the pattern (rolled 0, +6, -6 degrees) through a barrel lens
    with an off-centre principal point, a blank frame, and the lens's camera file."""
    d = tmp_path_factory.mktemp("clip")
    dist = Distortion(-0.12, 0.025, 0, 0, 0, reference_focal_px=F)
    for n, roll in enumerate((0.0, 6.0, -6.0), start=1):
        img = pattern_frame((W, H), F, PP, dist, roll_deg=roll, seed=n)
        write_png(d / f"frame_{n:04d}.png", img)
    write_png(d / "frame_0004.png", np.full((H, W), 9000, np.uint16))
    K = np.array([[F, 0, PP[0]], [0, F, PP[1]], [0, 0, 1.0]])
    camera_file = d / "lens.yml"
    camera_file.write_text(
        format_camera(CameraModel(K, dist.coefficients, (W, H)), "opencv")
    )
    src = ClipSource(d / "frame_0001.png", frame_duration=4, name="lens")
    return src, dist, camera_file


def test_one_frame_with_a_camera_file(lens_clip):
    src, dist, camera_file = lens_clip
    setup = PhotoSetup(DistortionSetup.CAMERA_FILE, camera_file=camera_file)
    res = calibrate_clip(
        src, [1], setup, alpha_deg=ALPHA_STAR_DEG, sensor_width_mm=36.0
    )
    assert abs(res.focal_length_px / F - 1) < 5e-4
    assert res.ci_px[0] < res.focal_length_px < res.ci_px[1]
    assert res.principal_point_px == pytest.approx(PP)
    cam = res.camera
    assert cam.distortion_model == "POLYNOMIAL"
    assert cam.principal_point_px == pytest.approx((PP[0] + 0.5, H - PP[1] - 0.5))
    assert cam.focal_length_px == res.focal_length_px
    # the file's distortion, the same pixel map, normalised by the new f
    q = res.focal_length_px / F
    assert cam.coefficient("k1") == pytest.approx(dist.k1 * q**2)
    assert cam.coefficient("k2") == pytest.approx(dist.k2 * q**4)
    assert res.focal_length_mm == pytest.approx(res.focal_length_px * 36 / W)
    assert "frame 1" in res.message and "POLYNOMIAL" in res.message
    assert res.to_dict()["tracking_camera"]["distortion_model"] == "POLYNOMIAL"
    # the pattern as made defaults to a print's tolerance, as a photo's does
    assert res.frames[0][1].std_pattern_px > 0
    exact = calibrate_clip(
        src, [1], setup, alpha_deg=ALPHA_STAR_DEG, sensor_width_mm=36.0,
        pattern=PatternOptions.exact(),
    )  # fmt: skip
    assert exact.frames[0][1].std_pattern_px == 0
    assert exact.std_px < res.std_px


def test_several_frames_fused_the_blank_one_left_out(lens_clip):
    """Frames 1-4 with k1, k2 estimated in each: one joint f, the mean of the
    frames' distortions, the frame without the pattern left out and named. The
    frames are renders, so the pattern is exact (a print's tolerance, the
    default, is shared by the frames and would not shrink with three)."""
    src, dist, _ = lens_clip
    setup = PhotoSetup(
        DistortionSetup.ESTIMATED, model="k1k2", principal_point=PP,
        distortion_required=False,
    )  # fmt: skip
    res = calibrate_clip(
        src, [1, 2, 3, 4], setup, alpha_deg=ALPHA_STAR_DEG, sensor_width_mm=36.0,
        pattern=PatternOptions.exact(),
    )  # fmt: skip
    assert [label for label, _ in res.frames] == ["frame 1", "frame 2", "frame 3"]
    assert [label for label, _ in res.left_out] == ["frame 4"]
    assert res.joint is not None and res.joint.n_views == 3
    assert abs(res.focal_length_px / F - 1) < 1e-3
    one = [cal.std_px for _, cal in res.frames]
    assert res.std_px < min(one)  # three views know f better than one
    assert "mean of 3 frames" in res.distortion_source
    d = res.distortion.with_reference_focal(F)
    assert d.k1 == pytest.approx(dist.k1, rel=0.05)
    ks = [cal.distortion.with_reference_focal(F).k1 for _, cal in res.frames]
    assert min(ks) - 1e-9 <= d.k1 <= max(ks) + 1e-9  # a weighted mean
    assert "3 frames fused" in res.message and "left out: frame 4" in res.message


def test_errors(lens_clip, tmp_path):
    src = lens_clip[0]
    kw = {"alpha_deg": ALPHA_STAR_DEG, "sensor_width_mm": 36.0}
    with pytest.raises(PatternNotFoundError):
        calibrate_clip(src, [4], **kw)
    with pytest.raises(InputError, match="not in the clip"):
        calibrate_clip(src, [9], **kw)
    with pytest.raises(InputError, match="no frame"):
        calibrate_clip(src, [], **kw)
    other = tmp_path / "small.yml"
    K = np.array([[F, 0, 100], [0, F, 80], [0, 0, 1.0]])
    other.write_text(format_camera(CameraModel(K, None, (200, 160)), "opencv"))
    setup = PhotoSetup(DistortionSetup.CAMERA_FILE, camera_file=other)
    with pytest.raises(InputError, match="200x160"):
        calibrate_clip(src, [1], setup, **kw)
    write_png(tmp_path / "mix_0001.png", np.zeros((H, W), np.uint8))
    write_png(tmp_path / "mix_0002.png", np.zeros((H // 2, W), np.uint8))
    with pytest.raises(InputError, match="differ in size"):
        calibrate_clip(ClipSource(tmp_path / "mix_0001.png"), [1, 2], **kw)


def test_the_probe_measures_a_whole_image_shift():
    """Blender's output shift is measured on one dot (addon/clip.py): a probe
    moved by (+9.25, -6.5) px, as 4.5's crop moves it, is found moved by that
    (the shift is taken off when over 0.02 px; Blender's are 0.5 px or more)."""
    point = (367.8, 198.1)
    img = probe_image((W, H), point)
    assert probe_shift(img, point) == pytest.approx((0.0, 0.0), abs=2e-3)
    moved = probe_image((W, H), (point[0] + 9.25, point[1] - 6.5))
    assert probe_shift(moved, point) == pytest.approx((9.25, -6.5), abs=2e-3)
    rgb = np.repeat(moved[..., None], 3, axis=2)
    assert probe_shift(rgb, point) == pytest.approx((9.25, -6.5), abs=2e-3)
    with pytest.raises(InputError, match="outside the 640x480 frame"):
        probe_image((W, H), (-3.0, 100.0))
    with pytest.raises(InputError, match="no probe dot"):
        probe_shift(np.zeros((H, W)), point)
