"""The streaming mode of calib/video.py (``calibrate_frames(stream=True)``) on a
short synthetic zoom (640x360, lens 35 -> 36.4 mm, noise): every frame found, the
same lines as the single-image path (to the one the robust solver may drop),
each streamed f inside its own interval and close to the single-image f on the
same frame; ignored where it does not apply (lens distortion); a lost frame
makes the next one a full detection; and ``detection.prior_lines`` leaves
detection unchanged outside its block.

The issue asks for agreement within 0.1 sigma. Both paths settle the lines
first (calib/grid/fixed_point.py: a refinement without discrete decisions, whose fixed
point does not depend on the start) and take the refinement's decisions once,
from the settled lines; the stream starts from every line the previous frame
detected (Calibration.detected_segments), so both mask the same crossings."""

from __future__ import annotations

import numpy as np
import pytest

from focalgrid.calib import CalibrationOptions, DetectionOptions, LensOptions, calibrate
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.grid.detection import prior_lines
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy
from focalgrid.calib.video import calibrate_frames, streamable

W, H = 640, 360
N = 8


@pytest.fixture(scope="module")
def zoom():
    d = design_pattern(
        DesignParams(camera=Camera(35 / 36 * W, W, H), stroke_width_px=3.0)
    )
    frames, truth = [], []
    for k in range(N):
        cam = Camera((35 + 0.2 * k) / 36 * W, W, H)
        si = sy.render_design(
            d, camera=cam, noise=0.05, blur_px=0.5, rng=np.random.default_rng(40 + k)
        )
        frames.append((k, k / 24, si.image))
        truth.append(cam.focal_length_px)
    opts = CalibrationOptions(angle_deg=d.alpha_deg)
    single = calibrate_frames(frames, opts)
    streamed = calibrate_frames(frames, opts, stream=True)
    return frames, truth, opts, single, streamed


def _dev(single, streamed):
    return np.array(
        [
            (b.calibration.focal_length_px - a.calibration.focal_length_px)
            / a.calibration.std_px
            for a, b in zip(single, streamed, strict=True)
        ]
    )


def test_stream_finds_every_frame_with_the_same_lines(zoom):
    _, truth, _, single, streamed = zoom
    assert all(r.calibration is not None for r in streamed)
    for a, b in zip(single, streamed, strict=True):
        # the robust solver may drop a line in one path and keep it in the other
        na, nb = a.calibration.n_lines, b.calibration.n_lines
        assert all(abs(x - y) <= 1 for x, y in zip(na, nb, strict=True))
    inside = [
        r.calibration.ci95_px[0] <= f <= r.calibration.ci95_px[1]
        for r, f in zip(streamed, truth, strict=True)
    ]
    assert np.mean(inside) >= 0.75


def test_stream_agrees_with_single_within_a_tenth_of_sigma(zoom):
    _, _, _, single, streamed = zoom
    dev = _dev(single, streamed)
    assert dev[0] == 0.0  # the first frame is a full detection
    assert np.all(np.abs(dev) <= 0.1), dev


def _tracking(monkeypatch) -> list[bool]:
    """Per streamed frame (after the first), whether the stream tracked it (True)
    or fell back to a search (False), filled in as calibrate_frames runs."""
    from focalgrid.calib import video

    tracked = []
    real = video._calibrate_streamed

    def spy(image, options, prev):
        cal = real(image, options, prev)
        tracked.append(cal is not None)
        return cal

    monkeypatch.setattr(video, "_calibrate_streamed", spy)
    return tracked


def test_the_stream_tracks_every_frame_after_the_first(zoom, monkeypatch):
    frames, _, opts, _, _ = zoom
    tracked = _tracking(monkeypatch)
    calibrate_frames(frames, opts, stream=True)
    assert tracked == [True] * (len(frames) - 1)


def test_the_stream_confirms_the_families_instead_of_searching(zoom, monkeypatch):
    """After the first frame the previous frame's families are only confirmed
    (families.confirm_split), never searched for, and each frame reports how
    many of its detected lines are of each family."""
    from focalgrid.calib.grid import families

    frames, _, opts, _, streamed = zoom
    for r in streamed:
        c = r.calibration
        assert sum(c.detected_family_sizes) == len(c.detected_segments)
    searched = []
    real = families.split_families

    def spy(*a, **k):
        searched.append(1)
        return real(*a, **k)

    monkeypatch.setattr(families, "split_families", spy)
    calibrate_frames(frames, opts, stream=True)
    assert len(searched) == 1  # the first frame's


def test_lost_frame_then_full_detection(zoom):
    frames, _, opts, single, _ = zoom
    blank = (99, None, np.full((H, W), 90, np.uint8))
    seq = [frames[0], blank, frames[2]]
    res = calibrate_frames(seq, opts, stream=True)
    assert res[1].calibration is None and res[1].error
    # after a lost frame the next is detected from scratch: the single answer
    assert res[2].calibration.focal_length_px == single[2].calibration.focal_length_px


def test_streaming_ignored_with_lens_distortion():
    from focalgrid.calib.camera.distortion import DistortionModel

    assert streamable(CalibrationOptions())
    assert not streamable(
        CalibrationOptions(lens=LensOptions(estimate=DistortionModel.K1))
    )
    assert not streamable(
        CalibrationOptions(detection=DetectionOptions(target="checkerboard"))
    )


def test_prior_lines_only_inside_its_block(zoom):
    frames, _, opts, single, _ = zoom
    img = frames[3][2]
    cal = single[3].calibration
    with prior_lines(np.concatenate(cal.segments)):
        inside = calibrate(img, opts)
    assert all(
        abs(a - b) <= 1 for a, b in zip(inside.n_lines, cal.n_lines, strict=True)
    )
    assert calibrate(img, opts).focal_length_px == cal.focal_length_px


def test_a_line_the_solver_drops_is_not_a_lost_line(monkeypatch):
    """Frames 4-5 of a 1920x1080 zoom (seeded): on frame 5 the robust solver drops
    a line, as it does after a search; the stream keeps tracking (it falls back to a
    search only when a detected line is lost) and still gives the search's f."""
    w, h = 1920, 1080
    d = design_pattern(DesignParams(camera=Camera(35 / 36 * w, w, h)))
    frames = []
    for k in (4, 5):
        cam = Camera((35 + 0.2 * k) / 36 * w, w, h)
        si = sy.render_design(
            d, camera=cam, noise=0.02, blur_px=0.5, rng=np.random.default_rng(k)
        )
        frames.append((k, None, si.image))
    opts = CalibrationOptions(angle_deg=d.alpha_deg)
    single = calibrate_frames(frames, opts)
    tracked = _tracking(monkeypatch)
    streamed = calibrate_frames(frames, opts, stream=True)
    assert tracked == [True]
    cal = streamed[1].calibration
    # the solver dropped a line of the 42 detected
    assert sum(cal.n_lines) < len(cal.detected_segments)
    assert abs(_dev(single, streamed)[1]) <= 0.1
