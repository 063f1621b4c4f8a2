"""The reference square's marks are harmless to the detector (issue 23, FINDINGS
§6.3): a render with them gives the same lines and the same f as without, and the
detector never uses a mark as (part of) a stroke.

The renders are noise free and deterministic, so without any effect of the marks the
two calibrations are identical. A mark taken into a stroke's profiles moves f by far
more than 1e-6 of f; the calibrated σ of f on these renders is 0.6-5e-6 of f, so
1e-6 of f is at most σ and mostly several σ below it (measured: ≤ 1.1e-7).

Where the robust solver's choice of lines is on a knife-edge, any change of the
image can flip it: at 60° on a 960 × 540 frame the clean render drops one true
stroke and the render with the marks keeps it (f moves by 4e-6 of f, about 1σ of
that frame). So there the test asks only that every line used is a true stroke."""

import numpy as np
import pytest
from printrender import calibrate_print, render_print

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern import DesignParams, design_pattern
from focalgrid.calib.pattern.asmade import PrintError
from focalgrid.calib.pattern.tolerances import tilted_pose


def _design(width_px: int):
    w, h = width_px, width_px * 9 // 16
    return design_pattern(DesignParams(camera=Camera(35 / 36 * w, w, h)))


def _renders(design, T):
    marks = design.reference_square.polygons()
    img0 = render_print(design, T=T)
    img1 = render_print(design, T=T, extra_polys_mm=marks)
    return img0, img1, np.count_nonzero(img0 != img1)


def _same(design, tilt):
    T = design.T_cam_plate if tilt is None else tilted_pose(design, tilt)
    img0, img1, seen = _renders(design, T)
    a, b = calibrate_print(img0, design), calibrate_print(img1, design)
    assert b.n_lines == a.n_lines
    assert float(b.focal_length_px) == pytest.approx(float(a.focal_length_px), rel=1e-6)
    return seen


def test_marks_leave_f_alone_at_the_design_pose():
    assert _same(_design(960), None) > 20  # the far crosses are in the frame


@pytest.mark.slow
@pytest.mark.parametrize("tilt", [35.0, None, 60.0])
def test_marks_leave_f_alone_on_the_default_frame(tilt):
    seen = _same(_design(1920), tilt)
    if tilt != 35.0:  # at 35° the frame ends below the far strip
        assert seen > 20


@pytest.mark.parametrize("tilt", [None, 60.0])
def test_the_detector_uses_no_mark(tilt):
    d = _design(960)
    T = d.T_cam_plate if tilt is None else tilted_pose(d, tilt)
    _, img1, _ = _renders(d, T)
    cal = calibrate_print(img1, d)
    true = []
    for fam in d.families:
        ends = np.array([[s.p0_mm, s.p1_mm] for s in fam.strokes])
        true.append(d.camera.project(ends @ T[:3, :2].T + T[:3, 3]))
    for k, segs in enumerate(cal.segments):
        for seg in np.asarray(segs):
            # both ends within a pixel of one true stroke's line
            dist = []
            for a, b in true[k]:
                n = np.array([a[1] - b[1], b[0] - a[0]]) / np.linalg.norm(b - a)
                dist.append(np.abs((seg - a) @ n).max())
            assert min(dist) < 1.0


def test_marks_move_with_the_print():
    """A mis-made print moves the marks with the strokes (the same model)."""
    d = _design(960)
    e = PrintError(scale_x=1.01)
    img = render_print(d, e, extra_polys_mm=d.reference_square.polygons())
    ref = render_print(d, e)
    assert np.count_nonzero(img != ref) > 20
