"""Run inside Blender: import a glTF file and print what Blender made of it as one JSON line.

    blender -b --factory-startup --python tests/blender_inspect.py -- FILE.glb TIME [TIME ...]

Prints ``RESULT {json}`` with the armatures' bone counts and names, each mesh's vertex
and polygon counts, every action's frame range, the scene fps, and the evaluated
(armature-deformed) world positions, in glTF's Y-up axes, of the first mesh's vertices
(``posed``) and of all meshes' vertices (``posed_all``) at each TIME in seconds (Blender's
importer puts glTF time t at frame t × scene fps).
"""
import json
import sys

import numpy

numpy.bool = bool  # Blender 3.4's glTF importer uses the alias removed in numpy 1.24

import bpy  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:]
path, times = args[0], [float(t) for t in args[1:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path, merge_vertices=False)
armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
scene = bpy.context.scene


def evaluated_vertices(obj, depsgraph):
    """World positions of an object's deformed vertices, in glTF's Y-up axes."""
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    world = evaluated.matrix_world
    # Blender (x, y, z) = glTF (x, -z, y)
    out = [[v[0], v[2], -v[1]] for v in (world @ vertex.co for vertex in mesh.vertices)]
    evaluated.to_mesh_clear()
    return out


posed, posed_all = [], []
fps = scene.render.fps / scene.render.fps_base
for time in times:
    frame = time * fps
    scene.frame_set(int(frame), subframe=frame - int(frame))
    depsgraph = bpy.context.evaluated_depsgraph_get()
    posed.append(evaluated_vertices(meshes[0], depsgraph))
    posed_all.append([v for obj in meshes for v in evaluated_vertices(obj, depsgraph)])
result = {
    "bones": [len(a.data.bones) for a in armatures],
    "bone_names": [b.name for a in armatures for b in a.data.bones],
    "meshes": [[o.name, len(o.data.vertices), len(o.data.polygons)] for o in meshes],
    "actions": {a.name: list(a.frame_range) for a in bpy.data.actions},
    "fps": fps,
    "posed": posed,
    "posed_all": posed_all,
}
print("RESULT " + json.dumps(result))
