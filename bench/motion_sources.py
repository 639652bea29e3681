"""Motion sources (issue 17): every human motion in the shared data, retargeted onto a
Mixamo character and a RigNet character, frame count and duration kept.

    .venv/bin/python bench/motion_sources.py [--quick] [--markdown]

Sources, loaded as ``animacy retarget`` loads its MOTION
(:func:`animacy.pipeline.load_human_motion`): every BVH take in ``mocap/`` (CMU names,
metres, 120 fps) and ``mocap/cmu_cc/`` (Character Creator ``CC_Base_*`` names,
centimetres, 60 fps), and every skeletal clip of every animated character in
``characters/`` (glTF, FBX, VRM; each clip picked as ``--clip NAME`` picks it). Clips
whose skeleton is not a human's (a bent tube, a bone chain) are listed with the error
``retarget`` gives them.

Characters: ``Xbot.glb`` (a Mixamo rig, kept) and RigNet ``17364`` (a humanoid mesh with
its RigNet rig). Each is read and mapped once (the names or the proposal do not depend on
the motion); per motion, as ``retarget`` does: the key frame closest to the rest pose,
the transfer, the GLB written with the clip added. The written clip is read back from
the GLB: its key count and last key time must equal the source's frame count and
duration (``(frames - 1) / fps``).

``--quick``: two takes (one per naming) and one glTF clip, onto the RigNet character only.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import pygltflib

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"

from animacy.asset import CharacterAsset  # noqa: E402
from animacy.errors import InputError  # noqa: E402
from animacy.io.asset_gltf import read_asset  # noqa: E402
from animacy.pipeline import correspondence, load_character, load_human_motion, write_outputs  # noqa: E402
from animacy.rig import Rig  # noqa: E402
from animacy.retarget.chains import CharacterChains  # noqa: E402
from animacy.retarget.transfer import human_inputs, rest_keyframe, retarget  # noqa: E402

ANIMATED = ("gltf", "fbx", "vrm")
QUICK_SOURCES = [("mocap/cmu_cc/002_03.bvh", None), ("mocap/cmu_131_01_scaled.bvh", None),
                 ("characters/gltf/Soldier.glb", "Run")]


@dataclass
class Character:
    """A retarget target, read and mapped once: ``asset`` None for a mesh with a rig file."""

    label: str
    rig: Rig
    asset: CharacterAsset | None
    pairs: list[tuple[str, str]]
    chains: CharacterChains


def sources(quick: bool) -> list[tuple[str, str | None]]:
    """``(path relative to DATA, clip name or None)`` of every motion source."""
    if quick:
        return QUICK_SOURCES
    takes = [(p.relative_to(DATA).as_posix(), None) for p in sorted((DATA / "mocap").rglob("*.bvh"))]
    clips = []
    for folder in ANIMATED:
        for path in sorted((DATA / "characters" / folder).rglob("*")):
            if path.suffix.lower() not in (".glb", ".gltf", ".vrm", ".fbx"):
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                names = list(read_asset(path).clips)  # skeletal clips only: morph-target clips have no skeleton
            clips += [(path.relative_to(DATA).as_posix(), name) for name in names]
    return takes + clips


def characters(quick: bool) -> list[Character]:
    out = []
    if not quick:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            asset = read_asset(DATA / "characters" / "gltf" / "Xbot.glb")
        out.append(("Xbot (Mixamo)", asset.rig, asset))
    rig = load_character(DATA / "rignet" / "17364_ori.obj", DATA / "rignet" / "17364_ori_rig.txt")
    out.append(("RigNet 17364", rig, None))
    mapped = []
    for label, rig, asset in out:
        pairs, _, chains = correspondence(rig)
        mapped.append(Character(label, rig, asset, pairs, chains))
    return mapped


def written_clip(path: Path, name: str = "animate") -> tuple[int, float]:
    """Key count and last key time of the clip ``name`` in a written GLB (its first sampler)."""
    document = pygltflib.GLTF2().load_binary(str(path))
    animation = next(a for a in document.animations if a.name == name)
    accessor = document.accessors[animation.samplers[0].input]
    return accessor.count, float(accessor.max[0])


def run(quick: bool) -> list[dict]:
    targets = characters(quick)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for relative, clip in sources(quick):
            label = relative + (f" --clip {clip}" if clip else "")
            started = time.perf_counter()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    human = load_human_motion(DATA / relative, clip=clip)
            except InputError as err:
                rows.append(dict(source=label, refused=str(err)))
                print(f"{label}: refused: {err}", file=sys.stderr, flush=True)
                continue
            positions = human_inputs(human)[0]
            row = dict(source=label, frames=human.num_frames, fps=human.fps, duration=human.duration,
                       load_s=time.perf_counter() - started, results={})
            for target in targets:
                started = time.perf_counter()
                out = Path(folder) / "out.glb"
                try:
                    key = rest_keyframe(positions, target.rig.skeleton, target.pairs, target.chains)
                    motion = retarget(human, None, target.rig.skeleton, target.pairs, key, target.chains)
                    write_outputs(target.rig, motion, out, asset=target.asset)
                    frames, last = written_clip(out)
                    kept = frames == human.num_frames and abs(last - human.duration) <= 0.5 / human.fps
                    row["results"][target.label] = dict(frames=frames, duration=last, kept=kept,
                                                        seconds=time.perf_counter() - started)
                except Exception as err:  # a cell per failure, the bench goes on
                    row["results"][target.label] = dict(error=f"{type(err).__name__}: {err}"[:120])
            rows.append(row)
            print(summary_line(row), file=sys.stderr, flush=True)
    return rows


def summary_line(row: dict) -> str:
    cells = []
    for label, result in row["results"].items():
        if "error" in result:
            cells.append(f"{label}: ERROR {result['error']}")
        else:
            cells.append(f"{label}: {result['frames']} keys, {result['duration']:.3f} s "
                         f"({'kept' if result['kept'] else 'NOT kept'}, {result['seconds']:.1f} s)")
    return f"{row['source']}: {row['frames']} frames at {row['fps']:g} fps, {row['duration']:.3f} s; " + "; ".join(cells)


def markdown(rows: list[dict]) -> str:
    labels = list(next((r["results"] for r in rows if "results" in r), {}))
    head = ["source", "frames", "fps", "duration s", *(f"{label} keys / s" for label in labels)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        if "refused" in row:
            problem = row["refused"].split(": ", 1)[-1]  # the file is named in the first column
            lines.append(f"| {row['source']} | - | - | - | refused: {problem[:110]}… |" + " refused |" * (len(labels) - 1))
            continue
        cells = []
        for label in labels:
            result = row["results"][label]
            cells.append(f"ERROR {result['error']}" if "error" in result else
                         f"{result['frames']} / {result['duration']:.3f}{'' if result['kept'] else ' NOT kept'}")
        lines.append(f"| {row['source']} | {row['frames']} | {row['fps']:g} | {row['duration']:.3f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def totals(rows: list[dict]) -> str:
    """One line: sources, retargets, how many kept frames and duration, errors, refusals."""
    results = [r for row in rows if "results" in row for r in row["results"].values()]
    kept = sum(r.get("kept", False) for r in results)
    errors = sum("error" in r for r in results)
    refused = sum("refused" in row for row in rows)
    return (f"{len(rows)} sources ({refused} refused as not human); {len(results)} retargets: "
            f"{kept} with frame count and duration kept, {errors} errors")


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="three sources onto the RigNet character")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args(argv)
    rows = run(args.quick)
    if args.markdown:
        print(markdown(rows))
    print(totals(rows))
    return rows


if __name__ == "__main__":
    main(sys.argv[1:])
