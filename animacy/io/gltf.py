"""glTF 2.0: skinned, animated characters in and out.

Writing (:func:`write_glb`) produces one binary ``.glb`` holding a skinned triangle mesh
(POSITION, NORMAL, optional COLOR_0, JOINTS_n/WEIGHTS_n), a neutral PBR material, one node
per joint and any number of animation clips. Joint nodes carry the rest offsets as their
translation and no rotation, so the file's default pose is the rest pose and every rest
frame is world-aligned, exactly like :class:`animacy.skeleton.Skeleton`. Clips key every
frame (LINEAR): a rotation channel per joint, a translation channel for the root, and
translation channels for the other joints only when the motion stretches bones
(``Motion.offsets``).

Skin influences: by default each vertex keeps its 4 largest weights, renormalised
(:func:`animacy.rig.limit_influences`), because every engine reads JOINTS_0/WEIGHTS_0 but
several (three.js, many game engines) ignore further sets. ``max_influences=8`` (or any
multiple of 4) writes the extra influences as JOINTS_1/WEIGHTS_1, … for a lossless file.

Reading (:func:`read_gltf`) converts a skinned glTF to a :class:`Rig` and one
:class:`Motion` per animation, in animacy's convention:

* The rest pose is the **bind pose** defined by the inverse bind matrices ``IBM_j``,
  placed in the world as the file places it: with ``C = G_top · IBM_top`` (``G`` the
  node world matrices of the file's default pose, ``top`` the skin's topmost joint),
  rest vertices are ``C · POSITION`` and joint rest positions the translations of
  ``C · inverse(IBM_j)``. ``C`` is the identity for most files; it carries a Z-up
  correction or an armature scale above the joints (CesiumMan, RobotExpressive), so the
  rest mesh stands where and as large as a viewer shows it. For files whose default pose
  is the bind pose the rest mesh is exactly the file's skinned mesh at its default pose.
* Per frame, the world rotation of joint ``j`` is the rotation of
  ``G_j(t) · IBM_j · C⁻¹`` (bind rotations and the armature's scale folded in) and its
  world position the origin of ``G_j(t)``; that is the glTF skinning equation rewritten
  for world-aligned rest frames, so :func:`animacy.rig.deform` poses the vertices exactly
  as the file does.
* Joint translations that differ from the bind offsets become ``Motion.offsets``.
* Scale (or mirroring) in joint transforms relative to the bind pose cannot be
  represented by rotations and offsets; the rotation part is kept (polar decomposition)
  and a warning gives the largest scale deviation.
* Meshes compressed with Draco or meshopt (required extensions) are refused.
* Several skins are merged into one rig when their bind poses agree on the joints they
  share (e.g. RobotExpressive's two hands); a skin that disagrees is dropped with a
  warning. Meshes without a skin that hang below a joint node (rigid parts, as in
  RobotExpressive's body) are bound rigidly to that joint, their node transforms applied.
  Per the glTF specification the transform of a *skinned* mesh node is ignored.
* Morph targets and ``weights`` channels are ignored (base shape only), with a warning.
* Clips are sampled at ``fps`` (default: the clip's key rate, capped at 120) from time 0
  to the clip's last key, with the file's interpolation (STEP, LINEAR with slerp,
  CUBICSPLINE).
* Sparse accessors are supported (values substituted into the base or zero array).
"""
from __future__ import annotations

import base64
import functools
import json
import os
import struct
import urllib.parse
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pygltflib
import scipy.sparse as sp

from animacy import rotations
from animacy.errors import InputError
from animacy.io.atomic import atomic_output
from animacy.motion import Motion
from animacy.rig import Rig, limit_influences
from animacy.skeleton import Skeleton

# --------------------------------------------------------------------------- constants
_COMPONENT_DTYPES = {
    5120: np.dtype("<i1"),
    5121: np.dtype("<u1"),
    5122: np.dtype("<i2"),
    5123: np.dtype("<u2"),
    5125: np.dtype("<u4"),
    5126: np.dtype("<f4"),
}
_TYPE_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
ARRAY_BUFFER = 34962
_ELEMENT_ARRAY_BUFFER = 34963
_TRIANGLES, _TRIANGLE_STRIP, _TRIANGLE_FAN = 4, 5, 6
#: Required extensions that store geometry in a form this reader cannot decode.
_COMPRESSION_EXTENSIONS = {"KHR_draco_mesh_compression", "EXT_meshopt_compression"}
#: Joint transforms whose singular values differ from 1 by more than this get a warning.
SCALE_TOLERANCE = 1e-4
#: Highest frame rate :func:`read_gltf` picks on its own.
MAX_AUTO_FPS = 120.0
#: Most numbers an accessor without a buffer view (zeros plus sparse values) may hold.
_MAX_UNBACKED_NUMBERS = 1 << 28


# =========================================================================== reading
class GltfImportWarning(UserWarning):
    """Something in a glTF file that :func:`read_gltf` dropped or approximated."""


@dataclass
class GltfFile:
    """A parsed glTF file (pygltflib) and the bytes of its buffers (:func:`load_gltf_file`)."""

    path: Path
    gltf: pygltflib.GLTF2
    buffers: list[bytes]


def _malformed_is_input_error(read):
    """Report structural nonsense that JSON allows anywhere (``"buffers": null``, a string
    where a number belongs, bad base64) as one InputError naming the file."""
    @functools.wraps(read)
    def checked(source, *args, **kwargs):
        try:
            return read(source, *args, **kwargs)
        except (TypeError, ValueError, AttributeError, KeyError, IndexError, OverflowError) as err:
            path = source.path if isinstance(source, GltfFile) else source
            raise InputError(path, f"is malformed glTF ({type(err).__name__}: {err})") from None
    return checked


@_malformed_is_input_error
def load_gltf_file(path: str | os.PathLike) -> GltfFile:
    """Parse a ``.glb``/``.gltf`` and resolve its buffers (GLB chunk, data URIs, files).

    Raises InputError when the file is missing, not glTF 2.0, or a buffer is missing/short.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such file")
    raw = path.read_bytes()
    try:
        if raw[:4] == b"glTF":
            gltf = pygltflib.GLTF2.load_from_bytes(raw)
        else:
            json.loads(raw.decode("utf-8"))  # pygltflib's own parser hides the reason
            gltf = pygltflib.GLTF2.from_json(raw.decode("utf-8"))
    except (ValueError, UnicodeDecodeError, struct.error, KeyError, TypeError, AttributeError) as exc:
        raise InputError(path, f"is not a readable glTF 2.0 file ({type(exc).__name__}: {exc})") from None
    if gltf is None or gltf.asset is None or not str(gltf.asset.version).startswith("2"):
        raise InputError(path, "is not a glTF 2.0 file")
    compressed = sorted(set(gltf.extensionsRequired or []) & _COMPRESSION_EXTENSIONS)
    if compressed:
        raise InputError(path, f"uses {', '.join(compressed)}, which animacy cannot decode; re-export it without mesh compression")
    buffers = []
    for index, buffer in enumerate(gltf.buffers):
        data = _buffer_bytes(path, gltf, index, buffer)
        if buffer.byteLength is not None and len(data) < buffer.byteLength:
            raise InputError(path, f"buffer {index} holds {len(data)} bytes, expected {buffer.byteLength}")
        buffers.append(data)
    return GltfFile(path, gltf, buffers)


def _buffer_bytes(path: Path, gltf: pygltflib.GLTF2, index: int, buffer: pygltflib.Buffer) -> bytes:
    uri = buffer.uri
    if uri is None:
        blob = gltf.binary_blob()
        if index != 0 or blob is None:
            raise InputError(path, f"buffer {index} has no uri and there is no GLB binary chunk")
        return bytes(blob)
    raw, problem = uri_bytes(path, uri)
    if problem is not None:
        raise InputError(path, f"buffer {index} {problem}")
    return raw


def uri_bytes(path: Path, uri: str) -> tuple[bytes, str | None]:
    """The bytes at a buffer's or image's ``uri`` in the model ``path`` (a data URI, or a
    file beside the model) and None; or no bytes and what is wrong (a file missing, or
    outside the model's folder)."""
    if uri.startswith("data:"):
        header, _, payload = uri.partition(",")
        return (base64.b64decode(payload) if header.endswith(";base64") else urllib.parse.unquote_to_bytes(payload)), None
    file = (path.parent / urllib.parse.unquote(uri)).resolve()
    if not file.is_relative_to(path.parent.resolve()):
        # An uploaded model must not read the server's files (``../../etc/passwd``).
        return b"", f"refers to a file outside the model's folder ({uri!r})"
    if not file.is_file():
        return b"", f"refers to a missing file {file.name!r}"
    return file.read_bytes(), None


def _view_array(doc: GltfFile, view_index: int, byte_offset: int, dtype: np.dtype, width: int, count: int) -> np.ndarray:
    """``(count, width)`` elements of a buffer view, honouring its byte stride."""
    try:
        view = doc.gltf.bufferViews[view_index]
        data = doc.buffers[view.buffer]
    except (IndexError, TypeError):
        raise InputError(doc.path, f"refers to a missing buffer view {view_index}") from None
    item = dtype.itemsize * width
    stride = view.byteStride or item
    start = (view.byteOffset or 0) + byte_offset
    end = start + stride * (count - 1) + item if count else start
    if end > (view.byteOffset or 0) + view.byteLength or end > len(data):
        raise InputError(doc.path, f"buffer view {view_index} is too short for its accessor")
    return np.ndarray((count, width), dtype, buffer=data, offset=start, strides=(stride, dtype.itemsize)).copy()


def read_accessor(doc: GltfFile, index: int) -> np.ndarray:
    """The elements of accessor ``index`` as ``(count, width)``, sparse values substituted.

    Normalised integer accessors are returned as float64 in [0, 1] (or [-1, 1]); other
    integer accessors as int64; float accessors as float64. Matrices come out flat,
    column-major (16 numbers for MAT4).
    """
    try:
        accessor = doc.gltf.accessors[index]
    except (IndexError, TypeError):
        raise InputError(doc.path, f"refers to a missing accessor {index}") from None
    if accessor.componentType not in _COMPONENT_DTYPES or accessor.type not in _TYPE_WIDTHS:
        raise InputError(doc.path, f"accessor {index} has an unknown type {accessor.type}/{accessor.componentType}")
    dtype = _COMPONENT_DTYPES[accessor.componentType]
    width = _TYPE_WIDTHS[accessor.type]
    if accessor.type.startswith("MAT") and dtype.itemsize != 4:
        raise InputError(doc.path, f"accessor {index}: padded small-integer matrices are not supported")
    count = int(accessor.count)
    if count < 1:
        raise InputError(doc.path, f"accessor {index} has count {count} (at least 1 is required)")
    if accessor.bufferView is None:
        # Zeros (plus sparse values) that no buffer backs: bound them, or a few bytes of
        # JSON could ask for terabytes.
        if count * width > _MAX_UNBACKED_NUMBERS:
            raise InputError(doc.path, f"accessor {index} declares {count} elements with no buffer view behind them")
        values = np.zeros((count, width), dtype)
    else:
        values = _view_array(doc, accessor.bufferView, accessor.byteOffset or 0, dtype, width, count)
    sparse = accessor.sparse
    if sparse is not None and sparse.count:
        index_dtype = _COMPONENT_DTYPES.get(sparse.indices.componentType)
        if index_dtype is None or index_dtype.kind != "u":
            raise InputError(doc.path, f"accessor {index}: sparse indices must be unsigned integers")
        rows = _view_array(doc, sparse.indices.bufferView, sparse.indices.byteOffset or 0, index_dtype, 1, sparse.count)[:, 0]
        if rows.size and rows.max() >= count:
            raise InputError(doc.path, f"accessor {index}: a sparse index is out of range")
        values[rows.astype(np.int64)] = _view_array(doc, sparse.values.bufferView, sparse.values.byteOffset or 0, dtype, width, sparse.count)
    if dtype.kind == "f":
        return values.astype(np.float64)
    if accessor.normalized:
        scale = float(np.iinfo(dtype).max)
        return np.maximum(values.astype(np.float64) / scale, -1.0)
    return values.astype(np.int64)


# --------------------------------------------------------------------------- node tree
def node_parents(doc: GltfFile) -> np.ndarray:
    nodes = doc.gltf.nodes
    parents = np.full(len(nodes), -1, dtype=np.int64)
    for i, node in enumerate(nodes):
        for child in node.children or []:
            if not 0 <= child < len(nodes) or parents[child] != -1 or child == i:
                raise InputError(doc.path, f"node {i} has an invalid child {child} (the nodes do not form a forest)")
            parents[child] = i
    return parents


def parents_first(parents: np.ndarray) -> np.ndarray:
    """Node indices ordered so that every parent comes before its children."""
    children: list[list[int]] = [[] for _ in parents]
    for j, p in enumerate(parents):
        if p >= 0:
            children[p].append(j)
    order = [int(j) for j in np.flatnonzero(parents == -1)]
    for j in order:  # grows while iterating
        order.extend(children[j])
    return np.asarray(order, dtype=np.int64)


def scene_nodes(doc: GltfFile, parents: np.ndarray) -> np.ndarray:
    """Boolean mask of the nodes in the file's default scene (all nodes if it has none)."""
    gltf = doc.gltf
    if not gltf.scenes:
        return np.ones(len(parents), dtype=bool)
    scene = gltf.scenes[gltf.scene or 0]
    inside = np.zeros(len(parents), dtype=bool)
    inside[list(scene.nodes or [])] = True
    for j in parents_first(parents):
        if parents[j] >= 0 and inside[parents[j]]:
            inside[j] = True
    return inside


def trs_matrices(translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Local matrices ``T · R · S``, ``(..., 4, 4)``, from ``(..., 3)``, ``(..., 4)`` xyzw, ``(..., 3)``."""
    translation, scale = np.asarray(translation, float), np.asarray(scale, float)
    lead = np.broadcast_shapes(translation.shape[:-1], np.shape(rotation)[:-1], scale.shape[:-1])
    m = np.zeros(lead + (4, 4))
    m[..., :3, :3] = rotations.to_matrix(np.broadcast_to(rotation, lead + (4,))) * np.broadcast_to(scale, lead + (3,))[..., None, :]
    m[..., :3, 3] = translation
    m[..., 3, 3] = 1.0
    return m


def default_trs(node: pygltflib.Node) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.array(node.translation if node.translation is not None else [0.0, 0.0, 0.0], float)
    r = np.array(node.rotation if node.rotation is not None else [0.0, 0.0, 0.0, 1.0], float)
    s = np.array(node.scale if node.scale is not None else [1.0, 1.0, 1.0], float)
    return t, rotations.normalize(r), s


def rest_local_matrices(doc: GltfFile) -> np.ndarray:
    """``(N, 4, 4)`` local matrix of every node in the file's default pose."""
    out = np.empty((len(doc.gltf.nodes), 4, 4))
    for i, node in enumerate(doc.gltf.nodes):
        if node.matrix is not None:
            out[i] = np.asarray(node.matrix, float).reshape(4, 4).T  # glTF is column-major
        else:
            out[i] = trs_matrices(*default_trs(node))
    return out


def world_matrices(local: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """World matrices ``(..., N, 4, 4)`` from node local matrices ``(..., N, 4, 4)``."""
    world = np.array(local, dtype=np.float64)
    for j in parents_first(parents):
        if parents[j] >= 0:
            world[..., j, :, :] = world[..., parents[j], :, :] @ local[..., j, :, :]
    return world


# --------------------------------------------------------------------------- animation sampling
def _slerp_pairs(q0: np.ndarray, q1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Shortest-arc slerp between rows of ``q0`` and ``q1`` ``(F, 4)`` at fractions ``u`` ``(F,)``."""
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.clip(np.abs(dot), 0.0, 1.0)
    theta = np.arccos(dot)
    sin = np.sin(theta)
    near = sin < 1e-9
    safe = np.where(near, 1.0, sin)
    a = np.where(near, 1.0 - u, np.sin((1.0 - u) * theta) / safe)
    b = np.where(near, u, np.sin(u * theta) / safe)
    return rotations.normalize(a[:, None] * q0 + b[:, None] * q1)


def sample_channel(key_times: np.ndarray, values: np.ndarray, interpolation: str, times: np.ndarray, is_rotation: bool) -> np.ndarray:
    """Evaluate one glTF sampler at ``times`` ``(F,)``.

    Parameters
    ----------
    key_times : (K,) float
        Sampler input, increasing.
    values : (K, W) or, for CUBICSPLINE, (3K, W) float
        Sampler output (in-tangent, value, out-tangent triplets for CUBICSPLINE).
    interpolation : {"LINEAR", "STEP", "CUBICSPLINE"}
    times : (F,) float
        Times to evaluate; clamped to the key range as glTF players do.
    is_rotation : bool
        Rotations are slerped (LINEAR) or renormalised (CUBICSPLINE).

    Returns
    -------
    (F, W) float
    """
    key_times = np.asarray(key_times, float).ravel()
    cubic = interpolation == "CUBICSPLINE"
    keys = values.reshape(len(key_times), 3, -1)[:, 1] if cubic else values
    if len(key_times) == 1:
        return np.repeat(keys[:1], len(times), axis=0)
    t = np.clip(times, key_times[0], key_times[-1])
    seg = np.clip(np.searchsorted(key_times, t, side="right") - 1, 0, len(key_times) - 2)
    t0, t1 = key_times[seg], key_times[seg + 1]
    span = t1 - t0
    u = np.where(span > 0, (t - t0) / np.where(span > 0, span, 1.0), 0.0)
    if interpolation == "STEP":
        return keys[np.where(u >= 1.0, seg + 1, seg)]
    if cubic:
        triplets = values.reshape(len(key_times), 3, -1)
        u2, u3 = u * u, u * u * u
        out = (
            (2 * u3 - 3 * u2 + 1)[:, None] * triplets[seg, 1]
            + ((u3 - 2 * u2 + u) * span)[:, None] * triplets[seg, 2]
            + (-2 * u3 + 3 * u2)[:, None] * triplets[seg + 1, 1]
            + ((u3 - u2) * span)[:, None] * triplets[seg + 1, 0]
        )
        return rotations.normalize(out) if is_rotation else out
    if interpolation != "LINEAR":
        raise ValueError(f"unknown interpolation {interpolation!r}")
    if is_rotation:
        return _slerp_pairs(keys[seg], keys[seg + 1], u)
    return (1.0 - u)[:, None] * keys[seg] + u[:, None] * keys[seg + 1]


def _clip_fps(key_times: list[np.ndarray]) -> float:
    """The key rate of a clip: 1 / the smallest key interval, rounded when close to an integer."""
    steps = np.concatenate([np.diff(np.unique(k)) for k in key_times if len(k) > 1] or [np.zeros(0)])
    steps = steps[steps > 1e-6]
    if not len(steps):
        return 30.0
    rate = 1.0 / steps.min()
    if abs(rate - round(rate)) < 0.01 * rate:
        rate = float(round(rate))
    return float(min(rate, MAX_AUTO_FPS))


def animated_local_matrices(doc: GltfFile, animation_index: int, times: np.ndarray, rest_local: np.ndarray) -> tuple[np.ndarray, set[int]]:
    """Node local matrices ``(F, N, 4, 4)`` of one animation at ``times`` ``(F,)``, and the
    set of nodes its translation/rotation/scale channels move."""
    gltf = doc.gltf
    animation = gltf.animations[animation_index]
    trs: dict[int, list[np.ndarray]] = {}
    for channel in animation.channels:
        target = channel.target
        if target.node is None or target.path not in ("translation", "rotation", "scale"):
            continue
        node = gltf.nodes[target.node]
        if node.matrix is not None:
            raise InputError(doc.path, f"animation {animation_index} moves node {target.node}, which has a matrix (not allowed in glTF)")
        sampler = animation.samplers[channel.sampler]
        key_times = read_accessor(doc, sampler.input)[:, 0]
        values = read_accessor(doc, sampler.output)
        interpolation = sampler.interpolation or "LINEAR"
        expected = len(key_times) * (3 if interpolation == "CUBICSPLINE" else 1)
        if len(values) != expected:
            raise InputError(doc.path, f"animation {animation_index}: a sampler has {len(values)} outputs for {len(key_times)} keys")
        slot = ("translation", "rotation", "scale").index(target.path)
        current = trs.setdefault(target.node, [np.broadcast_to(a, (len(times), len(a))) for a in default_trs(node)])
        current[slot] = sample_channel(key_times, values, interpolation, times, target.path == "rotation")
    local = np.repeat(rest_local[None], len(times), axis=0)
    for node_index, (t, r, s) in trs.items():
        local[:, node_index] = trs_matrices(t, rotations.normalize(r), s)
    return local, set(trs)


def _clip_key_times(doc: GltfFile, animation_index: int) -> list[np.ndarray]:
    animation = doc.gltf.animations[animation_index]
    used = {c.sampler for c in animation.channels if c.target.path in ("translation", "rotation", "scale")}
    return [read_accessor(doc, animation.samplers[s].input)[:, 0] for s in sorted(used)]


# --------------------------------------------------------------------------- meshes
def primitive_triangles(doc: GltfFile, primitive: pygltflib.Primitive, vertex_count: int) -> np.ndarray | None:
    """``(T, 3)`` triangles of a primitive (strips and fans converted); None for points/lines."""
    mode = _TRIANGLES if primitive.mode is None else primitive.mode
    if mode not in (_TRIANGLES, _TRIANGLE_STRIP, _TRIANGLE_FAN):
        return None
    idx = read_accessor(doc, primitive.indices)[:, 0] if primitive.indices is not None else np.arange(vertex_count)
    if mode == _TRIANGLES:
        tris = idx[: len(idx) // 3 * 3].reshape(-1, 3)
    elif mode == _TRIANGLE_STRIP:
        k = np.arange(max(len(idx) - 2, 0))
        tris = np.stack([idx[k], idx[k + 1 + (k % 2)], idx[k + 2 - (k % 2)]], axis=1)
    else:
        k = np.arange(1, max(len(idx) - 1, 1))
        tris = np.stack([np.full(len(k), idx[0]), idx[k], idx[k + 1]], axis=1)
    if tris.size and (tris.min() < 0 or tris.max() >= vertex_count):
        raise InputError(doc.path, "a triangle index is out of range")
    return tris


def _skin_weight_rows(doc: GltfFile, primitive: pygltflib.Primitive, vertex_count: int) -> tuple[np.ndarray, np.ndarray]:
    """Skin-local joint indices and weights ``(V, 4·sets)`` from JOINTS_n / WEIGHTS_n."""
    joints, weights = [], []
    n = 0
    while getattr(primitive.attributes, f"JOINTS_{n}", None) is not None:
        w_index = getattr(primitive.attributes, f"WEIGHTS_{n}", None)
        if w_index is None:
            raise InputError(doc.path, f"a primitive has JOINTS_{n} but no WEIGHTS_{n}")
        joints.append(read_accessor(doc, getattr(primitive.attributes, f"JOINTS_{n}")).astype(np.int64))
        weights.append(read_accessor(doc, w_index).astype(np.float64))
        n += 1
    if not joints:
        raise InputError(doc.path, "a skinned primitive has no JOINTS_0/WEIGHTS_0")
    j, w = np.concatenate(joints, axis=1), np.concatenate(weights, axis=1)
    if len(j) != vertex_count or len(w) != vertex_count:
        raise InputError(doc.path, "JOINTS/WEIGHTS and POSITION counts differ")
    return j, w


@dataclass
class _Part:
    """Vertices of one primitive, bound either through a skin or rigidly to one joint node."""

    vertices: np.ndarray  # (V, 3), already in the rig's bind space
    faces: np.ndarray  # (T, 3), local to the part
    joint_nodes: np.ndarray  # (V, K) node indices
    weights: np.ndarray  # (V, K)


def _mesh_parts(doc: GltfFile, mesh_index: int, to_bind: np.ndarray, skin_joints: list[int] | None, rigid_node: int | None, warn) -> list[_Part]:
    """Primitives of a mesh as parts; ``to_bind`` (4, 4) maps mesh coordinates to the rig's bind space."""
    mesh = doc.gltf.meshes[mesh_index]
    if any(primitive.targets for primitive in mesh.primitives):
        warn(f"mesh {mesh.name or mesh_index} has morph targets; only the base shape is read")
    parts = []
    for p, primitive in enumerate(mesh.primitives):
        if primitive.attributes.POSITION is None:
            raise InputError(doc.path, f"mesh {mesh_index} primitive {p} has no POSITION")
        positions = read_accessor(doc, primitive.attributes.POSITION)
        if positions.shape[1] != 3:
            raise InputError(doc.path, f"mesh {mesh_index} primitive {p}: POSITION is not VEC3")
        faces = primitive_triangles(doc, primitive, len(positions))
        if faces is None:
            warn(f"mesh {mesh.name or mesh_index} primitive {p} is made of points or lines; skipped")
            continue
        vertices = positions @ to_bind[:3, :3].T + to_bind[:3, 3]
        if skin_joints is None:
            joint_nodes = np.full((len(vertices), 1), rigid_node, dtype=np.int64)
            weights = np.ones((len(vertices), 1))
        else:
            local, weights = _skin_weight_rows(doc, primitive, len(vertices))
            if local.size and (local.min() < 0 or local.max() >= len(skin_joints)):
                raise InputError(doc.path, f"mesh {mesh.name or mesh_index}: a JOINTS index is out of range of its skin")
            joint_nodes = np.asarray(skin_joints, dtype=np.int64)[local]
        parts.append(_Part(vertices, faces, joint_nodes, weights))
    return parts


def _inverse_bind_matrices(doc: GltfFile, skin: pygltflib.Skin) -> np.ndarray:
    if skin.inverseBindMatrices is None:
        return np.tile(np.eye(4), (len(skin.joints), 1, 1))
    flat = read_accessor(doc, skin.inverseBindMatrices)
    if flat.shape != (len(skin.joints), 16):
        raise InputError(doc.path, "a skin's inverse bind matrices do not match its joints")
    return flat.reshape(-1, 4, 4).transpose(0, 2, 1)


def polar_rotations(m: np.ndarray) -> tuple[np.ndarray, float]:
    """Closest rotations to ``m (..., 3, 3)`` and how far ``m`` is from being one: the
    largest deviation of a singular value from 1 (2 where ``m`` mirrors)."""
    u, s, vt = np.linalg.svd(m)
    det = np.linalg.det(u @ vt)
    fix = np.ones(m.shape[:-1])
    fix[..., -1] = np.sign(det)
    rot = (u * fix[..., None, :]) @ vt
    if not s.size:
        return rot, 0.0
    return rot, max(float(np.abs(s - 1.0).max()), 2.0 if np.any(det < 0) else 0.0)


def _unique_names(raw: list[str | None], fallback: list[str]) -> list[str]:
    """``raw`` names made unique (``name_2``, …), ``fallback[i]`` where a name is missing."""
    names, seen = [], set()
    for i, name in enumerate(raw):
        base = name or fallback[i]
        candidate, k = base, 1
        while candidate in seen:
            k += 1
            candidate = f"{base}_{k}"
        seen.add(candidate)
        names.append(candidate)
    return names


@_malformed_is_input_error
def read_gltf(path: str | os.PathLike, fps: float | None = None) -> tuple[Rig, dict[str, Motion]]:
    """Read a skinned glTF 2.0 model (``.glb`` or ``.gltf``) as a rig and its animations.

    Parameters
    ----------
    path : str or PathLike
    fps : float, optional
        Frame rate at which every clip is sampled; by default each clip's own key rate
        (1 / its smallest key interval, at most 120).

    Returns
    -------
    rig : Rig
        The bind-pose mesh (all skinned meshes sharing a compatible bind pose, plus rigid
        meshes parented to joints), its skeleton and weights. Joints are in the order of
        the largest skin's ``joints`` list (so a file written by :func:`write_glb` keeps
        its joint order), named after their nodes (``node_N`` when unnamed).
    motions : dict of str to Motion
        One motion per animation, keyed by the animation's name (``animation_N`` if it
        has none). Empty when the file has no animation.

    Raises
    ------
    InputError
        Missing or unreadable file, no skin ("has no skin"), inconsistent data.

    Warns
    -----
    GltfImportWarning (a UserWarning)
        Dropped skins, ignored morph targets, unrepresentable joint scale, vertices
        without weights. See the module docstring for the conventions.
    """
    scene = skinned_scene(load_gltf_file(path), fps)
    return scene.rig, scene.clips


@dataclass
class SkinnedScene:
    """A glTF file's skins read as one rig (:func:`skinned_scene`), and where its joints are.

    Parameters
    ----------
    rig : Rig
        Bind-pose mesh, skeleton and weights, as :func:`read_gltf` returns them.
    clips : dict of str to Motion
        The file's animations on ``rig.skeleton``.
    joint_nodes : (J,) int
        Node index of each joint of ``rig.skeleton``.
    bind_world : (J, 4, 4) float
        World matrix of each joint node in the bind pose, ``C · IBM_j⁻¹`` (module docstring).
    mesh_to_rest : dict of int to (4, 4) float
        ``C`` of each skin read (skin index → the matrix placing its meshes' POSITION in
        the rest pose); skins dropped for a disagreeing bind pose are absent.
    """

    rig: Rig
    clips: dict[str, Motion]
    joint_nodes: np.ndarray
    bind_world: np.ndarray
    mesh_to_rest: dict[int, np.ndarray]


@_malformed_is_input_error
def skinned_scene(doc: GltfFile, fps: float | None = None, joints: list[int] | None = None) -> SkinnedScene:
    """The skins of a parsed glTF file as one rig, its clips and its joint nodes
    (the work of :func:`read_gltf`, which see for ``fps``, errors and warnings).

    With ``joints`` (node indices: a VRM's humanoid bones in a file without a skin) those
    nodes are the skeleton instead, their default pose its bind pose, and the meshes
    below them its rigid parts."""
    path = doc.path
    gltf = doc.gltf

    def warn(message: str) -> None:
        warnings.warn(f"{path.name}: {message}", GltfImportWarning, stacklevel=4)

    if not gltf.skins and joints is None:
        raise InputError(path, "has no skin (not a rigged model)")
    if not gltf.nodes:
        raise InputError(path, "has no nodes")
    parents = node_parents(doc)
    in_scene = scene_nodes(doc, parents)
    rest_local = rest_local_matrices(doc)
    rest_world = world_matrices(rest_local, parents)

    skinned = [] if joints is not None else \
        [(i, n.skin) for i, n in enumerate(gltf.nodes) if in_scene[i] and n.mesh is not None and n.skin is not None]
    if joints is None and not skinned:
        raise InputError(path, "has no skin used by a mesh in its scene (not a rigged model)")
    for node_index, skin_index in skinned:
        if not 0 <= skin_index < len(gltf.skins) or not 0 <= gltf.nodes[node_index].mesh < len(gltf.meshes):
            raise InputError(path, f"node {node_index} refers to a missing mesh or skin")

    # -- bind pose: the primary skin (most vertices) first, then every skin that agrees with it.
    # A skin's bind space is placed in the world by its top joint's rest transform,
    # C = G_top(rest) · IBM_top, so the rest mesh C·v stands where the file shows it
    # (a Z-up correction or an armature scale above the joints is applied) and
    # G_j(t) · IBM_j · C⁻¹ stays a rotation for every joint.
    def vertex_count(skin_index: int) -> int:
        return sum(
            gltf.accessors[p.attributes.POSITION].count
            for n, s in skinned if s == skin_index
            for p in gltf.meshes[gltf.nodes[n].mesh].primitives if p.attributes.POSITION is not None
        )

    def ancestors(node: int) -> list[int]:
        chain = []
        while parents[node] >= 0:
            node = int(parents[node])
            chain.append(node)
        return chain

    skins = sorted({s for _, s in skinned}, key=lambda s: (-vertex_count(s), s))
    bind: dict[int, np.ndarray] = {int(n): rest_world[n] for n in joints or []}  # joint node -> bind-pose world matrix
    skin_to_bind: dict[int, np.ndarray] = {}  # skin -> mesh-to-rest-space matrix C
    for skin_index in skins:
        skin = gltf.skins[skin_index]
        if not skin.joints or any(not 0 <= j < len(gltf.nodes) for j in skin.joints):
            raise InputError(path, f"skin {skin_index} has no joints or a missing joint node")
        ibm = _inverse_bind_matrices(doc, skin)
        try:
            skin_bind = np.linalg.inv(ibm)
        except np.linalg.LinAlgError:
            raise InputError(path, f"skin {skin_index} has a singular inverse bind matrix") from None
        top = min(range(len(skin.joints)), key=lambda k: len(ancestors(skin.joints[k])))
        to_rest = rest_world[skin.joints[top]] @ ibm[top]
        candidate = {int(j): to_rest @ skin_bind[k] for k, j in enumerate(skin.joints)}
        scale = max(1.0, float(np.abs(to_rest).max()))
        if any(np.abs(bind[j] - m).max() > 1e-5 * scale for j, m in candidate.items() if j in bind):
            warn(f"skin {skin.name or skin_index} has a bind pose that disagrees with skin {skins[0]}; its meshes are skipped")
            continue
        skin_to_bind[skin_index] = to_rest
        for j, m in candidate.items():
            bind.setdefault(j, m)

    # -- joint tree: nearest joint ancestor; several roots meet at their lowest common ancestor
    joint_set = set(bind)
    roots = [j for j in joint_set if not any(a in joint_set for a in ancestors(j))]
    if len(roots) > 1:
        common = set(ancestors(roots[0]))
        for r in roots[1:]:
            common &= set(ancestors(r))
        if not common:
            raise InputError(path, "the joints of its skins do not share a common ancestor node")
        lca = max(common, key=lambda a: len(ancestors(a)))
        bind[lca] = rest_world[lca]
        joint_set.add(lca)
    joint_nodes = list(bind)  # the primary skin's joint order, then other skins', then a common root
    joint_of_node = {node: k for k, node in enumerate(joint_nodes)}
    joint_parents = []
    for node in joint_nodes:
        up = next((a for a in ancestors(node) if a in joint_set), None)
        joint_parents.append(-1 if up is None else joint_of_node[up])
    names = _unique_names([gltf.nodes[n].name for n in joint_nodes], [f"node_{n}" for n in joint_nodes])
    bind_stack = np.stack([bind[n] for n in joint_nodes])
    skeleton = Skeleton(names, np.asarray(joint_parents), bind_stack[:, :3, 3])

    # -- geometry, in node order (a CharacterAsset's row order): skinned meshes in bind
    # space; unskinned meshes below a joint, rigidly
    parts: list[_Part] = []
    rigid_paths: dict[int, list[int]] = {}  # mesh node -> nodes between its joint and itself
    for node_index, node in enumerate(gltf.nodes):
        if not in_scene[node_index] or node.mesh is None:
            continue
        if node.skin is not None:
            if node.skin in skin_to_bind:
                parts += _mesh_parts(doc, node.mesh, skin_to_bind[node.skin], list(gltf.skins[node.skin].joints), None, warn)
            continue
        chain = [node_index] + ancestors(node_index)
        owner = next((a for a in chain if a in joint_set), None)
        if owner is None:
            warn(f"mesh node {node.name or node_index} is neither skinned nor below a joint; skipped")
            continue
        if abs(np.linalg.det(rest_world[owner][:3, :3])) < 1e-12:
            warn(f"mesh node {node.name or node_index} hangs below joint {gltf.nodes[owner].name or owner}, which is scaled to zero; skipped")
            continue
        rigid_paths[node_index] = chain[: chain.index(owner)]
        to_bind = bind[owner] @ np.linalg.inv(rest_world[owner]) @ rest_world[node_index]
        parts += _mesh_parts(doc, node.mesh, to_bind, None, owner, warn)
    if not parts:
        raise InputError(path, "has no triangle mesh bound to its skeleton")

    offsets = np.cumsum([0] + [len(p.vertices) for p in parts])
    vertices = np.concatenate([p.vertices for p in parts])
    faces = np.concatenate([p.faces + o for p, o in zip(parts, offsets)])
    rows = np.concatenate([np.repeat(np.arange(len(p.vertices)) + o, p.weights.shape[1]) for p, o in zip(parts, offsets)])
    cols_nodes = np.concatenate([p.joint_nodes.ravel() for p in parts])
    vals = np.concatenate([p.weights.ravel() for p in parts])
    use = vals > 0
    if any(int(n) not in joint_of_node for n in np.unique(cols_nodes[use])):
        raise InputError(path, "a skin weight refers to a node that is not a joint")
    cols = np.array([joint_of_node.get(int(n), 0) for n in cols_nodes], dtype=np.int64)
    weights = sp.csr_matrix((vals[use], (rows[use], cols[use])), shape=(len(vertices), len(joint_nodes)))
    sums = np.asarray(weights.sum(axis=1)).ravel()
    empty = np.flatnonzero(sums <= 0)
    if len(empty):
        warn(f"{len(empty)} vertices have no skin weight; bound to the root joint")
        weights = weights + sp.csr_matrix((np.ones(len(empty)), (empty, np.full(len(empty), skeleton.root))), shape=weights.shape)
        sums[empty] = 1.0
    weights = sp.diags(1.0 / sums) @ weights
    rig = Rig(vertices, faces, skeleton, weights)

    # -- animations
    motions: dict[str, Motion] = {}
    clip_names = _unique_names([a.name for a in gltf.animations], [f"animation_{a}" for a in range(len(gltf.animations))])
    ignored_rigid = {n for chain in rigid_paths.values() for n in chain}
    size = float(np.linalg.norm(np.ptp(vertices, axis=0))) or 1.0
    inv_bind_rot = np.linalg.inv(bind_stack[:, :3, :3])
    for a, clip_name in enumerate(clip_names):
        key_times = _clip_key_times(doc, a)
        if not key_times:
            if any(c.target.path == "weights" for c in gltf.animations[a].channels):
                warn(f"animation {clip_name} only animates morph weights; skipped")
            continue
        clip_fps = float(fps) if fps is not None else _clip_fps(key_times)
        end = max(float(k.max()) for k in key_times)
        times = np.arange(int(round(end * clip_fps)) + 1) / clip_fps
        local, moved = animated_local_matrices(doc, a, times, rest_local)
        if moved & ignored_rigid:
            warn(f"animation {clip_name} moves mesh nodes below joints; only joint motion is read")
        world = world_matrices(local, parents)[:, joint_nodes]
        rot, scale_error = polar_rotations(world[..., :3, :3] @ inv_bind_rot)
        if scale_error > SCALE_TOLERANCE:
            warn(f"animation {clip_name} scales or mirrors joints (up to {scale_error:.3g} from the bind pose); only their rotation is kept")
        world_q = rotations.normalize(rotations.from_matrix(rot))
        positions = world[..., :3, 3]
        local_q, frame_offsets = skeleton.local_pose(world_q, positions)
        stretched = np.abs(frame_offsets - skeleton.offsets()).max() > 1e-7 * size
        motions[clip_name] = Motion(
            skeleton, local_q, positions[:, skeleton.root], clip_fps, frame_offsets if stretched else None
        )
    return SkinnedScene(rig, motions, np.asarray(joint_nodes, dtype=np.int64), bind_stack, skin_to_bind)


# =========================================================================== writing
class BinaryChunk:
    """Accumulates arrays into one GLB buffer (buffer 0) with its buffer views and
    accessors; ``data``, ``views`` and ``accessors`` may start with a document's own,
    which new ones are appended to."""

    def __init__(self, data: bytes = b"", views: list | None = None, accessors: list | None = None) -> None:
        self.data = bytearray(data)
        self.views: list[pygltflib.BufferView] = [] if views is None else views
        self.accessors: list[pygltflib.Accessor] = [] if accessors is None else accessors

    def add_bytes(self, raw: bytes, target: int | None = None) -> int:
        """Append ``raw`` as a buffer view (4-byte aligned); return the view index."""
        while len(self.data) % 4:
            self.data.append(0)
        self.views.append(pygltflib.BufferView(buffer=0, byteOffset=len(self.data), byteLength=len(raw), target=target))
        self.data += raw
        return len(self.views) - 1

    def add(self, array: np.ndarray, type_: str, component: int, target: int | None = None,
            with_bounds: bool = False, normalized: bool = False) -> int:
        """Append ``array`` ``(count, width)`` (already of the component's dtype); return the accessor index."""
        array = np.ascontiguousarray(array, dtype=_COMPONENT_DTYPES[component])
        view = self.add_bytes(array.tobytes(), target)
        flat = array.reshape(len(array), -1)
        accessor = pygltflib.Accessor(
            bufferView=view, componentType=component, count=len(array), type=type_,
            normalized=True if normalized else None,
        )
        if with_bounds:
            accessor.min = [v.item() for v in flat.min(axis=0)]
            accessor.max = [v.item() for v in flat.max(axis=0)]
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Angle-weighted unit vertex normals ``(V, 3)`` (trimesh's); +Z for vertices on no (or degenerate) face."""
    import trimesh

    normals = np.zeros_like(vertices)
    if len(faces):
        mesh = trimesh.Trimesh(vertices, faces, process=False)
        normals = np.array(mesh.vertex_normals, dtype=np.float64)
    length = np.linalg.norm(normals, axis=1)
    bad = ~np.isfinite(length) | (length < 1e-8)
    normals[bad] = [0.0, 0.0, 1.0]
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def _skin_sets(weights: sp.csr_matrix, sets: int) -> tuple[np.ndarray, np.ndarray]:
    """Joint indices and weights ``(V, 4·sets)``, largest first, zero-padded (joint 0)."""
    w = weights.tocsr()
    w.sort_indices()
    width = 4 * sets
    joints = np.zeros((w.shape[0], width), dtype=np.int64)
    values = np.zeros((w.shape[0], width))
    counts = np.diff(w.indptr)
    row = np.repeat(np.arange(w.shape[0]), counts)
    order = np.lexsort((-w.data, row))
    rank = np.arange(len(order)) - np.repeat(w.indptr[:-1], counts)
    joints[row[order], rank] = w.indices[order]
    values[row[order], rank] = w.data[order]
    return joints, values


def skin_attributes(chunk: BinaryChunk, weights: sp.csr_matrix, max_influences: int, joint_count: int) -> dict[str, int]:
    """JOINTS_n/WEIGHTS_n accessors (``n`` from 0, as many sets as the weights need)
    for the vertices of ``weights`` ``(V, J)`` after keeping each vertex's
    ``max_influences`` largest weights (renormalised); returns ``{attribute: accessor}``."""
    weights = limit_influences(weights, max_influences)
    per_vertex = int(np.diff(weights.indptr).max()) if weights.nnz else 1
    joints, values = _skin_sets(weights, max(1, -(-per_vertex // 4)))
    values = values.astype(np.float32)
    # float32 rounding: put the residual on the largest weight so each row sums to 1 in float32
    values[:, 0] += (1.0 - values.astype(np.float64).sum(axis=1)).astype(np.float32)
    joint_component = 5121 if joint_count <= 256 else 5123
    attributes = {}
    for s in range(joints.shape[1] // 4):
        attributes[f"JOINTS_{s}"] = chunk.add(joints[:, 4 * s: 4 * s + 4], "VEC4", joint_component, ARRAY_BUFFER)
        attributes[f"WEIGHTS_{s}"] = chunk.add(values[:, 4 * s: 4 * s + 4], "VEC4", 5126, ARRAY_BUFFER)
    return attributes


def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """Flip quaternion signs ``(F, ..., 4)`` so consecutive keys are on the same hemisphere
    (LINEAR then interpolates the short way in every player).

    Key ``f`` keeps its sign when its dot product with key ``f - 1`` as given is
    non-negative and flips otherwise, relative to the sign key ``f - 1`` got: the signs are
    a running product, so no loop over the keys."""
    q = np.array(q, dtype=np.float64)
    steps = np.where(np.sum(q[1:] * q[:-1], axis=-1) < 0, -1.0, 1.0)
    q[1:] *= np.cumprod(steps, axis=0)[..., None]
    return q


def keyed_animation(chunk: BinaryChunk, name: str, times: np.ndarray, channels: list[tuple[int, str, np.ndarray]]) -> pygltflib.Animation:
    """A LINEAR glTF animation keyed at ``times`` ``(F,)``: one channel per
    ``(node, "rotation" | "translation" | "scale", values (F, 4 or 3))``."""
    key_times = chunk.add(np.asarray(times).reshape(-1, 1), "SCALAR", 5126, with_bounds=True)
    samplers, targets = [], []
    for node, path_, values in channels:
        kind = "VEC4" if path_ == "rotation" else "VEC3"
        samplers.append(pygltflib.AnimationSampler(input=key_times, output=chunk.add(values, kind, 5126), interpolation="LINEAR"))
        targets.append(pygltflib.AnimationChannel(sampler=len(samplers) - 1, target=pygltflib.AnimationChannelTarget(node=node, path=path_)))
    return pygltflib.Animation(name=name, samplers=samplers, channels=targets)


def skeleton_animation(chunk: BinaryChunk, name: str, motion: Motion, joint_nodes: list[int], rest_offsets: np.ndarray) -> pygltflib.Animation:
    """One clip on joint nodes laid out as :func:`write_glb` writes them (rest offsets as
    translations, world-aligned rest frames): a rotation channel per joint, a translation
    channel for the root, and translation channels for the other joints when the motion
    stretches bones or its rest offsets differ from ``rest_offsets`` ``(J, 3)``.
    ``joint_nodes[j]`` is the node of joint ``j``."""
    skeleton = motion.skeleton
    quats = continuous_quaternions(rotations.normalize(motion.rotations))
    channels = [(joint_nodes[j], "rotation", quats[:, j]) for j in range(skeleton.num_joints)]
    channels.append((joint_nodes[skeleton.root], "translation", motion.root_positions))
    frame_offsets = motion.offsets
    if frame_offsets is None and not np.allclose(skeleton.offsets(), rest_offsets, rtol=0, atol=1e-9):
        frame_offsets = np.broadcast_to(skeleton.offsets(), (motion.num_frames, skeleton.num_joints, 3))
    if frame_offsets is not None:
        channels += [(joint_nodes[j], "translation", frame_offsets[:, j]) for j in range(skeleton.num_joints) if j != skeleton.root]
    return keyed_animation(chunk, name, motion.times, channels)


def check_motion(name: str, motion: Motion, skeleton: Skeleton) -> None:
    if motion.skeleton.names != skeleton.names or not np.array_equal(motion.skeleton.parents, skeleton.parents):
        raise InputError(f"animation {name!r}", "its skeleton's joints differ from the rig's (names and parents must match)")


def write_glb(
    path: str | os.PathLike,
    rig: Rig,
    animations: dict[str, Motion] | None = None,
    *,
    name: str = "character",
    max_influences: int = 4,
    vertex_colors: np.ndarray | None = None,
    base_color: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0),
) -> None:
    """Write a skinned (and optionally animated) character as binary glTF 2.0.

    Parameters
    ----------
    path : str or PathLike
        Output ``.glb``; written atomically.
    rig : Rig
        Mesh, skeleton and weights; the skeleton's rest pose becomes the bind pose.
    animations : dict of str to Motion, optional
        Clips by name; each motion's skeleton must have the rig's joint names and parents.
        A motion whose skeleton's rest offsets differ from the rig's, or with
        ``offsets``, gets translation channels on every joint.
    name : str, default "character"
        Name of the mesh and its node.
    max_influences : int, default 4
        Skin influences kept per vertex. 4 prunes to JOINTS_0/WEIGHTS_0 (renormalised);
        8, 12, … write JOINTS_1/WEIGHTS_1, … as needed.
    vertex_colors : (V, 3) or (V, 4) float in [0, 1], optional
        Written as COLOR_0 (multiplies the base colour).
    base_color : 4 floats, default (0.8, 0.8, 0.8, 1)
        Base colour of the single metallic-roughness material (metallic 0, roughness 0.7).
    """
    animations = animations or {}
    if max_influences < 1:
        raise InputError("max_influences", f"must be at least 1, got {max_influences}")
    skeleton = rig.skeleton
    for clip_name, motion in animations.items():
        check_motion(clip_name, motion, skeleton)
    joint_count = skeleton.num_joints
    chunk = BinaryChunk()

    # -- mesh
    attributes = pygltflib.Attributes(
        POSITION=chunk.add(rig.vertices, "VEC3", 5126, ARRAY_BUFFER, with_bounds=True),
        NORMAL=chunk.add(_vertex_normals(rig.vertices, rig.faces), "VEC3", 5126, ARRAY_BUFFER),
    )
    if vertex_colors is not None:
        colors = np.asarray(vertex_colors, dtype=np.float64)
        if colors.shape not in ((rig.num_vertices, 3), (rig.num_vertices, 4)) or not np.all((colors >= 0) & (colors <= 1)):
            raise InputError("vertex_colors", f"expected ({rig.num_vertices}, 3 or 4) values in [0, 1], got shape {colors.shape}")
        attributes.COLOR_0 = chunk.add(colors, f"VEC{colors.shape[1]}", 5126, ARRAY_BUFFER)
    for attribute, accessor in skin_attributes(chunk, rig.weights, max_influences, joint_count).items():
        setattr(attributes, attribute, accessor)
    index_component = 5123 if rig.num_vertices < 65535 else 5125
    primitive = pygltflib.Primitive(attributes=attributes, material=0)
    if len(rig.faces):
        primitive.indices = chunk.add(rig.faces.reshape(-1, 1), "SCALAR", index_component, _ELEMENT_ARRAY_BUFFER)
    else:
        primitive.mode = 0  # POINTS: a rig without faces still carries its vertices
    ibm = chunk.add(rig.inverse_bind_matrices().transpose(0, 2, 1).reshape(joint_count, 16), "MAT4", 5126)

    # -- nodes: joints 0..J-1 in skeleton index order, then the mesh node
    offsets = skeleton.offsets()
    nodes = [
        pygltflib.Node(name=skeleton.names[j], translation=[float(v) for v in offsets[j]], children=skeleton.children(j) or None)
        for j in range(joint_count)
    ]
    nodes.append(pygltflib.Node(name=name, mesh=0, skin=0))

    # -- animations
    joint_nodes = list(range(joint_count))
    gltf_animations = [skeleton_animation(chunk, clip_name, motion, joint_nodes, offsets) for clip_name, motion in animations.items()]

    gltf = pygltflib.GLTF2(
        asset=pygltflib.Asset(generator="animacy", version="2.0"),
        scene=0,
        scenes=[pygltflib.Scene(nodes=[skeleton.root, joint_count])],
        nodes=nodes,
        meshes=[pygltflib.Mesh(name=name, primitives=[primitive])],
        skins=[pygltflib.Skin(name=f"{name}_skin", joints=list(range(joint_count)), skeleton=skeleton.root, inverseBindMatrices=ibm)],
        materials=[pygltflib.Material(
            name="neutral",
            pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(baseColorFactor=[float(c) for c in base_color], metallicFactor=0.0, roughnessFactor=0.7),
        )],
        animations=gltf_animations,
        accessors=chunk.accessors,
        bufferViews=chunk.views,
        buffers=[pygltflib.Buffer(byteLength=len(chunk.data))],
    )
    gltf.set_binary_blob(bytes(chunk.data))
    with atomic_output(path) as tmp:
        gltf.save_binary(str(tmp))
