"""Skeleton extraction time against mesh size.

The armadillo (86k faces) is decimated (fast-simplification) to 5k and 50k faces and
subdivided (then decimated) to 500k; each is timed with ``extract_skeleton`` (best of
``--repeat``), for the default method and the paper's: wall-clock seconds and CPU
seconds of this process (all threads; steadier than wall time on a shared machine).
The ratio columns compare each wall time with the 5k-face run and with what n·log n
growth from it would predict. ``keep gaps`` is the default method without reopening
narrow gaps (``gap_winding=0``: one grid thinned instead of two), for that step's cost.

    .venv/bin/python bench/rig_speed.py [--repeat 3]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import trimesh

from animacy.io.mesh import load_mesh
from animacy.rigging.skeleton_extraction import extract_skeleton, simplify_mesh

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SIZES = (5_000, 50_000, 500_000)


def armadillo(faces_wanted: int) -> tuple[np.ndarray, np.ndarray]:
    """The armadillo with about ``faces_wanted`` faces: ``(V, 3)``, ``(T, 3)``."""
    vertices, faces = load_mesh(DATA / "meshes" / "libigl_armadillo.obj")
    while len(faces) < faces_wanted:
        vertices, faces = trimesh.remesh.subdivide(vertices, faces)
    return simplify_mesh(vertices, faces, faces_wanted)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    meshes = {n: armadillo(n) for n in SIZES}
    print(f"{'method':<9}{'faces':>9}{'seconds':>10}{'cpu s':>8}{'x 5k':>8}{'n log n':>9}{'joints':>8}")
    for label, method, params in (("default", "default", {}), ("keep gaps", "default", {"gap_winding": 0}),
                                  ("paper", "paper", {})):
        base = None
        for n, (vertices, faces) in meshes.items():
            best, best_cpu = np.inf, np.inf
            for _ in range(args.repeat):
                start, start_cpu = time.perf_counter(), time.process_time()
                skeleton = extract_skeleton(vertices, faces, method=method, **params)
                best = min(best, time.perf_counter() - start)
                best_cpu = min(best_cpu, time.process_time() - start_cpu)
            if base is None:
                base = (len(faces), best)
            ratio = best / base[1]
            nlogn = len(faces) * np.log(len(faces)) / (base[0] * np.log(base[0]))
            print(f"{label:<9}{len(faces):>9}{best:>10.3f}{best_cpu:>8.2f}{ratio:>8.2f}{nlogn:>9.2f}{skeleton.num_joints:>8}")


if __name__ == "__main__":
    main()
