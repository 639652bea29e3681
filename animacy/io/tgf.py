"""libigl TGF skeletons (``.tgf``).

Lines ``index x y z [extra columns]`` for the joints, a line ``#``, then bone lines
``a b [extra columns]`` with 1-based joint numbers (``a`` the parent, ``b`` the child),
then ``#``; anything after that (libigl's cage edges) is ignored. As in libigl's
``readTGF``, joints are numbered by their line order; the leading index is not used.
TGF has no joint names: they are ``joint_<i>`` (0-based).
"""
from __future__ import annotations

import os

import numpy as np

from animacy.errors import InputError
from animacy.io.atomic import atomic_output
from animacy.io.textfile import finite_number, read_text
from animacy.skeleton import Skeleton


def read_tgf(path: str | os.PathLike) -> Skeleton:
    """Read a TGF skeleton.

    Returns
    -------
    Skeleton
        ``joint_<i>`` names in file order; the root is the one joint that is no bone's
        child.

    Raises
    ------
    InputError
        Bad numbers, a missing ``#`` separator, bone numbers out of range, or bones that
        do not form one rooted tree (two roots, a joint with two parents, a cycle).
    """
    source = os.fspath(path)
    lines = read_text(path).splitlines()
    section = 0
    positions: list[list[float]] = []
    bones: list[tuple[int, int, int]] = []
    for number, line in enumerate(lines, start=1):
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "#":
            section += 1
            if section == 2:
                break
            continue
        if section == 0:
            if len(parts) < 4:
                raise InputError(source, f"line {number}: a joint line needs 'index x y z', found {len(parts)} fields")
            positions.append([finite_number(source, number, v, "joint coordinate") for v in parts[1:4]])
        else:
            if len(parts) < 2 or not (parts[0].isdigit() and parts[1].isdigit()):
                raise InputError(source, f"line {number}: a bone line needs two joint numbers, found {line.strip()[:40]!r}")
            bones.append((int(parts[0]), int(parts[1]), number))
    if not positions:
        raise InputError(source, "has no joint lines: not a TGF file")
    if section == 0:
        raise InputError(source, f"line {len(lines)}: no '#' line after the joints (truncated file?)")
    count = len(positions)
    parents = np.full(count, -1, dtype=np.int64)
    for a, b, number in bones:
        for k in (a, b):
            if not 1 <= k <= count:
                raise InputError(source, f"line {number}: joint number {k} is out of range 1..{count}")
        if a == b:
            raise InputError(source, f"line {number}: bone from joint {a} to itself")
        if parents[b - 1] != -1:
            raise InputError(source, f"line {number}: joint {b} has a second parent {a} (bones must form a tree)")
        parents[b - 1] = a - 1
    roots = np.flatnonzero(parents == -1)
    if len(roots) != 1:
        shown = ", ".join(str(r + 1) for r in roots[:5])
        raise InputError(source, f"bones do not form one rooted tree: {len(roots)} joints have no parent ({shown})")
    try:
        return Skeleton([f"joint_{i}" for i in range(count)], parents, np.array(positions))
    except InputError as err:  # a cycle
        raise InputError(source, f"bones do not form a rooted tree: {err.problem}") from None


def write_tgf(path: str | os.PathLike, skeleton: Skeleton) -> None:
    """Write ``skeleton`` as TGF (atomically, coordinates exact); joint names are not stored."""
    lines = [f"{j + 1} " + " ".join(repr(float(v)) for v in p) for j, p in enumerate(skeleton.rest_positions)]
    lines.append("#")
    lines.extend(f"{p + 1} {c + 1}" for p, c in skeleton.bones())
    lines.append("#")
    with atomic_output(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
