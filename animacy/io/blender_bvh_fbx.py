"""Run inside Blender: import a human BVH and export it as FBX (armature and its action).

    blender -b --factory-startup --python animacy/io/blender_bvh_fbx.py -- IN.bvh OUT.fbx [TRAVEL.json]

TRAVEL.json, when given, is the per-frame horizontal travel ``[[x, y, z], …]`` (the BVH's
y-up axes) keyed on the armature object's location (``--root-motion object``). Prints
``RESULT {json}`` with the bone names and the frame range exported.
"""
import builtins
import json
import sys

import bpy

_open = builtins.open  # Blender 3.4's BVH importer opens with mode 'rU' (gone in Python 3.11)
builtins.open = lambda f, mode="r", *a, **k: _open(f, mode.replace("U", ""), *a, **k)

args = sys.argv[sys.argv.index("--") + 1:]
source, target = args[:2]
bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)  # an empty scene (read_factory_settings: 8x slower)
bpy.ops.import_anim.bvh(filepath=source, frame_start=1, use_fps_scale=False, update_scene_fps=True,
                        update_scene_duration=True, rotate_mode="NATIVE")
armature = next(o for o in bpy.data.objects if o.type == "ARMATURE")
scene = bpy.context.scene
first, last = (int(v) for v in armature.animation_data.action.frame_range)
scene.frame_start, scene.frame_end = first, last
# The exporter writes each bone's transform at the current frame, which importers take as
# the rest: key the BVH rest (the T-pose) on the frame before the clip and export from there.
rest_frame = first - 1
for bone in armature.pose.bones:
    bone.matrix_basis.identity()
    rotation = "rotation_quaternion" if bone.rotation_mode == "QUATERNION" else "rotation_euler"
    for path in ("location", rotation):
        bone.keyframe_insert(path, frame=rest_frame)
if len(args) > 2:
    with _open(args[2]) as f:
        travel = json.load(f)
    armature.location = (0.0, 0.0, 0.0)
    armature.keyframe_insert("location", frame=rest_frame)
    for frame, (x, y, z) in enumerate(travel, start=first):
        armature.location = (x, -z, y)  # the importer's axes: BVH -Z forward, Y up
        armature.keyframe_insert("location", frame=frame)
scene.frame_set(rest_frame)
bpy.ops.export_scene.fbx(filepath=target, object_types={"ARMATURE"}, add_leaf_bones=False, bake_anim=True,
                         bake_anim_use_all_actions=False, bake_anim_use_nla_strips=False,
                         bake_anim_force_startend_keying=True, bake_anim_simplify_factor=0.0)
print("RESULT " + json.dumps({"bones": [b.name for b in armature.data.bones],
                              "frame_range": [scene.frame_start, scene.frame_end]}))
