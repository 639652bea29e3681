"""Skin-weight speed: ours against Blender's automatic weights on the same inputs.

Two RigNet characters with their ground-truth skeletons, remeshed to about 5k, 50k and
500k triangles (midpoint subdivision, then quadric decimation to the target), so the
skeleton stays the same while the mesh grows. Ours is timed in this process (arrays in,
sparse weights out), Blender's ``parent_set(type='ARMATURE_AUTO')`` in a headless
Blender subprocess started right after ours for the same case, so that both run under
the same load (start-up, mesh building and reading the vertex groups back excluded);
both keep the best of ``--repeat`` runs (one run at 500k), which damps the noise of a
shared machine. Wall and CPU time (all threads) are both printed, with the load
average: under load the CPU-time ratio is the steadier of the two.

    .venv/bin/python bench/skin_speed.py [--sizes 5000 50000 500000] [--no-blender]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import fast_simplification
import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from animacy.io.mesh import load_mesh  # noqa: E402
from animacy.io.rignet import read_rig_txt  # noqa: E402
from animacy.rigging.skeleton_extraction import extract_skeleton  # noqa: E402
from animacy.rigging.skinning import bone_heat_weights, bone_segments  # noqa: E402
from skin_common import blender_auto_weights, blender_available  # noqa: E402

DATA = HERE.parent.parent / "shared" / "data" / "rignet"
CHARACTERS = ("3318", "17364")


def remeshed(vertices: np.ndarray, faces: np.ndarray, target: int) -> tuple[np.ndarray, np.ndarray]:
    """The mesh subdivided past ``2 × target`` triangles, then decimated to about ``target``."""
    v, f = vertices, faces
    while len(f) < 2 * target:
        v, f = trimesh.remesh.subdivide(v, f)
    v, f = fast_simplification.simplify(v, f, target_reduction=1.0 - target / len(f))
    return np.asarray(v, np.float64), np.asarray(f, np.int64)


def repeats(repeat: int, size: int) -> int:
    """Runs per case: ``repeat``, but one for the largest meshes."""
    return repeat if size < 200000 else 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[5000, 50000, 500000])
    parser.add_argument("--repeat", type=int, default=3, help="runs of ours per case (best is kept)")
    parser.add_argument("--no-blender", action="store_true")
    args = parser.parse_args()
    use_blender = blender_available() and not args.no_blender

    load_before = os.getloadavg()[0]
    cases = []
    blender_total = 0.0
    for name in CHARACTERS:
        vertices, faces = load_mesh(DATA / f"{name}_ori.obj")
        skeleton, _ = read_rig_txt(DATA / f"{name}_ori_rig.txt", num_vertices=len(vertices))
        for size in args.sizes:
            v, f = remeshed(vertices, faces, size)
            best = best_cpu = np.inf
            for _ in range(repeats(args.repeat, size)):
                start, cpu_start = time.perf_counter(), time.process_time()
                weights = bone_heat_weights(v, f, skeleton)
                best = min(best, time.perf_counter() - start)
                best_cpu = min(best_cpu, time.process_time() - cpu_start)
            case = {"name": name, "size": size, "vertices": v, "faces": f, "skeleton": skeleton,
                    "ours": best, "ours_cpu": best_cpu, "empty": int(np.sum(np.diff(weights.indptr) == 0))}
            if use_blender:
                _, seconds, total, cpu_seconds = blender_auto_weights(
                    [(v, f, bone_segments(skeleton), skeleton.num_joints)], repeats=[repeats(args.repeat, size)])
                case["blender"], case["blender_cpu"] = seconds[0], cpu_seconds[0]
                blender_total += total
            # the whole binding step of `animacy rig`: extracted skeleton, then its weights
            start = time.perf_counter()
            extracted = extract_skeleton(v, f)
            skeleton_seconds = time.perf_counter() - start
            start = time.perf_counter()
            bone_heat_weights(v, f, extracted)
            rig_weights_seconds = time.perf_counter() - start
            case.update({"extract": skeleton_seconds, "rig_weights": rig_weights_seconds,
                         "rig_joints": extracted.num_joints})
            cases.append(case)

    header = (f"{'model':>6} {'faces':>7} {'verts':>7} {'bones':>5} {'ours s':>7} {'blender s':>9} {'speed-up':>8}"
              f" {'ours cpu':>8} {'bl. cpu':>7} {'cpu x':>6} | {'extract s':>9} {'joints':>6} {'weights s':>9} {'rig total':>9}")
    print(header)
    print("-" * len(header))
    for c in cases:
        bones = len(bone_segments(c["skeleton"]))
        blender = c.get("blender")
        ratio = f"{blender / c['ours']:7.1f}x" if blender else "       -"
        blender_text = f"{blender:9.2f}" if blender else "        -"
        cpu = c.get("blender_cpu")
        cpu_text = f"{cpu:7.2f} {cpu / c['ours_cpu']:5.1f}x" if cpu else "      -      -"
        print(f"{c['name']:>6} {len(c['faces']):7d} {len(c['vertices']):7d} {bones:5d} {c['ours']:7.2f} {blender_text} {ratio}"
              f" {c['ours_cpu']:8.2f} {cpu_text} | {c['extract']:9.2f} {c['rig_joints']:6d} {c['rig_weights']:9.2f} {c['extract'] + c['rig_weights']:9.2f}")
    print("left: weights for the ground-truth skeleton, ours vs Blender; right: `animacy rig`'s binding"
          " step, skeleton extraction then weights for the extracted skeleton")
    if use_blender:
        print(f"(Blender subprocesses' wall time, start-up and mesh building included: {blender_total:.1f} s)")
    print(f"1-minute load average on {os.cpu_count()} cores: {load_before:.1f} at the start, {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
