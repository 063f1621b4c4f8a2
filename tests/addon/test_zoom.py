"""*Keyframe Lens from CSV* (addon/zoom.py) under the bpy module: a per-frame table
of a 35 -> 50 mm zoom becomes keyframes on the scene camera's lens with those
values; frames without the pattern get no key; a bad file changes nothing."""

from __future__ import annotations

import pytest

from focalgrid.calib.errors import InputError
from focalgrid.calib.video import CSV_HEADER, read_per_frame_csv

pytestmark = pytest.mark.blender

#: 35 -> 50 mm over 8 frames; frames 3 and 6 lost.
LENSES = [35 + 15 * k / 7 for k in range(8)]
LOST = {3, 6}


def _table(tmp_path, scene_fx_per_mm: float):
    rows = [CSV_HEADER]
    for k, lens in enumerate(LENSES):
        if k in LOST:
            rows.append(f"{k},{k / 24:.6f},,,,,")
        else:
            f = lens * scene_fx_per_mm
            rows.append(f"{k},{k / 24:.6f},{f:.6f},1.0,{f - 2:.6f},{f + 2:.6f},30")
    path = tmp_path / "zoom.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


def _lens_fcurve(cam_data):
    from bpy_extras import anim_utils

    ad = cam_data.animation_data
    if ad is None or ad.action is None:
        return None
    bag = anim_utils.action_get_channelbag_for_slot(ad.action, ad.action_slot)
    return None if bag is None else bag.fcurves.find("lens")


def _setup(sensor_fit="AUTO", size=(1920, 1080)):
    import bpy

    sc = bpy.context.scene
    cam = sc.camera
    cam.data.sensor_fit = sensor_fit
    cam.data.sensor_width = 36.0
    cam.data.sensor_height = 24.0
    sc.render.resolution_x, sc.render.resolution_y = size
    sc.render.resolution_percentage = 100
    sc.frame_start = 1
    return sc, cam


@pytest.mark.parametrize(
    ("fit", "size"),
    [("AUTO", (1920, 1080)), ("VERTICAL", (1920, 1080)), ("AUTO", (1080, 1920))],
    ids=["auto-land", "vertical", "auto-portrait"],
)
def test_zoom_ramp_becomes_lens_keys(focalgrid_addon, tmp_path, fit, size):
    import bpy

    from focalgrid.addon.scene import scene_intrinsics

    sc, cam = _setup(fit, size)
    cam.data.lens = 1.0
    fx_per_mm = scene_intrinsics(sc).fx  # pixels per mm of lens on this camera
    cam.data.lens = 50.0
    path = _table(tmp_path, fx_per_mm)
    assert bpy.ops.focalgrid.keyframe_lens(filepath=str(path), frame_offset=10) == {
        "FINISHED"
    }
    fc = _lens_fcurve(cam.data)
    assert fc is not None
    keys = {round(p.co.x): p.co.y for p in fc.keyframe_points}
    expect = {1 + 10 + k: lens for k, lens in enumerate(LENSES) if k not in LOST}
    assert sorted(keys) == sorted(expect)
    for frame, lens in expect.items():
        assert keys[frame] == pytest.approx(lens, rel=1e-6)
        sc.frame_set(frame)
        assert cam.data.lens == pytest.approx(lens, rel=1e-6)
        assert scene_intrinsics(sc).fx == pytest.approx(lens * fx_per_mm, rel=1e-6)


@pytest.mark.parametrize(
    "text",
    [
        "frame,f\n0,1000\n",  # wrong header
        CSV_HEADER + "\n0,0.0,1000.0,1,998,1002\n",  # six fields
        CSV_HEADER + "\nx,0.0,1000.0,1,998,1002,30\n",  # frame not an integer
        CSV_HEADER + "\n0,0.0,-5,1,998,1002,30\n",  # not positive
        CSV_HEADER + "\n0,0.0,abc,1,998,1002,30\n",  # not a number
        CSV_HEADER + "\n0,0.0,,,,,\n",  # no frame with f
        "",  # empty
    ],
    ids=["header", "fields", "frame", "negative", "nan", "all-lost", "empty"],
)
def test_bad_table_changes_nothing(focalgrid_addon, tmp_path, text):
    import bpy

    _sc, cam = _setup()
    cam.data.lens = 42.0
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(RuntimeError, match="Error"):
        bpy.ops.focalgrid.keyframe_lens(filepath=str(path))
    assert cam.data.animation_data is None or _lens_fcurve(cam.data) is None
    assert cam.data.lens == 42.0


def test_missing_file_changes_nothing(focalgrid_addon, tmp_path):
    import bpy

    _sc, cam = _setup()
    with pytest.raises(RuntimeError, match="no such per-frame table"):
        bpy.ops.focalgrid.keyframe_lens(filepath=str(tmp_path / "none.csv"))
    assert cam.data.animation_data is None


def test_read_per_frame_csv_round_trip(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text(CSV_HEADER + "\n0,0.0,1000.5,1,998,1002,30\n1,0.04,,,,,\n")
    assert read_per_frame_csv(path) == [(0, 1000.5), (1, None)]
    path.write_text(CSV_HEADER + "\n0,0,1,1,1,1,1\n0,0,1,1,1,1,1\n")
    with pytest.raises(InputError, match="repeats"):
        read_per_frame_csv(path)
