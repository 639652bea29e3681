"""Characters in other formats, converted to one GLB that keeps what the file had.

:func:`as_gltf` turns FBX, OBJ (+MTL), PLY, STL and OFF files into a GLB in a work folder,
so that the rest of animacy reads one format (glTF) only. It keeps the meshes (one node
per part, with its name), the materials as PBR with their textures embedded, UVs, vertex
colours, an existing skin and existing animations, and converts units and axes so that the
GLB is Y-up and in metres; the file's own unit is recorded in the GLB's
``asset.extras["animacy_unit_metres"]``.

Which implementation reads what, and why (measured in ``bench/fbx_readers.py``):

* **binary FBX 7.x** — Blender's own FBX importer and glTF exporter (Debian's ``blender``
  3.4, already the project's reference client), in a background Blender. It reads skins,
  every take, embedded and referenced textures, the unit and the axis settings.
* **ASCII FBX 7.x** — Blender 3.4 refuses ASCII FBX, so Assimp (Debian's ``assimp-utils``,
  ``assimp export IN.fbx OUT.glb``) converts it; Assimp leaves the file's axes and unit
  as they are, so the GLB gets a root node that turns them into glTF's Y-up metres.
* **OBJ with its .mtl** — Blender's OBJ importer: one node per OBJ group, the materials
  with their diffuse (``map_Kd``) and normal (``map_Bump``/``norm``) maps, texture paths
  written Windows-style (``.\\name.jpg``) found beside the ``.obj``. trimesh's MTL reader
  merges the groups and kept 2 of the spider's 4 materials and 1 of its 4 textures.
* **PLY/STL/OFF, and OBJ without materials** — trimesh, in process (PLY vertex colours
  kept; a surface without colours gets one grey material).

FBX older than 7.1 (FBX 6.x, ASCII or binary) is refused with an :class:`InputError`
that says so, as are truncated or unreadable files. Missing texture images and a missing
``.mtl`` are one warning each; the GLB is still written (those materials keep their
colour, or a grey one).
"""
from __future__ import annotations

import json
import os
import re
import shutil
import struct
import subprocess
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path, PureWindowsPath

import numpy as np

from animacy.errors import InputError
from animacy.io.atomic import atomic_output
from animacy.io.mesh import check_mesh

#: Suffixes :func:`as_gltf` converts.
CONVERTED_SUFFIXES = (".fbx", ".obj", ".ply", ".stl", ".off")
#: Suffixes that already are glTF (returned unchanged).
GLTF_SUFFIXES = (".glb", ".gltf", ".vrm")
#: Key in the GLB's ``asset.extras``: the source file's unit, in metres (0.01 for centimetres).
UNIT_KEY = "animacy_unit_metres"
#: Oldest FBX version read (FBX 2011, 7.1); Blender 3.4's importer starts there too.
OLDEST_FBX = 7100

#: The Blender script that converts a binary FBX or an OBJ to GLB (its RESULT times its parts).
BLENDER_TO_GLB = Path(__file__).with_name("blender_to_glb.py")
_BINARY_MAGIC = b"Kaydara FBX Binary  \x00"
_GREY = [0.5, 0.5, 0.5, 1.0]


@dataclass(frozen=True)
class FbxHeader:
    """What the first bytes of an FBX file say: ``version`` as an int (7400 for 7.4) and
    whether the file is ``binary`` (else ASCII)."""

    version: int
    binary: bool


def as_gltf(path: str | os.PathLike, workdir: str | os.PathLike, timeout: float = 600.0) -> Path:
    """Convert a character file to a GLB in ``workdir`` and return the GLB's path.

    Parameters
    ----------
    path : str or PathLike
        ``.fbx``, ``.obj`` (with its ``.mtl`` and textures beside it), ``.ply``, ``.stl`` or
        ``.off``. A ``.glb``, ``.gltf`` or ``.vrm`` is already glTF and is returned as is.
    workdir : str or PathLike
        Folder for the GLB (``<stem>.glb``), made if missing.
    timeout : float
        Seconds allowed for the Blender or Assimp conversion of an FBX.

    Returns
    -------
    Path
        A GLB, Y-up, in metres, with ``asset.extras["animacy_unit_metres"]`` (float).

    Raises
    ------
    InputError
        Unknown suffix; missing, empty, truncated or unreadable file; FBX older than 7.1.
    """
    source = Path(path)
    suffix = source.suffix.lower()
    if suffix in GLTF_SUFFIXES:
        return source
    if suffix not in CONVERTED_SUFFIXES:
        raise InputError(source, f"unknown character format {suffix or '(no suffix)'!r}; "
                                 f"use one of {', '.join(CONVERTED_SUFFIXES + GLTF_SUFFIXES)}")
    if not source.is_file():
        raise InputError(source, "file not found" if not source.exists() else "is a folder, not a file")
    if source.stat().st_size == 0:
        raise InputError(source, "file is empty")
    target = Path(workdir) / f"{source.stem}.glb"
    if suffix == ".fbx":
        _fbx_to_glb(source, target, timeout)
    else:
        _mesh_to_glb(source, target, timeout)
    return target


# ----------------------------------------------------------------------------- FBX
def fbx_header(source: Path) -> FbxHeader:
    """Version and encoding of an FBX file; InputError if it is not FBX or older than 7.1."""
    with open(source, "rb") as file:
        head = file.read(4096)
    if head.startswith(_BINARY_MAGIC):
        if len(head) < 27:
            raise InputError(source, "FBX file is truncated (its header is incomplete)")
        header = FbxHeader(version=struct.unpack_from("<I", head, 23)[0], binary=True)
    else:
        found = re.search(rb"FBXVersion:\s*(\d+)", head) or re.match(rb"\s*; FBX (\d)\.(\d)", head)
        if found is None:
            raise InputError(source, "is not an FBX file (neither the binary 'Kaydara FBX Binary' header "
                                     "nor an ASCII 'FBXVersion')")
        digits = found.groups()
        version = int(digits[0]) if len(digits) == 1 else int(digits[0]) * 1000 + int(digits[1]) * 100
        header = FbxHeader(version=version, binary=False)
    if header.version < OLDEST_FBX:
        kind = "binary" if header.binary else "ASCII"
        raise InputError(source, f"FBX {header.version // 1000}.{header.version % 1000 // 100} ({kind}) is not "
                                 "supported: only FBX 7.1 (2011) or later is read; re-export it as FBX 7.x")
    return header


def check_fbx_complete(source: Path, version: int) -> None:
    """Raise InputError unless a binary FBX's top-level records all end inside the file
    and the list ends with its null record (a download or copy cut short fails here).

    A record starts with its end offset (uint32, uint64 from FBX 7.5) followed by the
    property count and length of the same width and a one-byte name length; a record
    whose end offset is 0 closes the list.
    """
    width = 8 if version >= 7500 else 4
    unpack = "<Q" if width == 8 else "<I"
    size = source.stat().st_size
    with open(source, "rb") as file:
        offset = 27
        while True:
            file.seek(offset)
            field = file.read(width)
            if len(field) < width:
                raise InputError(source, f"FBX file is truncated (ends at byte {size} inside its node list)")
            end = struct.unpack(unpack, field)[0]
            if end == 0:
                return
            if end <= offset or end > size:
                raise InputError(source, f"FBX file is truncated or corrupt (a node ends at byte {end}, "
                                         f"the file has {size})")
            offset = end


def binary_fbx_setting(source: Path, version: int, name: str) -> float | None:
    """A number from a binary FBX's ``GlobalSettings`` (its ``Properties70`` record ``P``
    whose first property is ``name``; the value is the last), or None when it has none.

    A record is its end offset, property count and property bytes (uint32, uint64 from
    FBX 7.5), a name length (uint8) and name, the properties (a type code each: ``S``/``R``
    length-prefixed bytes, ``D``/``F``/``L``/``I``/``Y``/``C`` numbers), then its nested
    records up to the end offset, closed by a null record. Only the records on the way are
    read: Blender's parser reads the whole file (samba_dancing: 0.08 s).
    """
    head = struct.Struct("<QQQB" if version >= 7500 else "<IIIB")
    numbers = {b"D": "<d", b"F": "<f", b"L": "<q", b"I": "<i", b"Y": "<h", b"C": "<?"}
    data = source.read_bytes()

    def records(offset: int, stop: int):
        """``(name, property count, first property offset, first child offset, end offset)``
        of the records from ``offset``; a record not ending after its start and by ``stop``
        (a corrupt file: check_fbx_complete checks the top level only) ends the list."""
        while offset + head.size <= stop:
            end, count, length, name_length = head.unpack_from(data, offset)
            if end == 0 or not offset < end <= stop:
                return
            properties = offset + head.size + name_length
            yield data[offset + head.size:properties], count, properties, properties + length, end
            offset = end

    def first_and_last(offset: int, stop: int, count: int) -> tuple:
        """The first and last of ``count`` properties from ``offset``, which end by ``stop``."""
        values = []
        for _ in range(count):
            code, offset = data[offset:offset + 1], offset + 1
            if code in (b"S", b"R") and offset + 4 <= stop:
                size = struct.unpack_from("<I", data, offset)[0]
                values.append(data[offset + 4:offset + 4 + size])
                offset += 4 + size
            elif code in numbers and offset + struct.calcsize(numbers[code]) <= stop:
                values.append(struct.unpack_from(numbers[code], data, offset)[0])
                offset += struct.calcsize(numbers[code])
            else:  # an array (not a setting) or a property running past the record's
                return None, None
        return (values[0], values[-1]) if values and offset <= stop else (None, None)

    wanted = name.encode()
    for top, _, _, children, end in records(27, len(data)):  # after the 23-byte magic and the version
        for group, _, _, entries, group_end in (records(children, end) if top == b"GlobalSettings" else ()):
            for _, count, properties, values_end, _ in (records(entries, group_end) if group == b"Properties70" else ()):
                key, value = first_and_last(properties, values_end, count)
                if key == wanted and isinstance(value, (int, float)):
                    return float(value)
    return None


def _fbx_to_glb(source: Path, target: Path, timeout: float) -> None:
    header = fbx_header(source)
    if header.binary:
        check_fbx_complete(source, header.version)
        factor = binary_fbx_setting(source, header.version, "UnitScaleFactor")
        _blender_to_glb(source, target, timeout, 0.01 * (1.0 if factor is None else factor))  # FBX units: cm × factor
    else:
        _ascii_fbx_to_glb(source, target, timeout)


def _blender_to_glb(source: Path, target: Path, timeout: float, unit_metres: float) -> None:
    """Blender imports the FBX (unit and axes converted) or OBJ and exports the GLB, stamped
    with the file's ``unit_metres``; the clips of a bone-keyed armature come as their
    F-curve keys and are added here (:func:`add_bone_clips`)."""
    from animacy.eval.blender import run_blender_script

    with atomic_output(target) as tmp, tempfile.TemporaryDirectory(prefix="animacy-keys-") as folder:
        keys_file = Path(folder) / "keys.npz"
        try:
            report = run_blender_script(BLENDER_TO_GLB, source.resolve(), tmp, keys_file, timeout=timeout)
        except RuntimeError as err:
            raise InputError(source, f"Blender could not convert it: {_last_error_line(str(err))}") from None
        if report.get("error"):
            raise InputError(source, f"Blender's importer could not read it: {report['error']}")
        _stamp_unit(tmp, unit_metres, bone_keys=None if report["bone_keys"] is None else BoneKeys.load(report, keys_file))
    if report["missing_images"]:
        _warn_missing_images(source, report["missing_images"])


@dataclass(frozen=True)
class BoneKeys:
    """An armature's clips as Blender's F-curve keys (``blender_to_glb.py`` with a keys
    file): group ``i`` (``groups[i]``: ``{"clip", "bone", "property", "interpolation"}``,
    property ``location``, ``rotation_quaternion`` (w, x, y, z) or ``scale`` of a pose
    bone, interpolation ``LINEAR`` or ``STEP``) has keys at ``frames[i]`` ``(K,)`` (times
    ``frames · seconds_per_frame``) with values ``values[i]`` ``(K, 3 | 4)``; the bones
    are the nodes below the node named ``armature``."""

    armature: str
    groups: list[dict]
    frames: list[np.ndarray]
    values: list[np.ndarray]
    seconds_per_frame: float

    @classmethod
    def load(cls, report: dict, keys_file: Path) -> "BoneKeys":
        """From the conversion's RESULT ``report`` and the ``.npz`` it wrote."""
        with np.load(keys_file) as arrays:
            counts, frames, values = arrays["counts"], arrays["frames"], arrays["values"]
        widths = [4 if group["property"] == "rotation_quaternion" else 3 for group in report["bone_keys"]]
        frame_parts = np.split(frames, np.cumsum(counts)[:-1]) if len(counts) else []
        value_parts = np.split(values, np.cumsum(counts * widths)[:-1]) if len(counts) else []
        return cls(report["armature"], report["bone_keys"], frame_parts,
                   [part.reshape(-1, width) for part, width in zip(value_parts, widths)], report["seconds_per_frame"])


def add_bone_clips(document: dict, blob: bytearray, keys: BoneKeys) -> None:
    """Append ``keys``' clips to a GLB (its JSON ``document`` and binary chunk ``blob``, see
    :func:`read_glb_chunks`) as glTF animations, one per clip in order, in place.

    A pose bone's keyed basis (location ``l``, rotation ``q``, scale ``s``, in the bone's
    rest frame) takes its node from the rest local matrix ``N`` that Blender's glTF
    exporter wrote as the node's TRS (``parent_rest⁻¹ · rest``, and the Z-up to Y-up turn
    for a root bone) to ``N · T(l) · R(q) · S(s)``. Each property becomes its own channel
    at its own keys, as that exporter computes it: translation ``N₃ l + N_t``, rotation
    that of ``N₃ R(q)`` (for a bone's rigid rest, the rest rotation times ``q``), scale the
    column lengths of ``N₃ diag(s)`` (``N₃`` the upper-left 3×3).
    """
    from animacy import rotations
    from animacy.io.gltf import continuous_quaternions

    nodes = document["nodes"]
    armature = next(i for i, node in enumerate(nodes) if node.get("name") == keys.armature)
    bones, below = {}, list(nodes[armature].get("children", []))
    while below:
        index = below.pop()
        bones[nodes[index].get("name")] = index
        below += nodes[index].get("children", [])

    def add_floats(array: np.ndarray, kind: str, bounds: bool = False) -> int:
        """``array`` ``(count, width)`` as float32 in a new buffer view and accessor; its index."""
        raw = np.ascontiguousarray(array, np.float32)
        blob.extend(b"\0" * (-len(blob) % 4))
        document.setdefault("bufferViews", []).append({"buffer": 0, "byteOffset": len(blob), "byteLength": raw.nbytes})
        blob.extend(raw.tobytes())
        accessor = {"bufferView": len(document["bufferViews"]) - 1, "componentType": 5126, "count": len(raw), "type": kind}
        if bounds:
            accessor.update(min=raw.min(axis=0).tolist(), max=raw.max(axis=0).tolist())
        document.setdefault("accessors", []).append(accessor)
        return len(document["accessors"]) - 1

    time_accessors: dict[bytes, int] = {}  # groups keyed at the same frames share their times
    animations: dict[str, dict] = {}
    for group, frames, values in zip(keys.groups, keys.frames, keys.values):
        node = bones[group["bone"]]
        turn = rotations.normalize(np.asarray(nodes[node].get("rotation", [0.0, 0.0, 0.0, 1.0]), float))
        linear = rotations.to_matrix(turn) * np.asarray(nodes[node].get("scale", [1.0, 1.0, 1.0]), float)
        if group["property"] == "location":
            path, out = "translation", values @ linear.T + np.asarray(nodes[node].get("translation", [0.0, 0.0, 0.0]), float)
        elif group["property"] == "scale":
            path, out = "scale", np.abs(values) * np.linalg.norm(linear, axis=0)
        else:  # a bone's rest is rigid (Blender's edit bones have no scale): N₃ R(q) is the turn times q
            path, out = "rotation", continuous_quaternions(rotations.multiply(turn, rotations.normalize(values[:, [1, 2, 3, 0]])))
        times = (frames * keys.seconds_per_frame).astype(np.float32)
        key_times = times.tobytes()
        if key_times not in time_accessors:
            time_accessors[key_times] = add_floats(times.reshape(-1, 1), "SCALAR", bounds=True)
        animation = animations.setdefault(group["clip"], {"name": group["clip"], "samplers": [], "channels": []})
        animation["samplers"].append({"input": time_accessors[key_times], "interpolation": group["interpolation"],
                                      "output": add_floats(out, "VEC4" if path == "rotation" else "VEC3")})
        animation["channels"].append({"sampler": len(animation["samplers"]) - 1, "target": {"node": node, "path": path}})
    if animations:  # glTF allows no empty arrays
        document["animations"] = [*document.get("animations", []), *animations.values()]


def read_glb_chunks(path: Path) -> tuple[dict, bytearray]:
    """A GLB's JSON chunk, parsed, and its binary chunk (empty without one): what the
    conversions edit (pygltflib's dataclasses take 0.15 s to load samba_dancing's)."""
    data = path.read_bytes()
    document, blob, offset = {}, bytearray(), 12
    while offset + 8 <= len(data):
        length, kind = struct.unpack_from("<I4s", data, offset)
        if kind == b"JSON":
            document = json.loads(data[offset + 8:offset + 8 + length])
        elif kind == b"BIN\0":
            blob = bytearray(data[offset + 8:offset + 8 + length])
        offset += 8 + length
    return document, blob


def write_glb_chunks(path: Path, document: dict, blob: bytes) -> None:
    """Write a GLB of ``document`` (JSON) and ``blob`` (buffer 0, its length recorded)."""
    if blob:
        document.setdefault("buffers", [{}])[0]["byteLength"] = len(blob)
    text = json.dumps(document, separators=(",", ":")).encode()
    chunks = struct.pack("<I4s", len(text) + -len(text) % 4, b"JSON") + text + b" " * (-len(text) % 4)
    if blob:
        chunks += struct.pack("<I4s", len(blob) + -len(blob) % 4, b"BIN\0") + bytes(blob) + b"\0" * (-len(blob) % 4)
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks)


def _ascii_fbx_to_glb(source: Path, target: Path, timeout: float) -> None:
    """Assimp converts the FBX as stored; a root node turns its axes and unit into Y-up metres."""
    assimp = shutil.which("assimp")
    if assimp is None:
        raise InputError(source, "ASCII FBX needs Assimp (Debian package `assimp-utils`, installed by setup.sh)")
    text = source.read_bytes().decode("utf-8", errors="replace")
    with atomic_output(target) as tmp:
        done = subprocess.run([assimp, "export", str(source), str(tmp), "-fglb2"],
                              capture_output=True, text=True, timeout=timeout, check=False)
        if done.returncode != 0 or not tmp.stat().st_size:
            raise InputError(source, f"Assimp could not read this ASCII FBX: {_last_error_line(done.stdout + done.stderr)}")
        unit = _ascii_setting(text, "UnitScaleFactor", 1.0) / 100.0
        _stamp_unit(tmp, unit, root_matrix=fbx_axes_to_gltf(text) * unit)


def _ascii_setting(text: str, name: str, default: float) -> float:
    """A number from an ASCII FBX's ``GlobalSettings`` (``P: "NAME", "type", …, VALUE``)."""
    found = re.search(rf'P:\s*"{name}",\s*"[^"]*",\s*"[^"]*",\s*"[^"]*",\s*(-?[\d.eE+-]+)', text)
    return float(found.group(1)) if found else default


def fbx_axes_to_gltf(text: str) -> np.ndarray:
    """``(3, 3)`` rotation taking an ASCII FBX's axes (``CoordAxis``, ``UpAxis``,
    ``FrontAxis`` and their signs in ``GlobalSettings``) to glTF's: X right-hand coordinate,
    Y up, Z towards the front. FBX's default (Y-up, Z front) gives the identity."""
    rotation = np.zeros((3, 3))
    for row, (axis, default) in enumerate((("CoordAxis", 0), ("UpAxis", 1), ("FrontAxis", 2))):
        rotation[row, int(_ascii_setting(text, axis, default))] = _ascii_setting(text, axis + "Sign", 1)
    return rotation


def _stamp_unit(glb: Path, unit_metres: float, root_matrix: np.ndarray | None = None,
                bone_keys: BoneKeys | None = None) -> None:
    """Record the source unit in the GLB's ``asset.extras``, make its normals unit length
    (Blender 3.4 exports an OBJ's unnormalised ``vn`` as they are, which glTF forbids),
    with ``root_matrix (3, 3)`` put the scene's root nodes under one node with that
    linear transform, and add the clips of ``bone_keys`` (:func:`add_bone_clips`)."""
    document, blob = read_glb_chunks(glb)
    _normalise_normals(document, blob)
    if bone_keys is not None:
        add_bone_clips(document, blob, bone_keys)
    asset = document.setdefault("asset", {"version": "2.0"})
    asset["extras"] = {**(asset.get("extras") if isinstance(asset.get("extras"), dict) else {}), UNIT_KEY: float(unit_metres)}
    if root_matrix is not None and not np.allclose(root_matrix, np.eye(3)):
        scene = document["scenes"][document.get("scene", 0)]
        matrix = np.eye(4)
        matrix[:3, :3] = root_matrix
        document["nodes"].append({"name": "animacy_axes_and_unit", "children": list(scene.get("nodes", [])),
                                  "matrix": matrix.T.reshape(-1).tolist()})  # glTF is column-major
        scene["nodes"] = [len(document["nodes"]) - 1]
    write_glb_chunks(glb, document, blob)


def _normalise_normals(document: dict, blob: bytearray) -> None:
    """Scale every float ``NORMAL`` accessor of a GLB (``document``, ``blob``, see
    :func:`read_glb_chunks`) to unit length, in place (zero vectors become +Y)."""
    normal_accessors = {p["attributes"].get("NORMAL") for m in document.get("meshes", []) for p in m["primitives"]} - {None}
    for index in normal_accessors:
        accessor = document["accessors"][index]
        if accessor["componentType"] != 5126 or "bufferView" not in accessor or "sparse" in accessor:
            continue
        view = document["bufferViews"][accessor["bufferView"]]
        start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
        rows = np.ndarray((accessor["count"], 3), np.float32, blob, start, (view.get("byteStride", 12), 4))
        lengths = np.linalg.norm(rows, axis=1, keepdims=True)
        rows[:] = np.where(lengths > 0, rows / np.maximum(lengths, 1e-30), [0.0, 1.0, 0.0])


def _last_error_line(output: str) -> str:
    lines = [line.strip() for line in output.splitlines() if line.strip()]
    errors = [line for line in lines if "error" in line.lower()]
    return (errors or lines or ["no message"])[-1][:300]


# ----------------------------------------------------------------------------- OBJ, PLY, STL, OFF
def _mesh_to_glb(source: Path, target: Path, timeout: float) -> None:
    """An OBJ with its material library goes through Blender's OBJ importer (groups,
    materials, diffuse and normal maps); anything else through trimesh."""
    libraries = _mtl_libraries(source) if source.suffix.lower() == ".obj" else []
    missing = [name for name in libraries if _beside(source, name) is None]
    if missing:
        warnings.warn(f"{source}: material library {', '.join(missing)} not found beside it; "
                      "the character is written with a grey material")
    if libraries and not missing:
        _blender_to_glb(source, target, timeout, 1.0)  # OBJ has no unit; animacy reads it as metres
    else:
        _trimesh_to_glb(source, target)


def _mtl_libraries(source: Path) -> list[str]:
    """The ``mtllib`` names an OBJ refers to, as written."""
    from animacy.io.textfile import read_text

    return [line.split(None, 1)[1].strip() for line in read_text(str(source)).splitlines()
            if line.startswith("mtllib") and len(line.split()) > 1]


def _beside(source: Path, name: str) -> Path | None:
    """The file ``name`` refers to, as written or (for Windows-style and absolute paths
    from another machine) by its file name beside ``source``; None if neither exists."""
    written = name.strip().strip('"')
    for candidate in (source.parent / written.replace("\\", "/"), source.parent / PureWindowsPath(written).name):
        if candidate.is_file():
            return candidate
    return None


def _trimesh_to_glb(source: Path, target: Path) -> None:
    """trimesh keeps PLY vertex colours; surfaces without colours get one grey PBR material."""
    import trimesh
    from trimesh.visual.material import PBRMaterial

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # trimesh's chatter about missing materials, reported above
            scene = trimesh.load(str(source), process=False, maintain_order=True, force="scene")
    except Exception as err:  # trimesh raises many types for unreadable files
        raise InputError(source, f"cannot read it: {err}") from None
    if not any(len(getattr(g, "faces", ())) for g in scene.geometry.values()):
        raise InputError(source, "has no faces (a point cloud or lines only?); a surface mesh is needed")
    for geometry in (g for g in scene.geometry.values() if len(getattr(g, "faces", ()))):
        check_mesh(np.asarray(geometry.vertices), np.asarray(geometry.faces), source)  # NaN would reach the GLB's JSON
    for geometry in scene.geometry.values():
        if geometry.visual.kind != "vertex":
            geometry.visual = trimesh.visual.TextureVisuals(
                uv=getattr(geometry.visual, "uv", None),
                material=PBRMaterial(name="grey", baseColorFactor=_GREY, metallicFactor=0.0, roughnessFactor=1.0))
    with atomic_output(target) as tmp:
        tmp.write_bytes(scene.export(file_type="glb"))
        _stamp_unit(tmp, 1.0)


def _warn_missing_images(source: Path, names: list[str]) -> None:
    shown = sorted(dict.fromkeys(names))
    warnings.warn(f"{source}: texture image{'s' if len(shown) > 1 else ''} not found: {', '.join(shown)}; "
                  "the character is written with those materials' colours instead")
