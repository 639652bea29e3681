"""Blender's "Automatic Weights" (bone heat) on given meshes and bones, run headless.

Run by the skinning benchmarks, not by hand::

    blender -b --factory-startup --python-exit-code 1 -P bench/blender_auto_weights.py -- JOBS.txt

``JOBS.txt`` holds one ``INPUT.npz OUTPUT.npz [REPEAT]`` line per mesh, so that one
Blender start serves many meshes; with REPEAT > 1 the binding is redone that many times
and the fastest time is kept. Each input has ``vertices (V, 3)``, ``faces (T, 3)``, ``heads (B, 3)``
and ``tails (B, 3)`` (one Blender bone per segment). Each output gets ``weights (V, B)``
float32 (the vertex groups; a vertex Blender left unweighted has an all-zero row),
``seconds``: the wall time of ``parent_set(type='ARMATURE_AUTO')`` alone (the best of
REPEAT runs), and ``cpu_seconds``: its CPU time (all threads; the best of REPEAT runs).
"""
import sys
import time

import bpy
import numpy as np


def clear_scene():
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj, do_unlink=True)
    for block in (bpy.data.meshes, bpy.data.armatures):
        for item in list(block):
            block.remove(item)


def auto_weights(vertices, faces, heads, tails):
    clear_scene()
    scene = bpy.context.scene
    mesh = bpy.data.meshes.new("mesh")
    mesh.from_pydata(vertices.tolist(), [], faces.tolist())  # keeps the vertex order
    mesh.update()
    mesh_obj = bpy.data.objects.new("mesh", mesh)
    scene.collection.objects.link(mesh_obj)
    armature = bpy.data.armatures.new("armature")
    arm_obj = bpy.data.objects.new("armature", armature)
    scene.collection.objects.link(arm_obj)
    bpy.context.view_layer.objects.active = arm_obj
    bpy.ops.object.mode_set(mode="EDIT")
    scale = float(np.linalg.norm(np.ptp(vertices, axis=0))) or 1.0
    for i, (head, tail) in enumerate(zip(heads, tails)):
        bone = armature.edit_bones.new(f"b{i}")
        bone.head = head.tolist()
        if np.linalg.norm(tail - head) < 1e-6 * scale:  # Blender deletes zero-length bones
            tail = head + np.array([0.0, 0.0, 1e-3 * scale])
        bone.tail = tail.tolist()
        bone.use_deform = True
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.ops.object.select_all(action="DESELECT")
    mesh_obj.select_set(True)
    arm_obj.select_set(True)
    bpy.context.view_layer.objects.active = arm_obj
    start, cpu_start = time.perf_counter(), time.process_time()
    bpy.ops.object.parent_set(type="ARMATURE_AUTO")
    seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - cpu_start
    weights = np.zeros((len(vertices), len(heads)), dtype=np.float32)
    column = {g.index: int(g.name[1:]) for g in mesh_obj.vertex_groups}
    for vertex in mesh_obj.data.vertices:
        for g in vertex.groups:
            weights[vertex.index, column[g.group]] = g.weight
    return weights, seconds, cpu_seconds


def main():
    jobs = sys.argv[sys.argv.index("--") + 1]
    with open(jobs) as handle:
        pairs = [line.split() for line in handle if line.strip()]
    for source, target, *repeat in pairs:
        data = np.load(source)
        runs = [auto_weights(data["vertices"], data["faces"], data["heads"], data["tails"])
                for _ in range(int(repeat[0]) if repeat else 1)]
        weights, seconds, cpu_seconds = runs[0][0], min(run[1] for run in runs), min(run[2] for run in runs)
        np.savez(target, weights=weights, seconds=seconds, cpu_seconds=cpu_seconds)
        print(f"blender_auto_weights: {source} {seconds:.3f}s", flush=True)


main()
