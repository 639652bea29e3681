"""A procedural four-legged creature for the demo: implicit capsules blended by a smooth
union and meshed with marching cubes (:func:`skimage.measure.marching_cubes`).

The creature stands on the ground plane y = 0, faces +z and is about 1 m long: a body,
a neck and head, four legs and a curled tail. It is symmetric about x = 0.
"""
from __future__ import annotations

import numpy as np

#: Capsules ``(start, end, radius at start, radius at end)``, metres, y up, facing +z.
#: Right legs and the rest are mirrored from these left-side and central parts.
_CENTRAL = [
    ((0, 0.62, -0.30), (0, 0.66, 0.25), 0.17, 0.15),      # body
    ((0, 0.68, 0.28), (0, 0.92, 0.45), 0.09, 0.07),       # neck
    ((0, 0.95, 0.47), (0, 0.90, 0.66), 0.10, 0.06),       # head and snout
    ((0, 0.62, -0.38), (0, 0.72, -0.62), 0.06, 0.045),    # tail, first part
    ((0, 0.72, -0.62), (0, 0.90, -0.74), 0.045, 0.03),    # tail, curling up
]
_LEFT = [
    ((0.11, 0.56, 0.18), (0.13, 0.30, 0.22), 0.07, 0.05),   # front leg, upper
    ((0.13, 0.30, 0.22), (0.13, 0.05, 0.20), 0.05, 0.04),   # front leg, lower
    ((0.11, 0.56, -0.24), (0.13, 0.32, -0.30), 0.08, 0.05),  # hind leg, upper
    ((0.13, 0.32, -0.30), (0.13, 0.05, -0.24), 0.05, 0.04),  # hind leg, lower
]


def _capsules() -> list[tuple[np.ndarray, np.ndarray, float, float]]:
    parts = [(np.array(a, float), np.array(b, float), ra, rb) for a, b, ra, rb in _CENTRAL + _LEFT]
    mirror = np.array([-1.0, 1.0, 1.0])
    parts += [(np.array(a, float) * mirror, np.array(b, float) * mirror, ra, rb) for a, b, ra, rb in _LEFT]
    return parts


def creature_field(points: np.ndarray, blend: float = 0.04) -> np.ndarray:
    """Signed distance-like field of the creature at ``points (N, 3)``: negative inside.

    Each part is a tapered capsule; parts are joined by a polynomial smooth minimum of
    width ``blend`` (metres) so that joints are rounded rather than creased.
    """
    p = np.asarray(points, float)
    field = None
    for a, b, ra, rb in _capsules():
        ab = b - a
        t = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
        d = np.linalg.norm(p - (a + t[:, None] * ab), axis=1) - (ra + (rb - ra) * t)
        if field is None:
            field = d
        else:
            h = np.clip(0.5 + 0.5 * (d - field) / blend, 0.0, 1.0)
            field = d * (1 - h) + field * h - blend * h * (1 - h)
    return field


def make_creature(resolution: int = 96, blend: float = 0.04) -> tuple[np.ndarray, np.ndarray]:
    """Mesh the creature.

    Parameters
    ----------
    resolution : int, default 96
        Grid cells along the longest side (about 1.1 m); the mesh has roughly
        ``2.5 · resolution²`` triangles.
    blend : float, default 0.04
        Smooth-union width in metres.

    Returns
    -------
    vertices : (V, 3) float, metres
    faces : (T, 3) int, outward-facing triangles (closed surface)
    """
    from skimage.measure import marching_cubes

    lo = np.array([-0.32, -0.02, -0.86])
    hi = np.array([0.32, 1.10, 0.80])
    step = float(np.max(hi - lo)) / resolution
    axes = [np.arange(lo[k], hi[k] + step, step) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    values = creature_field(grid, blend).reshape(len(axes[0]), len(axes[1]), len(axes[2]))
    # Clip at the ground so the feet are flat and the surface closes there.
    values = np.maximum(values, -(axes[1][None, :, None] - 0.0))
    verts, faces, _, _ = marching_cubes(values, level=0.0, spacing=(step, step, step))
    verts += lo
    return verts.astype(np.float64), faces.astype(np.int64)
