"""A character file in, the same character out: :class:`~animacy.asset.CharacterAsset` from
glTF/GLB/VRM (other formats through :mod:`animacy.io.interchange`) and back to GLB.

:func:`write_asset_glb` modifies a *copy* of the document the asset was read from, so every
node, mesh, primitive (with its UVs, vertex colours and morph targets), material, texture,
sampler, clip, extension and name the file had is written back as it was. What animacy
adds is appended:

* all buffers merged into the GLB's one binary chunk, external or data-URI images
  embedded in it (a missing or unreadable image becomes a 1×1 grey placeholder, with a
  warning, so the file stays valid);
* for a character without a skin: one joint node per joint under the scene's root (rest
  offsets as translations, world-aligned rest frames, as :func:`~animacy.io.gltf.write_glb`
  writes them), one skin per distinct mesh placement ``M`` (a span's world matrix) with
  ``IBM_j = translate(-rest_j) · M``, so that the bind pose is exactly what the file
  showed, and JOINTS_0/WEIGHTS_0 on every primitive of the mesh nodes;
* for a character whose own skin is kept: the new clip drives the existing joint nodes.
  With the reader's convention (world-aligned rest frames), a motion's joint world
  transform ``T_j(t)`` gives the node world matrix
  ``G_j(t) = T_j(t) · translate(-rest_j) · G_j(bind)``, and the local TRS written is that
  of ``G_parent(t)⁻¹ · G_j(t)``;
* the new clips, beside the file's own (``replace_animations`` drops those).

Two exporter slips that the Khronos validator counts as errors are mended on the way,
without changing what a player shows: skin weights whose sums are off 1 (Mixamo exports,
RobotExpressive) are renormalised, and animation or inverse-bind-matrix accessors in
strided buffer views (which the specification forbids) are copied out packed.
"""
from __future__ import annotations

import copy
import dataclasses
import io
import os
import tempfile
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pygltflib
import scipy.sparse as sp

from animacy import rotations
from animacy.asset import CharacterAsset, PrimitiveSpan
from animacy.errors import InputError
from animacy.io.atomic import atomic_output
from animacy.io.gltf import (
    ARRAY_BUFFER, BinaryChunk, GltfFile, GltfImportWarning, check_motion, continuous_quaternions, default_trs, keyed_animation, load_gltf_file,
    node_parents, parents_first, polar_rotations, primitive_triangles, read_accessor, rest_local_matrices,
    scene_nodes, skeleton_animation, skin_attributes, skinned_scene, uri_bytes, world_matrices,
)
from animacy.io.mesh import check_mesh
from animacy.io.vrm import vrm_humanoid
from animacy.motion import Motion
from animacy.rig import Rig

if TYPE_CHECKING:  # for the annotation: reading a file needs nothing of the renderer
    from animacy.render import Texturing

#: Reader warnings that do not hold for an asset, which keeps what the rig leaves out.
_RIG_ONLY_WARNINGS = (r".*morph", r".*is neither skinned nor below a joint")


# =========================================================================== reading
def read_asset(path: str | os.PathLike, fps: float | None = None) -> CharacterAsset:
    """Read a character file whole.

    Parameters
    ----------
    path : str or PathLike
        ``.glb``, ``.gltf`` or ``.vrm``; other formats are converted to GLB first
        (:func:`animacy.io.interchange.as_gltf`).
    fps : float, optional
        Frame rate at which the file's skeletal clips are sampled (see
        :func:`animacy.io.gltf.read_gltf`).

    Raises
    ------
    InputError
        Unreadable or malformed file, or no triangle mesh in its scene.
    """
    from animacy.io.interchange import GLTF_SUFFIXES, as_gltf

    path = Path(path)
    if path.suffix.lower() in GLTF_SUFFIXES:
        return asset_from_document(path, load_gltf_file(path), fps)
    with tempfile.TemporaryDirectory(prefix="animacy-asset-") as work:
        converted = load_gltf_file(as_gltf(path, work))
    # Errors and warnings name the user's file; the converted GLB holds its images.
    return asset_from_document(path, GltfFile(path, converted.gltf, converted.buffers), fps)


def asset_from_document(source: Path, doc: GltfFile, fps: float | None = None) -> CharacterAsset:
    """The :class:`CharacterAsset` of a parsed glTF document (``source`` names the user's file)."""
    gltf = doc.gltf
    if not gltf.nodes:
        raise InputError(source, "has no nodes")
    parents = node_parents(doc)
    in_scene = scene_nodes(doc, parents)
    rest_world = world_matrices(rest_local_matrices(doc), parents)
    humanoid = vrm_humanoid(gltf.extensions, len(gltf.nodes), source)
    bones = set(humanoid.values())
    skinned = None
    # A VRM without a skin whose meshes hang below its humanoid bones (parts moved by
    # their nodes) is rigged by those nodes: the rig the file has.
    if any(in_scene[i] and n.mesh is not None and n.skin is not None for i, n in enumerate(gltf.nodes)) or \
            any(in_scene[i] and n.mesh is not None and _has_ancestor_in(i, parents, bones) for i, n in enumerate(gltf.nodes)):
        with warnings.catch_warnings():
            for message in _RIG_ONLY_WARNINGS:
                warnings.filterwarnings("ignore", message=message, category=GltfImportWarning)
            skinned = skinned_scene(doc, fps, joints=None if gltf.skins else list(humanoid.values()))
    spans, vertices, faces, start = [], [], [], 0
    for node_index, node in enumerate(gltf.nodes):
        if not in_scene[node_index] or node.mesh is None:
            continue
        if not 0 <= node.mesh < len(gltf.meshes):
            raise InputError(source, f"node {node_index} refers to a missing mesh {node.mesh}")
        world = rest_world[node_index]
        if skinned is not None and node.skin in skinned.mesh_to_rest:
            world = skinned.mesh_to_rest[node.skin]
        for p, primitive in enumerate(gltf.meshes[node.mesh].primitives):
            if primitive.attributes.POSITION is None:
                raise InputError(source, f"mesh {node.mesh} primitive {p} has no POSITION")
            positions = read_accessor(doc, primitive.attributes.POSITION)
            triangles = primitive_triangles(doc, primitive, len(positions))
            if triangles is None:
                continue
            vertices.append(positions @ world[:3, :3].T + world[:3, 3])
            faces.append(triangles + start)
            spans.append(PrimitiveSpan(node_index, node.mesh, p, start, len(positions), world))
            start += len(positions)
    if not spans:
        raise InputError(source, "has no triangle mesh in its scene")
    vertices, faces = np.concatenate(vertices), np.concatenate(faces)
    check_mesh(vertices, faces, str(source))  # NaN/Inf positions would reach the rig and the written JSON bounds
    asset = CharacterAsset(source, doc, vertices, faces, spans)
    if skinned is not None:
        asset.rig, asset.clips = skinned.rig, skinned.clips
        asset.joint_nodes, asset.bind_world = skinned.joint_nodes, skinned.bind_world
        joint_of_node = {int(n): j for j, n in enumerate(skinned.joint_nodes)}
        asset.humanoid = {bone: skinned.rig.skeleton.names[joint_of_node[n]] for bone, n in humanoid.items() if n in joint_of_node}
    return asset


def _has_ancestor_in(node: int, parents: np.ndarray, nodes: set[int]) -> bool:
    """Whether ``node`` or a node above it is one of ``nodes``."""
    while node >= 0:
        if node in nodes:
            return True
        node = int(parents[node])
    return False


# =========================================================================== colours
def _texture_uv(doc: GltfFile, primitive, reference) -> np.ndarray | None:
    """``(N, 2)`` coordinates of ``primitive``'s vertices in the texture of ``reference``
    (a textureInfo): its TEXCOORD set, through its KHR_texture_transform (offset, rotation,
    scale, as the extension's specification composes them: scale, then rotation, then
    offset; its ``texCoord`` overrides the set). None when the primitive has no such set."""
    transform = (reference.extensions or {}).get("KHR_texture_transform") or {}
    accessor = getattr(primitive.attributes, f"TEXCOORD_{transform.get('texCoord', reference.texCoord or 0)}", None)
    if accessor is None:
        return None
    uv = read_accessor(doc, accessor)[:, :2]
    if not transform:
        return uv
    offset = np.asarray(transform.get("offset", [0.0, 0.0]), dtype=np.float64)
    scale = np.asarray(transform.get("scale", [1.0, 1.0]), dtype=np.float64)
    c, s = np.cos(transform.get("rotation", 0.0)), np.sin(transform.get("rotation", 0.0))
    return (uv * scale) @ np.array([[c, -s], [s, c]]) + offset


def preview_surface(asset: CharacterAsset, tile: int = 512) -> tuple[np.ndarray, Texturing | None]:
    """How the preview draws ``asset``'s materials: ``(colours, texturing)``.

    ``colours (V, 3)``: each vertex's base-colour factor × COLOR_0 (grey where a primitive
    has no material); ``texturing`` (:class:`animacy.render.Texturing`, None when no
    material has a readable base-colour texture): those textures packed into one atlas
    (:func:`animacy.render.pack_atlas`, ``tile`` pixels at the most a side) and each
    vertex's TEXCOORD (the texture's set, through KHR_texture_transform) into its own.
    An image that cannot be read leaves its primitives their colours.
    """
    from PIL import Image

    from animacy.render import Texturing, pack_atlas

    doc, gltf = asset.document, asset.document.gltf
    colours = np.full((len(asset.vertices), 3), 0.8)
    images: dict[int, np.ndarray | None] = {}

    def texture_pixels(texture_index: int) -> np.ndarray | None:
        source = gltf.textures[texture_index].source
        if source not in images:
            image = gltf.images[source]
            try:
                if image.bufferView is not None:
                    view = gltf.bufferViews[image.bufferView]
                    raw = doc.buffers[view.buffer][(view.byteOffset or 0):(view.byteOffset or 0) + view.byteLength]
                else:  # a data URI or a file beside the model, as the writer reads it (_image_bytes)
                    raw, problem = uri_bytes(doc.path, image.uri)
                    if problem is not None:
                        raise ValueError(problem)
                images[source] = np.asarray(Image.open(io.BytesIO(raw)).convert("RGB"))
            except (OSError, ValueError, TypeError):
                images[source] = None
        return images[source]

    mapped = []  # (span, uv, image source)
    for span in asset.spans:
        primitive = gltf.meshes[span.mesh].primitives[span.primitive]
        colour = np.ones((span.count, 3))
        if primitive.material is not None and gltf.materials[primitive.material].pbrMetallicRoughness is not None:
            pbr = gltf.materials[primitive.material].pbrMetallicRoughness
            colour *= np.asarray(pbr.baseColorFactor or [1.0] * 4)[:3]
            reference = pbr.baseColorTexture
            if reference is not None and texture_pixels(reference.index) is not None:
                uv = _texture_uv(doc, primitive, reference)
                if uv is not None:
                    mapped.append((span, uv, gltf.textures[reference.index].source))
        if primitive.attributes.COLOR_0 is not None:
            colour *= read_accessor(doc, primitive.attributes.COLOR_0)[:, :3]
        colours[span.start:span.start + span.count] = colour
    colours = np.clip(colours, 0.0, 1.0)
    if not mapped:
        return colours, None
    sources = sorted({source for _, _, source in mapped})
    atlas, rects = pack_atlas([images[source] for source in sources], tile)
    uv, rect = np.zeros((len(asset.vertices), 2)), np.zeros((len(asset.vertices), 4))
    for span, span_uv, source in mapped:
        rows = slice(span.start, span.start + span.count)
        uv[rows], rect[rows] = span_uv, rects[sources.index(source)]
    return colours, Texturing(atlas, uv, rect)


# =========================================================================== writing
def write_asset_glb(path: str | os.PathLike, asset: CharacterAsset, rig: Rig | None,
                    animations: dict[str, Motion] | None = None, replace_animations: bool = False,
                    max_influences: int = 4) -> None:
    """Write ``asset`` as binary glTF with ``rig``'s skin and ``animations`` added.

    Parameters
    ----------
    path : str or PathLike
        Output ``.glb``; written atomically.
    asset : CharacterAsset
    rig : Rig or None
        ``asset.rig`` (the file's own skin, kept: the clips drive its joint nodes), a new
        rig on ``asset.vertices`` (its skeleton and weights are added; a skin the file had
        is replaced on every mesh node), or None (no skin: ``animations`` must be empty).
    animations : dict of str to Motion, optional
        New clips on ``rig.skeleton``, added beside the file's own clips (a name already
        taken gets a ``_2`` suffix).
    replace_animations : bool, default False
        Drop the file's own clips.
    max_influences : int, default 4
        Skin influences per vertex of a new skin (see :func:`animacy.io.gltf.write_glb`).
    """
    animations = animations or {}
    if rig is None and animations:
        raise InputError("animations", "a character without a rig cannot be animated")
    for name, motion in animations.items():
        check_motion(name, motion, rig.skeleton)
    gltf = copy.deepcopy(asset.document.gltf)
    chunk = _merged_chunk(asset.document, gltf)
    _mend_for_validator(chunk, asset.document, gltf)
    if replace_animations:
        gltf.animations = []
    names = {a.name for a in gltf.animations}
    clips = []
    if rig is not None and rig is asset.rig:
        for name, motion in animations.items():
            clips.append(_kept_rig_animation(chunk, gltf, asset, _fresh_name(name, names), motion))
    elif rig is not None:
        joint_nodes = _add_skin(chunk, gltf, asset, rig, max_influences)
        for name, motion in animations.items():
            clips.append(skeleton_animation(chunk, _fresh_name(name, names), motion, joint_nodes, rig.skeleton.offsets()))
    gltf.animations += clips
    gltf.buffers = [pygltflib.Buffer(byteLength=len(chunk.data))]
    gltf.set_binary_blob(bytes(chunk.data))
    with atomic_output(path) as tmp:
        gltf.save_binary(str(tmp))


def _fresh_name(name: str, taken: set[str]) -> str:
    candidate, k = name, 1
    while candidate in taken:
        k += 1
        candidate = f"{name}_{k}"
    taken.add(candidate)
    return candidate


def _merged_chunk(doc: GltfFile, gltf: pygltflib.GLTF2) -> BinaryChunk:
    """All of ``doc``'s buffers as one chunk behind ``gltf``'s (copied) buffer views, and
    every image with a URI embedded in it."""
    data, starts = bytearray(), []
    for raw in doc.buffers:
        data += b"\0" * (-len(data) % 8)
        starts.append(len(data))
        data += raw
    for view in gltf.bufferViews:
        view.byteOffset = (view.byteOffset or 0) + starts[view.buffer]
        view.buffer = 0
    chunk = BinaryChunk(bytes(data), gltf.bufferViews, gltf.accessors)
    for index, image in enumerate(gltf.images):
        if image.uri is not None:
            raw, mime = _image_bytes(doc, index, image.uri)
            image.bufferView, image.mimeType, image.uri = chunk.add_bytes(raw), mime, None
    return chunk


def _mend_for_validator(chunk: BinaryChunk, doc: GltfFile, gltf: pygltflib.GLTF2) -> None:
    """Renormalise skin weights that do not sum to 1 and pack animation and
    inverse-bind-matrix accessors held in strided views (module docstring)."""
    for mesh in gltf.meshes:
        for primitive in mesh.primitives:
            names = [n for n in vars(primitive.attributes) if n.startswith("WEIGHTS_") and getattr(primitive.attributes, n) is not None]
            if not names:
                continue
            names.sort(key=lambda n: int(n.split("_")[1]))
            weights = np.concatenate([read_accessor(doc, getattr(primitive.attributes, n)) for n in names], axis=1)
            sums = weights.sum(axis=1)
            if np.abs(sums - 1.0).max() <= 2e-7 * weights.shape[1]:
                continue
            weights = np.where(sums[:, None] > 0, weights / np.where(sums > 0, sums, 1.0)[:, None], weights).astype(np.float32)
            largest = np.argmax(weights, axis=1)
            rows = np.arange(len(weights))
            weights[rows, largest] += (1.0 - weights.astype(np.float64).sum(axis=1)).astype(np.float32) * (sums > 0)
            for k, name in enumerate(names):
                setattr(primitive.attributes, name, chunk.add(weights[:, 4 * k: 4 * k + 4], "VEC4", 5126, ARRAY_BUFFER))
    unstrided = [s.inverseBindMatrices for s in gltf.skins if s.inverseBindMatrices is not None]
    unstrided += [i for a in gltf.animations for sampler in a.samplers for i in (sampler.input, sampler.output)]
    for index in unstrided:  # an accessor used twice is packed once: its view has no stride then
        accessor = gltf.accessors[index]
        if accessor.bufferView is None or not gltf.bufferViews[accessor.bufferView].byteStride:
            continue
        values = read_accessor(doc, index).astype(np.float32)
        accessor.bufferView, accessor.byteOffset = chunk.add_bytes(values.tobytes()), 0
        accessor.componentType, accessor.normalized, accessor.sparse = 5126, None, None


_MAGIC_MIME = ((b"\x89PNG", "image/png"), (b"\xff\xd8\xff", "image/jpeg"), (b"RIFF", "image/webp"), (b"\xabKTX 20", "image/ktx2"))


def _image_bytes(doc: GltfFile, index: int, uri: str) -> tuple[bytes, str]:
    """The bytes and MIME type of image ``index`` at ``uri`` (a data URI or a file beside
    the model); a grey placeholder, with a warning, when it is missing or not an image."""
    raw, problem = uri_bytes(doc.path, uri)
    mime = next((m for magic, m in _MAGIC_MIME if raw.startswith(magic)), None)
    if problem is None and mime is None:
        problem = f"({uri[:40]!r}) is not a PNG, JPEG, WebP or KTX2 image"
    if problem is None:
        return raw, mime
    warnings.warn(f"{doc.path.name}: image {index} {problem}; written as a grey placeholder", GltfImportWarning, stacklevel=4)
    return _placeholder_png(), "image/png"


def _placeholder_png() -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.new("RGB", (1, 1), (128, 128, 128)).save(out, format="PNG")
    return out.getvalue()


def _add_skin(chunk: BinaryChunk, gltf: pygltflib.GLTF2, asset: CharacterAsset, rig: Rig, max_influences: int) -> list[int]:
    """Append ``rig``'s joints as nodes under the scene and skin every mesh node of
    ``asset.spans`` to them; returns the node index of each joint."""
    skeleton = rig.skeleton
    if rig.num_vertices != len(asset.vertices):
        raise InputError("rig", f"has {rig.num_vertices} vertices, the character {len(asset.vertices)}")
    first = len(gltf.nodes)
    joint_nodes = [first + j for j in range(skeleton.num_joints)]
    offsets = skeleton.offsets()
    gltf.nodes += [
        pygltflib.Node(name=skeleton.names[j], translation=[float(v) for v in offsets[j]],
                       children=[first + c for c in skeleton.children(j)])
        for j in range(skeleton.num_joints)
    ]
    if not gltf.scenes:  # every node without a parent is shown
        gltf.scenes = [pygltflib.Scene(nodes=[int(n) for n in np.flatnonzero(node_parents(asset.document) < 0)])]
        gltf.scene = 0
    gltf.scenes[gltf.scene or 0].nodes.append(joint_nodes[skeleton.root])

    unbind = np.tile(np.eye(4), (skeleton.num_joints, 1, 1))
    unbind[:, :3, 3] = -skeleton.rest_positions
    skin_of_placement: dict[bytes, int] = {}
    by_node: dict[int, list[PrimitiveSpan]] = {}
    for span in asset.spans:
        by_node.setdefault(span.node, []).append(span)
        key = span.world.tobytes()
        if key not in skin_of_placement:
            ibm = (unbind @ span.world).transpose(0, 2, 1).reshape(-1, 16)
            gltf.skins.append(pygltflib.Skin(name=f"{skeleton.names[skeleton.root]}_skin_{len(skin_of_placement)}",
                                             joints=joint_nodes, skeleton=joint_nodes[skeleton.root],
                                             inverseBindMatrices=chunk.add(ibm, "MAT4", 5126)))
            skin_of_placement[key] = len(gltf.skins) - 1

    weighted: set[int] = set()
    for node_index, spans in by_node.items():
        node = gltf.nodes[node_index]
        if node.mesh in weighted:  # the mesh is drawn again, elsewhere: this node gets a copy to weight
            gltf.meshes.append(copy.deepcopy(gltf.meshes[node.mesh]))
            node.mesh = len(gltf.meshes) - 1
        weighted.add(node.mesh)
        node.skin = skin_of_placement[spans[0].world.tobytes()]
        primitives = gltf.meshes[node.mesh].primitives
        rows = {span.primitive: rig.weights[span.start:span.start + span.count] for span in spans}
        for p, primitive in enumerate(primitives):
            if p not in rows:  # points or lines: each vertex follows its nearest joint
                rows[p] = _nearest_joint_weights(asset.document, primitive, spans[0].world, skeleton.rest_positions)
            attributes = vars(primitive.attributes)
            for name in [n for n in attributes if n.startswith(("JOINTS_", "WEIGHTS_"))]:
                attributes.pop(name) if name[-2:] != "_0" else attributes.__setitem__(name, None)
            for name, accessor in skin_attributes(chunk, rows[p], max_influences, skeleton.num_joints).items():
                setattr(primitive.attributes, name, accessor)
    return joint_nodes


def _nearest_joint_weights(doc: GltfFile, primitive, world: np.ndarray, joints: np.ndarray) -> sp.csr_matrix:
    """``(V, J)`` one-hot weights binding each vertex of ``primitive`` to its nearest joint."""
    from scipy.spatial import cKDTree

    positions = read_accessor(doc, primitive.attributes.POSITION) @ world[:3, :3].T + world[:3, 3]
    nearest = cKDTree(joints).query(positions)[1]
    return sp.csr_matrix((np.ones(len(positions)), (np.arange(len(positions)), nearest)), shape=(len(positions), len(joints)))


def _kept_rig_animation(chunk: BinaryChunk, gltf: pygltflib.GLTF2, asset: CharacterAsset, name: str, motion: Motion) -> pygltflib.Animation:
    """``motion`` (on ``asset.rig.skeleton``) as a clip on the file's own joint nodes
    (module docstring): a rotation channel per joint, translation and scale channels where
    they leave the node's default."""
    doc = asset.document
    skeleton = asset.rig.skeleton
    parents = node_parents(doc)
    rest_local = rest_local_matrices(doc)
    unbind = np.tile(np.eye(4), (skeleton.num_joints, 1, 1))
    unbind[:, :3, 3] = -skeleton.rest_positions
    joint_world = motion.world_transforms() @ (unbind @ asset.bind_world)[None]  # (F, J, 4, 4)
    joint_of_node = {int(n): j for j, n in enumerate(asset.joint_nodes)}
    world = np.repeat(rest_local[None], motion.num_frames, axis=0)
    for n in parents_first(parents):
        if n in joint_of_node:
            world[:, n] = joint_world[:, joint_of_node[n]]
        elif parents[n] >= 0:
            world[:, n] = world[:, parents[n]] @ rest_local[n]
    tolerance = 1e-6 * asset.size
    channels = []
    for j, n in enumerate(asset.joint_nodes):
        n = int(n)
        local = joint_world[:, j] if parents[n] < 0 else affine_inverse(world[:, parents[n]]) @ joint_world[:, j]
        scale = np.linalg.norm(local[:, :3, :3], axis=1)  # column lengths (F, 3)
        rotation, _ = polar_rotations(local[:, :3, :3] / scale[:, None, :])
        node = gltf.nodes[n]
        if node.matrix is not None:  # an animated node must use TRS
            node.translation, node.rotation, node.scale = (np.asarray(v).tolist() for v in _decompose(rest_local[n]))
            node.matrix = None
        rest_t, _, rest_s = default_trs(node)
        channels.append((n, "rotation", continuous_quaternions(rotations.normalize(rotations.from_matrix(rotation))[:, None])[:, 0]))
        if j == skeleton.root or np.abs(local[:, :3, 3] - rest_t).max() > tolerance:
            channels.append((n, "translation", local[:, :3, 3]))
        if np.abs(scale - rest_s).max() > 1e-6:
            channels.append((n, "scale", scale))
    return keyed_animation(chunk, name, motion.times, channels)


def affine_inverse(matrices: np.ndarray) -> np.ndarray:
    """``(..., 4, 4)`` inverses of affine matrices (last row 0 0 0 1), from the adjugate of
    their linear part. No LAPACK call: on a busy machine OpenBLAS's threads made a batched
    ``np.linalg.solve`` of 1000 frames take 0.4 s instead of 0.5 ms (Xbot's 67 joints:
    25 s of a 33 s write)."""
    linear = matrices[..., :3, :3]
    c0, c1, c2 = linear[..., :, 0], linear[..., :, 1], linear[..., :, 2]
    adjugate = np.stack([np.cross(c1, c2), np.cross(c2, c0), np.cross(c0, c1)], axis=-2)  # rows of det · A⁻¹
    inverse_linear = adjugate / np.sum(c0 * adjugate[..., 0, :], axis=-1)[..., None, None]
    out = np.zeros_like(matrices)
    out[..., :3, :3] = inverse_linear
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", inverse_linear, matrices[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def _decompose(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Translation, rotation (xyzw) and scale of a ``(4, 4)`` TRS matrix."""
    scale = np.linalg.norm(matrix[:3, :3], axis=0)
    rotation, _ = polar_rotations(matrix[:3, :3] / scale)
    return matrix[:3, 3], rotations.normalize(rotations.from_matrix(rotation)), scale


def with_joint_names(asset: CharacterAsset, rig: Rig) -> CharacterAsset:
    """``asset`` with its own skin's joint nodes named as ``rig.skeleton``'s joints
    (``--names``: the same joints, renamed) and ``rig`` as its skin; every other node,
    mesh and material keeps its name."""
    gltf = copy.copy(asset.document.gltf)
    gltf.nodes = [copy.copy(node) for node in gltf.nodes]
    for node, name in zip(asset.joint_nodes, rig.skeleton.names):
        gltf.nodes[int(node)].name = name
    return dataclasses.replace(asset, document=GltfFile(asset.document.path, gltf, asset.document.buffers), rig=rig)
