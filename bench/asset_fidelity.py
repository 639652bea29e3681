"""Asset fidelity: does a user's character come out of animacy whole?

    .venv/bin/python bench/asset_fidelity.py [--quick] [--only TEXT ...] [DATA_DIR]

For every character in ``DATA_DIR/characters/`` (gltf, fbx, obj, vrm) and ``DATA_DIR/rigged/``
(default ``../shared/data``), through ``convert`` (→ ``.glb``) and through ``animate`` with
``video/openpose_video.avi`` (tracked once, its motion put on every character), prints a
markdown table row per output: input → output counts of meshes, primitives, materials,
textures, UV sets, morph targets, bones and clips; whether the file's own rig was kept; the
Khronos validator's errors; Blender 3.4's counts after importing the output (meshes,
materials, images, UV layers, shape keys, bones, actions; "-" without Blender) against
its import of the user's file itself (glTF, FBX and OBJ through Blender's own importers;
"refused" for the ASCII FBX Blender 3.4 cannot read); and, for ``animate``, the preview's
coverage: the fraction of the character panel the character covers, least over the frames
(target ≥ 1 %).

Writes the outputs and the contact sheet ``bench/out/assets.png`` (input, converted and
animated output per row at the file's bind or default pose, rendered with their
base-colour textures, :func:`animacy.io.asset_gltf.preview_surface`).
``--quick``: two characters and the video's first 12 frames. ``--only TEXT``: the characters
whose path (relative to DATA_DIR) contains TEXT (repeatable); their contact sheet is
``bench/out/assets_only.png``, so the whole run's sheet stays.
"""
from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

from animacy.asset import CharacterAsset
from animacy.eval.blender import BlenderUnavailable, run_blender_script
from animacy.io.asset_gltf import preview_surface, read_asset, write_asset_glb
from animacy.io.gltf_validate import ValidatorUnavailable, validate_gltf
from animacy.pipeline import StageLog, capture_stage, follow_cameras, map_stage, output_stage, rig_stage, transfer_stage

ROOT = Path(__file__).resolve().parent
OUT = ROOT / "out" / "assets"
BLENDER_SCRIPT = ROOT / "blender_counts.py"
COUNTS = ("meshes", "primitives", "materials", "textures", "uv sets", "morph targets", "bones", "clips")
BLENDER_COUNTS = ("meshes", "materials", "images", "uv_layers", "shape_keys", "bones", "actions")
PANEL = 480  # the preview's character panel (write_preview's default size)
BACKGROUND = np.array([237, 242, 247])  # write_preview's background, (0.93, 0.95, 0.97) in 8 bits
QUICK_CHARACTERS = ("characters/gltf/Horse.glb", "rigged/CesiumMan.glb")


def characters(data: Path, quick: bool) -> list[Path]:
    if quick:
        return [data / c for c in QUICK_CHARACTERS]
    found = [p for folder in ("gltf", "fbx", "obj", "vrm") for p in sorted((data / "characters" / folder).rglob("*"))
             if p.suffix.lower() in (".glb", ".gltf", ".vrm", ".fbx", ".obj")]
    return found + sorted(p for p in (data / "rigged").iterdir() if p.suffix.lower() in (".glb", ".gltf"))


def counts(asset: CharacterAsset) -> dict[str, int]:
    """The :data:`COUNTS` of an asset's document."""
    gltf = asset.document.gltf
    primitives = [p for m in gltf.meshes for p in m.primitives]
    uv_sets = sum(sum(getattr(p.attributes, f"TEXCOORD_{k}", None) is not None for k in range(8)) for p in primitives)
    return dict(zip(COUNTS, (
        len(gltf.meshes), len(primitives), len(gltf.materials), len(gltf.textures), uv_sets,
        sum(len(p.targets or []) for p in primitives), len({j for s in gltf.skins for j in s.joints}), len(gltf.animations),
    )))


def blender_counts(path: Path) -> dict | None:
    """What Blender 3.4 holds after importing ``path``; None without Blender or when its
    importer refuses the file (ASCII FBX)."""
    try:
        return run_blender_script(BLENDER_SCRIPT, path)
    except (BlenderUnavailable, RuntimeError):
        return None


def validator_errors(path: Path) -> str:
    try:
        return str(validate_gltf(path)["errors"])
    except ValidatorUnavailable:
        return "-"


def coverage(preview: Path) -> float:
    """Least fraction, over the frames of a preview video, of its character panel (the
    right ``PANEL`` columns) that differs from the background."""
    from animacy.io.video import read_frames

    least = 1.0
    for _, frame in read_frames(preview):
        panel = frame[:, -PANEL:].astype(int)
        least = min(least, float((np.abs(panel - BACKGROUND).max(axis=-1) > 12).mean()))
    return least


# --------------------------------------------------------------------------- contact sheet
def still(asset: CharacterAsset, size: int = 200) -> np.ndarray:
    """The asset at its bind/default pose, textured, from the preview camera."""
    from animacy.render import Renderer

    camera = follow_cameras(asset.vertices[None], size, size)[0]
    colours, texturing = preview_surface(asset)
    with Renderer(size, size) as renderer:
        return renderer.render([(asset.vertices.astype(np.float32), asset.faces, colours, None, texturing)], camera,
                               background=(1.0, 1.0, 1.0))


def contact_sheet(rows: list[tuple[str, list[np.ndarray]]], path: Path) -> None:
    from PIL import Image, ImageDraw

    size, label = 200, 16
    sheet = Image.new("RGB", (3 * size, len(rows) * (size + label)), "white")
    draw = ImageDraw.Draw(sheet)
    for r, (name, images) in enumerate(rows):
        top = r * (size + label)
        draw.text((4, top + 2), f"{name}: input | convert | animate", fill=(0, 0, 0))
        for c, image in enumerate(images):
            sheet.paste(Image.fromarray(image), (c * size, top + label))
    sheet.save(path)


# --------------------------------------------------------------------------- the table
def first_frames(video: Path, count: int, target: Path) -> Path:
    """The first ``count`` frames of ``video`` as a new video ``target``."""
    from animacy.io.video import VideoWriter, probe, read_frames

    with VideoWriter(target, probe(video).fps) as out:
        for n, (_, frame) in enumerate(read_frames(video)):
            if n == count:
                break
            out.write(frame)
    return target


def animate_character(path: Path, asset: CharacterAsset, track, human, video: Path, target: Path, preview: Path) -> bool:
    """``animate``'s stages after the capture for one character; returns whether its own rig was kept."""
    from animacy.retarget.transfer import typical_keyframe

    log = StageLog()
    rig = asset.rig if asset.rig is not None else rig_stage(log, None, asset.vertices, asset.faces, path)
    pairs, key, chains = map_stage(log, None, rig, human.num_frames, default_keyframe=typical_keyframe(human.world_positions()),
                                   asset=asset)
    motion = transfer_stage(log, None, track, human, rig, pairs, key, chains)
    output_stage(log, None, rig, motion, target, preview=preview, video=video, track=track, forward=chains.forward, asset=asset)
    return rig is asset.rig


def run(data: Path, quick: bool, only: list[str] | None = None) -> list[dict]:
    OUT.mkdir(parents=True, exist_ok=True)
    video = data / "video" / "openpose_video.avi"
    if quick:
        video = first_frames(video, 12, OUT / "video_12_frames.mp4")
    track, human = capture_stage(StageLog(), None, video)
    results, sheet = [], []
    for path in characters(data, quick):
        name = path.relative_to(data).as_posix()
        if only and not any(text in name for text in only):
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            asset = read_asset(path)
        before = counts(asset)
        blender_in = blender_counts(path)  # the user's file as Blender imports it, the reference
        images = [still(asset)]
        stem = f"{path.stem}_{path.suffix.lstrip('.').lower()}"  # spider.fbx and spider.obj apart
        for how in ("convert", "animate"):
            out = OUT / f"{stem}_{how}.glb"
            row = {"character": name, "path": how, "before": before, "blender in": blender_in, "coverage": None}
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    if how == "convert":
                        write_asset_glb(out, asset, asset.rig)
                        row["rig kept"] = asset.rig is not None
                    else:
                        preview = OUT / f"{stem}_preview.mp4"
                        row["rig kept"] = animate_character(path, asset, track, human, video, out, preview)
                        row["coverage"] = coverage(preview)
                    written = read_asset(out)
            except Exception as err:  # a row per failure, the bench goes on
                row["error"] = f"{type(err).__name__}: {err}"[:120]
                results.append(row)
                images.append(np.full_like(images[0], 255))
                continue
            row.update(after=counts(written), errors=validator_errors(out), blender=blender_counts(out))
            images.append(still(written))
            results.append(row)
        sheet.append((name, images))
    contact_sheet(sheet, ROOT / "out" / ("assets_only.png" if only else "assets.png"))
    return results


def markdown(results: list[dict]) -> str:
    head = ["character", "path", *COUNTS, "rig kept", "validator errors", "Blender in → out (" + "/".join(BLENDER_COUNTS) + ")", "preview coverage"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in results:
        if "error" in row:
            lines.append(f"| {row['character']} | {row['path']} | " + " | ".join(["-"] * (len(head) - 3)) + f" | {row['error']} |")
            continue
        cells = [f"{row['before'][k]} → {row['after'][k]}" for k in COUNTS]
        blender = "-" if row["blender"] is None else "/".join(str(row["blender"][k]) for k in BLENDER_COUNTS)
        source = "refused" if row["blender in"] is None else "/".join(str(row["blender in"][k]) for k in BLENDER_COUNTS)
        blender = f"{source} → {blender}"
        cover = "" if row["coverage"] is None else f"{100 * row['coverage']:.2f} %"
        lines.append(f"| {row['character']} | {row['path']} | " + " | ".join(cells)
                     + f" | {'yes' if row['rig kept'] else 'no'} | {row['errors']} | {blender} | {cover} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", nargs="?", type=Path, default=ROOT.parents[1] / "shared" / "data")
    parser.add_argument("--quick", action="store_true", help="two characters, the video's first 12 frames")
    parser.add_argument("--only", action="append", metavar="TEXT", help="only the characters whose path contains TEXT")
    args = parser.parse_args(argv)
    results = run(args.data, args.quick, args.only)
    print(markdown(results))
    return results


if __name__ == "__main__":
    main(sys.argv[1:])
