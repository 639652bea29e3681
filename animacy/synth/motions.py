"""Procedural human motions on the schema skeleton, so demos and tests need no mocap files.

:func:`generate_motion` makes a :class:`~animacy.motion.Motion` on
:func:`schema_skeleton` (the 19 schema joints, y up, metres, facing +z, "left" = +x,
the performer's left), so :func:`animacy.capture.schema.schema_positions` is the
identity for it. Kinds:

* ``walk`` — a gait cycle with planted feet (footprints, heel strike, foot flat,
  heel-off rolling over the ball of the foot, swing with toe clearance), legs solved by
  two-bone IK onto the feet, pelvis bob, sway and rotation, counter-rotating chest and
  arms swinging opposite to the legs;
* ``turn`` — stepping on the spot while turning by ``angle`` degrees;
* ``wave`` — standing, waving the right hand above the shoulder, weight shifting;
* ``jump`` — counter-movement jumps: crouch, arm swing, flight, landing;
* ``crouch`` — squatting down and up with the trunk leaning and arms reaching forward.

Proportions follow standard anthropometric ratios of stature (Drillis & Contini).
The seed varies speed, cadence, amplitudes and timing within natural ranges.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from animacy import rotations
from animacy.errors import InputError
from animacy.human import JOINTS, PARENTS
from animacy.motion import Motion
from animacy.skeleton import Skeleton

KINDS = ("walk", "turn", "wave", "jump", "crouch")

_J = {name: i for i, name in enumerate(JOINTS)}

#: Rest positions of the schema joints for a 1.7 m person, as fractions of stature
#: (x: performer's left, y: up, z: forward).
_REST_FRACTIONS = {
    "pelvis": (0.0, 0.53, 0.0), "spine": (0.0, 0.53 + 0.288 / 3, 0.0), "chest": (0.0, 0.53 + 2 * 0.288 / 3, 0.0),
    "neck": (0.0, 0.818, 0.0), "head": (0.0, 0.92, 0.0),
    "left_shoulder": (0.106, 0.818, 0.0), "left_elbow": (0.106, 0.632, 0.0), "left_wrist": (0.106, 0.486, 0.0),
    "left_hip": (0.05, 0.53, 0.0), "left_knee": (0.05, 0.285, 0.0), "left_ankle": (0.05, 0.039, 0.0),
    "left_foot": (0.05, 0.012, 0.105),
}


def schema_skeleton(height: float = 1.7) -> Skeleton:
    """The schema skeleton of a person ``height`` metres tall, standing at the origin
    facing +z with arms hanging (rest pose), feet on the ground ``y = 0``."""
    rest = np.zeros((len(JOINTS), 3))
    for name, i in _J.items():
        key = name.replace("right_", "left_")
        frac = np.array(_REST_FRACTIONS[key], float)
        if name.startswith("right_"):
            frac[0] = -frac[0]
        rest[i] = frac * height
    return Skeleton(list(JOINTS), PARENTS.copy(), rest)


# ---------------------------------------------------------------------------- helpers
def _axis_rotation(axis: str, angle) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` about a world axis by ``angle`` radians ``(...)``."""
    a = np.asarray(angle, float)
    return Rotation.from_euler(axis, a.reshape(-1, 1)).as_matrix().reshape(a.shape + (3, 3))


def _rx(a):
    return _axis_rotation("x", a)


def _ry(a):
    return _axis_rotation("y", a)


def _rz(a):
    return _axis_rotation("z", a)


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, 1.0)


def _smooth(x):
    """Smoothstep of ``x`` clipped to [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _aim(direction, left):
    """World rotation (F, 3, 3) taking the rest bone direction −y onto ``direction`` (F, 3),
    keeping x as close to ``left`` (F, 3) as possible."""
    y = -_unit(direction)
    x = _unit(left - np.sum(left * y, axis=-1, keepdims=True) * y)
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def _two_bone_ik(hip, target, upper, lower, knee_dir):
    """Knee and reached ankle positions ``(F, 3)`` for a leg from ``hip`` to ``target``,
    the knee bending towards ``knee_dir``; out-of-reach targets are approached along the
    hip→target line."""
    d = target - hip
    dist = np.linalg.norm(d, axis=-1, keepdims=True)
    dhat = d / np.maximum(dist, 1e-9)
    reach = np.clip(dist, abs(upper - lower) + 1e-3, (upper + lower) * 0.9999)
    cos_a = np.clip((upper ** 2 + reach ** 2 - lower ** 2) / (2 * upper * reach), -1, 1)
    n = _unit(knee_dir - np.sum(knee_dir * dhat, axis=-1, keepdims=True) * dhat)
    knee = hip + upper * (cos_a * dhat + np.sqrt(1 - cos_a ** 2) * n)
    return knee, hip + reach * dhat


class _Pose:
    """World rotations of every joint per frame, filled in by the motion kinds."""

    def __init__(self, frames: int):
        self.R = np.broadcast_to(np.eye(3), (frames, len(JOINTS), 3, 3)).copy()

    def set(self, name: str, rot: np.ndarray) -> None:
        self.R[:, _J[name]] = rot


class _Body:
    """Lengths of the schema skeleton's bones."""

    def __init__(self, skel: Skeleton):
        r = skel.rest_positions
        self.skel = skel
        self.rest = r
        self.thigh = np.linalg.norm(r[_J["left_hip"]] - r[_J["left_knee"]])
        self.shin = np.linalg.norm(r[_J["left_knee"]] - r[_J["left_ankle"]])
        self.hip_offset = r[_J["left_hip"]] - r[_J["pelvis"]]
        self.ankle_height = r[_J["left_ankle"], 1]
        self.toe = r[_J["left_foot"]] - r[_J["left_ankle"]]  # ankle → toe tip at rest
        self.height = r[_J["head"], 1] / 0.92


# ---------------------------------------------------------------------------- feet
def _foot_roll(ankle_flat, yaw, pitch, pivot, body):
    """Ankle position and foot rotation when the foot, flat with its ankle at
    ``ankle_flat`` (F, 3), pitches by ``pitch`` (F,) radians (positive: heel up) about a
    pivot on its sole (``"heel"`` or ``"ball"``)."""
    h = body.height
    local = {"heel": np.array([0.0, -body.ankle_height, -0.03 * h]),
             "ball": np.array([0.0, -body.ankle_height, 0.095 * h])}[pivot]
    Ryaw = _ry(yaw)
    R = Ryaw @ _rx(pitch)
    pivot_world = ankle_flat + np.einsum("fij,j->fi", Ryaw, local)
    ankle = pivot_world - np.einsum("fij,j->fi", R, local)
    return ankle, R


def _interp_linear(x, xp, fp):
    """``np.interp`` that extrapolates linearly beyond the ends (footprints before the
    clip starts or after it ends)."""
    y = np.interp(x, xp, fp)
    if len(xp) > 1:
        lo, hi = x < xp[0], x > xp[-1]
        y = np.where(lo, fp[0] + (x - xp[0]) * (fp[1] - fp[0]) / (xp[1] - xp[0]), y)
        y = np.where(hi, fp[-1] + (x - xp[-1]) * (fp[-1] - fp[-2]) / (xp[-1] - xp[-2]), y)
    return y


def _gait_feet(t, pelvis_xz, heading, body, period, stance, lead, lift, phase0=0.0, roll=True):
    """Ankle targets and foot rotations of both feet for stepping with footprints.

    Each foot lands (heel strike) at phase 0 of its cycle and lifts off at ``stance``;
    a footprint is placed where the pelvis will be ``lead`` metres behind it along the
    heading at landing time. The right foot runs half a cycle behind the left.
    Returns dict side → (ankle (F, 3), rotation (F, 3, 3), cycle phase (F,)).
    """
    out = {}
    for side, offset, sign in (("left", 0.0, 1.0), ("right", 0.5, -1.0)):
        cyc = t / period + offset + phase0
        k = np.floor(cyc)
        phase = cyc - k

        def footprint(kk):
            t_land = (kk - offset - phase0) * period
            px, pz, yaw = (_interp_linear(t_land, t, v) for v in (pelvis_xz[:, 0], pelvis_xz[:, 1], heading))
            fwd = np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], -1)
            leftv = np.stack([np.cos(yaw), np.zeros_like(yaw), -np.sin(yaw)], -1)
            pos = np.stack([px, np.full_like(px, body.ankle_height), pz], -1) + lead * fwd + sign * 0.055 * body.height * leftv
            return pos, yaw

        cur, cur_yaw = footprint(k)
        nxt, nxt_yaw = footprint(k + 1)
        in_stance = phase < stance
        # Stance: heel rocker, flat, then heel-off over the ball.
        heel_pitch = np.where(phase < 0.1 * stance / 0.6, -0.26 * (1 - phase / (0.1 * stance / 0.6)), 0.0) if roll else 0 * phase
        toe_s = np.clip((phase - 0.5 * stance) / (0.5 * stance), 0, 1)
        ball_pitch = (0.85 * toe_s ** 1.5) if roll else 0 * phase
        a_heel, R_heel = _foot_roll(cur, cur_yaw, heel_pitch, "heel", body)
        a_ball, R_ball = _foot_roll(cur, cur_yaw, ball_pitch, "ball", body)
        use_heel = (heel_pitch < 0)[:, None]
        ankle_st = np.where(use_heel, a_heel, a_ball)
        rot_st = np.where(use_heel[:, :, None], R_heel, R_ball)
        # Swing: from the toe-off pose of this footprint to the heel strike of the next.
        s = np.clip((phase - stance) / (1 - stance), 0, 1)
        a_off, _ = _foot_roll(cur, cur_yaw, np.full_like(phase, 0.85 if roll else 0.0), "ball", body)
        a_on, _ = _foot_roll(nxt, nxt_yaw, np.full_like(phase, -0.26 if roll else 0.0), "heel", body)
        w = _smooth(s)
        ankle_sw = a_off * (1 - w)[:, None] + a_on * w[:, None]
        ankle_sw[:, 1] += lift * np.sin(np.pi * s) ** 1.5
        pitch_sw = (0.85 * (1 - s) - 0.26 * s) if roll else 0 * s
        yaw_sw = cur_yaw * (1 - w) + nxt_yaw * w
        rot_sw = _ry(yaw_sw) @ _rx(pitch_sw)
        ankle = np.where(in_stance[:, None], ankle_st, ankle_sw)
        rot = np.where(in_stance[:, None, None], rot_st, rot_sw)
        out[side] = (ankle, rot, phase)
    return out


# ---------------------------------------------------------------------------- assembly
def _arms(pose, chest_R, left_dirs, right_dirs):
    """Set shoulder and elbow world rotations from upper-arm and forearm directions given
    in the chest frame: ``*_dirs = (upper (F, 3), forearm (F, 3))``."""
    left_axis = chest_R[:, :, 0]
    for side, (upper, fore) in (("left", left_dirs), ("right", right_dirs)):
        up_w = np.einsum("fij,fj->fi", chest_R, upper)
        fo_w = np.einsum("fij,fj->fi", chest_R, fore)
        R_up = _aim(up_w, left_axis)
        pose.set(f"{side}_shoulder", R_up)
        pose.set(f"{side}_elbow", _aim(fo_w, R_up[:, :, 0]))
        pose.set(f"{side}_wrist", _aim(fo_w, R_up[:, :, 0]))


def _arm_dir(flex, abduct, side_sign):
    """Direction (F, 3) of a hanging bone flexed forward by ``flex`` and abducted by
    ``abduct`` radians (chest frame)."""
    flex, abduct = np.broadcast_arrays(np.asarray(flex, float), np.asarray(abduct, float))
    return np.stack([side_sign * np.sin(abduct) * np.cos(flex),
                     -np.cos(abduct) * np.cos(flex),
                     np.sin(flex) * np.ones_like(abduct)], axis=-1)


def _legs(pose, body, pelvis_pos, pelvis_R, feet):
    for side, sign in (("left", 1.0), ("right", -1.0)):
        ankle_target, foot_R, _ = feet[side]
        off = body.hip_offset * np.array([sign, 1.0, 1.0])
        hip = pelvis_pos + np.einsum("fij,j->fi", pelvis_R, off)
        knee_dir = foot_R[:, :, 2] + 0.3 * pelvis_R[:, :, 2]
        knee, ankle = _two_bone_ik(hip, ankle_target, body.thigh, body.shin, knee_dir)
        left_axis = pelvis_R[:, :, 0]
        R_thigh = _aim(knee - hip, left_axis)
        pose.set(f"{side}_hip", R_thigh)
        pose.set(f"{side}_knee", _aim(ankle - knee, R_thigh[:, :, 0]))
        pose.set(f"{side}_ankle", foot_R)
        pose.set(f"{side}_foot", foot_R)


def _finish(pose, body, pelvis_pos, fps) -> Motion:
    R = pose.R
    local = R.copy()
    for j, p in enumerate(PARENTS):
        if p >= 0:
            local[:, j] = np.einsum("fji,fjk->fik", R[:, p], R[:, j])
    quats = rotations.normalize(rotations.from_matrix(local))
    return Motion(body.skel, quats, pelvis_pos, fps)


def _trunk(pose, heading, yaw_osc, pitch, roll, lean=0.0, head_pitch=0.0):
    """Pelvis, spine, chest, neck and head world rotations from the heading and the
    trunk's oscillations (each (F,) radians or a scalar); returns pelvis and chest."""
    F = len(heading)

    def per_frame(x):
        return np.broadcast_to(np.asarray(x, float), (F,))

    heading, yaw_osc, pitch, roll, lean, head_pitch = map(per_frame, (heading, yaw_osc, pitch, roll, lean, head_pitch))
    Rp = _ry(heading + yaw_osc) @ _rx(pitch) @ _rz(roll)
    pose.set("pelvis", Rp)
    pose.set("spine", _ry(heading + 0.4 * yaw_osc) @ _rx(0.5 * (pitch + lean)))
    chest = _ry(heading - 0.5 * yaw_osc) @ _rx(lean) @ _rz(-0.5 * roll)
    pose.set("chest", chest)
    head = _ry(heading) @ _rx(head_pitch)
    pose.set("neck", head)
    pose.set("head", head)
    return Rp, chest


# ---------------------------------------------------------------------------- kinds
def _walk(t, body, rng, speed=None, turn_rate=0.0, heading0=0.0, in_place=False, angle=None):
    F = len(t)
    h = body.height
    if speed is None:
        speed = rng.uniform(1.0, 1.35) * (h / 1.7)
    period = rng.uniform(1.0, 1.15) if not in_place else rng.uniform(0.85, 1.0)
    stance = 0.6 if not in_place else 0.7
    phase0 = rng.uniform(0, 1)
    if angle is not None:  # turn on the spot by `angle` over the clip
        heading = heading0 + np.radians(angle) * _smooth((t - 0.4) / max(t[-1] - 0.8, 1e-3))
    else:
        heading = heading0 + turn_rate * t
    fwd = np.stack([np.sin(heading), np.cos(heading)], -1)
    step_speed = 0.0 if in_place else speed
    xz = np.cumsum(np.concatenate([[0.0], np.diff(t)])[:, None] * step_speed * fwd, axis=0)
    cyc = 2 * np.pi * (t / period + phase0)  # left heel strike at cycle 0
    bob = -(0.012 if not in_place else 0.004) * h * np.cos(2 * cyc)  # lowest at heel strikes
    base_y = body.rest[_J["pelvis"], 1] - (0.028 * h if not in_place else 0.012 * h)
    # Pelvis sways towards the stance leg, rotates forward with the swinging leg.
    sway = 0.012 * h * np.sin(cyc + 0.5)
    side_v = np.stack([np.cos(heading), np.zeros(F), -np.sin(heading)], -1)
    pelvis = np.stack([xz[:, 0], base_y + bob, xz[:, 1]], -1) + sway[:, None] * side_v
    lead = 0.16 * h * (speed / 1.2) if not in_place else 0.0
    feet = _gait_feet(t, xz, heading, body, period, stance, lead, (0.05 if not in_place else 0.07) * h,
                      phase0=phase0, roll=not in_place)
    pose = _Pose(F)
    yaw_osc = -(0.1 if not in_place else 0.0) * np.cos(cyc)  # the hip of the leading leg forward
    Rp, chest = _trunk(pose, heading, yaw_osc, 0.05 + 0.02 * np.cos(2 * cyc), 0.05 * np.cos(cyc), lean=-0.04)
    _legs(pose, body, pelvis, Rp, feet)
    amp = rng.uniform(0.3, 0.5) if not in_place else 0.12
    swing = amp * np.cos(cyc)  # each arm swings back as its own leg reaches forward
    _arms(pose, chest,
          (_arm_dir(-swing, 0.1, 1.0), _arm_dir(-swing + 0.25 + 0.25 * np.maximum(-swing, 0), 0.08, 1.0)),
          (_arm_dir(swing, 0.1, -1.0), _arm_dir(swing + 0.25 + 0.25 * np.maximum(swing, 0), 0.08, -1.0)))
    return pose, pelvis


def _stand(t, body, pelvis_drop, pelvis_back, feet_lift=None):
    """Feet planted side by side (optionally lifted (F,)), pelvis lowered/moved back (F,)."""
    F = len(t)
    h = body.height
    heading = np.zeros(F)
    zero = np.zeros(F)
    pelvis = np.stack([zero, body.rest[_J["pelvis"], 1] - 0.005 * h - pelvis_drop, -pelvis_back], -1)
    feet = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        ankle = np.tile([sign * 0.06 * h, body.ankle_height, 0.0], (F, 1))
        if feet_lift is not None:
            ankle[:, 1] += feet_lift
        yaw = np.full(F, sign * 0.12)
        feet[side] = (ankle, _ry(yaw), zero)
    return pelvis, feet, heading


def _wave(t, body, rng):
    F = len(t)
    rate = rng.uniform(1.2, 1.8)
    shift = 0.012 * body.height * np.sin(2 * np.pi * 0.25 * t)
    pelvis, feet, heading = _stand(t, body, np.zeros(F), np.zeros(F))
    pelvis[:, 0] += shift
    pose = _Pose(F)
    Rp, chest = _trunk(pose, heading, 0.05 * np.sin(2 * np.pi * 0.25 * t), np.zeros(F), 0.03 * np.sin(2 * np.pi * 0.25 * t),
                       head_pitch=0.05 * np.sin(2 * np.pi * 0.4 * t))
    _legs(pose, body, pelvis, Rp, feet)
    raise_s = _smooth(t / 0.8)
    wave = np.sin(2 * np.pi * rate * t) * raise_s
    upper_r = _unit((1 - raise_s)[:, None] * _arm_dir(np.zeros(F), 0.1, -1.0)
                    + raise_s[:, None] * np.array([-0.9, 0.35, 0.25]))
    fore_r = _unit((1 - raise_s)[:, None] * _arm_dir(np.full(F, 0.2), 0.08, -1.0)
                   + raise_s[:, None] * np.stack([-0.1 - 0.45 * wave, np.ones(F), 0.3 * np.ones(F)], -1))
    _arms(pose, chest, (_arm_dir(np.zeros(F), 0.12, 1.0), _arm_dir(np.full(F, 0.25), 0.1, 1.0)), (upper_r, fore_r))
    return pose, pelvis


def _crouch(t, body, rng):
    F = len(t)
    period = rng.uniform(2.2, 3.0)
    depth = rng.uniform(0.2, 0.26) * body.height
    s = 0.5 - 0.5 * np.cos(2 * np.pi * np.clip(t - 0.3, 0, None) / period)
    pelvis, feet, heading = _stand(t, body, depth * s, 0.07 * body.height * s)
    pose = _Pose(F)
    Rp, chest = _trunk(pose, heading, np.zeros(F), 0.45 * s, np.zeros(F), lean=0.2 * s, head_pitch=-0.1 * s)
    _legs(pose, body, pelvis, Rp, feet)
    flex = 1.3 * s
    _arms(pose, chest, (_arm_dir(flex, 0.1, 1.0), _arm_dir(flex + 0.2, 0.05, 1.0)),
          (_arm_dir(flex, 0.1, -1.0), _arm_dir(flex + 0.2, 0.05, -1.0)))
    return pose, pelvis


def _jump(t, body, rng):
    F = len(t)
    h = body.height
    period = rng.uniform(1.6, 2.0)
    height = rng.uniform(0.12, 0.2) * h
    g = 9.81
    flight = 2 * np.sqrt(2 * height / g)
    u = np.mod(t - 0.2, period)  # time within one jump cycle
    # Cycle: stand, counter-movement dip, push-off, flight, landing absorption, stand.
    t_dip, t_push, t_land = 0.25, 0.55, 0.55 + flight
    dip = 0.13 * h * (np.sin(np.pi * np.clip((u - t_dip) / (t_push - t_dip), 0, 1)) ** 2 * (u < t_push))
    dip += 0.1 * h * (np.sin(np.pi * np.clip((u - t_land) / 0.35, 0, 1)) ** 2 * (u > t_land))
    air = np.clip(u - t_push, 0, flight) * (u < t_land)
    rise = np.where(air > 0, (flight / 2) ** 2 * g / 2 - g / 2 * (air - flight / 2) ** 2, 0.0)
    lift = np.maximum(rise - 0.02 * h, 0)
    pelvis, feet, heading = _stand(t, body, dip - rise, 0.03 * h * (dip > 0), feet_lift=lift)
    for side in feet:  # toes point down in the air
        ankle, R, ph = feet[side]
        feet[side] = (ankle, np.einsum("fij,fjk->fik", R, _rx(0.6 * np.clip(lift / (0.05 * h), 0, 1))), ph)
    pose = _Pose(F)
    crouch = dip / (0.13 * h)
    Rp, chest = _trunk(pose, heading, np.zeros(F), 0.35 * crouch, np.zeros(F), lean=0.1 * crouch)
    _legs(pose, body, pelvis, Rp, feet)
    arm = np.where(u < t_push, -0.8 * crouch, 2.4 * np.clip((u - t_push) / 0.15, 0, 1) * (u < t_land)
                   + 2.4 * (1 - _smooth((u - t_land) / 0.5)) * (u >= t_land))
    _arms(pose, chest, (_arm_dir(arm, 0.15, 1.0), _arm_dir(arm + 0.2, 0.12, 1.0)),
          (_arm_dir(arm, 0.15, -1.0), _arm_dir(arm + 0.2, 0.12, -1.0)))
    return pose, pelvis


def generate_motion(
    kind: str = "walk",
    seconds: float = 4.0,
    fps: float = 30.0,
    seed: int = 0,
    height: float = 1.7,
    speed: float | None = None,
    turn_rate: float = 0.0,
    angle: float = 180.0,
) -> Motion:
    """A procedural human motion on :func:`schema_skeleton`.

    Parameters
    ----------
    kind : {"walk", "turn", "wave", "jump", "crouch"}, default "walk"
    seconds : float, default 4.0
        Duration; the motion has ``round(seconds * fps)`` frames.
    fps : float, default 30
    seed : int, default 0
        Varies speed, cadence, amplitudes and phase.
    height : float, default 1.7
        Stature in metres.
    speed : float, optional
        Walking speed in m/s (``walk``); by default 1.0–1.35 m/s scaled by height.
    turn_rate : float, default 0
        Heading change in rad/s while walking (a curved path).
    angle : float, default 180
        Total turn in degrees (``turn``).

    Returns
    -------
    Motion
        Root (``pelvis``) trajectory in metres, y up, starting near the origin facing +z.
    """
    if kind not in KINDS:
        raise InputError("kind", f"unknown motion {kind!r}; choose one of {', '.join(KINDS)}")
    if not (seconds > 0 and fps > 0 and height > 0):
        raise InputError("motion", "seconds, fps and height must be positive")
    frames = max(int(round(seconds * fps)), 2)
    t = np.arange(frames) / fps
    rng = np.random.default_rng(seed)
    body = _Body(schema_skeleton(height))
    if kind == "walk":
        pose, pelvis = _walk(t, body, rng, speed=speed, turn_rate=turn_rate)
    elif kind == "turn":
        pose, pelvis = _walk(t, body, rng, in_place=True, angle=angle)
    else:
        pose, pelvis = {"wave": _wave, "jump": _jump, "crouch": _crouch}[kind](t, body, rng)
    return _finish(pose, body, pelvis, fps)
