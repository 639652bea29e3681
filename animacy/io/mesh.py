"""Triangle meshes: load and save OBJ, PLY, STL, OFF and glTF/GLB.

OBJ is parsed here rather than by trimesh because skin-weight files (RigNet's
``skin VERTEX …`` lines) index the vertices of the ``.obj`` *as written*: trimesh
re-orders and duplicates vertices when faces carry texture coordinates or several
materials, and libigl's reader prints warnings straight to the terminal. Every other
format goes through :func:`trimesh.load` with ``process=False`` (no merging, no
re-ordering); STL, which stores each triangle separately, gets its coincident vertices
merged so the mesh is connected. glTF scenes are flattened with their node transforms;
a skinned glTF model is read by :func:`animacy.io.gltf.read_gltf`, in the bind pose a
viewer shows.

Polygons are triangulated as fans. Bad input (missing, empty or unreadable files,
NaN/Inf coordinates, out-of-range face indices, no faces) raises
:class:`animacy.errors.InputError`; nothing is silently repaired.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from animacy.errors import InputError
from animacy.io.atomic import atomic_output
from animacy.io.textfile import read_text

#: Suffixes :func:`load_mesh` reads.
READ_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
#: Suffixes :func:`save_mesh` writes.
WRITE_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb")


def load_mesh(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Load a triangle mesh.

    Parameters
    ----------
    path : str or PathLike
        ``.obj``, ``.ply``, ``.stl``, ``.off``, ``.glb`` or ``.gltf``.

    Returns
    -------
    vertices : (V, 3) float64
        In file order for OBJ, PLY, OFF and glTF.
    faces : (T, 3) int64
        Vertex indices; polygons are split into triangle fans.

    Raises
    ------
    InputError
        Unknown suffix, missing/empty/unreadable file, NaN or Inf coordinates, face
        indices out of range, or no faces (a point cloud).
    """
    source = os.fspath(path)
    suffix = Path(path).suffix.lower()
    if suffix not in READ_SUFFIXES:
        raise InputError(source, f"unknown mesh format {suffix or '(no suffix)'!r}; use one of {', '.join(READ_SUFFIXES)}")
    file = Path(path)
    if not file.exists():
        raise InputError(source, "file not found")
    if file.is_dir():
        raise InputError(source, "is a folder, not a file")
    if file.stat().st_size == 0:
        raise InputError(source, "file is empty")
    if suffix == ".obj":
        vertices, faces = _read_obj(source)
    elif suffix in (".glb", ".gltf"):
        vertices, faces = _read_gltf(source, suffix)
    else:
        vertices, faces = _read_with_trimesh(source, suffix)
    check_mesh(vertices, faces, source)
    return vertices, faces


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals ``(V, 3)`` float64 of ``vertices (V, 3)`` and
    ``faces (T, 3)`` (libigl); zero for vertices in no face or only in degenerate ones."""
    import igl

    vertices = np.asarray(vertices, dtype=np.float64)
    if len(faces) == 0:
        return np.zeros_like(vertices)
    normals = igl.per_vertex_normals(vertices, np.asarray(faces, dtype=np.int64), igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_AREA)
    return np.nan_to_num(normals)


def distinct_corners(faces: np.ndarray) -> np.ndarray:
    """``(T,)`` bool: True where the three corner indices of ``faces (T, 3)`` differ (False
    for faces that welding or clustering collapsed to an edge or a point)."""
    return (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])


def check_mesh(vertices: np.ndarray, faces: np.ndarray, source: str = "mesh") -> None:
    """Raise InputError unless ``vertices (V, 3)`` are finite and ``faces (T, 3)`` (T >= 1) index them."""
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
        raise InputError(source, f"has no vertices (vertex array of shape {vertices.shape})")
    bad = np.flatnonzero(~np.all(np.isfinite(vertices), axis=1))
    if len(bad):
        raise InputError(source, f"vertex {bad[0]} has NaN or infinite coordinates ({len(bad)} such vertices; refusing to repair)")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise InputError(source, "has no faces (a point cloud or lines only?); a surface mesh is needed")
    low, high = int(faces.min()), int(faces.max())
    if low < 0 or high >= len(vertices):
        row = int(np.flatnonzero(np.any((faces < 0) | (faces >= len(vertices)), axis=1))[0])
        raise InputError(source, f"face {row} uses vertex index {faces[row].tolist()} out of range for {len(vertices)} vertices")


def _read_obj(source: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and fan-triangulated faces of an OBJ, vertices in file order."""
    vertex_rows: list[list[str]] = []
    vertex_lines: list[int] = []
    triangles: list[tuple[int, int, int]] = []
    for number, line in enumerate(read_text(source).splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        if fields[0] == "v":
            if len(fields) < 4:
                raise InputError(source, f"line {number}: a vertex needs three coordinates")
            vertex_rows.append(fields[1:4])
            vertex_lines.append(number)
        elif fields[0] == "f":
            corners = []
            for token in fields[1:]:
                head = token.split("/", 1)[0]
                try:
                    index = int(head)
                except ValueError:
                    raise InputError(source, f"line {number}: face corner {token!r} is not a vertex number") from None
                if index == 0:
                    raise InputError(source, f"line {number}: face uses vertex 0 (OBJ numbers vertices from 1)")
                if abs(index) > 2**62:  # beyond any mesh, and beyond what an index array holds
                    raise InputError(source, f"line {number}: face corner {token!r} is out of range")
                # Negative numbers count back from the vertices read so far.
                corners.append(index - 1 if index > 0 else len(vertex_rows) + index)
            if len(corners) < 3:
                raise InputError(source, f"line {number}: a face needs at least three vertices")
            triangles.extend((corners[0], corners[k], corners[k + 1]) for k in range(1, len(corners) - 1))
    if not vertex_rows:
        raise InputError(source, "has no 'v' lines: not an OBJ mesh")
    try:
        vertices = np.array(vertex_rows, dtype=np.float64)
    except ValueError:
        for row, number in zip(vertex_rows, vertex_lines):
            try:
                [float(v) for v in row]
            except ValueError:
                raise InputError(source, f"line {number}: vertex coordinates {' '.join(row)!r} are not numbers") from None
        raise
    bad = np.flatnonzero(~np.all(np.isfinite(vertices), axis=1))
    if len(bad):
        raise InputError(source, f"line {vertex_lines[bad[0]]}: vertex {bad[0]} has NaN or infinite coordinates ({len(bad)} such vertices; refusing to repair)")
    return vertices, np.array(triangles, dtype=np.int64).reshape(-1, 3)


def _read_gltf(source: str, suffix: str) -> tuple[np.ndarray, np.ndarray]:
    """A skinned model in its bind pose as :func:`animacy.io.gltf.read_gltf` places it
    (glTF ignores a skinned mesh's node transform: joints × inverse bind matrices place
    it); any other scene flattened by trimesh with its node transforms."""
    from animacy.io.gltf import load_gltf_file, read_gltf

    if load_gltf_file(source).gltf.skins:
        rig, _ = read_gltf(source)
        return rig.vertices, rig.faces
    return _read_with_trimesh(source, suffix)


def _read_with_trimesh(source: str, suffix: str) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    try:
        loaded = trimesh.load(source, file_type=suffix[1:], process=False, maintain_order=True)
    except Exception as err:  # trimesh raises many types on malformed files
        # Lookup and import errors (e.g. of a text-encoding detector tried on binary
        # noise) say nothing useful to a user.
        vague = isinstance(err, (ImportError, KeyError, IndexError)) or not str(err)
        detail = "the file is malformed or not of this type" if vague else str(err)
        raise InputError(source, f"cannot read as {suffix[1:].upper()}: {detail}") from None
    if isinstance(loaded, trimesh.Scene):
        meshes = [g for g in loaded.geometry.values() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
        if not meshes:
            # Noise decoded as text (trimesh tries a charset detector when one is installed)
            # parses as an empty scene: say the file was not readable as its format.
            raise InputError(source, f"cannot read as {suffix[1:].upper()}: no triangle meshes in it "
                                     "(not of this type, or a point cloud or lines only)")
        loaded = loaded.to_mesh()  # applies every node transform
    if not isinstance(loaded, trimesh.Trimesh):
        raise InputError(source, f"holds a {type(loaded).__name__}, not a triangle mesh (a point cloud?)")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    faces = np.asarray(loaded.faces, dtype=np.int64).reshape(-1, 3)
    if suffix == ".stl":
        check_mesh(vertices, faces, source)  # before merging, which NaN would confuse
        # STL repeats each corner per triangle; merge exact duplicates to connect the surface.
        vertices, inverse = np.unique(vertices, axis=0, return_inverse=True)
        faces = inverse.reshape(-1)[faces]
    return vertices, faces


def save_mesh(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Save a triangle mesh (atomically); the suffix picks the format.

    Parameters
    ----------
    path : str or PathLike
        ``.obj``, ``.ply``, ``.stl``, ``.off`` or ``.glb``.
    vertices : (V, 3) float
    faces : (T, 3) int

    Notes
    -----
    Every format keeps the vertex order (STL re-merges on loading). OBJ and OFF keep
    full float64 precision (shortest exact decimal form); PLY, STL and GLB store
    float32.
    """
    import trimesh

    source = os.fspath(path)
    suffix = Path(path).suffix.lower()
    if suffix not in WRITE_SUFFIXES:
        raise InputError(source, f"cannot write a mesh as {suffix or '(no suffix)'!r}; use one of {', '.join(WRITE_SUFFIXES)}")
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    check_mesh(vertices, faces, "mesh")
    if suffix == ".obj":
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices.tolist()]
        lines.extend(f"f {a} {b} {c}" for a, b, c in (faces + 1).tolist())
        data = ("\n".join(lines) + "\n").encode("utf-8")
    elif suffix == ".off":
        lines = [f"OFF\n{len(vertices)} {len(faces)} 0"]
        lines.extend(f"{x!r} {y!r} {z!r}" for x, y, z in vertices.tolist())
        lines.extend(f"3 {a} {b} {c}" for a, b, c in faces.tolist())
        data = ("\n".join(lines) + "\n").encode("utf-8")
    else:
        mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
        data = mesh.export(file_type=suffix[1:])
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)
