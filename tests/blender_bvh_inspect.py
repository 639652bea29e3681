"""Run inside Blender: import a BVH file and print what Blender made of it as one JSON line.

    blender -b --factory-startup --python tests/blender_bvh_inspect.py -- FILE.bvh FRAME [FRAME ...]

Prints ``RESULT {json}`` with the armature's bone names, the imported action's frame
range, the scene fps and, at each FRAME (0-based BVH frame), the world head position of
every pose bone (Blender's Z-up axes).
"""
import builtins
import json
import sys

import bpy

_open = builtins.open  # Blender 3.4's BVH importer opens with mode 'rU' (gone in Python 3.11)
builtins.open = lambda f, mode="r", *a, **k: _open(f, mode.replace("U", ""), *a, **k)

args = sys.argv[sys.argv.index("--") + 1:]
path, frames = args[0], [int(f) for f in args[1:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(filepath=path, frame_start=1, use_fps_scale=False, update_scene_fps=True,
                        update_scene_duration=True, rotate_mode="NATIVE")
armature = next(o for o in bpy.data.objects if o.type == "ARMATURE")
scene = bpy.context.scene
action = armature.animation_data.action
heads = {}
for f in frames:
    scene.frame_set(scene.frame_start + f)
    heads[f] = {b.name: list(armature.matrix_world @ b.head) for b in armature.pose.bones}
print("RESULT " + json.dumps({
    "bones": [b.name for b in armature.data.bones],
    "frame_range": list(action.frame_range),
    "frame_start": scene.frame_start,
    "fps": scene.render.fps / scene.render.fps_base,
    "heads": heads,
}))
