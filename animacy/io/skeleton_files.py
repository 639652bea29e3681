"""Read or write a skeleton in any supported format, picked by the file suffix.

========  =========================================  ============
suffix    format                                     skin weights
========  =========================================  ============
``.txt``  RigNet rig (:mod:`animacy.io.rignet`)       yes
``.tgf``  libigl TGF (:mod:`animacy.io.tgf`)          no
``.json`` skeleton JSON (:mod:`animacy.io.skeleton_json`)  no
``.bvh``  BVH rest pose (:mod:`animacy.io.bvh`, read only)  no
========  =========================================  ============
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from animacy.errors import InputError
from animacy.skeleton import Skeleton

READ_SUFFIXES = (".txt", ".tgf", ".json", ".bvh")
WRITE_SUFFIXES = (".txt", ".tgf", ".json")


def read_skeleton(path: str | os.PathLike, num_vertices: int | None = None) -> tuple[Skeleton, sp.csr_matrix | None]:
    """Read a skeleton, and its skin weights where the format has them.

    Parameters
    ----------
    path : str or PathLike
        ``.txt`` (RigNet), ``.tgf``, ``.json`` or ``.bvh``.
    num_vertices : int, optional
        Mesh vertex count V for the weight matrix (RigNet files only).

    Returns
    -------
    skeleton : Skeleton
    weights : (V, J) scipy.sparse.csr_matrix or None
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".txt":
        from animacy.io.rignet import read_rig_txt

        return read_rig_txt(path, num_vertices=num_vertices)
    if suffix == ".tgf":
        from animacy.io.tgf import read_tgf

        return read_tgf(path), None
    if suffix == ".json":
        from animacy.io.skeleton_json import read_skeleton_json

        return read_skeleton_json(path), None
    if suffix == ".bvh":
        from animacy.io.bvh import read_bvh

        return read_bvh(path).skeleton, None
    raise InputError(os.fspath(path), f"unknown skeleton format {suffix or '(no suffix)'!r}; use one of {', '.join(READ_SUFFIXES)}")


def write_skeleton(
    path: str | os.PathLike,
    skeleton: Skeleton,
    weights: sp.spmatrix | np.ndarray | None = None,
) -> None:
    """Write a skeleton (atomically); ``weights`` only into formats that hold them (``.txt``)."""
    suffix = Path(path).suffix.lower()
    if suffix not in WRITE_SUFFIXES:
        raise InputError(os.fspath(path), f"cannot write a skeleton as {suffix or '(no suffix)'!r}; use one of {', '.join(WRITE_SUFFIXES)}")
    if weights is not None and suffix != ".txt":
        raise InputError(os.fspath(path), f"{suffix} files cannot hold skin weights; write a RigNet .txt")
    if suffix == ".txt":
        from animacy.io.rignet import write_rig_txt

        write_rig_txt(path, skeleton, weights)
    elif suffix == ".tgf":
        from animacy.io.tgf import write_tgf

        write_tgf(path, skeleton)
    else:
        from animacy.io.skeleton_json import write_skeleton_json

        write_skeleton_json(path, skeleton)
