"""Shared by the skinning benchmarks: run Blender's automatic weights in a subprocess."""
from __future__ import annotations

import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from animacy.rig import limit_influences
from animacy.rigging.skinning import BoneSegments, segment_weights_to_joints

HERE = Path(__file__).resolve().parent
BLENDER_SCRIPT = HERE / "blender_auto_weights.py"


def blender_available() -> bool:
    return shutil.which("blender") is not None


def blender_auto_weights(
    cases: list[tuple[np.ndarray, np.ndarray, BoneSegments, int]],
    max_influences: int = 4,
    repeats: list[int] | None = None,
) -> tuple[list[sp.csr_matrix], list[float], float, list[float]]:
    """Blender's automatic weights for each ``(vertices, faces, segments, num_joints)``.

    Blender gets one bone per segment; the vertex groups are summed into the segments'
    joint columns and limited to ``max_influences`` like ours (rows Blender left empty
    stay empty). ``repeats`` (one per case, default 1) redoes a binding and keeps the
    fastest time.

    Returns
    -------
    weights : list of (V, J) csr_matrix
    seconds : list of float
        Time of ``parent_set(type='ARMATURE_AUTO')`` inside Blender, per case.
    total_seconds : float
        Wall time of the whole Blender subprocess (start-up, mesh building, reading back).
    cpu_seconds : list of float
        CPU time (all threads) of ``parent_set``, per case: on a shared machine it
        varies less with the load than ``seconds``.
    """
    with tempfile.TemporaryDirectory(prefix="animacy_blender_") as tmp:
        tmp = Path(tmp)
        lines = []
        for i, (vertices, faces, segments, _) in enumerate(cases):
            source, target = tmp / f"in{i}.npz", tmp / f"out{i}.npz"
            np.savez(source, vertices=vertices, faces=faces, heads=segments.starts, tails=segments.ends)
            lines.append(f"{source} {target} {repeats[i] if repeats else 1}\n")
        (tmp / "jobs.txt").write_text("".join(lines))
        start = time.perf_counter()
        subprocess.run(
            ["blender", "-b", "--factory-startup", "--python-exit-code", "1", "-P", str(BLENDER_SCRIPT),
             "--", str(tmp / "jobs.txt")],
            check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
        total = time.perf_counter() - start
        weights, seconds, cpu_seconds = [], [], []
        for i, (_, _, segments, num_joints) in enumerate(cases):
            out = np.load(tmp / f"out{i}.npz")
            w = sp.csr_matrix(segment_weights_to_joints(out["weights"].astype(np.float64), segments, num_joints))
            weights.append(limit_influences(w, max_influences))
            seconds.append(float(out["seconds"]))
            cpu_seconds.append(float(out["cpu_seconds"]))
    return weights, seconds, total, cpu_seconds
