"""Rig: a mesh bound to a skeleton by skin weights, and linear blend skinning."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from animacy.background import one_blas_thread
from animacy.errors import InputError
from animacy.skeleton import Skeleton


@dataclass
class Rig:
    """A skinned mesh.

    Parameters
    ----------
    vertices : (V, 3) float
        Rest-pose vertex positions, in the same space as the skeleton's rest positions.
    faces : (T, 3) int
        Triangle vertex indices.
    skeleton : Skeleton
    weights : (V, J) scipy.sparse matrix
        Skin weights, non-negative, each row summing to 1. Stored as CSR.
    """

    vertices: np.ndarray
    faces: np.ndarray
    skeleton: Skeleton
    weights: sp.csr_matrix

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=np.float64)
        self.faces = np.asarray(self.faces, dtype=np.int64).reshape(-1, 3)
        self.weights = sp.csr_matrix(self.weights, dtype=np.float64)
        self.validate()

    def validate(self, tolerance: float = 1e-4) -> None:
        """Raise InputError when shapes disagree or weights are negative or do not sum to 1."""
        v = len(self.vertices)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise InputError("rig", f"vertices have shape {self.vertices.shape}, expected (V, 3)")
        if len(self.faces) and (self.faces.min() < 0 or self.faces.max() >= v):
            raise InputError("rig", "a face index is out of range")
        if self.weights.shape != (v, self.skeleton.num_joints):
            raise InputError("rig", f"weights have shape {self.weights.shape}, expected ({v}, {self.skeleton.num_joints})")
        if self.weights.nnz and self.weights.data.min() < 0:
            raise InputError("rig", "skin weights are negative")
        sums = np.asarray(self.weights.sum(axis=1)).ravel()
        bad = np.flatnonzero(np.abs(sums - 1.0) > tolerance)
        if len(bad):
            raise InputError("rig", f"skin weights of {len(bad)} vertices do not sum to 1 (first: vertex {bad[0]}, sum {sums[bad[0]]:.4g})")

    @property
    def num_vertices(self) -> int:
        return len(self.vertices)

    def inverse_bind_matrices(self) -> np.ndarray:
        """``(J, 4, 4)``: world-to-joint transforms of the rest pose (translations only,
        since rest frames are world-aligned)."""
        ibm = np.tile(np.eye(4), (self.skeleton.num_joints, 1, 1))
        ibm[:, :3, 3] = -self.skeleton.rest_positions
        return ibm

    def limit_influences(self, max_influences: int = 4) -> "Rig":
        """A copy keeping each vertex's ``max_influences`` largest weights, renormalised."""
        return Rig(self.vertices, self.faces, self.skeleton, limit_influences(self.weights, max_influences))


def limit_influences(weights: sp.spmatrix, max_influences: int = 4, min_weight: float = 0.0) -> sp.csr_matrix:
    """Keep the ``max_influences`` largest weights per row that exceed ``min_weight``,
    then renormalise rows to sum to 1.

    A non-empty row that would lose all its weights keeps its largest one. Rows with no
    weights stay empty (the caller decides how to fill them).
    """
    w = sp.csr_matrix(weights, dtype=np.float64, copy=True)
    w.sum_duplicates()  # also sorts every row by column
    counts = np.diff(w.indptr)
    row = np.repeat(np.arange(w.shape[0]), counts)
    slot = np.arange(w.nnz) - w.indptr[row]  # position in the row
    # rank in the row, largest weight first, ties to the lower column (a stable sort)
    longest = int(counts.max(initial=0))
    if longest * w.shape[0] <= 4 * w.nnz + w.shape[0]:
        # rows of similar length: one small sort per row of a padded table, much faster than lexsort
        padded = np.full((w.shape[0], longest), np.inf)
        padded[row, slot] = -w.data
        rank = np.empty((w.shape[0], longest), dtype=np.int64)
        np.put_along_axis(rank, np.argsort(padded, axis=1, kind="stable"), np.arange(longest)[None, :], axis=1)
        rank = rank[row, slot]
    else:
        order = np.lexsort((-w.data, row))
        rank = np.empty(w.nnz, dtype=np.int64)
        rank[order] = slot
    keep = (rank < max_influences) & ((w.data > min_weight) | (rank == 0))
    row, val = row[keep], w.data[keep]
    sums = np.bincount(row, weights=val, minlength=w.shape[0])
    val = val / np.where(sums[row] > 0, sums[row], 1.0)
    indptr = np.r_[0, np.cumsum(np.bincount(row, minlength=w.shape[0]))]
    return sp.csr_matrix((val, w.indices[keep], indptr), shape=w.shape)


def deform(rig: Rig, joint_world_transforms: np.ndarray) -> np.ndarray:
    """Linear blend skinning.

    Parameters
    ----------
    rig : Rig
    joint_world_transforms : (J, 4, 4) or (F, J, 4, 4) float
        Posed world transform of every joint (e.g. :meth:`Motion.world_transforms`).

    Returns
    -------
    (V, 3) or (F, V, 3) float
        Deformed vertices: ``v' = Σ_j w_vj · T_j · B_j⁻¹ · v``.

    Any number of influences per vertex works: the per-joint skinning matrices are
    blended by one sparse product ``W (V×J) @ M (J×12F)``.
    """
    t = np.asarray(joint_world_transforms, dtype=np.float64)
    single = t.ndim == 3
    if single:
        t = t[None]
    frames, joints = t.shape[:2]
    if t.shape[1:] != (rig.skeleton.num_joints, 4, 4):
        raise InputError("deform", f"transforms have shape {t.shape}, expected (F, {rig.skeleton.num_joints}, 4, 4)")
    skin = t @ rig.inverse_bind_matrices()[None]  # (F, J, 4, 4)
    flat = skin[:, :, :3, :].transpose(1, 0, 2, 3).reshape(joints, frames * 12)
    blended = (rig.weights @ flat).reshape(rig.num_vertices, frames, 3, 4).transpose(1, 0, 2, 3)
    v = rig.vertices
    out = np.einsum("fvij,vj->fvi", blended[..., :3], v) + blended[..., 3]
    return out[0] if single else out


class Skinner:
    """Linear blend skinning of many frames at once, for playback and previews.

    LBS is linear in the joints' skinning matrices, so with the per-vertex feature rows
    ``Φ[v, 4j + c] = w_vj · (v_x, v_y, v_z, 1)[c]`` (``V × 4J``, 4 non-zeros per
    influence) every frame's vertices are one product ``Φ @ S`` with the stacked
    ``3 × 4`` skinning matrices ``S`` (``4J × 3F``). Same result as :func:`deform`.

    Vertices bound to the same set of joints (few sets on most characters: a rigid part,
    a joint's blend zone) share the non-zero columns of ``Φ``; each such group with at
    least ``min_group`` vertices is one dense (BLAS) product of its ``n × 4k`` features
    with the ``4k`` rows of ``S`` it needs, and the remaining vertices one sparse product.
    The dense products run on one BLAS thread: with so few columns they are bound by
    writing the output, and more threads only add synchronisation (on a busy 2-core
    machine, one thread is ~1.7× faster than two).

    Parameters
    ----------
    rig : Rig
    dtype : numpy dtype, default float32
        Arithmetic precision (float32 halves the memory traffic; ~1e-6 relative error).
    min_group : int, default 64
        Smallest group of vertices with the same joints that gets its own dense product.
    """

    def __init__(self, rig: Rig, dtype=np.float32, min_group: int = 64):
        w = sp.csr_matrix(rig.weights)
        w.eliminate_zeros()
        w.sort_indices()
        homogeneous = np.c_[rig.vertices, np.ones(rig.num_vertices)]
        # Each vertex's joints (ascending, padded with -1) name its group; its weights in the same slots.
        counts = np.diff(w.indptr)
        rows = np.repeat(np.arange(rig.num_vertices), counts)
        slots = np.arange(w.nnz) - np.repeat(w.indptr[:-1], counts)
        joint_sets = np.full((rig.num_vertices, max(int(counts.max(initial=0)), 1)), -1)
        joint_sets[rows, slots] = w.indices
        weight_sets = np.zeros(joint_sets.shape)
        weight_sets[rows, slots] = w.data
        sets, group, sizes = np.unique(joint_sets, axis=0, return_inverse=True, return_counts=True)
        group = group.ravel()
        self.groups: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (vertices, S rows, features)
        for g in np.flatnonzero(sizes >= min_group):
            members = np.flatnonzero(group == g)
            joints = sets[g][sets[g] >= 0]
            wg = weight_sets[members, :len(joints)]
            features = (wg[:, :, None] * homogeneous[members, None, :]).reshape(len(members), 4 * len(joints))
            self.groups.append((members, (joints[:, None] * 4 + np.arange(4)).ravel(), features.astype(dtype)))
        self.rest = np.flatnonzero(sizes[group] < min_group)  # vertices of the small groups
        wr = sp.coo_matrix(w[self.rest])
        cols = (wr.col[:, None] * 4 + np.arange(4)[None]).ravel()
        vals = (wr.data[:, None] * homogeneous[self.rest[wr.row]]).ravel()
        self.rest_features = sp.csr_matrix((vals.astype(dtype), (np.repeat(wr.row, 4), cols)),
                                           shape=(len(self.rest), 4 * rig.skeleton.num_joints))
        self.inverse_bind = rig.inverse_bind_matrices()
        self.num_joints = rig.skeleton.num_joints
        self.num_vertices = rig.num_vertices
        self.dtype = dtype

    def __call__(self, joint_world_transforms: np.ndarray) -> np.ndarray:
        """Deformed vertices ``(F, V, 3)`` (a view of a vertex-major array) from joint
        world transforms ``(F, J, 4, 4)``; ``(V, 3)`` for a single ``(J, 4, 4)``."""
        t = np.asarray(joint_world_transforms, dtype=np.float64)
        single = t.ndim == 3
        if single:
            t = t[None]
        if t.shape[1:] != (self.num_joints, 4, 4):
            raise InputError("deform", f"transforms have shape {t.shape}, expected (F, {self.num_joints}, 4, 4)")
        frames = t.shape[0]
        skin = (t @ self.inverse_bind[None])[:, :, :3, :]  # (F, J, 3, 4)
        stacked = skin.transpose(1, 3, 0, 2).reshape(4 * self.num_joints, 3 * frames).astype(self.dtype)
        out = np.empty((self.num_vertices, 3 * frames), dtype=self.dtype)
        with one_blas_thread():
            for members, s_rows, features in self.groups:
                out[members] = features @ stacked[s_rows]
        if len(self.rest):
            out[self.rest] = self.rest_features @ stacked
        out = out.reshape(-1, frames, 3).transpose(1, 0, 2)
        return out[0] if single else out
