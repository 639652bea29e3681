"""The Skeleton: a tree of named joints with rest-pose positions.

Conventions used across animacy:

* ``parents[j]`` is the index of joint ``j``'s parent, ``-1`` for the single root.
* ``rest_positions`` are world positions ``(J, 3)`` (metres, or mesh units for a
  character). In the rest pose every joint's frame is aligned with the world axes, so a
  local rotation of identity for every joint reproduces the rest pose. (This is BVH's
  convention; glTF rest rotations are folded in on import.)
* Local rotations are quaternions ``(x, y, z, w)`` relative to that rest frame, composed
  parent-first: ``world_rot[j] = world_rot[parent] * local_rot[j]`` and
  ``pos[j] = pos[parent] + world_rot[parent] (rest_pos[j] - rest_pos[parent])``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from animacy import rotations
from animacy.errors import InputError


@dataclass(frozen=True)
class Skeleton:
    """A tree of named joints.

    Parameters
    ----------
    names : list of str, length J
        Unique joint names.
    parents : (J,) int
        Parent index of each joint; exactly one ``-1`` (the root).
    rest_positions : (J, 3) float
        World positions of the joints in the rest pose.
    """

    names: list[str]
    parents: np.ndarray
    rest_positions: np.ndarray
    _order: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = [str(n) for n in self.names]
        parents = np.asarray(self.parents, dtype=np.int64).reshape(-1)
        rest = np.asarray(self.rest_positions, dtype=np.float64)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "rest_positions", rest)
        count = len(names)
        if count == 0:
            raise InputError("skeleton", "has no joints")
        if len(set(names)) != count:
            dup = sorted({n for n in names if names.count(n) > 1})
            raise InputError("skeleton", f"joint names are not unique: {', '.join(dup[:5])}")
        if parents.shape != (count,):
            raise InputError("skeleton", f"{len(parents)} parents for {count} joints")
        if rest.shape != (count, 3):
            raise InputError("skeleton", f"rest positions have shape {rest.shape}, expected ({count}, 3)")
        if not np.all(np.isfinite(rest)):
            raise InputError("skeleton", "rest positions contain NaN or Inf")
        roots = np.flatnonzero(parents == -1)
        if len(roots) != 1:
            raise InputError("skeleton", f"needs exactly one root, found {len(roots)}")
        if np.any((parents < -1) | (parents >= count)):
            raise InputError("skeleton", "a parent index is out of range")
        object.__setattr__(self, "_order", self._topological_order(parents, int(roots[0])))

    @staticmethod
    def _topological_order(parents: np.ndarray, root: int) -> np.ndarray:
        children: list[list[int]] = [[] for _ in parents]
        for j, p in enumerate(parents):
            if p >= 0:
                children[p].append(j)
        order = [root]
        for j in order:  # breadth-first; grows while iterating
            order.extend(children[j])
        if len(order) != len(parents):
            raise InputError("skeleton", "the parent links contain a cycle (not a tree)")
        return np.asarray(order, dtype=np.int64)

    # ------------------------------------------------------------------ structure
    @property
    def num_joints(self) -> int:
        return len(self.names)

    @property
    def root(self) -> int:
        return int(self._order[0])

    @property
    def order(self) -> np.ndarray:
        """Joint indices parents-first (breadth-first from the root), ``(J,)``."""
        return self._order

    def index(self, name: str) -> int:
        """Index of the joint called ``name``; InputError if there is none."""
        try:
            return self.names.index(name)
        except ValueError:
            raise InputError("skeleton", f"has no joint named {name!r}") from None

    def children(self, joint: int) -> list[int]:
        """Indices of the children of ``joint``."""
        return [int(j) for j in np.flatnonzero(self.parents == joint)]

    def bones(self) -> np.ndarray:
        """``(J-1, 2)`` array of (parent, child) joint index pairs, parents-first."""
        child = self._order[1:]
        return np.stack([self.parents[child], child], axis=1)

    def offsets(self) -> np.ndarray:
        """Rest offsets from each joint's parent, ``(J, 3)``; the root's is its position."""
        off = self.rest_positions.copy()
        nonroot = self.parents >= 0
        off[nonroot] -= self.rest_positions[self.parents[nonroot]]
        return off

    def depth(self) -> np.ndarray:
        """Number of bones between each joint and the root, ``(J,)``."""
        depth = np.zeros(self.num_joints, dtype=np.int64)
        for j in self._order[1:]:
            depth[j] = depth[self.parents[j]] + 1
        return depth

    # ------------------------------------------------------------------ kinematics
    def forward_kinematics(
        self,
        local_rotations: np.ndarray,
        root_positions: np.ndarray | None = None,
        offsets: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """World rotations and positions from local rotations.

        Parameters
        ----------
        local_rotations : (..., J, 4) float
            Local rotations relative to the rest frame, ``(x, y, z, w)``.
        root_positions : (..., 3) float, optional
            World position of the root; the rest position if omitted.
        offsets : (..., J, 3) float, optional
            Per-frame offsets from the parent (for skeletons whose bones stretch);
            :meth:`offsets` if omitted.

        Returns
        -------
        world_rotations : (..., J, 4)
        world_positions : (..., J, 3)
        """
        local = np.asarray(local_rotations, dtype=np.float64)
        lead = local.shape[:-2]
        if local.shape[-2:] != (self.num_joints, 4):
            raise InputError("motion", f"rotations have shape {local.shape}, expected (..., {self.num_joints}, 4)")
        off = self.offsets() if offsets is None else np.asarray(offsets, dtype=np.float64)
        off = np.broadcast_to(off, lead + (self.num_joints, 3))
        world_rot = np.empty(lead + (self.num_joints, 4))
        world_pos = np.empty(lead + (self.num_joints, 3))
        root = self.root
        world_rot[..., root, :] = local[..., root, :]
        world_pos[..., root, :] = (
            self.rest_positions[root] if root_positions is None else np.asarray(root_positions, float)
        )
        for j in self._order[1:]:
            p = self.parents[j]
            world_rot[..., j, :] = rotations.multiply(world_rot[..., p, :], local[..., j, :])
            world_pos[..., j, :] = world_pos[..., p, :] + rotations.apply(world_rot[..., p, :], off[..., j, :])
        return world_rot, world_pos

    def local_pose(
        self, world_rotations: np.ndarray, world_positions: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The inverse of :meth:`forward_kinematics`: local rotations (normalised) and,
        given world positions, the per-frame offsets from each joint's parent in its
        parent's frame (the root's is its rest position, as in :meth:`offsets`: the root's
        position is the motion's root trajectory).

        Parameters
        ----------
        world_rotations : (..., J, 4) float
        world_positions : (..., J, 3) float, optional

        Returns
        -------
        local_rotations : (..., J, 4)
        offsets : (..., J, 3), or None without ``world_positions``
        """
        world = np.asarray(world_rotations, dtype=np.float64)
        child = np.flatnonzero(self.parents >= 0)
        to_parent = rotations.inverse(world[..., self.parents[child], :])
        local = world.copy()
        local[..., child, :] = rotations.multiply(to_parent, world[..., child, :])
        if world_positions is None:
            return rotations.normalize(local), None
        positions = np.asarray(world_positions, dtype=np.float64)
        offsets = np.broadcast_to(self.offsets(), positions.shape).copy()
        offsets[..., child, :] = rotations.apply(to_parent, positions[..., child, :] - positions[..., self.parents[child], :])
        return rotations.normalize(local), offsets

    def world_transforms(self, world_rotations: np.ndarray, world_positions: np.ndarray) -> np.ndarray:
        """4×4 joint world transforms ``(..., J, 4, 4)`` from world rotations and positions."""
        lead = np.asarray(world_positions).shape[:-1]
        m = np.zeros(lead + (4, 4))
        m[..., :3, :3] = rotations.to_matrix(world_rotations)
        m[..., :3, 3] = world_positions
        m[..., 3, 3] = 1.0
        return m

    # ------------------------------------------------------------------ editing
    def subset(self, keep: np.ndarray | list[int]) -> "Skeleton":
        """The skeleton restricted to joints ``keep`` (must include the root and be
        closed under taking parents' nearest kept ancestor)."""
        keep = [int(k) for k in keep]
        keep_set = set(keep)
        new_index = {old: new for new, old in enumerate(keep)}
        parents = []
        for j in keep:
            p = int(self.parents[j])
            while p >= 0 and p not in keep_set:
                p = int(self.parents[p])
            parents.append(new_index[p] if p >= 0 else -1)
        return Skeleton([self.names[j] for j in keep], np.array(parents), self.rest_positions[keep])

    def scaled(self, factor: float) -> "Skeleton":
        """The same skeleton with rest positions multiplied by ``factor``."""
        return Skeleton(list(self.names), self.parents.copy(), self.rest_positions * factor)

    def __repr__(self) -> str:
        return f"Skeleton({self.num_joints} joints, root={self.names[self.root]!r})"
