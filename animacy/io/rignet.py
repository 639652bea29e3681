"""RigNet rig text files (``*_rig.txt``): skeleton plus optional skin weights.

One record a line::

    joints NAME x y z            # a joint and its rest position
    root NAME                    # exactly one
    hier PARENT CHILD            # one per bone
    skin VERTEX JOINT W JOINT W  # 0-based vertex id into the mesh, then (joint, weight) pairs

RigNet's ground truth duplicates a joint with several children (``NAME_dup_0``,
``NAME_dup_1`` …, at nearly the same position) so each bone gets its own weights; they
are ordinary joints here.
"""
from __future__ import annotations

import os
import numpy as np
import scipy.sparse as sp

from animacy.errors import InputError
from animacy.io.atomic import atomic_output
from animacy.io.textfile import finite_number, read_text
from animacy.skeleton import Skeleton


def read_rig_txt(
    path: str | os.PathLike,
    num_vertices: int | None = None,
    normalize: bool = True,
) -> tuple[Skeleton, sp.csr_matrix | None]:
    """Read a RigNet rig file.

    Parameters
    ----------
    path : str or PathLike
    num_vertices : int, optional
        Number of mesh vertices V; the weight matrix gets V rows and a vertex id
        ``>= V`` is an error. Default: one more than the largest vertex id.
    normalize : bool, default True
        Rescale each vertex's weights to sum to 1 (the files round weights to four
        decimals, so sums are off by up to a few 1e-4).

    Returns
    -------
    skeleton : Skeleton
        Joints in the order of the ``joints`` lines.
    weights : (V, J) scipy.sparse.csr_matrix or None
        Skin weights; ``None`` when the file has no ``skin`` lines. Vertices without a
        ``skin`` line have an empty row.

    Raises
    ------
    InputError
        Unknown record, unknown or duplicate joints, not exactly one root, a joint
        with two parents, cycles or joints cut off from the root, bad numbers.
    """
    source = os.fspath(path)
    lines = read_text(path).splitlines()
    names: list[str] = []
    positions: list[list[float]] = []
    index: dict[str, int] = {}
    roots: list[tuple[str, int]] = []
    bones: list[tuple[str, str, int]] = []
    skins: list[tuple[list[str], int]] = []
    for number, line in enumerate(lines, start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        kind = parts[0]
        if kind == "joints":
            if len(parts) != 5:
                raise InputError(source, f"line {number}: 'joints' needs a name and x y z, found {len(parts) - 1} fields")
            name = parts[1]
            if name in index:
                raise InputError(source, f"line {number}: joint {name!r} is defined twice")
            index[name] = len(names)
            names.append(name)
            positions.append([finite_number(source, number, v, f"coordinate of joint {name!r}") for v in parts[2:]])
        elif kind == "root":
            if len(parts) != 2:
                raise InputError(source, f"line {number}: 'root' needs exactly one joint name")
            roots.append((parts[1], number))
        elif kind == "hier":
            if len(parts) != 3:
                raise InputError(source, f"line {number}: 'hier' needs a parent and a child name")
            bones.append((parts[1], parts[2], number))
        elif kind == "skin":
            if len(parts) < 4 or len(parts) % 2 != 0:
                raise InputError(source, f"line {number}: 'skin' needs a vertex id then joint/weight pairs")
            skins.append((parts, number))
        else:
            raise InputError(source, f"line {number}: unknown record {kind!r} (expected joints, root, hier or skin)")
    if not names:
        raise InputError(source, "has no 'joints' lines: not a RigNet rig file")

    def joint(name: str, number: int, role: str) -> int:
        if name not in index:
            raise InputError(source, f"line {number}: {role} {name!r} is not a declared joint")
        return index[name]

    if len(roots) != 1:
        where = ", ".join(f"line {n}" for _, n in roots)
        raise InputError(source, f"needs exactly one 'root' line, found {len(roots)}" + (f" ({where})" if where else ""))
    root = joint(roots[0][0], roots[0][1], "root")
    parents = np.full(len(names), -2, dtype=np.int64)
    parents[root] = -1
    for parent_name, child_name, number in bones:
        parent = joint(parent_name, number, "parent")
        child = joint(child_name, number, "child")
        if child == root:
            raise InputError(source, f"line {number}: the root {child_name!r} cannot have a parent")
        if parents[child] != -2:
            raise InputError(source, f"line {number}: joint {child_name!r} has a second parent {parent_name!r}")
        parents[child] = parent
    orphans = [names[j] for j in np.flatnonzero(parents == -2)]
    if orphans:
        raise InputError(source, f"joints without a parent that are not the root (two roots?): {', '.join(orphans[:5])}")
    try:
        skeleton = Skeleton(names, parents, np.array(positions))
    except InputError as err:  # cycles: re-label with the file
        raise InputError(source, err.problem) from None
    weights = _skin_matrix(source, skins, index, num_vertices, normalize) if skins else None
    return skeleton, weights


def _skin_matrix(
    source: str,
    skins: list[tuple[list[str], int]],
    index: dict[str, int],
    num_vertices: int | None,
    normalize: bool,
) -> sp.csr_matrix:
    rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []
    seen: dict[int, int] = {}
    for parts, number in skins:
        if not parts[1].isdigit():
            raise InputError(source, f"line {number}: vertex id {parts[1]!r} is not a non-negative whole number")
        vertex = int(parts[1])
        if num_vertices is not None and vertex >= num_vertices:
            raise InputError(source, f"line {number}: vertex {vertex} is out of range for a mesh of {num_vertices} vertices")
        if vertex in seen:
            raise InputError(source, f"line {number}: vertex {vertex} already has weights (line {seen[vertex]})")
        seen[vertex] = number
        for name, text in zip(parts[2::2], parts[3::2]):
            if name not in index:
                raise InputError(source, f"line {number}: skin joint {name!r} is not a declared joint")
            weight = finite_number(source, number, text, f"weight of joint {name!r}")
            if weight < 0:
                raise InputError(source, f"line {number}: weight {text} of joint {name!r} is negative")
            rows.append(vertex)
            cols.append(index[name])
            vals.append(weight)
    if num_vertices is None and max(seen) + 1 > 4 * len(seen) + 100_000:
        # Without the mesh the vertex count is the largest id + 1; a stray huge id would
        # otherwise cost memory in proportion to it, not to the file.
        far = max(seen)
        raise InputError(source, f"line {seen[far]}: vertex id {far} is far beyond the {len(seen)} vertices that have "
                                 "skin lines (ids number the mesh's vertices; give the mesh to check them)")
    count = num_vertices if num_vertices is not None else max(seen) + 1
    weights = sp.csr_matrix((vals, (rows, cols)), shape=(count, len(index)), dtype=np.float64)
    weights.eliminate_zeros()
    if normalize:
        sums = np.asarray(weights.sum(axis=1)).ravel()
        scale = np.divide(1.0, sums, out=np.zeros_like(sums), where=sums > 0)
        weights = sp.diags(scale) @ weights
    weights = sp.csr_matrix(weights)
    weights.sort_indices()
    return weights


def write_rig_txt(
    path: str | os.PathLike,
    skeleton: Skeleton,
    weights: sp.spmatrix | np.ndarray | None = None,
    weight_digits: int = 6,
) -> None:
    """Write a RigNet rig file (atomically).

    Parameters
    ----------
    path : str or PathLike
    skeleton : Skeleton
        Joint names must not contain whitespace.
    weights : (V, J) sparse matrix or array, optional
        Skin weights; one ``skin`` line per vertex with a non-zero weight.
    weight_digits : int, default 6
        Decimals written for the weights (positions are written exactly).
    """
    bad = [n for n in skeleton.names if not n or any(c.isspace() for c in n)]
    if bad:
        raise InputError(os.fspath(path), f"RigNet files cannot hold joint names with spaces: {bad[0]!r}")
    names = skeleton.names
    lines = [
        f"joints {name} " + " ".join(repr(float(v)) for v in skeleton.rest_positions[j])
        for j, name in enumerate(names)
    ]
    lines.append(f"root {names[skeleton.root]}")
    lines.extend(f"hier {names[p]} {names[c]}" for p, c in skeleton.bones())
    if weights is not None:
        w = sp.csr_matrix(weights, dtype=np.float64)
        if w.shape[1] != skeleton.num_joints:
            raise InputError("weights", f"have {w.shape[1]} columns for {skeleton.num_joints} joints")
        w.eliminate_zeros()
        w.sort_indices()
        for v in range(w.shape[0]):
            start, stop = w.indptr[v], w.indptr[v + 1]
            if start == stop:
                continue
            pairs = " ".join(f"{names[j]} {x:.{weight_digits}f}" for j, x in zip(w.indices[start:stop], w.data[start:stop]))
            lines.append(f"skin {v} {pairs}")
    with atomic_output(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
