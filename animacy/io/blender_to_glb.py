"""Run inside Blender: import a binary FBX (7.1 or later) or an OBJ with its MTL and
export it as GLB.

    blender -b --factory-startup --python animacy/io/blender_to_glb.py -- IN.fbx OUT.glb

Meshes, materials with their textures (embedded in the GLB), UVs, vertex colours, the
skin and every action (one glTF animation each) are exported; Blender's FBX importer
converts the file's unit and axes to metres, Y-up. Prints ``RESULT {json}`` with the
file's own unit in metres (``unit_metres``), the texture files Blender could not find
(``missing_images``) and the import and export seconds, or ``{"error": …}`` when the
importer refuses the file.
"""
import json
import sys
import time

import numpy

numpy.bool = bool  # Blender 3.4's glTF add-on uses the alias removed in numpy 1.24

import bpy  # noqa: E402

source, target = sys.argv[sys.argv.index("--") + 1:][:2]
bpy.ops.wm.read_factory_settings(use_empty=True)
started = time.perf_counter()
is_fbx = source.lower().endswith(".fbx")
try:
    if is_fbx:
        bpy.ops.import_scene.fbx(filepath=source, use_anim=True, use_image_search=False)
    else:  # one object per OBJ group, as the file names its parts
        bpy.ops.import_scene.obj(filepath=source, use_split_objects=True, use_split_groups=True, use_image_search=False)
except RuntimeError as err:  # the importer's report ("Version 6100 unsupported", …)
    print("RESULT " + json.dumps({"error": str(err).replace("Error: ", "").strip()}))
    sys.exit(0)
imported = time.perf_counter()

from io_scene_fbx import parse_fbx  # noqa: E402  (Blender's own FBX parser, the importer's first stage)

unit_metres = None if is_fbx else 1.0  # OBJ has no unit; animacy reads it as metres
for element in parse_fbx.parse(source)[0].elems if is_fbx else ():
    if element.id == b"GlobalSettings":
        for props in element.elems:
            for prop in props.elems:
                if prop.props and prop.props[0] == b"UnitScaleFactor":
                    unit_metres = float(prop.props[-1]) / 100.0  # FBX units are centimetres × factor

# Every armature action becomes its own glTF animation: the FBX importer assigns one
# take and leaves the others unassigned, and the glTF exporter sees only NLA strips.
armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
bone_actions = [a for a in bpy.data.actions if any(c.data_path.startswith("pose.bones") for c in a.fcurves)]
if len(armatures) == 1 and len(bone_actions) > 1:
    owner = armatures[0]
    for action in bone_actions:
        owner.animation_data.nla_tracks.new().strips.new(action.name, int(action.frame_range[0]), action)
    owner.animation_data.action = None

# Sampling the clip evaluates the scene at every frame; with the armature modifiers off
# the meshes are not deformed each time (samba_dancing's export: 41 s -> 11 s). The skin is still
# exported: it comes from the vertex groups and the armature parent, not the modifier.
for mesh in (o for o in bpy.data.objects if o.type == "MESH"):
    for modifier in mesh.modifiers:
        if modifier.type == "ARMATURE":
            modifier.show_viewport = False

# A channel with one key (a bone whose scale never changes) makes the exporter sample the
# whole armature frame by frame; a second, equal key at the clip's end lets it write the
# keys as they are (samba_dancing's export 35 s -> 21 s on a loaded machine, same curves
# to 2e-5).
for action in bone_actions:
    end = action.frame_range[1]
    for curve in action.fcurves:
        if len(curve.keyframe_points) == 1 and curve.keyframe_points[0].co[0] != end:
            only = curve.keyframe_points[0]
            curve.keyframe_points.insert(end, only.co[1], options={"FAST"}).interpolation = only.interpolation

# An image Blender could not load has no pixels (size 0 x 0); asking for the size loads it.
missing = sorted({image.filepath.replace("\\", "/").rsplit("/", 1)[-1] for image in bpy.data.images
                  if image.source == "FILE" and image.size[0] == 0})
bpy.ops.export_scene.gltf(filepath=target, export_format="GLB", export_image_format="AUTO", export_colors=True,
                          export_skins=True, export_morph=True, export_animations=True, export_nla_strips=True,
                          export_def_bones=False, export_yup=True, export_apply=False,
                          export_force_sampling=False, export_optimize_animation_size=False)
exported = time.perf_counter()
print("RESULT " + json.dumps({"unit_metres": unit_metres, "missing_images": missing,
                              "import_s": imported - started, "export_s": exported - imported}))
