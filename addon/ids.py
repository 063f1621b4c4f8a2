"""Names shared by the add-on: operator idnames, panel ids, data-block names.

Kept in one place so that the panel, the tests and the packaging tests spell them
the same way; these idnames are part of the add-on's public interface.
"""

#: Operator idnames (``bpy.ops.focalgrid.<name>``).
OP_GENERATE_RIG = "focalgrid.generate_rig"
OP_RENDER_VERIFY = "focalgrid.render_verify"
OP_EXPORT_FABRICATION = "focalgrid.export_fabrication"
OP_CALIBRATE_IMAGE = "focalgrid.calibrate_image"
#: ``File › Import › focalgrid camera`` (``addon/camera_import.py``).
OP_IMPORT_CAMERA = "focalgrid.import_camera"
#: Keyframe the scene camera's lens from a per-frame CSV (``addon/zoom.py``).
OP_KEYFRAME_LENS = "focalgrid.keyframe_lens"
#: A Movie Clip's tracking camera (``addon/clip.py``).
OP_CALIBRATE_CLIP = "focalgrid.calibrate_clip"
OP_IMPORT_CLIP_CAMERA = "focalgrid.import_clip_camera"
OP_EXPORT_CLIP_CAMERA = "focalgrid.export_clip_camera"
OP_CLIP_DISTORTION_NODES = "focalgrid.clip_distortion_nodes"

#: Sidebar panel.
PANEL_MAIN = "FOCALGRID_PT_main"
PANEL_RENDER = "FOCALGRID_PT_render"
PANEL_RESULT = "FOCALGRID_PT_result"
PANEL_CATEGORY = "focalgrid"
#: The Movie Clip Editor's panel (sidebar, Track tab).
PANEL_CLIP = "FOCALGRID_PT_clip"

#: Name of the collection that holds the rig, and of the rig's objects.
RIG_COLLECTION = "focalgrid rig"
OBJ_PLATE = "focalgrid plate"
OBJ_STROKES = "focalgrid strokes"
OBJ_LIGHT_BOX = "focalgrid light box"
#: The reference square's marks (only when asked: ``reference_square``).
OBJ_REFERENCE_SQUARE = "focalgrid reference square"
MAT_PLATE = "focalgrid plate emission"
MAT_STROKES = "focalgrid strokes"
MAT_LIGHT_BOX = "focalgrid light box"
WORLD = "focalgrid world"

#: Custom property that marks every data-block the rig builder creates.
TAG = "focalgrid_rig"
#: Custom property (on the rig collection) holding the design JSON.
DESIGN_PROP = "focalgrid_design"
#: Custom property (on the rig collection) holding the print error it was built
#: with (:class:`calib.pattern.PrintError` as JSON), only when it has one.
PRINT_ERROR_PROP = "focalgrid_print_error"
