"""glTF round trip on the real rigged models: import, export, validate, re-import, Blender.

    .venv/bin/python bench/gltf_roundtrip.py [DATA_DIR]

For each file in ``DATA_DIR/rigged`` (default ``../shared/data/rigged``) prints:

* joints, vertices, triangles, clips and frames read by :func:`animacy.io.gltf.read_gltf`;
* **re-export**: the largest vertex distance between the original import and the
  re-import of our ``.glb`` (``bench/out/gltf/``) over every frame of every clip, skinned
  with :func:`animacy.rig.deform`, relative to the model's bounding-box diagonal;
* **Blender**: headless Blender 3.4 imports the original file (and our export) and
  deforms it with its own armature code at 4 frames of the first clip; the Hausdorff
  distance between its vertices and ours, relative to the model size ("-" without Blender);
* the Khronos glTF-Validator summary of our ``.glb`` and of the original file.
"""
from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table
from scipy.spatial import cKDTree

from animacy.eval.blender import BlenderUnavailable, run_blender_script
from animacy.io.gltf import read_gltf, write_glb
from animacy.io.gltf_validate import summary, validate_gltf
from animacy.rig import deform

ROOT = Path(__file__).resolve().parents[1]
BLENDER_SCRIPT = ROOT / "tests" / "blender_inspect.py"


def blender_distance(path: Path, rig, motion) -> float | None:
    """Hausdorff distance / model size between Blender's and our deformed vertices, worst of 4 frames."""
    frames = [0, motion.num_frames // 3, 2 * motion.num_frames // 3, motion.num_frames - 1]
    try:
        seen = run_blender_script(BLENDER_SCRIPT, path, *(repr(f / motion.fps) for f in frames))
    except BlenderUnavailable:
        return None
    ours = deform(rig, motion.world_transforms()[frames])
    size = float(np.linalg.norm(np.ptp(rig.vertices, axis=0)))
    worst = 0.0
    for k in range(len(frames)):
        theirs = np.asarray(seen["posed_all"][k])
        worst = max(worst, cKDTree(theirs).query(ours[k])[0].max(), cKDTree(ours[k]).query(theirs)[0].max())
    return worst / size


def main(data_dir: Path) -> None:
    out_dir = ROOT / "bench" / "out" / "gltf"
    figures = Table(title="glTF import -> export -> import (errors relative to the model's bounding-box diagonal)")
    for column in ("file", "joints", "vertices", "triangles", "clips", "frames", "re-export max err",
                   "Blender vs ours (original)", "Blender vs ours (export)", "read s", "write s"):
        figures.add_column(column)
    validation = Table(title="Khronos glTF-Validator")
    for column in ("file", "our export", "original file", "import warnings"):
        validation.add_column(column)
    for path in sorted((data_dir / "rigged").iterdir()):
        if path.suffix.lower() not in (".glb", ".gltf"):
            continue
        start = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            rig, motions = read_gltf(path)
        read_s = time.perf_counter() - start
        exported = out_dir / f"{path.stem}.glb"
        start = time.perf_counter()
        write_glb(exported, rig, motions, name=path.stem)
        write_s = time.perf_counter() - start
        rig2, motions2 = read_gltf(exported)
        size = float(np.linalg.norm(np.ptp(rig.vertices, axis=0)))
        error = float(np.abs(rig2.vertices - rig.vertices).max()) / size
        for clip, motion in motions.items():
            posed = deform(rig, motion.world_transforms())
            again = deform(rig2, motions2[clip].world_transforms())
            error = max(error, float(np.abs(posed - again).max()) / size)
        first = next(iter(motions))
        original_b = blender_distance(path, rig, motions[first])
        export_b = blender_distance(exported, rig2, motions2[first])
        figures.add_row(
            path.name, str(rig.skeleton.num_joints), str(rig.num_vertices), str(len(rig.faces)), str(len(motions)),
            str(sum(m.num_frames for m in motions.values())), f"{error:.1e}",
            "-" if original_b is None else f"{original_b:.1e}", "-" if export_b is None else f"{export_b:.1e}",
            f"{read_s:.2f}", f"{write_s:.2f}",
        )
        validation.add_row(path.name, summary(validate_gltf(exported)), summary(validate_gltf(path)),
                           "; ".join(sorted({str(w.message).split(": ", 1)[1] for w in caught})) or "none")
    console = Console(width=160)
    console.print(figures)
    console.print(validation)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT.parent / "shared" / "data")
