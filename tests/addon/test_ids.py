"""addon/ids.py: the add-on's public names. Every operator and panel the add-on
registers carries one of them and every one of them is registered; the rig's
data-blocks are named and tagged with them."""

from __future__ import annotations

import re

import pytest

from focalgrid.addon import ids


def _names(prefix: str) -> dict[str, str]:
    return {k: v for k, v in vars(ids).items() if k.startswith(prefix)}


def test_the_names_are_distinct_and_well_formed():
    ops = _names("OP_")
    assert len(set(ops.values())) == len(ops) == 10
    for v in ops.values():
        assert re.fullmatch(r"focalgrid\.[a-z_]+", v), v  # bpy.ops.focalgrid.<name>
    panels = _names("PANEL_")
    assert all(re.fullmatch(r"FOCALGRID_PT_[a-z]+", v) for k, v in panels.items()
               if k != "PANEL_CATEGORY")  # fmt: skip
    blocks = [ids.RIG_COLLECTION, *_names("OBJ_").values(), ids.WORLD]
    assert len(set(blocks)) == len(blocks)


@pytest.mark.blender
def test_the_registered_classes_are_the_ids(focalgrid_addon):
    import bpy

    from focalgrid.addon import camera_import, clip, operators, panel, zoom

    ops = (*operators.CLASSES, *camera_import.CLASSES, *zoom.CLASSES, *clip.CLASSES)
    classes = [c for c in ops if issubclass(c, bpy.types.Operator)]
    assert {c.bl_idname for c in classes} == set(_names("OP_").values())
    for idname in _names("OP_").values():
        # registered: Blender lists it under its C-style name
        assert hasattr(bpy.types, "FOCALGRID_OT_" + idname.split(".")[1]), idname
    assert {c.bl_idname for c in panel.CLASSES} == {
        ids.PANEL_MAIN, ids.PANEL_RENDER, ids.PANEL_RESULT,
    }  # fmt: skip
    assert {c.bl_category for c in panel.CLASSES} == {ids.PANEL_CATEGORY}
    for c in panel.CLASSES:
        assert getattr(bpy.types, c.bl_idname) is c
    # the Movie Clip Editor's panel: its sidebar's Track tab, beside Blender's own
    (clip_panel,) = [c for c in clip.CLASSES if issubclass(c, bpy.types.Panel)]
    assert clip_panel.bl_idname == ids.PANEL_CLIP
    where = (clip_panel.bl_space_type, clip_panel.bl_category)
    assert where == ("CLIP_EDITOR", "Track")
    assert getattr(bpy.types, ids.PANEL_CLIP) is clip_panel


@pytest.mark.blender
def test_the_rig_is_named_and_tagged_with_them(focalgrid_addon):
    import bpy

    bpy.data.objects.remove(bpy.data.objects["Cube"])
    bpy.context.scene.render.resolution_x, bpy.context.scene.render.resolution_y = (
        480, 270,
    )  # fmt: skip
    assert bpy.ops.focalgrid.generate_rig() == {"FINISHED"}
    coll = bpy.data.collections[ids.RIG_COLLECTION]
    assert coll.get(ids.TAG) and coll.get(ids.DESIGN_PROP, "").startswith("{")
    names = {o.name for o in coll.all_objects}
    assert names == {ids.OBJ_PLATE, ids.OBJ_STROKES, ids.OBJ_LIGHT_BOX}
    for o in coll.all_objects:
        assert o.get(ids.TAG)
    materials = {m.name for m in bpy.data.materials if m.get(ids.TAG)}
    assert materials == {ids.MAT_PLATE, ids.MAT_STROKES, ids.MAT_LIGHT_BOX}
    assert bpy.context.scene.world.name == ids.WORLD
