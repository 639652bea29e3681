"""The synthetic performer: a clothed mannequin with a face, posed by the 19 schema joints.

The body is built around exactly the points the truth is defined from, so a detector
that finds "the shoulder" on the image finds the truth's shoulder:

* limbs are tapered capsules between schema joints (thigh hip→knee, shin knee→ankle,
  foot ankle→toe tip, upper arm, forearm, and a hand continuing the forearm);
* pelvis, abdomen and chest are ellipsoids spanned by the hip and shoulder lines
  (their frames follow the joints: left axis along the hip or shoulder line, up
  axis along the spine), a neck capsule joins chest and head;
* the head is an ellipsoid whose centre lies just above the schema ``head`` point
  (the midpoint of the ears), oriented by the mocap head joint's rotation, with
  ears, eyes (white and pupil), brows, nose, mouth and hair — without a face
  MediaPipe cannot tell front from back and swaps left and right.

Local frames are (x = performer's left, y = up, z = forward), which is the world frame
of a BVH rest pose facing +z. Sizes scale with the stature estimated from the joints.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from animacy.human import JOINTS
from animacy.motion import Motion
from animacy import rotations

_J = {name: i for i, name in enumerate(JOINTS)}

#: Fraction of the stature made up by ankle→knee→hip plus pelvis→neck→head (ears):
#: 0.88 for standard proportions (Drillis & Contini); CMU 131 gives 1.53 m with it.
CHAIN_FRACTION = 0.88


@dataclass
class Appearance:
    """Colours (RGB in [0, 1]) of the mannequin."""

    skin: tuple = (0.87, 0.68, 0.55)
    shirt: tuple = (0.15, 0.35, 0.75)
    trousers: tuple = (0.2, 0.2, 0.25)
    shoes: tuple = (0.85, 0.85, 0.82)
    hair: tuple = (0.22, 0.14, 0.08)

    @classmethod
    def random(cls, rng: np.random.Generator) -> "Appearance":
        """A plausible random outfit: skin tones from light to dark, saturated shirts."""
        tones = np.array([[0.95, 0.78, 0.66], [0.87, 0.68, 0.55], [0.72, 0.52, 0.38], [0.48, 0.32, 0.22]])
        skin = tones[rng.integers(len(tones))] * rng.uniform(0.95, 1.05)
        hue = rng.uniform(0, 1)
        shirt = np.clip(_hsv(hue, rng.uniform(0.5, 0.9), rng.uniform(0.55, 0.9)), 0, 1)
        trousers = np.clip(_hsv((hue + rng.uniform(0.3, 0.7)) % 1, rng.uniform(0.2, 0.6), rng.uniform(0.2, 0.45)), 0, 1)
        hair = np.array([0.22, 0.14, 0.08]) * rng.uniform(0.3, 1.6)
        # Shoes contrast with the trousers so that the ankle shows.
        shoes = [(0.85, 0.85, 0.82), (0.55, 0.35, 0.2), (0.7, 0.1, 0.1), (0.9, 0.75, 0.3)][rng.integers(4)]
        return cls(tuple(np.clip(skin, 0, 1)), tuple(shirt), tuple(trousers), shoes, tuple(np.clip(hair, 0, 1)))


def _hsv(h: float, s: float, v: float) -> np.ndarray:
    import colorsys

    return np.array(colorsys.hsv_to_rgb(h, s, v))


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, 1.0)


def _sphere_template(subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    return np.asarray(s.vertices), np.asarray(s.faces, dtype=np.int64)


def _capsule_template(rings: int = 5, segments: int = 14) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit directions ``(N, 3)`` of a capsule around +z, a ``(N,)`` flag of the
    vertices on the far cap, and faces ``(T, 3)``."""
    lat = np.concatenate([np.linspace(-np.pi / 2, 0, rings + 1), np.linspace(0, np.pi / 2, rings + 1)])
    top = np.concatenate([np.zeros(rings + 1, bool), np.ones(rings + 1, bool)])
    lon = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    cl, sl = np.cos(lat)[:, None], np.sin(lat)[:, None]
    dirs = np.stack([cl * np.cos(lon), cl * np.sin(lon), np.broadcast_to(sl, (len(lat), segments))], axis=-1)
    flags = np.repeat(top, segments)
    faces = []
    for r in range(len(lat) - 1):
        for s in range(segments):
            a, b = r * segments + s, r * segments + (s + 1) % segments
            c, d = a + segments, b + segments
            faces += [(a, b, d), (a, d, c)]
    return dirs.reshape(-1, 3), flags, np.asarray(faces, dtype=np.int64)


_SPHERE = _sphere_template()
_SPHERE_FINE = _sphere_template(3)  # head and hair, whose intersection shows facets
_CAPSULE = _capsule_template()


def _basis_from_axis(axis: np.ndarray) -> np.ndarray:
    """A rotation ``(3, 3)`` whose third column is the unit ``axis``."""
    z = _unit(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = _unit(np.cross(helper, z))
    return np.stack([x, np.cross(z, x), z], axis=1)


class _Builder:
    """Collects primitives of one frame into a single mesh with normals and colours."""

    def __init__(self) -> None:
        self.v: list[np.ndarray] = []
        self.n: list[np.ndarray] = []
        self.c: list[np.ndarray] = []
        self.f: list[np.ndarray] = []
        self.count = 0

    def _add(self, v, n, f, color) -> None:
        self.v.append(v)
        self.n.append(n)
        self.c.append(np.broadcast_to(np.asarray(color, float), v.shape))
        self.f.append(f + self.count)
        self.count += len(v)

    def capsule(self, a: np.ndarray, b: np.ndarray, ra: float, rb: float, color) -> None:
        dirs, top, faces = _CAPSULE
        frame = _basis_from_axis(b - a)
        world_dirs = dirs @ frame.T
        centre = np.where(top[:, None], b, a)
        radius = np.where(top, rb, ra)[:, None]
        self._add(centre + radius * world_dirs, world_dirs, faces, color)

    def ellipsoid(self, centre: np.ndarray, frame: np.ndarray, semi_axes, color, fine: bool = False) -> None:
        dirs, faces = _SPHERE_FINE if fine else _SPHERE
        semi = np.asarray(semi_axes, float)
        self._add(centre + (dirs * semi) @ frame.T, _unit((dirs / semi) @ frame.T), faces, color)

    def mesh(self) -> tuple:
        return (np.concatenate(self.v), np.concatenate(self.f), np.concatenate(self.c), np.concatenate(self.n))


def _frame(left: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation with columns (left, up, forward) from a left and a roughly-up direction."""
    y = _unit(up)
    x = _unit(left - np.dot(left, y) * y)
    return np.stack([x, y, np.cross(x, y)], axis=1)


def stature(joints: np.ndarray) -> float:
    """Estimated standing height (m) from schema joints ``(F, 19, 3)`` or ``(19, 3)``.

    The chain ankle→knee→hip, pelvis→neck→head (ears) is :data:`CHAIN_FRACTION` of the
    stature (ankle height and the head above the ears make up the rest); the median
    over frames is taken.
    """
    j = np.asarray(joints, float).reshape(-1, len(JOINTS), 3)

    def length(a, b):
        return np.linalg.norm(j[:, _J[a]] - j[:, _J[b]], axis=-1)

    legs = 0.5 * sum(length(f"{s}_ankle", f"{s}_knee") + length(f"{s}_knee", f"{s}_hip") for s in ("left", "right"))
    chain = legs + length("pelvis", "neck") + length("neck", "head")
    return float(np.median(chain) / CHAIN_FRACTION)


def head_rotations(motion: Motion) -> np.ndarray:
    """World rotation matrices ``(F, 3, 3)`` of the head (columns: left, up, forward).

    The head joint is ``Head`` (CMU, Mixamo) or ``head`` (schema skeletons); with none,
    identity (facing +z) is returned.
    """
    names = [n.rsplit(":", 1)[-1] for n in motion.skeleton.names]
    for name in ("Head", "head"):
        if name in names:
            world_rot, _ = motion.world()
            return rotations.to_matrix(world_rot[:, names.index(name)])
    return np.broadcast_to(np.eye(3), (motion.num_frames, 3, 3)).copy()


@dataclass
class Mannequin:
    """The mannequin's shape and colours.

    Parameters
    ----------
    height : float
        Stature in metres (use :func:`stature` on the joints it will be posed by).
    appearance : Appearance
        Colours.
    build : float, default 1.0
        Girth multiplier of limbs and torso (0.85 slim … 1.2 broad).
    """

    height: float
    appearance: Appearance = field(default_factory=Appearance)
    build: float = 1.0

    def joint_radii(self) -> np.ndarray:
        """Body half-thickness around each schema joint ``(19,)`` in metres: how far the
        surface lies in front of a joint seen head-on (used for occlusion tests)."""
        h, g = self.height, self.build
        # The hips and neck sit inside the pelvis and chest ellipsoids; the foot reaches
        # forward over the ankle.
        r = {"pelvis": 0.065, "spine": 0.06, "chest": 0.07, "neck": 0.065, "head": 0.07,
             "shoulder": 0.04, "elbow": 0.03, "wrist": 0.02, "hip": 0.065, "knee": 0.035,
             "ankle": 0.045, "foot": 0.018}
        out = []
        for name in JOINTS:
            key = name.split("_", 1)[1] if name.startswith(("left_", "right_")) else name
            out.append(r[key] * h * (g if key != "head" else 1.0))
        return np.asarray(out)

    def mesh(self, joints: np.ndarray, head_rotation: np.ndarray | None = None) -> tuple:
        """The posed mannequin as one mesh.

        Parameters
        ----------
        joints : (19, 3) float
            World positions of the schema joints (:data:`animacy.human.JOINTS`).
        head_rotation : (3, 3) float, optional
            Head orientation (columns: left, up, forward); by default the chest's frame
            turned to look along the neck→head direction.

        Returns
        -------
        (vertices (N, 3), faces (T, 3), colors (N, 3), normals (N, 3))
        """
        p = {name: np.asarray(joints[i], float) for name, i in _J.items()}
        h, g, a = self.height, self.build, self.appearance
        b = _Builder()
        spine_up = _unit(p["neck"] - p["pelvis"])
        pelvis_frame = _frame(p["left_hip"] - p["right_hip"], p["spine"] - p["pelvis"])
        chest_frame = _frame(p["left_shoulder"] - p["right_shoulder"], p["neck"] - p["spine"])
        abdomen_frame = _frame(pelvis_frame[:, 0] + chest_frame[:, 0], spine_up)

        hip_half = 0.5 * np.linalg.norm(p["left_hip"] - p["right_hip"])
        shoulder_half = 0.5 * np.linalg.norm(p["left_shoulder"] - p["right_shoulder"])
        # Trunk: pelvis, abdomen and chest ellipsoids overlapping into one smooth torso.
        b.ellipsoid(p["pelvis"] + 0.015 * h * pelvis_frame[:, 1], pelvis_frame,
                    (hip_half + 0.05 * h * g, 0.075 * h, 0.06 * h * g), a.trousers)
        b.ellipsoid(0.5 * (p["spine"] + p["chest"]), abdomen_frame,
                    (max(hip_half + 0.035 * h * g, 0.75 * shoulder_half), 0.1 * h, 0.055 * h * g), a.shirt)
        b.ellipsoid(0.45 * p["chest"] + 0.55 * p["neck"] - 0.015 * h * chest_frame[:, 1], chest_frame,
                    (shoulder_half * 0.95 + 0.01 * h * g, 0.095 * h, 0.065 * h * g), a.shirt)
        # Neck and head.
        if head_rotation is None:
            head_rotation = _frame(chest_frame[:, 0], p["head"] - p["neck"])
        head_frame = np.asarray(head_rotation, float)
        up, fwd = head_frame[:, 1], head_frame[:, 2]
        b.capsule(p["neck"] - 0.01 * h * spine_up, p["head"] - 0.03 * h * up - 0.01 * h * fwd,
                  0.03 * h * g, 0.027 * h * g, a.skin)
        self._head(b, p["head"], head_frame)
        # Limbs.
        for side in ("left", "right"):
            sh, el, wr = p[f"{side}_shoulder"], p[f"{side}_elbow"], p[f"{side}_wrist"]
            b.capsule(sh, el, 0.033 * h * g, 0.024 * h * g, a.shirt)
            b.capsule(el, wr, 0.022 * h * g, 0.016 * h * g, a.skin)
            hand_dir = _unit(wr - el)
            b.ellipsoid(wr + 0.045 * h * hand_dir, _frame(np.cross(hand_dir, chest_frame[:, 2]) + 1e-6, hand_dir),
                        (0.022 * h, 0.05 * h, 0.012 * h), a.skin)
            hp, kn, an, ft = p[f"{side}_hip"], p[f"{side}_knee"], p[f"{side}_ankle"], p[f"{side}_foot"]
            b.capsule(hp, kn, 0.052 * h * g, 0.034 * h * g, a.trousers)
            b.capsule(kn, an, 0.033 * h * g, 0.022 * h * g, a.trousers)
            # The shoe's top edge sits just above the ankle joint, where the trousers end.
            foot_dir = _unit(ft - an)
            heel = an - 0.03 * h * foot_dir - 0.012 * h * _unit(kn - an)
            b.capsule(heel, ft - 0.016 * h * foot_dir, 0.021 * h, 0.016 * h, a.shoes)
        return b.mesh()

    def _head(self, b: _Builder, ears: np.ndarray, frame: np.ndarray) -> None:
        """Head ellipsoid, hair, ears and face around the ears' midpoint ``ears (3,)``."""
        h, a = self.height, self.appearance
        # The ear canals lie about level with the lower eyelids (the Frankfurt plane);
        # vertex ≈ 0.08 h above them, chin ≈ 0.065 h below.
        semi = np.array([0.048, 0.072, 0.058]) * h
        centre = ears + frame @ (np.array([0.0, 0.009, 0.004]) * h)

        def on_surface(direction, lift: float = 0.0) -> np.ndarray:
            d = _unit(np.asarray(direction, float))
            s = 1.0 / np.sqrt(np.sum((d / semi) ** 2))
            return centre + frame @ (d * (s + lift))

        b.ellipsoid(centre, frame, semi, a.skin, fine=True)
        # Hair: a slightly larger shell shifted up and back, covering crown and nape.
        b.ellipsoid(centre + frame @ (np.array([0.0, 0.012, -0.012]) * h), frame, semi * [1.04, 0.96, 1.02], a.hair,
                    fine=True)
        for side in (1.0, -1.0):
            b.ellipsoid(on_surface([side, -0.1, -0.1]), frame, np.array([0.006, 0.016, 0.011]) * h, a.skin)
            eye = on_surface([side * 0.36, 0.06, 1.0], -0.004 * h)
            b.ellipsoid(eye, frame, np.array([0.009, 0.006, 0.005]) * h, (0.95, 0.95, 0.95))
            b.ellipsoid(on_surface([side * 0.36, 0.06, 1.0], -0.001 * h), frame, np.array([0.0045, 0.0045, 0.003]) * h, (0.08, 0.05, 0.03))
            brow_in, brow_out = on_surface([side * 0.15, 0.22, 1.0]), on_surface([side * 0.55, 0.22, 0.85])
            b.capsule(brow_in, brow_out, 0.0025 * h, 0.002 * h, np.asarray(a.hair) * 0.6)
        b.ellipsoid(on_surface([0.0, -0.12, 1.0]), frame, np.array([0.007, 0.012, 0.01]) * h, np.asarray(a.skin) * 0.95)
        b.capsule(on_surface([-0.22, -0.5, 1.0]), on_surface([0.22, -0.5, 1.0]), 0.003 * h, 0.003 * h, (0.6, 0.15, 0.15))

