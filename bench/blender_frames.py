"""Run inside Blender: set the scene's frame rate, import a glTF file, print its actions'
frame ranges as one JSON line (``RESULT {...}``).

    blender -b --factory-startup --python bench/blender_frames.py -- FILE.glb FPS
"""
import json
import sys

import numpy

numpy.bool = bool  # Blender 3.4's glTF importer uses the alias removed in numpy 1.24

import bpy  # noqa: E402

path, fps = sys.argv[sys.argv.index("--") + 1:][:2]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.context.scene.render.fps = int(round(float(fps)))
bpy.context.scene.render.fps_base = 1.0
bpy.ops.import_scene.gltf(filepath=path, merge_vertices=False)
armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
print("RESULT " + json.dumps({
    "actions": {a.name: list(a.frame_range) for a in bpy.data.actions},
    "fps": bpy.context.scene.render.fps,
    "bones": [len(a.data.bones) for a in armatures],
    "meshes": [[len(o.data.vertices), len(o.data.polygons)] for o in bpy.data.objects if o.type == "MESH"],
}))
