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

``--speed`` times loading and writing the 65-bone Mixamo FBX (samba_dancing.fbx, 25k
vertices, materials without textures) and a textured one, ``readyplayer.me.glb`` (67 bones,
19 textures) written as FBX by ``write_fbx`` with its textures embedded (huesitos.fbx alone
with ``--quick``), against Blender's own FBX import time, with where the time
goes: Blender's start-up and quit (an empty scene; whether its scripts are compiled to
bytecode, as setup.sh does), its importer and exporter (timed inside Blender; the
conversion's exporter leaves out the clips animacy adds from their F-curve keys), and
animacy's own glTF reading and writing. Each row gives wall seconds
and CPU seconds (this process and its children: what a busy, shared machine inflates
least). Target: ``read_asset`` and ``write_fbx`` ≤ 3 s each on 2 cores. Run it alone
(``flock /tmp/timing.lock``).
"""
from __future__ import annotations

import argparse
import resource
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

from animacy.eval.blender import blender_executable, run_blender_script  # noqa: E402
from animacy.io.asset_gltf import read_asset, write_asset_glb  # noqa: E402
from animacy.io.fbx import glb_to_fbx, write_fbx  # noqa: E402
from animacy.io.gltf_validate import validate_gltf  # noqa: E402
from animacy.io.interchange import BLENDER_TO_GLB, UNIT_KEY, as_gltf  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "characters"
COUNTS = Path(__file__).with_name("blender_counts.py")
FILES = ["fbx/samba_dancing.fbx", "fbx/spider.fbx", "fbx/huesitos.fbx", "fbx/animation_with_skeleton.fbx",
         "fbx/box_ascii_embedded_texture.fbx", "obj/spider/spider.obj"]
QUICK = ["fbx/huesitos.fbx", "fbx/box_ascii_embedded_texture.fbx"]
SPEED, QUICK_SPEED = "fbx/samba_dancing.fbx", "fbx/huesitos.fbx"
TARGET_S = 3.0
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


def cpu_seconds() -> float:
    """User and system CPU seconds of this process and its finished children."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def timed(call):
    """``(call(), wall seconds, CPU seconds)``."""
    cpu, started = cpu_seconds(), time.perf_counter()
    result = call()
    return result, time.perf_counter() - started, cpu_seconds() - cpu


def textured_fbx(work: Path) -> Path:
    """``readyplayer.me.glb`` written as FBX with its textures embedded (``write_fbx``)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        asset = read_asset(DATA / "gltf" / "readyplayer.me.glb")
    target = work / "readyplayer.me.fbx"
    write_fbx(target, asset.rig, {}, asset=asset)
    return target


def speed(source: Path, work: Path) -> None:
    """Print the ``--speed`` table for one FBX (module docstring)."""
    rows = []  # (what, wall s, CPU s or None, note)
    probe = "import bl_ui, os; print('BYTECODE', os.path.exists(bl_ui.__cached__))"  # setup.sh compiles Blender's scripts
    probed, wall, cpu = timed(lambda: subprocess.run([blender_executable(), "-b", "--factory-startup", "--python-expr", probe],
                                                      capture_output=True, text=True, check=True))
    compiled = "BYTECODE True" in probed.stdout
    rows.append(("Blender start and quit, empty scene", wall, cpu,
                 f"in every Blender call below; its scripts {'compiled' if compiled else 'NOT compiled (run setup.sh)'}"))
    reference, wall, cpu = timed(lambda: blender_counts(source))
    rows.append(("Blender's own FBX import (baseline, timed inside Blender)", reference["import_s"], None,
                 f"{reference['vertices']} vertices, {reference['bones']} bones, {reference['images']} images; "
                 f"its process {wall:.2f} s"))
    report, wall, cpu = timed(lambda: run_blender_script(BLENDER_TO_GLB, source, work / "converted.glb", work / "keys.npz"))
    keyed = report["bone_keys"]
    rows += [("  read: Blender's FBX import", report["import_s"], None, "inside the conversion"),
             ("  read: Blender's glTF export", report["export_s"], None, "inside the conversion; " + (
                 f"clips from their F-curve keys ({len(keyed)} channels), added by animacy" if keyed is not None
                 else "clips by the exporter")),
             ("  read: the conversion's Blender process", wall, cpu, "start, import, export, quit")]
    if keyed is not None:  # the same conversion with the clips through the exporter, as before
        report, wall, cpu = timed(lambda: run_blender_script(BLENDER_TO_GLB, source, work / "exporter.glb"))
        rows += [("  read: Blender's glTF export with the clips", report["export_s"], None, "the exporter's own clips, for comparison"),
                 ("  read: that conversion's Blender process", wall, cpu, "start, import, export, quit")]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        asset, read_wall, read_cpu = timed(lambda: read_asset(source))
    rows.append(("read_asset (the whole load)", read_wall, read_cpu,
                 f"{len(asset.vertices)} vertices, {len(asset.rig.skeleton.names) if asset.rig else 0} bones, "
                 f"{len(asset.document.gltf.textures)} textures"))
    clips = {"animate": next(iter(asset.clips.values()))} if asset.clips else {}
    _, wall, cpu = timed(lambda: write_asset_glb(work / "animated.glb", asset, asset.rig, clips))
    rows.append(("  write: the GLB with the clip added", wall, cpu, "animacy, in this process"))
    fps = max((clip.fps for clip in clips.values()), default=None)  # as write_fbx keys and bakes them
    report, wall, cpu = timed(lambda: glb_to_fbx(work / "animated.glb", work / "animated.fbx", fps=fps))
    rows += [("  write: Blender's glTF import", report["import_s"], None, "inside the conversion"),
             ("  write: Blender's FBX export", report["export_s"], None, "inside the conversion"),
             ("  write: the conversion's Blender process", wall, cpu, "start, import, export, quit")]
    _, write_wall, write_cpu = timed(lambda: write_fbx(work / "written.fbx", asset.rig, clips, asset=asset))
    rows.append(("write_fbx (the whole write)", write_wall, write_cpu, f"{report['bones']} bones, {report['images']} images"))
    print(f"\n{source.name}:\n| step | wall s | CPU s | note |\n|---|---|---|---|")
    for what, wall, cpu, note in rows:
        print(f"| {what} | {wall:.2f} | {'-' if cpu is None else f'{cpu:.2f}'} | {note} |")
    baseline = reference["import_s"]
    for what, wall in (("read_asset", read_wall), ("write_fbx", write_wall)):
        print(f"{what}: {wall:.2f} s wall = {wall / baseline:.1f} × Blender's own import ({baseline:.2f} s); "
              f"target ≤ {TARGET_S:g} s {'met' if wall <= TARGET_S else 'NOT met'}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two small files only")
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--speed", action="store_true", help="time loading and writing a rigged FBX instead")
    args = parser.parse_args()
    if args.speed:
        with tempfile.TemporaryDirectory() as folder:
            speed(DATA / (QUICK_SPEED if args.quick else SPEED), Path(folder))
            if not args.quick:
                speed(textured_fbx(Path(folder)), Path(folder))
        return 0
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
