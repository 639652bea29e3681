"""Run inside Blender: import an FBX, OBJ or glTF file and print what Blender made of it.

    blender -b --factory-startup --python bench/blender_counts.py -- FILE

Prints ``RESULT {json}``: mesh objects, used materials, images, UV layers (summed over
meshes), shape keys (excluding each mesh's basis), bones, actions, vertices, the height of
the meshes' world bounding box in metres (Blender is Z-up) and the importer's own time in
seconds: the counts a user sees in Blender (``bench/fbx_readers.py``,
``bench/asset_fidelity.py``).
"""
import json
import sys
import time

import numpy

numpy.bool = bool  # Blender 3.4's glTF importer uses the alias removed in numpy 1.24

import bpy  # noqa: E402
from mathutils import Vector  # noqa: E402

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
started = time.perf_counter()
suffix = path.lower().rsplit(".", 1)[-1]
if suffix == "fbx":
    bpy.ops.import_scene.fbx(filepath=path)
elif suffix == "obj":
    bpy.ops.import_scene.obj(filepath=path, use_split_objects=True, use_split_groups=True)
else:
    bpy.ops.import_scene.gltf(filepath=path, merge_vertices=False)
seconds = time.perf_counter() - started
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
keys = [m.data.shape_keys for m in meshes if m.data.shape_keys is not None]
heights = [(o.matrix_world @ Vector(corner)).z for o in meshes for corner in o.bound_box]
print("RESULT " + json.dumps({
    "meshes": len(meshes),
    "materials": len([m for m in bpy.data.materials if m.users]),
    "images": len([i for i in bpy.data.images if i.users and i.type == "IMAGE"]),
    "uv_layers": sum(len(m.data.uv_layers) for m in meshes),
    "shape_keys": sum(len(k.key_blocks) - 1 for k in keys),
    "bones": sum(len(o.data.bones) for o in bpy.data.objects if o.type == "ARMATURE"),
    "actions": len(bpy.data.actions),
    "vertices": sum(len(m.data.vertices) for m in meshes),
    "height_m": max(heights) - min(heights) if heights else 0.0,
    "import_s": seconds,
}))
