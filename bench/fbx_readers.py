"""Character files in: what each FBX/OBJ reader keeps, and how long it takes (issue 17).

    .venv/bin/python bench/fbx_readers.py [--quick] [--markdown]

For every file in ``../shared/data/characters/fbx/`` and the spider OBJ, one row per
reader:

* ``blender`` — the counts Blender 3.4 reports after importing the source itself (the
  reference), and its importer's own seconds (the baseline, timed inside Blender);
* ``as_gltf`` — :func:`animacy.io.interchange.as_gltf` (the chosen implementations):
  the GLB's meshes, materials, images, skin joints, animations, height in metres and
  recorded unit, its Khronos validator errors, the counts Blender reports re-importing
  the GLB, and the wall seconds of the whole conversion (Blender or Assimp start-up
  included);
* ``assimp`` — ``assimp export IN OUT.glb`` alone, for comparison: the same GLB counts,
  its helper nodes (``$AssimpFbx$`` pivots), validator errors and wall seconds.

``--quick`` runs two small files (huesitos.fbx, the ASCII box).
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pygltflib

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from animacy.eval.blender import run_blender_script  # noqa: E402
from animacy.io.gltf_validate import validate_gltf  # noqa: E402
from animacy.io.interchange import UNIT_KEY, as_gltf  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "characters"
COUNTS = Path(__file__).with_name("blender_counts.py")
FILES = ["fbx/samba_dancing.fbx", "fbx/spider.fbx", "fbx/huesitos.fbx", "fbx/animation_with_skeleton.fbx",
         "fbx/box_ascii_embedded_texture.fbx", "obj/spider/spider.obj"]
QUICK = ["fbx/huesitos.fbx", "fbx/box_ascii_embedded_texture.fbx"]
COLUMNS = ["file", "reader", "meshes", "materials", "images", "bones", "clips", "height_m", "unit_m",
           "validator_errors", "helper_nodes", "blender_reimport", "seconds"]


def glb_counts(path: Path) -> dict:
    """Counts of a GLB as written: meshes, materials, images, skin joints (distinct),
    animations, world height (Y extent, trimesh), recorded unit, validator errors."""
    import trimesh

    document = pygltflib.GLTF2().load_binary(str(path))
    height = float(np.ptp(trimesh.load(str(path), force="scene").bounds[:, 1]))
    return {
        "meshes": len(document.meshes), "materials": len(document.materials), "images": len(document.images),
        "bones": len({j for s in document.skins for j in s.joints}), "clips": len(document.animations),
        "height_m": round(height, 3), "unit_m": (document.asset.extras or {}).get(UNIT_KEY, "-"),
        "validator_errors": validate_gltf(path)["errors"],
        "helper_nodes": sum("$AssimpFbx$" in (n.name or "") for n in document.nodes),
    }


def blender_counts(path: Path) -> dict | None:
    """What Blender reports after importing ``path``; None when its importer refuses it."""
    try:
        return run_blender_script(COUNTS, path)
    except RuntimeError:
        return None


def short(counts: dict | None) -> str:
    if counts is None:
        return "refused"
    return "/".join(str(counts[k]) for k in ("meshes", "materials", "images", "bones", "actions"))


def rows_for(relative: str, work: Path) -> list[dict]:
    source = DATA / relative
    rows = []
    reference = blender_counts(source)
    rows.append({"file": relative, "reader": "blender",
                 **({k: reference[k] for k in ("meshes", "materials", "images", "bones")} if reference else {}),
                 "clips": reference["actions"] if reference else "-",
                 "height_m": round(reference["height_m"], 3) if reference else "-",
                 "seconds": f"{reference['import_s']:.2f} (import)" if reference else "refused"})
    started = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = as_gltf(source, work / "as_gltf")
    seconds = time.perf_counter() - started
    rows.append({"file": relative, "reader": "as_gltf", **glb_counts(out),
                 "blender_reimport": short(blender_counts(out)), "seconds": f"{seconds:.2f}"})
    if relative.endswith(".fbx") and shutil.which("assimp"):
        target = work / "assimp" / f"{source.stem}.glb"
        target.parent.mkdir(parents=True, exist_ok=True)
        started = time.perf_counter()
        subprocess.run(["assimp", "export", str(source), str(target), "-fglb2"], capture_output=True, check=True)
        rows.append({"file": relative, "reader": "assimp", **glb_counts(target),
                     "seconds": f"{time.perf_counter() - started:.2f}"})
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two small files only")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        rows = [row for name in (QUICK if args.quick else FILES) for row in rows_for(name, Path(folder))]
    cells = [[str(row.get(c, "-")) for c in COLUMNS] for row in rows]
    if args.markdown:
        print("| " + " | ".join(COLUMNS) + " |\n|" + "---|" * len(COLUMNS))
        for line in cells:
            print("| " + " | ".join(line) + " |")
    else:
        widths = [max(len(c), *(len(line[i]) for line in cells)) for i, c in enumerate(COLUMNS)]
        print("  ".join(c.ljust(w) for c, w in zip(COLUMNS, widths)))
        for line in cells:
            print("  ".join(v.ljust(w) for v, w in zip(line, widths)))
    print("blender_reimport: meshes/materials/images/bones/actions Blender 3.4 reports importing the GLB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
