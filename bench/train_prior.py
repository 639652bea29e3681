"""Train the learned 2D → 3D lifter (:mod:`animacy.capture.learned_lifter`) on CMU mocap.

    .venv/bin/python bench/train_prior.py [--steps N] [--causal] [--no-noise] [--no-mirror]
        [--blocks B] [--width C] [--out PATH] [--quick]

Data: the 49 takes of ``../shared/data/mocap/cmu_cc/`` (Character Creator names, cm,
60 fps; frame 0, a T-pose, skipped), mapped to the 19 schema joints by
:data:`CC_SCHEMA`. Every 7th take (sorted by name) is held out for validation. Never the
evaluation clips (``mocap/cmu_131_*``, the generated motions, Human3.6M).

Each training sample is a window of ``1 + 2·(1 + 3 + 9 + …)`` frames (27 with the
default two blocks) taken at a random stride of 1-3 source frames (20-60 fps; 2 = the
30 fps of the benches), then

* mirrored (x → -x, left ↔ right) with probability 1/2 (``--no-mirror``: never);
* resized per bone group (torso, neck-head, shoulder and hip widths, upper/lower arms
  and legs, feet: ×U(0.92, 1.08) each, left and right alike) and overall (×U(0.85, 1.15));
* seen by a virtual 640×480 camera: random yaw all round, pitch -5° to 25° (looking
  down), focal length 0.6-1.6 × 640 px, distance such that the person is 140-420 px
  tall, the optical axis up to 12° / 8° off the person;
* given 2D noise shaped like the tracker's measured errors (``--no-noise``: none): per
  joint Gaussian, std U(1.5, 8) px for a 300 px tall person (×1.5 on wrists, ankles
  and toes), half of it as a bias held over the window; in 30 % of windows a run of
  1-6 frames with the arms', the legs' or all left/right keypoints swapped; 2 % of
  joints and 2 % of frames dropped.

The target is the centre frame's (``--causal``: the last frame's) pelvis-relative
joints in the frame of the viewing ray through its pelvis, divided by the overall size
factor. The network (kernel-3 convolutions, strided during training as in VideoPose3D,
dilated at inference) is trained with Adam (written here in a few lines of jax) on the
mean per-joint position error; the validation curve (MPJPE in mm on 4096 fixed samples
of the held-out takes, same augmentation) is printed as it trains. Seeded: the same
command rebuilds the same weights on the same machine and library versions.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from animacy import human, rotations  # noqa: E402
from animacy.capture.learned_lifter import (  # noqa: E402
    CAUSAL_WEIGHTS, FEATURES, WEIGHTS, LifterWeights, frame_features, network, save_weights,
)

DATA = ROOT.parent / "shared" / "data" / "mocap" / "cmu_cc"
CACHE = ROOT / "bench" / "out" / "train_prior_joints.npz"
J = {n: k for k, n in enumerate(human.JOINTS)}
SIZE = (640, 480)
#: Channels of every layer (the shipped weights' width).
WIDTH = 256

#: Schema joint → Character Creator joint (left side; "_L_" ↔ "_R_" for the right).
#: The toe tip is extrapolated from the toe base through the middle toe's joint
#: (``2·MidToe1 − ToeBase``, about 5 cm past the ball of the foot, the CMU toe length);
#: the head is the ears' midpoint, ``Head + 0.6·(Head − NeckTwist01)``: CC's ``Head``
#: is the skull base, the ears about 5 cm above it.
CC_SCHEMA = {"hip": "CC_Base_L_Thigh", "knee": "CC_Base_L_Calf", "ankle": "CC_Base_L_Foot",
             "shoulder": "CC_Base_L_Upperarm", "elbow": "CC_Base_L_Forearm", "wrist": "CC_Base_L_Hand"}

#: Parent of each measured schema joint in the resizing tree (pelvis → neck is the torso;
#: spine and chest are re-interpolated afterwards) and the bone group it scales with.
RESIZE = [("left_hip", "pelvis", "hips"), ("right_hip", "pelvis", "hips"), ("neck", "pelvis", "torso"),
          ("head", "neck", "head"), ("left_shoulder", "neck", "shoulders"), ("right_shoulder", "neck", "shoulders"),
          ("left_elbow", "left_shoulder", "upper_arm"), ("right_elbow", "right_shoulder", "upper_arm"),
          ("left_wrist", "left_elbow", "forearm"), ("right_wrist", "right_elbow", "forearm"),
          ("left_knee", "left_hip", "thigh"), ("right_knee", "right_hip", "thigh"),
          ("left_ankle", "left_knee", "shin"), ("right_ankle", "right_knee", "shin"),
          ("left_foot", "left_ankle", "foot"), ("right_foot", "right_ankle", "foot")]
GROUPS = sorted({g for _, _, g in RESIZE})
NOISY = [J[n] for n in ("left_wrist", "right_wrist", "left_ankle", "right_ankle", "left_foot", "right_foot")]
#: Left joints whose keypoints a simulated left/right confusion swaps with the right ones: the arms, the legs, all.
SWAP_SETS = [[J[f"left_{part}"] for part in parts]
             for parts in (("shoulder", "elbow", "wrist"), ("hip", "knee", "ankle", "foot"),
                           ("shoulder", "elbow", "wrist", "hip", "knee", "ankle", "foot"))]


def cc_schema_positions(path: Path) -> np.ndarray:
    """Schema joints ``(F - 1, 19, 3)`` (metres, y up) of a Character Creator BVH, T-pose frame dropped."""
    from animacy.io.bvh import read_bvh

    motion = read_bvh(path)
    names = motion.skeleton.names
    world = motion.world_positions()[1:] / 100.0

    def at(name: str) -> np.ndarray:
        return world[:, names.index(name)]

    out = np.zeros((len(world), len(human.JOINTS), 3))
    for side, tag in (("left", "_L_"), ("right", "_R_")):
        for part, cc in CC_SCHEMA.items():
            out[:, J[f"{side}_{part}"]] = at(cc.replace("_L_", tag))
        out[:, J[f"{side}_foot"]] = 2 * at(f"CC_Base{tag}MidToe1") - at(f"CC_Base{tag}ToeBase")
    out[:, J["head"]] = at("CC_Base_Head") + 0.6 * (at("CC_Base_Head") - at("CC_Base_NeckTwist01"))
    return _with_derived(out)


def _with_derived(joints: np.ndarray) -> np.ndarray:
    """``joints (..., 19, 3)`` with pelvis, neck, spine and chest set from hips and shoulders."""
    out = joints.copy()
    out[..., J["pelvis"], :] = 0.5 * (joints[..., J["left_hip"], :] + joints[..., J["right_hip"], :])
    out[..., J["neck"], :] = 0.5 * (joints[..., J["left_shoulder"], :] + joints[..., J["right_shoulder"], :])
    pelvis, neck = out[..., J["pelvis"], :], out[..., J["neck"], :]
    out[..., J["spine"], :] = pelvis + (neck - pelvis) / 3
    out[..., J["chest"], :] = pelvis + 2 * (neck - pelvis) / 3
    return out


def resize_bones(world: np.ndarray, group: dict[str, np.ndarray]) -> np.ndarray:
    """``world (B, ..., 19, 3)`` with every bone of :data:`RESIZE` scaled about its parent
    (parents first, from the pelvis) by its group's factor ``group[g] (B,)``; spine and
    chest re-derived."""
    shape = (-1,) + (1,) * (world.ndim - 2)
    resized = world.copy()
    for child, parent, g in RESIZE:
        bone = world[..., J[child], :] - world[..., J[parent], :]
        resized[..., J[child], :] = resized[..., J[parent], :] + np.reshape(group[g], shape) * bone
    return _with_derived(resized)


def load_takes() -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(training takes, validation takes), each ``(F, 19, 3)``; cached under ``bench/out``."""
    paths = sorted(DATA.glob("*.bvh"))
    if not paths:
        sys.exit(f"error: {DATA}: no BVH takes")
    if CACHE.exists():
        with np.load(CACHE) as data:
            takes = [data[p.stem] for p in paths]
    else:
        takes = [cc_schema_positions(p) for p in paths]
        CACHE.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(CACHE, **{p.stem: t.astype(np.float32) for p, t in zip(paths, takes)})
    held_out = {k for k in range(len(paths)) if k % 7 == 3}
    print(f"takes: {len(paths) - len(held_out)} training, {len(held_out)} validation "
          f"({', '.join(paths[k].stem for k in sorted(held_out))})", flush=True)
    return ([t for k, t in enumerate(takes) if k not in held_out], [t for k, t in enumerate(takes) if k in held_out])


def _camera(rng: np.random.Generator, look_at: np.ndarray, stature: np.ndarray):
    """Random cameras for ``B`` windows: rotations ``(B, 3, 3)`` (rows: camera axes in
    world coordinates), centres ``(B, 3)`` and focal lengths ``(B,)``."""
    count = len(look_at)
    yaw = rng.uniform(0, 2 * np.pi, count)
    pitch = np.radians(rng.uniform(-5, 25, count))
    focal = rng.uniform(0.6, 1.6, count) * SIZE[0]
    distance = focal * stature / rng.uniform(140, 420, count)

    def direction(y, p):
        return np.stack([np.sin(y) * np.cos(p), -np.sin(p), np.cos(y) * np.cos(p)], axis=-1)

    centre = look_at - distance[:, None] * direction(yaw, pitch)
    forward = direction(yaw + np.radians(rng.uniform(-12, 12, count)), pitch + np.radians(rng.uniform(-8, 8, count)))
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right, axis=-1, keepdims=True)
    down = np.cross(forward, right)
    return np.stack([right, down, forward], axis=1), centre, focal


def sample_batch(rng: np.random.Generator, takes: list[np.ndarray], count: int, window: int, causal: bool,
                 noise: bool, mirror: bool) -> tuple[np.ndarray, np.ndarray]:
    """``count`` training samples: network input ``(count, window, FEATURES)`` and
    targets ``(count, 19, 3)`` (see the module docstring)."""
    lengths = np.array([len(t) for t in takes])
    usable = lengths * (lengths > window + 1)  # a take shorter than the window gives none
    take = rng.choice(len(takes), count, p=usable / usable.sum())
    stride = np.minimum(rng.choice([1, 2, 3], count, p=[0.2, 0.6, 0.2]), (lengths[take] - 1) // window)
    # one frame before the window, so that its first frame has a true image velocity
    start = (rng.random(count) * (lengths[take] - stride * window)).astype(int)
    frames = start[:, None] + stride[:, None] * np.arange(window + 1)
    world = np.stack([takes[t][f] for t, f in zip(take, frames)]).astype(float)  # (B, W, 19, 3)
    if mirror:
        flip = rng.random(count) < 0.5
        world[flip] = world[flip][:, :, human.MIRROR] * [-1.0, 1.0, 1.0]
    factor = rng.uniform(0.85, 1.15, count)
    world = resize_bones(world, {g: factor * rng.uniform(0.92, 1.08, count) for g in GROUPS})
    centre_frame = window if causal else window // 2 + 1
    rot, origin, focal = _camera(rng, world[:, centre_frame, J["pelvis"]], 1.7 * factor)
    cam = np.einsum("bij,bwkj->bwki", rot, world - origin[:, None, None])
    depth = np.maximum(cam[..., 2], 0.1)
    pixels = focal[:, None, None, None] * cam[..., :2] / depth[..., None] + np.array(SIZE) / 2
    if noise:
        tall = 1.7 * factor * focal / depth[:, centre_frame, J["pelvis"]]
        sigma = rng.uniform(1.5, 8.0, count) * tall / 300.0
        per_joint = np.ones(len(human.JOINTS))
        per_joint[NOISY] = 1.5
        scale = sigma[:, None, None, None] * per_joint[None, None, :, None]
        bias = rng.normal(size=(count, 1, len(human.JOINTS), 2))
        pixels = pixels + scale * (0.5 * bias + rng.normal(size=pixels.shape))
        for b in np.flatnonzero(rng.random(count) < 0.3):
            left = np.array(SWAP_SETS[rng.integers(len(SWAP_SETS))])
            first = rng.integers(window)
            run = slice(first, first + rng.integers(1, 7))
            pixels[b, run, left], pixels[b, run, human.MIRROR[left]] = \
                pixels[b, run, human.MIRROR[left]].copy(), pixels[b, run, left].copy()
        dropped = (rng.random(pixels.shape[:3]) < 0.02) | (rng.random(pixels.shape[:2]) < 0.02)[..., None]
        pixels[dropped] = np.nan
    keypoints = np.concatenate([pixels, np.ones(pixels.shape[:3] + (1,))], axis=-1)
    # the first frame's velocity is from the previous window's last frame: dropped
    features = frame_features(keypoints.reshape(-1, len(human.JOINTS), 3)).reshape(count, window + 1, FEATURES)[:, 1:]
    target = cam[:, centre_frame] - cam[:, centre_frame, [J["pelvis"]]]
    ray = cam[:, centre_frame, J["pelvis"]]
    turn = rotations.between(ray, np.array([0.0, 0.0, 1.0]))
    target = rotations.apply(turn[:, None], target) / factor[:, None, None]
    return features, target.astype(np.float32)


def init_params(rng: np.random.Generator, blocks: int, width: int = WIDTH) -> list[tuple[np.ndarray, np.ndarray]]:
    """He-initialised ``(weight, bias)`` list in :class:`LifterWeights` layer order."""
    def dense(fan_in: int, fan_out: int, gain: float = 2.0):
        return (rng.normal(0, np.sqrt(gain / fan_in), (fan_in, fan_out)).astype(np.float32),
                np.zeros(fan_out, np.float32))

    layers = [dense(3 * FEATURES, width)]
    for _ in range(blocks):
        layers += [dense(3 * width, width), dense(width, width)]
    # a near-zero output layer: at He scale the first outputs are metres off, and the
    # first steps' large gradients leave units dead (validation 263 vs 126 mm after 400 steps)
    layers.append(dense(width, 3 * len(human.JOINTS), gain=1e-4))
    return layers


def make_train_step(blocks: int):
    """The network in its strided training form ``(params, features (B, W, FEATURES)) →
    (B, 19, 3)``, a jitted Adam step ``(params, state, features, target, lr) → (params,
    state, loss)`` and the jitted loss."""
    import jax
    import jax.numpy as jnp

    def forward(params, x):
        (w, b), rest = params[0], params[1:]
        batch = x.shape[0]
        x = jax.nn.relu(x.reshape(batch, -1, 3 * x.shape[-1]) @ w + b)
        for k in range(blocks):
            (w3, b3), (w1, b1) = rest[2 * k], rest[2 * k + 1]
            inner = jax.nn.relu(x.reshape(batch, -1, 3 * x.shape[-1]) @ w3 + b3)
            x = x[:, 1::3] + jax.nn.relu(inner @ w1 + b1)
        w_out, b_out = rest[-1]
        joints = (x[:, 0] @ w_out + b_out).reshape(batch, -1, 3)
        return joints - joints[:, :1]

    def loss(params, x, target):
        # the pelvis (joint 0) is zero in both: its norm would have no gradient
        return jnp.mean(jnp.linalg.norm(forward(params, x)[:, 1:] - target[:, 1:], axis=-1))

    grad = jax.value_and_grad(loss)

    @jax.jit
    def step(params, state, x, target, lr):
        value, g = grad(params, x, target)
        m, v, t = state
        t = t + 1
        m = jax.tree_util.tree_map(lambda a, b: 0.9 * a + 0.1 * b, m, g)
        v = jax.tree_util.tree_map(lambda a, b: 0.999 * a + 0.001 * b * b, v, g)
        correction = jnp.sqrt(1 - 0.999 ** t) / (1 - 0.9 ** t)
        params = jax.tree_util.tree_map(lambda p, a, b: p - lr * correction * a / (jnp.sqrt(b) + 1e-8), params, m, v)
        return params, (m, v, t), value

    return forward, step, jax.jit(loss)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--blocks", type=int, default=2, help="residual blocks (window 9, 27, 81 for 1, 2, 3)")
    parser.add_argument("--width", type=int, default=WIDTH, help="channels of every layer")
    parser.add_argument("--causal", action="store_true", help="predict the window's last frame (live mode)")
    parser.add_argument("--no-noise", action="store_true", help="ablation: exact 2D input")
    parser.add_argument("--no-mirror", action="store_true", help="ablation: no mirrored takes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, help="default: the shipped weights (the causal ones with --causal)")
    parser.add_argument("--quick", action="store_true", help="a few steps on two takes (a smoke test)")
    args = parser.parse_args()
    args.out = args.out or (CAUSAL_WEIGHTS if args.causal else WEIGHTS)
    import jax

    jax.config.update("jax_default_matmul_precision", "float32")
    rng = np.random.default_rng(args.seed)
    if args.quick:
        takes = [cc_schema_positions(p) for p in sorted(DATA.glob("*.bvh"))[:2]]
        train, val = takes[:1], takes[1:]
        args.steps, args.batch, evals, val_count = 4, 16, 2, 64
    else:
        train, val = load_takes()
        evals, val_count = 20, 4096
    window = 1 + 2 * sum(3 ** k for k in range(args.blocks + 1))
    options = dict(window=window, causal=args.causal, noise=not args.no_noise, mirror=not args.no_mirror)
    val_x, val_y = sample_batch(np.random.default_rng(12345), val, val_count, **options)
    params = [tuple(jax.numpy.asarray(a) for a in pair) for pair in init_params(rng, args.blocks, args.width)]
    zeros = jax.tree_util.tree_map(jax.numpy.zeros_like, params)
    state = (zeros, zeros, 0)
    forward, step, loss = make_train_step(args.blocks)
    print(f"window {window}, {'causal' if args.causal else 'centred'}, noise {options['noise']}, "
          f"mirror {options['mirror']}, {args.steps} steps × {args.batch}, seed {args.seed}", flush=True)
    print("| step | train loss mm | validation MPJPE mm | minutes |\n|---:|---:|---:|---:|", flush=True)
    start, running = time.perf_counter(), []
    for k in range(1, args.steps + 1):
        lr = 1e-3 * (0.01 ** (k / args.steps))  # exponential decay 1e-3 → 1e-5
        x, y = sample_batch(rng, train, args.batch, **options)
        params, state, value = step(params, state, x, y, lr)
        running.append(float(value))
        if k % max(args.steps // evals, 1) == 0 or k == args.steps:
            val_mm = 1000 * np.mean([float(loss(params, val_x[i:i + 1024], val_y[i:i + 1024]))
                                     for i in range(0, len(val_x), 1024)])
            print(f"| {k} | {1000 * np.mean(running):.1f} | {val_mm:.1f} | "
                  f"{(time.perf_counter() - start) / 60:.1f} |", flush=True)
            running = []
    weights = LifterWeights(tuple(tuple(np.asarray(a) for a in pair) for pair in params),
                            tuple(3 ** k for k in range(args.blocks + 1)), args.causal)
    # the shipped form (dilated convolutions in numpy) must compute what was trained (strided, jax)
    shipped = np.stack([network(weights, features)[0] for features in val_x[:8]])
    trained = np.asarray(forward(params, val_x[:8]))
    difference = float(np.abs(shipped - trained).max())
    print(f"shipped vs trained network: largest difference {1000 * difference:.4f} mm")
    if not difference < 1e-3:
        sys.exit("error: the dilated (shipped) network does not compute what the strided one was trained to")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_weights(args.out, weights)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB) after {(time.perf_counter() - start) / 60:.1f} min")


if __name__ == "__main__":
    main()
