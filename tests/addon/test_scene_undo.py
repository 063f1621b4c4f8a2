"""Generate Rig's undo, as far as the bpy module allows.

Blender's undo (``bpy.ops.ed.undo``) needs the window manager's undo stack, which
the bpy module (background mode) does not keep: ``ed.undo``'s poll fails even
after ``ed.undo_push`` (the first test records that, and turns into a real undo
test the day it works). What makes an operator safe under global (memfile) undo
is that everything it changes is ID data in ``bpy.data``, that it is flagged
``UNDO`` and that the add-on holds no Python reference to data-blocks across an
undo. The other tests show that for Generate Rig:

- its changes are the tagged rig data-blocks plus the scene camera's pose, clip
  range and depth of field and the scene's world; ``remove_rig`` and putting those
  settings back leave the file exactly as before;
- reverting to the saved .blend (the same restore of ``bpy.data`` from a file that
  memfile undo does from memory) brings back the scene as it was, and the add-on
  then works on the restored file (generate again, no stale references).
"""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.blender


def _file_state(bpy) -> dict:
    sc = bpy.context.scene
    cam = sc.camera
    return {
        "ids": {
            # orphans (no users, e.g. the startup's "Dots Stroke") are not saved
            kind: sorted(b.name for b in getattr(bpy.data, kind) if b.users)
            for kind in (
                "objects",
                "meshes",
                "materials",
                "worlds",
                "collections",
                "cameras",
                "images",
            )
        },
        "camera": cam.name,
        "pose": [tuple(round(v, 6) for v in row) for row in cam.matrix_world],
        "clip": (round(cam.data.clip_start, 6), round(cam.data.clip_end, 3)),
        "dof": cam.data.dof.use_dof,
        "world": sc.world.name if sc.world else None,
        "children": sorted(c.name for c in sc.collection.children),
    }


def test_the_bpy_module_has_no_undo_stack(focalgrid_addon):
    """Why undo is shown safe by the two tests below rather than run: in the bpy
    module ``ed.undo``'s poll fails even after ``ed.undo_push`` (no undo stack in
    background mode). If a Blender build ever has one, this fails and undo itself
    should be tested here."""
    import bpy

    bpy.ops.ed.undo_push(message="before the rig")
    assert bpy.ops.focalgrid.generate_rig() == {"FINISHED"}
    assert not bpy.ops.ed.undo.poll()


def test_generate_changes_only_rig_data_and_the_camera(focalgrid_addon):
    import bpy

    from focalgrid.addon import ids, scene

    assert "UNDO" in bpy.types.FOCALGRID_OT_generate_rig.bl_options
    sc = bpy.context.scene
    before = _file_state(bpy)
    cam = sc.camera
    saved = (cam.matrix_world.copy(), cam.data.clip_start, cam.data.clip_end)
    world = sc.world
    bpy.ops.focalgrid.generate_rig()
    after = _file_state(bpy)
    for kind, names in after["ids"].items():
        new = set(names) - set(before["ids"][kind])
        blocks = getattr(bpy.data, kind)
        assert all(blocks[n].get(ids.TAG) for n in new), (kind, new)
        assert new or kind not in ("objects", "meshes", "materials", "collections")
        # nothing removed (the startup world, replaced, is kept as an orphan)
        assert set(before["ids"][kind]) <= {b.name for b in blocks}
    # the rest: the camera pose and clip range, the world
    assert scene.remove_rig(sc) > 0
    cam.matrix_world, cam.data.clip_start, cam.data.clip_end = saved
    sc.world = world
    assert _file_state(bpy) == before


def test_revert_restores_the_file_and_the_addon_still_works(focalgrid_addon, tmp_path):
    import bpy

    from focalgrid.addon import scene

    path = tmp_path / "before.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    before = _file_state(bpy)
    bpy.ops.focalgrid.generate_rig()
    assert _file_state(bpy) != before
    bpy.ops.wm.revert_mainfile()
    assert _file_state(bpy) == before
    assert scene.rig_collection(bpy.context.scene) is None
    # the add-on holds nothing from before: it works on the restored file
    assert bpy.ops.focalgrid.generate_rig() == {"FINISHED"}
    assert scene.rig_design_json(bpy.context.scene)
