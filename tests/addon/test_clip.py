"""Calibrate Clip and the Movie Clip's tracking camera (addon/clip.py), checked by
Blender's own undistortion (issue 26 part 2).

Each case is a clip of numbered frames: the optimal pattern seen through a lens
(frames 1-3, rolled 0, +6, -6 degrees) and, as the last frame, Gaussian dots drawn
where OpenCV's model (or the division model) puts the nodes of a grid through an
**off-centre** principal point (tests/clipdots.py). ``calibrate_clip`` calibrates
the pattern and sets the tracking camera; a Movie Distortion node (Undistort) of
that camera renders the dots' frame, and every dot must land back on its grid
node, once Blender's constant output shift is taken off (the dot at the principal
point, which no model moves, measures it):

- within 0.1 px and f within 0.05 % when the lens is given (coefficients, or a
  camera file whose principal point and distortion are used);
- within 0.5 px and f within 0.1 % when the distortion is estimated;
- the principal point within 0.1 px of Blender's convention (x + 0.5, H - y - 0.5).

POLYNOMIAL (OpenCV's radial terms), BROWN (tangential terms: p1/p2 swapped, one
negated) and DIVISION (fitted to the division model). The same principal point
with y not flipped leaves the dots pixels off: the check can fail.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest
from clipdots import (
    dot_residuals,
    dots_frame,
    load_clip,
    movie_distortion_render,
    pattern_frame,
    write_png,
)

from focalgrid.calib.camera import CameraModel, Distortion
from focalgrid.calib.camera.writers import format_camera

pytestmark = pytest.mark.blender

W, H, F = 640, 480, 520.0
#: Off-centre by (+48.3, -41.4) px: a centred one cannot tell a y flip.
PP = (367.8, 198.1)
#: Blender's convention for PP (from the bottom-left corner, y up).
PP_BLENDER = (PP[0] + 0.5, H - PP[1] - 0.5)
ROLLS = (0.0, 6.0, -6.0)
DOTS_FRAME = len(ROLLS) + 1

RADIAL = Distortion(-0.12, 0.025, 0.0, 0.0, -0.004, reference_focal_px=F)
TANGENTIAL = Distortion(-0.12, 0.025, 0.0035, -0.0025, -0.004, reference_focal_px=F)
DIVISION = Distortion(-0.09, division=True, reference_focal_px=F)


@dataclass(frozen=True)
class Case:
    name: str
    dist: Distortion
    options: str  # GIVEN, CAMERA_FILE (opencv or json), or the estimate
    model: str  # the tracking camera's
    dots_px: float  # the largest residual allowed
    f_rel: float  # f's relative error allowed
    frames: str = ""


CASES = [
    Case("polynomial-given", RADIAL, "GIVEN", "POLYNOMIAL", 0.1, 5e-4),
    Case("brown-camera-file", TANGENTIAL, "opencv", "BROWN", 0.1, 5e-4),
    Case("division-camera-file", DIVISION, "json", "DIVISION", 0.1, 5e-4),
    Case("polynomial-estimated", RADIAL, "ESTIMATE_K1K2", "POLYNOMIAL", 0.5, 1e-3,
         frames="1,2,3"),
    Case("division-estimated", DIVISION, "ESTIMATE_DIVISION", "DIVISION", 0.5, 1e-3),
]  # fmt: skip


def _write_clip(d, dist: Distortion):
    """The pattern frames and the dots' frame of one lens: (first file, ideal grid
    points, their distorted positions)."""
    for n, roll in enumerate(ROLLS, start=1):
        img = pattern_frame((W, H), F, PP, dist, roll_deg=roll, seed=n)
        write_png(d / f"plate_{n:04d}.png", img)
    img, ideal, distorted = dots_frame((W, H), F, PP, dist)
    write_png(d / f"plate_{DOTS_FRAME:04d}.png", img)
    return d / "plate_0001.png", ideal, distorted


def _camera_file(d, dist: Distortion, fmt: str):
    K = np.array([[F, 0, PP[0]], [0, F, PP[1]], [0, 0, 1.0]])
    model = CameraModel(K, dist.coefficients, (W, H), division=dist.division)
    path = d / ("lens.yml" if fmt == "opencv" else "lens.json")
    path.write_text(format_camera(model, fmt))
    return path


def _options(case: Case, d) -> dict:
    kw = {"pattern_process": "EXACT"}  # renders: the pattern is the design
    if case.options == "GIVEN":
        coef = ",".join(f"{v:.17g}" for v in case.dist.coefficients)
        return kw | {
            "lens_distortion": "GIVEN",
            "distortion_coefficients": f"{coef}@{F}",
            "principal_point": f"{PP[0]},{PP[1]}",
        }
    if case.options in ("opencv", "json"):
        # the file's principal point and distortion: no principal_point given
        path = _camera_file(d, case.dist, case.options)
        return kw | {"lens_distortion": "CAMERA_FILE", "camera_file": str(path)}
    return kw | {
        "lens_distortion": case.options,
        "principal_point": f"{PP[0]},{PP[1]}",
    }


@pytest.fixture(scope="module")
def clip_files(tmp_path_factory):
    """Each lens's frames, drawn once: {lens name: (dir, first file, ideal,
    distorted)}."""
    out = {}
    for name, dist in (("radial", RADIAL), ("tangential", TANGENTIAL),
                       ("division", DIVISION)):  # fmt: skip
        d = tmp_path_factory.mktemp(name)
        out[id(dist)] = (d, *_write_clip(d, dist))
    return out


def _calibrated(focalgrid_addon, clip_files, case: Case, **extra):
    import bpy

    d, first, ideal, distorted = clip_files[id(case.dist)]
    clip = load_clip(first)
    kw = _options(case, d) | extra
    if case.frames:
        kw["frames"] = case.frames
    else:
        kw["frame"] = 1
    assert bpy.ops.focalgrid.calibrate_clip(clip=clip.name, **kw) == {"FINISHED"}
    return clip, d, ideal, distorted


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_the_tracking_camera_undistorts_the_dots_onto_their_grid(
    focalgrid_addon, clip_files, case, tmp_path
):
    clip, _, ideal, _ = _calibrated(focalgrid_addon, clip_files, case)
    cam = clip.tracking.camera
    assert cam.distortion_model == case.model
    assert abs(cam.focal_length_pixels / F - 1) < case.f_rel
    # Blender derives the mm from the sensor width (the clip's own, 35 mm here)
    assert cam.focal_length == pytest.approx(
        cam.focal_length_pixels * cam.sensor_width / W, rel=1e-6
    )
    assert np.hypot(*np.subtract(cam.principal_point_pixels, PP_BLENDER)) < 0.1
    assert cam.pixel_aspect == 1.0
    r = clip.focalgrid
    assert r.has_result and r.f_px == pytest.approx(cam.focal_length_pixels, 1e-6)
    assert r.ci_low_px < F < r.ci_high_px
    und = movie_distortion_render(clip, DOTS_FRAME, tmp_path / "undistorted.png")
    res = dot_residuals(und, ideal)
    print(f"{case.name}: f {cam.focal_length_pixels:.3f} px, {res}")
    assert res.found == res.total > 100
    assert res.max_px < case.dots_px, str(res)


def test_a_principal_point_not_flipped_leaves_the_dots_off(
    focalgrid_addon, clip_files, tmp_path
):
    """The control: the same camera with y counted from the top, as OpenCV's."""
    clip, _, ideal, _ = _calibrated(focalgrid_addon, clip_files, CASES[0])
    cam = clip.tracking.camera
    cam.principal_point_pixels = (PP[0] + 0.5, PP[1] + 0.5)
    und = movie_distortion_render(clip, DOTS_FRAME, tmp_path / "flipped.png")
    assert dot_residuals(und, ideal).max_px > 1.0


def test_distort_puts_ideal_dots_where_the_lens_does(
    focalgrid_addon, clip_files, tmp_path
):
    """The other way, as CG is distorted to match the plate: the grid's ideal
    dots through Movie Distortion (Distort) land where OpenCV's model puts them;
    and Blender's shift, which the Distortion Nodes take off, is the one the
    operator measures on its probe."""
    import bpy
    from clipdots import draw_dots

    from focalgrid.addon.clip import measure_output_shift

    case = CASES[1]  # BROWN: radial and tangential
    clip, _, ideal, distorted = _calibrated(focalgrid_addon, clip_files, case)
    path = write_png(tmp_path / "cg.png", draw_dots(ideal, (W, H)))
    cg = bpy.data.images.load(str(path))
    cg.colorspace_settings.name = "Non-Color"
    out = movie_distortion_render(
        clip, DOTS_FRAME, tmp_path / "d.png", undistort=False, image=cg
    )
    res = dot_residuals(out, distorted)
    assert res.found == res.total and res.max_px < 0.1, str(res)
    probe = measure_output_shift(clip, undistort=False)
    assert np.hypot(*np.subtract(probe, res.shift_px)) < 0.05, (probe, res)
    und = movie_distortion_render(clip, DOTS_FRAME, tmp_path / "u.png")
    shift = dot_residuals(und, ideal).shift_px
    probe = measure_output_shift(clip, undistort=True)
    assert np.hypot(*np.subtract(probe, shift)) < 0.05, (probe, shift)
    assert len(bpy.data.scenes) == 1  # the probe's scene is gone


def _compositor_tree(scene):
    import bpy

    if bpy.app.version >= (5, 0, 0):
        return scene.compositing_node_group
    return scene.node_tree


def test_distortion_nodes(focalgrid_addon, clip_files):
    """build_nodes: the render distorted by the clip's lens over the plate, to the
    compositor's output, the plate undistorted to a Viewer; the render size the
    clip's; built twice, the nodes are replaced, not doubled."""
    import bpy

    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    clip, *_ = _calibrated(focalgrid_addon, clip_files, CASES[0], build_nodes=True)
    assert bpy.ops.focalgrid.clip_distortion_nodes(clip=clip.name) == {"FINISHED"}
    tree = _compositor_tree(scene)
    nodes = {n.name: n for n in tree.nodes if n.name.startswith("focalgrid")}
    kinds = sorted(n.bl_idname for n in nodes.values())
    assert kinds.count("CompositorNodeMovieDistortion") == 2
    for kind in ("CompositorNodeMovieClip", "CompositorNodeRLayers",
                 "CompositorNodeAlphaOver", "CompositorNodeViewer"):  # fmt: skip
        assert kinds.count(kind) == 1, kinds

    def upstream(socket):
        """The node chain feeding ``socket`` (first input links only)."""
        chain = []
        while socket.is_linked:
            node = socket.links[0].from_node
            chain.append(node.bl_idname)
            linked = [s for s in node.inputs if s.is_linked]
            if not linked:
                break
            socket = linked[0]
        return chain

    over = nodes["focalgrid render over plate"]
    outs = [n for n in tree.nodes if n.bl_idname in (
        "NodeGroupOutput", "CompositorNodeComposite")]  # fmt: skip
    assert len(outs) == 1 and outs[0].inputs[0].links[0].from_node == over
    bg, fg = [s for s in over.inputs if s.type == "RGBA"][:2]
    assert upstream(bg) == ["CompositorNodeMovieClip"]
    chain = [k for k in upstream(fg) if k != "CompositorNodeTranslate"]
    assert chain == ["CompositorNodeMovieDistortion", "CompositorNodeRLayers"]
    distort = nodes["focalgrid distort render"]
    undistort = nodes["focalgrid undistort plate"]
    for node, kind in ((distort, "DISTORT"), (undistort, "UNDISTORT")):
        assert node.clip == clip
        if hasattr(node, "distortion_type"):
            assert node.distortion_type == kind
        else:
            assert node.inputs["Type"].default_value.upper() == kind
    viewer = nodes["focalgrid undistorted plate"]
    chain = [k for k in upstream(viewer.inputs["Image"])
             if k != "CompositorNodeTranslate"]  # fmt: skip
    assert chain == ["CompositorNodeMovieDistortion", "CompositorNodeMovieClip"]
    assert (scene.render.resolution_x, scene.render.resolution_y) == (W, H)
    assert scene.render.resolution_percentage == 100


def test_several_frames_and_the_panel(focalgrid_addon, clip_files):
    """frames="1,2,3": one joint f; the Movie Clip Editor's panel shows f ± its
    interval in px and mm (on the sensor width asked for)."""
    from focalgrid.addon.clip import FOCALGRID_PT_clip, result_lines

    case = CASES[3]
    clip, *_ = _calibrated(focalgrid_addon, clip_files, case, sensor_width=23.5)
    cam = clip.tracking.camera
    assert cam.sensor_width == pytest.approx(23.5)
    assert cam.focal_length == pytest.approx(cam.focal_length_pixels * 23.5 / W)
    r = clip.focalgrid
    assert r.frames == "1, 2, 3"
    d = json.loads(r.result_json)
    assert d["joint"]["n_views"] == 3 and len(d["frames"]) == 3
    lines = result_lines(r)
    half = 0.5 * (r.ci_high_px - r.ci_low_px)
    assert lines[0] == f"f = {r.f_px:.2f} ± {half:.2f} px (95 %)"
    assert f"{r.f_mm:.3f} ±" in lines[1] and "23.5 mm" in lines[1]
    assert lines[-1] == "frames 1, 2, 3"

    class Layout:
        def __init__(self):
            self.labels, self.ops = [], []

        def column(self, **_):
            return self

        def label(self, text=""):
            self.labels.append(text)

        def operator(self, idname, **_):
            self.ops.append(idname)
            return SimpleNamespace(clip="")

    layout = Layout()
    panel = SimpleNamespace(layout=layout)
    context = SimpleNamespace(space_data=SimpleNamespace(clip=clip))
    assert FOCALGRID_PT_clip.poll(context)
    FOCALGRID_PT_clip.draw(panel, context)
    assert layout.labels == lines
    assert "focalgrid.calibrate_clip" in layout.ops
    assert "focalgrid.export_clip_camera" in layout.ops


@pytest.mark.parametrize("case", [CASES[1], CASES[2]], ids=["brown", "division"])
def test_the_tracking_camera_exports_as_a_camera_file(
    focalgrid_addon, clip_files, case, tmp_path, capsys
):
    """Export Tracking Camera writes what ``--camera-file`` reads: the clip's f,
    OpenCV's principal point and distortion (BROWN back to k1, k2, p1, p2, k3;
    DIVISION fitted back to lambda); ``focalgrid calibrate --camera-file`` on the
    clip's frame gives f again. Camera File to Clip reads it back."""
    import bpy

    from focalgrid.calib.camera import read_camera_file
    from focalgrid.cli import main

    clip, d, *_ = _calibrated(focalgrid_addon, clip_files, case)
    cam = clip.tracking.camera
    f = cam.focal_length_pixels
    path = tmp_path / "tracking.yml"
    fmt = "opencv" if case.model == "BROWN" else "json"
    got = bpy.ops.focalgrid.export_clip_camera(
        clip=clip.name, filepath=str(path), format=fmt
    )
    assert got == {"FINISHED"}
    back = read_camera_file(path)
    assert back.image_size == (W, H)
    assert back.K[0, 0] == pytest.approx(f, rel=1e-7)
    assert back.principal_point == pytest.approx(PP, abs=1e-3)
    assert back.division == case.dist.division
    q = f / F  # the coefficients are normalised by the clip's f
    if case.model == "BROWN":
        want = case.dist.coefficients * [q**2, q**4, q, q, q**6]
        assert back.dist == pytest.approx(want, rel=1e-5, abs=1e-9)
    else:  # the division fit there and back: lambda to a fraction of a percent
        assert back.dist[0] == pytest.approx(case.dist.k1 * q**2, rel=5e-3)
    capsys.readouterr()  # Blender's reports so far
    rc = main(["calibrate", str(d / "plate_0001.png"), "--camera-file", str(path),
               "--as-built", "exact", "--json"])  # fmt: skip
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert abs(json.loads(out.out)["focal_length_px"] / F - 1) < 5e-4
    # and back into another clip's tracking camera
    other = load_clip(d / "plate_0001.png")
    assert bpy.ops.focalgrid.import_clip_camera(
        clip=other.name, filepath=str(path)
    ) == {"FINISHED"}
    oc = other.tracking.camera
    assert oc.distortion_model == case.model
    assert oc.focal_length_pixels == pytest.approx(f, rel=1e-6)
    assert tuple(oc.principal_point_pixels) == pytest.approx(PP_BLENDER, abs=1e-3)


def _state(clip) -> dict:
    cam = clip.tracking.camera
    names = ("sensor_width", "focal_length_pixels", "distortion_model", "k1", "k2",
             "k3", "brown_p1", "brown_p2", "division_k1", "pixel_aspect")  # fmt: skip
    out = {n: getattr(cam, n) for n in names}
    out["pp"] = tuple(cam.principal_point_pixels)
    out["result"] = clip.focalgrid.has_result
    return out


def test_bad_input_is_one_line_and_changes_nothing(
    focalgrid_addon, clip_files, tmp_path
):
    import bpy

    _, first, *_ = clip_files[id(RADIAL)]
    clip = load_clip(first)
    before = _state(clip)
    small = tmp_path / "small.yml"
    K = np.array([[F, 0, 100], [0, F, 80], [0, 0, 1.0]])
    small.write_text(format_camera(CameraModel(K, None, (200, 160)), "opencv"))
    blank = write_png(tmp_path / "blank_0001.png", np.full((H, W), 9000, np.uint16))
    blank_clip = load_clip(blank)
    bad = [
        ({"clip": "nope"}, "no Movie Clip named 'nope'"),
        ({"clip": clip.name, "frame": 9}, "frame 9 is not in the clip"),
        ({"clip": clip.name, "frames": "1,x"}, "not a frame number"),
        ({"clip": clip.name, "lens_distortion": "CAMERA_FILE",
          "camera_file": str(small)}, "200x160"),
        ({"clip": clip.name, "lens_distortion": "GIVEN",
          "distortion_coefficients": "a,b"}, ""),
        ({"clip": clip.name, "principal_point": "1,2,3"}, ""),
        ({"clip": blank_clip.name}, ""),
    ]  # fmt: skip
    for kw, why in bad:
        with pytest.raises(RuntimeError, match=why) as err:
            bpy.ops.focalgrid.calibrate_clip(**kw)
        assert "\n" not in str(err.value).strip(), str(err.value)
        assert _state(clip) == before, kw
    assert not blank_clip.focalgrid.has_result
    with pytest.raises(RuntimeError, match="no such camera file"):
        bpy.ops.focalgrid.import_clip_camera(clip=clip.name, filepath="/no/such")
    with pytest.raises(RuntimeError, match="200x160"):
        bpy.ops.focalgrid.import_clip_camera(clip=clip.name, filepath=str(small))
    assert _state(clip) == before
    clip.tracking.camera.principal_point_pixels = (-50.0, -50.0)
    with pytest.raises(RuntimeError, match="outside the 640x480 frame"):
        bpy.ops.focalgrid.clip_distortion_nodes(clip=clip.name)
    tree = _compositor_tree(bpy.context.scene)
    assert tree is None or not any(n.name.startswith("focalgrid") for n in tree.nodes)
    assert len(bpy.data.scenes) == 1
    clip.tracking.camera.distortion_model = "NUKE"
    with pytest.raises(RuntimeError, match="NUKE"):
        bpy.ops.focalgrid.export_clip_camera(
            clip=clip.name, filepath=str(tmp_path / "x.yml")
        )
    assert not (tmp_path / "x.yml").exists()
