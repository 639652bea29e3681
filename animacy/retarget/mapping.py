"""Correspondence maps between the human schema and a character skeleton (``MAP.json``).

Format::

    {"pairs": [["left_wrist", "joint_12"], ["head", "joint_9"], ...], "keyframe": 0,
     "transfer": "direction"}

Each pair joins a human schema joint (:data:`animacy.human.JOINTS`) to a character
joint: the human chain ending at the human joint drives the character chain ending at
the character joint (each chain starting at its nearest mapped or branching ancestor).
One human joint may drive several character chains (a butterfly's two wing pairs); a
character joint takes at most one human joint. ``keyframe`` is the video frame whose
human pose corresponds to the character's rest pose; ``transfer`` (optional) is
``"direction"`` or ``"keyframe"`` (:class:`animacy.retarget.transfer.Retargeter`).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from animacy import human
from animacy.errors import InputError
from animacy.io.atomic import write_text_atomic
from animacy.skeleton import Skeleton


def validate_pairs(pairs, skeleton: Skeleton | None = None, source: str | os.PathLike = "map") -> list[tuple[str, str]]:
    """Check a list of correspondences and return it as ``[(human, character), …]``.

    Parameters
    ----------
    pairs : iterable of 2-sequences of str
    skeleton : Skeleton, optional
        The character skeleton; when given, character joints must exist in it and
        may not be its root.
    source : str or PathLike
        Named in error messages (the map file).

    Raises
    ------
    InputError
        Malformed pairs, unknown human or character joints, the human pelvis (it always
        drives the character's root), duplicate pairs, a character joint mapped twice.
    """
    source = os.fspath(source)
    if not isinstance(pairs, (list, tuple)) or not pairs:
        raise InputError(source, "'pairs' must be a non-empty list of [human_joint, character_joint]")
    out: list[tuple[str, str]] = []
    seen: dict[str, str] = {}
    for i, pair in enumerate(pairs):
        if not (isinstance(pair, (list, tuple)) and len(pair) == 2 and all(isinstance(p, str) for p in pair)):
            raise InputError(source, f"pair {i} is not a [human_joint, character_joint] pair of names: {pair!r}")
        h, c = pair
        if h not in human.JOINTS:
            raise InputError(source, f"pair {i}: unknown human joint {h!r} (expected one of {', '.join(human.JOINTS)})")
        if h == "pelvis":
            raise InputError(source, f"pair {i}: the pelvis cannot be mapped (it always drives the character's root)")
        if skeleton is not None:
            if c not in skeleton.names:
                raise InputError(source, f"pair {i}: the character has no joint {c!r}")
            if skeleton.names.index(c) == skeleton.root:
                raise InputError(source, f"pair {i}: {c!r} is the character's root, which follows the pelvis")
        if (h, c) in out:
            raise InputError(source, f"pair {i}: duplicate pair [{h!r}, {c!r}]")
        if c in seen:
            raise InputError(source, f"pair {i}: character joint {c!r} is already mapped to {seen[c]!r}")
        seen[c] = h
        out.append((h, c))
    return out


@dataclass(frozen=True)
class MapFile:
    """What ``MAP.json`` says: the validated pairs, and the key frame and transfer mode
    (None where the file gives none: the caller's default applies)."""

    pairs: list[tuple[str, str]]
    keyframe: int | None
    transfer: str | None


def read_map(path: str | os.PathLike, skeleton: Skeleton | None = None) -> tuple[list[tuple[str, str]], int | None]:
    """Read ``MAP.json``; returns ``(pairs, keyframe)`` (:func:`read_map_file`'s)."""
    found = read_map_file(path, skeleton)
    return found.pairs, found.keyframe


def read_map_file(path: str | os.PathLike, skeleton: Skeleton | None = None) -> MapFile:
    """Read ``MAP.json`` (pairs checked with :func:`validate_pairs`)."""
    from animacy.retarget.transfer import TRANSFERS

    source = os.fspath(path)
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(source, "file not found") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(source, f"not valid JSON ({err.__class__.__name__})") from None
    if not isinstance(data, dict) or "pairs" not in data:
        raise InputError(source, 'expected an object {"pairs": [[human, character], ...], "keyframe": N}')
    keyframe = data.get("keyframe")
    if keyframe is not None and (not isinstance(keyframe, int) or isinstance(keyframe, bool) or keyframe < 0):
        raise InputError(source, f"'keyframe' must be a non-negative whole number, got {keyframe!r}")
    transfer = data.get("transfer")
    if transfer is not None and transfer not in TRANSFERS:
        raise InputError(source, f"'transfer' must be one of {', '.join(TRANSFERS)}, got {transfer!r}")
    return MapFile(validate_pairs(data["pairs"], skeleton, source), keyframe, transfer)


def write_map(path: str | os.PathLike, pairs, keyframe: int = 0, transfer: str | None = None) -> None:
    """Write ``MAP.json`` atomically, one pair a line so that a person can edit it
    (``transfer`` only when given)."""
    checked = validate_pairs(pairs, None, path)
    lines = ",\n".join(f"    {json.dumps(list(p))}" for p in checked)
    mode = "" if transfer is None else f',\n  "transfer": {json.dumps(transfer)}'
    write_text_atomic(path, f'{{\n  "pairs": [\n{lines}\n  ],\n  "keyframe": {int(keyframe)}{mode}\n}}\n')


def chain_limb_joints(skeleton: Skeleton, chains) -> dict[str, int]:
    """Schema joint → character joint along a biped's detected arm and leg chains.

    An arm chain (attachment … shoulder, elbow, wrist) gives its last three joints; a
    leg chain its first three below the attachment (hip, knee, ankle) and, where the
    chain goes on, its end as the toe tip; zero-length links are skipped, and chains of
    fewer than three joints give none.

    Parameters
    ----------
    skeleton : Skeleton
    chains : CharacterChains
        :func:`animacy.retarget.chains.detect_chains` of ``skeleton``.

    Returns
    -------
    dict of str to int
        Keys such as ``left_elbow`` for the joints found (none for a chain too short).
    """
    from animacy.retarget.chains import is_link

    joints: dict[str, int] = {}
    for chain in chains.chains:
        if chain.kind not in ("arm", "leg") or chain.side not in ("left", "right"):
            continue
        path = [j for j in chain.joints[1:] if not is_link(skeleton, j)]
        if len(path) < 3:
            continue
        if chain.kind == "arm":
            found = dict(zip(("shoulder", "elbow", "wrist"), path[-3:]))
        else:
            found = dict(zip(("hip", "knee", "ankle"), path))
            if len(path) > 3:  # the chain's end is the toe tip
                found["foot"] = path[-1]
        joints.update({f"{chain.side}_{part}": j for part, j in found.items()})
    return joints


def limb_pairs(skeleton: Skeleton, pairs: list[tuple[str, str]], chains) -> list[tuple[str, str]]:
    """A biped's proposed ``pairs`` (chain ends) with the joints along its arms and legs
    paired too (:func:`chain_limb_joints`): elbows, shoulders, knees and ankles, so that
    each character limb bone follows its own human bone rather than a stretch by arc
    length. A leg that ends at its ankle has that end paired with the human ankle."""
    if chains.body != "biped":
        return pairs
    limb = {h: j for h, j in chain_limb_joints(skeleton, chains).items() if not h.endswith("_hip")}
    kept = [(h, c) for h, c in pairs if skeleton.index(c) not in limb.values()]
    return kept + [(h, skeleton.names[j]) for h, j in limb.items()]
