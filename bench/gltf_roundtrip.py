"""glTF round trip on the real rigged models: import, export, validate, re-import.

    .venv/bin/python bench/gltf_roundtrip.py [DATA_DIR]

For each file in ``DATA_DIR/rigged`` (default ``../shared/data/rigged``) prints the joints,
vertices, triangles, clips and frames read, the largest vertex distance between the
original import and the re-import over every frame of every clip (skinned with
:func:`animacy.rig.deform`) relative to the model's bounding-box diagonal, the Khronos
glTF-Validator summary of the exported ``.glb`` (written to ``bench/out/gltf/``) and of the
original file, and the read/write times.
"""
from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from animacy.io.gltf import read_gltf, write_glb
from animacy.io.gltf_validate import summary, validate_gltf
from animacy.rig import deform

ROOT = Path(__file__).resolve().parents[1]


def main(data_dir: Path) -> None:
    out_dir = ROOT / "bench" / "out" / "gltf"
    table = Table(title="glTF import → export → import")
    for column in ("file", "joints", "vertices", "triangles", "clips", "frames", "max re-export error / size",
                   "exported glb (validator)", "original file (validator)", "read s", "write s", "import warnings"):
        table.add_column(column)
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
        table.add_row(
            path.name, str(rig.skeleton.num_joints), str(rig.num_vertices), str(len(rig.faces)), str(len(motions)),
            str(sum(m.num_frames for m in motions.values())), f"{error:.2e}",
            summary(validate_gltf(exported)), summary(validate_gltf(path)),
            f"{read_s:.2f}", f"{write_s:.2f}", str(len({str(w.message) for w in caught})),
        )
    Console(width=250).print(table)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT.parent / "shared" / "data")
