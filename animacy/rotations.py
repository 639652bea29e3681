"""Quaternion helpers over arrays of any leading shape.

Quaternions are stored scalar-last, ``(x, y, z, w)``, as in scipy and glTF. Every
function accepts arrays of shape ``(..., 4)`` (or ``(..., 3)`` for vectors,
``(..., 3, 3)`` for matrices) and broadcasts over the leading axes; the work is done
by :class:`scipy.spatial.transform.Rotation` on a flattened batch.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def _flat(a: np.ndarray, width: int) -> tuple[np.ndarray, tuple[int, ...]]:
    a = np.asarray(a, dtype=np.float64)
    flat = a.reshape(-1, width)
    if not flat.flags.writeable:  # broadcast views; scipy needs a writable buffer
        flat = flat.copy()
    return flat, a.shape[:-1]


def identity(shape: tuple[int, ...] = ()) -> np.ndarray:
    """Identity quaternions of shape ``shape + (4,)``."""
    return np.broadcast_to(IDENTITY, tuple(shape) + (4,)).copy()


def normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions, with a non-negative w (one of the two equivalent signs)."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    q = q / np.where(n > 0, n, 1.0)
    return np.where(q[..., 3:4] < 0, -q, q)


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``); broadcasts."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    shape = np.broadcast_shapes(a.shape, b.shape)
    fa, lead = _flat(np.broadcast_to(a, shape), 4)
    fb, _ = _flat(np.broadcast_to(b, shape), 4)
    return (Rotation.from_quat(fa) * Rotation.from_quat(fb)).as_quat().reshape(lead + (4,))


def inverse(q: np.ndarray) -> np.ndarray:
    """Inverse (conjugate) of unit quaternions."""
    q = np.array(q, dtype=np.float64)
    q[..., :3] *= -1.0
    return q


def apply(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v (..., 3)`` by quaternions ``q (..., 4)``; broadcasts."""
    q = np.asarray(q, float)
    v = np.asarray(v, float)
    shape = np.broadcast_shapes(q.shape[:-1], v.shape[:-1])
    fq, _ = _flat(np.broadcast_to(q, shape + (4,)), 4)
    fv, _ = _flat(np.broadcast_to(v, shape + (3,)), 3)
    return Rotation.from_quat(fq).apply(fv).reshape(shape + (3,))


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from quaternions ``(..., 4)``."""
    fq, shape = _flat(q, 4)
    return Rotation.from_quat(fq).as_matrix().reshape(shape + (3, 3))


def from_matrix(m: np.ndarray) -> np.ndarray:
    """Quaternions ``(..., 4)`` from rotation matrices ``(..., 3, 3)``."""
    m = np.asarray(m, dtype=np.float64)
    shape = m.shape[:-2]
    return Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat().reshape(shape + (4,))


def between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Shortest-arc rotation taking directions ``u`` to ``v`` (both ``(..., 3)``).

    Antiparallel pairs get a half turn about an axis perpendicular to ``u``.
    """
    u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    d = np.sum(u * v, axis=-1, keepdims=True)
    axis = np.cross(u, v)
    q = np.concatenate([axis, 1.0 + d], axis=-1)
    opposite = (1.0 + d[..., 0]) < 1e-9
    if np.any(opposite):
        uo = u[opposite]
        helper = np.where(np.abs(uo[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
        perp = np.cross(uo, helper)
        q[opposite] = np.concatenate([perp, np.zeros((len(uo), 1))], axis=-1)
    return normalize(q)


def angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle in radians, in ``[0, pi]``."""
    q = normalize(q)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., :3], axis=-1), np.abs(q[..., 3]))


def slerp(times: np.ndarray, quats: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """Resample a quaternion track ``quats (T, ..., 4)`` at ``new_times`` by slerp."""
    from scipy.spatial.transform import Slerp

    times = np.asarray(times, float)
    quats = np.asarray(quats, float)
    rest = quats.shape[1:-1]
    flat = quats.reshape(len(times), -1, 4)
    t = np.clip(np.asarray(new_times, float), times[0], times[-1])
    out = np.empty((len(t), flat.shape[1], 4))
    for k in range(flat.shape[1]):
        out[:, k] = Slerp(times, Rotation.from_quat(flat[:, k]))(t).as_quat()
    return out.reshape((len(t),) + rest + (4,))
