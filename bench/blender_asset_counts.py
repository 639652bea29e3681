"""Run inside Blender: import a glTF/GLB file and print what Blender holds as one JSON line.

    blender -b --factory-startup --python bench/blender_asset_counts.py -- FILE.glb

Prints ``RESULT {json}``: mesh objects, materials, images, UV layers (summed over meshes),
shape keys (excluding each mesh's basis), bones and actions after the import; the counts
a user sees in Blender, for ``bench/asset_fidelity.py``.
"""
import json
import sys

import numpy

numpy.bool = bool  # Blender 3.4's glTF importer uses the alias removed in numpy 1.24

import bpy  # noqa: E402

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path, merge_vertices=False)
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
keys = [m.data.shape_keys for m in meshes if m.data.shape_keys is not None]
print("RESULT " + json.dumps({
    "meshes": len(meshes),
    "materials": len([m for m in bpy.data.materials if m.users]),
    "images": len(bpy.data.images),
    "uv_layers": sum(len(m.data.uv_layers) for m in meshes),
    "shape_keys": sum(len(k.key_blocks) - 1 for k in keys),
    "bones": sum(len(o.data.bones) for o in bpy.data.objects if o.type == "ARMATURE"),
    "actions": len(bpy.data.actions),
}))
