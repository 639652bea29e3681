"""Skeleton JSON: ``{"joints": [{"name": str, "parent": str | null, "position": [x, y, z]}, ...]}``.

Joints may be listed in any order; exactly one has ``"parent": null``.
"""
from __future__ import annotations

import json
import math
import os

from animacy.errors import InputError
from animacy.io.atomic import write_text_atomic
from animacy.io.textfile import read_text
from animacy.skeleton import Skeleton


def skeleton_to_dict(skeleton: Skeleton) -> dict:
    """The JSON-ready dictionary of ``skeleton``."""
    return {
        "joints": [
            {
                "name": name,
                "parent": None if p < 0 else skeleton.names[p],
                "position": [float(v) for v in skeleton.rest_positions[j]],
            }
            for j, (name, p) in enumerate(zip(skeleton.names, skeleton.parents))
        ]
    }


def skeleton_from_dict(data: object, source: str = "skeleton json") -> Skeleton:
    """Build a Skeleton from the dictionary form; InputError naming ``source`` when it is malformed."""
    if not isinstance(data, dict) or not isinstance(data.get("joints"), list) or not data["joints"]:
        raise InputError(source, 'expected an object with a non-empty "joints" list')
    names: list[str] = []
    parent_names: list[str | None] = []
    positions: list[list[float]] = []
    for k, joint in enumerate(data["joints"]):
        where = f"joints[{k}]"
        if not isinstance(joint, dict):
            raise InputError(source, f"{where} is not an object")
        name, parent, position = joint.get("name"), joint.get("parent"), joint.get("position")
        if not isinstance(name, str) or not name:
            raise InputError(source, f'{where} needs a non-empty string "name"')
        if parent is not None and not isinstance(parent, str):
            raise InputError(source, f'{where} ({name!r}): "parent" must be a joint name or null')
        if (
            not isinstance(position, list)
            or len(position) != 3
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in position)
        ):
            raise InputError(source, f'{where} ({name!r}): "position" must be three finite numbers')
        if name in names:
            raise InputError(source, f"{where}: joint name {name!r} is used twice")
        names.append(name)
        parent_names.append(parent)
        positions.append([float(v) for v in position])
    index = {n: j for j, n in enumerate(names)}
    parents = []
    for name, parent in zip(names, parent_names):
        if parent is not None and parent not in index:
            raise InputError(source, f"joint {name!r} has unknown parent {parent!r}")
        parents.append(-1 if parent is None else index[parent])
    try:
        return Skeleton(names, parents, positions)
    except InputError as err:  # two roots, cycles
        raise InputError(source, err.problem) from None


def read_skeleton_json(path: str | os.PathLike) -> Skeleton:
    """Read a skeleton JSON file."""
    source = os.fspath(path)
    text = read_text(path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError(source, f"line {err.lineno}: not valid JSON ({err.msg})") from None
    return skeleton_from_dict(data, source)


def write_skeleton_json(path: str | os.PathLike, skeleton: Skeleton) -> None:
    """Write ``skeleton`` as skeleton JSON (atomically)."""
    write_text_atomic(path, json.dumps(skeleton_to_dict(skeleton), indent=1) + "\n")
