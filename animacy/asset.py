"""CharacterAsset: the user's character file as it is, and what the stages take from it.

The pipeline's stages (skeleton extraction, skinning, correspondences, transfer, preview)
see vertices, faces, a skeleton and weights; a user's file holds much more (nodes and
their hierarchy, meshes of several primitives with UVs, vertex colours and morph targets,
PBR materials and textures, an existing skin and clips). A :class:`CharacterAsset` keeps
the parsed glTF document untouched and derives the stages' arrays from it, with the table
(:class:`PrimitiveSpan`) that puts new skin weights back on the primitives they came from
(:func:`animacy.io.asset_gltf.write_asset_glb`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from animacy.io.gltf import GltfFile
from animacy.motion import Motion
from animacy.rig import Rig


@dataclass
class PrimitiveSpan:
    """Where one triangle primitive of a mesh node lies in :attr:`CharacterAsset.vertices`.

    Parameters
    ----------
    node, mesh, primitive : int
        The node drawing the mesh, the mesh, and the primitive's index in the mesh.
    start, count : int
        The primitive's POSITION rows are ``vertices[start:start + count]``.
    world : (4, 4) float
        Maps the primitive's POSITION to those rows: the node's world matrix at the file's
        default pose, or, for a skinned node, its skin's bind placement ``C``
        (:class:`animacy.io.gltf.SkinnedScene`).
    """

    node: int
    mesh: int
    primitive: int
    start: int
    count: int
    world: np.ndarray


@dataclass
class CharacterAsset:
    """A character file read whole (:func:`animacy.io.asset_gltf.read_asset`).

    Parameters
    ----------
    source : Path
        The file the user gave.
    document : GltfFile
        The parsed glTF (pygltflib document and buffer bytes), as the file has it; writers
        modify a copy. Non-glTF inputs are converted to glTF first.
    vertices : (V, 3) float
        POSITION of every triangle primitive drawn by the scene, in world space at the
        bind pose (skinned nodes) or the default pose (the others): what a viewer shows.
    faces : (T, 3) int
        Their triangles, indexing ``vertices``.
    spans : list of PrimitiveSpan
        Which rows of ``vertices`` belong to which node's primitive, in row order.
    rig : Rig or None
        The file's own skin as a rig (:func:`animacy.io.gltf.read_gltf`'s conventions), or
        a skinless VRM's humanoid nodes (see ``humanoid``); None when the file has neither.
    joint_nodes : (J,) int or None
        Node index of each joint of ``rig.skeleton``.
    bind_world : (J, 4, 4) float or None
        World matrix of each joint node in the bind pose.
    clips : dict of str to Motion
        The file's skeletal animations on ``rig.skeleton`` (empty without a rig).
    humanoid : dict of str to str
        A VRM's humanoid map: VRM bone name (``"leftUpperLeg"``) → joint of ``rig.skeleton``
        (empty for other files). The correspondences follow it whatever the joints are
        called. A VRM without a skin whose meshes hang below its humanoid bones is rigged
        by those nodes: ``rig`` is them, the meshes its rigid parts.
    up : str
        The up axis of ``vertices`` ("Y": glTF's; other formats are converted to it).
    unit : float
        Metres per unit of ``vertices`` (glTF is in metres by its specification).
    """

    source: Path
    document: GltfFile
    vertices: np.ndarray
    faces: np.ndarray
    spans: list[PrimitiveSpan]
    rig: Rig | None = None
    joint_nodes: np.ndarray | None = None
    bind_world: np.ndarray | None = None
    clips: dict[str, Motion] = field(default_factory=dict)
    humanoid: dict[str, str] = field(default_factory=dict)
    up: str = "Y"
    unit: float = 1.0

    @property
    def size(self) -> float:
        """Diagonal of the bounding box of ``vertices`` (1 for an empty asset): the
        length that distance thresholds scale with."""
        if not len(self.vertices):
            return 1.0
        return float(np.linalg.norm(np.ptp(self.vertices, axis=0))) or 1.0
