"""Run inside Blender: import a glTF file and print what Blender made of it as one JSON line.

    blender -b --factory-startup --python tests/blender_inspect.py -- FILE.glb FRAME [FRAME ...]

Prints ``RESULT {json}`` with the armatures' bone counts and names, each mesh's vertex
and polygon counts, every action's frame range, the scene fps and, for each FRAME, the
evaluated (armature-deformed) world positions of the first mesh's vertices, converted
back from Blender's Z-up to glTF's Y-up axes.
"""
import json
import sys

import numpy

numpy.bool = bool  # Blender 3.4's glTF importer uses the alias removed in numpy 1.24

import bpy  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:]
path, frames = args[0], [int(f) for f in args[1:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path, merge_vertices=False)
armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
scene = bpy.context.scene
posed = []
for frame in frames:
    scene.frame_set(frame)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = meshes[0].evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    world = evaluated.matrix_world
    # Blender (x, y, z) = glTF (x, -z, y)
    posed.append([[v[0], v[2], -v[1]] for v in (world @ vertex.co for vertex in mesh.vertices)])
    evaluated.to_mesh_clear()
result = {
    "bones": [len(a.data.bones) for a in armatures],
    "bone_names": [b.name for a in armatures for b in a.data.bones],
    "meshes": [[o.name, len(o.data.vertices), len(o.data.polygons)] for o in meshes],
    "actions": {a.name: list(a.frame_range) for a in bpy.data.actions},
    "fps": scene.render.fps / scene.render.fps_base,
    "posed": posed,
}
print("RESULT " + json.dumps(result))
