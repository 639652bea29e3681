"""Body types and limb pairs detected on every real character.

For every character in ``../shared/data/characters/`` (glTF/GLB, VRM, OBJ, FBX converted
by :func:`animacy.io.interchange.as_gltf`), ``rigged/``, ``meshes/`` and the demo creature
(:func:`animacy.retarget.creature.make_creature`): the body type and pairs that
:func:`animacy.retarget.chains.detect_chains` finds, on the file's own rig when it has
one and on the extracted skeleton (:func:`extract_skeleton`) otherwise, the proposed map
(:func:`propose_map`, checked by :func:`validate_pairs`), and whether the issue's target
for that character is met. Prints a markdown table.

    .venv/bin/python bench/body_types.py [--quick]

``--quick``: the Horse, the spider OBJ, CesiumMan, the creature, libigl's horse and
elephant and the Parrot only.
"""
from __future__ import annotations

import argparse
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from animacy.errors import InputError
from animacy.retarget.chains import CharacterChains, detect_chains, propose_map
from animacy.retarget.mapping import validate_pairs
from animacy.skeleton import Skeleton

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
HUMANOIDS = ("Soldier.glb", "Xbot.glb", "readyplayer.me.glb", "CesiumMan.glb", "RobotExpressive.glb",
             "samba_dancing.fbx", "c3d_homer.obj", "libigl_decimated-knight.off")
QUICK = ("Horse.glb", "spider.obj", "CesiumMan.glb", "creature", "libigl_horse_quad.obj", "libigl_elephant.obj",
         "Parrot.glb")
#: Characters for which "legless" is the honest answer: assimp's test rigs (a straight
#: tube of two 8-bone chains; a post with one side branch), libigl's arm, a bending bar
#: and a 2-joint strip.
LEGLESS = ("animation_with_skeleton.fbx", "huesitos.fbx", "libigl_arm.obj", "RiggedSimple.glb", "SimpleSkin.gltf")
MESH_SUFFIXES = (".glb", ".gltf", ".vrm", ".obj", ".off", ".fbx")


@dataclass
class Row:
    """One character's detection."""

    name: str
    rig: str                  # "rig" (the file's own) or "extracted"
    skeleton: Skeleton
    chains: CharacterChains
    pairs: list[tuple[str, str]]
    seconds: float

    def count(self, *kinds: str) -> int:
        return sum(c.kind in kinds for c in self.chains.chains)

    def mapped(self, human_joint: str) -> bool:
        return any(h == human_joint for h, _ in self.pairs)


def target(row: Row) -> tuple[str, bool | None]:
    """The issue's target for this character and whether it is met (None: no target)."""
    legs = row.count("leg", "front_leg", "mid_leg", "hind_leg")
    # libigl's horse stands with its head turned, the Horse is modelled mid-gallop.
    if row.name in ("Horse.glb", "libigl_horse_quad.obj"):
        return "quadruped, 4 legs, head", row.chains.body == "quadruped" and legs == 4 and row.mapped("head")
    if row.name.startswith("spider"):
        return "multiped, ≥ 6 legs", row.chains.body == "multiped" and legs >= 6
    if row.name in HUMANOIDS:
        limbs = row.count("arm") == 2 and row.count("leg") == 2
        return ("biped, 2 arms, 2 legs, chest, head",
                row.chains.body == "biped" and limbs and row.mapped("chest") and row.mapped("head"))
    if row.name == "creature":
        return "quadruped (procedural)", row.chains.body == "quadruped"
    # Looked at: libigl's elephant is a cartoon elephant standing on two legs with its arms
    # held out (as its reference skeleton libigl_elephant.tgf: two legs, two arms); the
    # Parrot flies, its legs tucked in (none extracted).
    if row.name == "libigl_elephant.obj":
        return "biped, 2 arms, 2 legs, head", (row.chains.body == "biped" and row.count("arm") == row.count("leg") == 2
                                               and row.mapped("head"))
    if row.name == "Parrot.glb":
        return "bird, 2 wings, head", row.chains.body == "bird" and row.count("wing") == 2 and row.mapped("head")
    if row.name in LEGLESS:
        return "legless (right)", row.chains.body == "legless"
    return "not legless", None if row.chains.body != "legless" else False


def character_files(quick: bool) -> list[Path]:
    """Every character file of the data set (``QUICK`` ones for ``quick``)."""
    files = sorted(p for folder in ("characters", "rigged", "meshes") for p in (DATA / folder).rglob("*")
                   if p.suffix.lower() in MESH_SUFFIXES and "ascii" not in p.name)
    return [p for p in files if p.name in QUICK] if quick else files


def load_character(path: Path) -> tuple[str, Skeleton, np.ndarray, np.ndarray]:
    """``(rig, skeleton, vertices, faces)``: a skinned file's own rig, else the mesh with
    the skeleton extracted from it; read as ``animate`` reads it (:func:`read_asset`)."""
    from animacy.io.asset_gltf import read_asset
    from animacy.rigging.skeleton_extraction import extract_skeleton

    asset = read_asset(path)
    if asset.rig is not None:
        return "rig", asset.rig.skeleton, asset.rig.vertices, asset.rig.faces
    return "extracted", extract_skeleton(asset.vertices, asset.faces), asset.vertices, asset.faces


def detect(name: str, rig: str, skeleton: Skeleton, vertices: np.ndarray, faces: np.ndarray, started: float) -> Row:
    chains = detect_chains(skeleton, vertices, faces=faces)
    proposed = propose_map(skeleton, vertices, chains)
    pairs = validate_pairs(proposed, skeleton, "proposed map") if proposed else []
    return Row(name, rig, skeleton, chains, pairs, time.perf_counter() - started)


def creature_row() -> Row:
    from animacy.retarget.creature import make_creature
    from animacy.rigging.skeleton_extraction import extract_skeleton

    started = time.perf_counter()
    vertices, faces = make_creature()
    return detect("creature", "extracted", extract_skeleton(vertices, faces), vertices, faces, started)


def pair_summary(row: Row) -> str:
    """``front_leg ×1, hind_leg ×1, …``: the detected pairs by kind, then central chains."""
    kinds: dict[str, int] = {}
    for chain in row.chains.chains:
        if chain.side != "right":
            kinds[chain.kind] = kinds.get(chain.kind, 0) + 1
    return ", ".join(f"{k} ×{n}" for k, n in kinds.items()) or "none"


def main(quick: bool = False) -> list[Row]:
    """Detect every character; print the table; return the rows (skipped files left out)."""
    rows: list[Row] = []
    warnings.simplefilter("ignore")
    for path in character_files(quick):
        started = time.perf_counter()
        try:
            rig, skeleton, vertices, faces = load_character(path)
        except InputError as err:
            print(f"skipped {path.relative_to(DATA)}: {err.problem}")
            continue
        rows.append(detect(path.name, rig, skeleton, vertices, faces, started))
    rows.append(creature_row())
    print("\n| character | skeleton | joints | body | pairs (left+right) and central chains | mapped human joints | target | met | s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        goal, met = target(row)
        mark = "–" if met is None else "yes" if met else "**no**"
        humans = " ".join(sorted({h for h, _ in row.pairs}))
        print(f"| {row.name} | {row.rig} | {row.skeleton.num_joints} | {row.chains.body} | {pair_summary(row)} | {humans} | "
              f"{goal} | {mark} | {row.seconds:.1f} |")
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the characters of QUICK only")
    main(parser.parse_args().quick)
