"""Run inside Blender: import several BVH/FBX files, each into an empty scene, and report them.

    blender -b --factory-startup --python tests/blender_export_inspect.py -- FRAME FILE [FILE ...]

Prints ``RESULT {json}``: per file, the armature's bone names, each bone's rest head
(armature space), the world head of every pose bone and the armature object's location at
the first frame and at the 0-based FRAME after it (Blender's Z-up axes).
"""
import builtins
import json
import sys

import bpy

_open = builtins.open  # Blender 3.4's BVH importer opens with mode 'rU' (gone in Python 3.11)
builtins.open = lambda f, mode="r", *a, **k: _open(f, mode.replace("U", ""), *a, **k)

args = sys.argv[sys.argv.index("--") + 1:]
frame, paths = int(args[0]), args[1:]
report = {}
for path in paths:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if path.endswith(".bvh"):
        bpy.ops.import_anim.bvh(filepath=path, frame_start=1, use_fps_scale=False, update_scene_fps=True,
                                update_scene_duration=True, rotate_mode="NATIVE")
    else:
        bpy.ops.import_scene.fbx(filepath=path)
    armature = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    if path.endswith(".fbx"):
        # Blender's FBX importer connects a bone whose head lands on its parent's tail (the
        # hips on a root bone) and then ignores its translation; engines do not connect bones.
        bpy.context.view_layer.objects.active = armature
        bpy.ops.object.mode_set(mode="EDIT")
        for bone in armature.data.edit_bones:
            bone.use_connect = False
        bpy.ops.object.mode_set(mode="OBJECT")
    scene = bpy.context.scene
    action = armature.animation_data.action if armature.animation_data else None
    start = int(action.frame_range[0]) if action else scene.frame_start
    poses = {}
    for f in (0, frame):
        scene.frame_set(start + f)
        poses[f] = {"heads": {b.name: list(armature.matrix_world @ b.head) for b in armature.pose.bones},
                    "object": list(armature.matrix_world.translation)}
    report[path] = {
        "bones": [b.name for b in armature.data.bones],
        "rest": {b.name: list(b.head_local) for b in armature.data.bones},
        "poses": poses,
    }
print("RESULT " + json.dumps(report))
