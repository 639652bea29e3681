"""VRM humanoid bone maps: which glTF node is the character's hips, left upper leg, ….

A VRM file is a glTF 2.0 binary whose JSON names the humanoid bones. VRM 0.x lists them
in ``extensions.VRM.humanoid.humanBones`` as ``[{"bone": "hips", "node": 3}, …]``; VRM 1.0
keys them by name in ``extensions.VRMC_vrm.humanoid.humanBones`` as
``{"hips": {"node": 3}, …}``. Both use the same bone names (``hips``, ``spine``,
``leftUpperLeg``, … ; VRM 1.0 renamed none of the 0.x bones that both have).
"""
from __future__ import annotations

import os

from animacy.errors import InputError


def vrm_humanoid(extensions: dict | None, node_count: int, source: str | os.PathLike | None = None) -> dict[str, int]:
    """The humanoid map of a VRM 0.x or 1.0 glTF document.

    Parameters
    ----------
    extensions : dict or None
        The document's top-level ``extensions`` (``pygltflib.GLTF2().extensions``, or the
        parsed JSON's).
    node_count : int
        How many nodes the document has.
    source : str or PathLike, optional
        The file it came from, named in errors.

    Returns
    -------
    dict[str, int]
        VRM bone name (``"hips"``, ``"leftUpperLeg"``, …) → node index. Empty when the
        document is not VRM.

    Raises
    ------
    InputError
        A bone refers to a node index the document does not have.
    """
    extensions = extensions or {}
    if "VRMC_vrm" in extensions:
        bones = {name: entry.get("node") for name, entry in
                 ((extensions["VRMC_vrm"].get("humanoid") or {}).get("humanBones") or {}).items()}
    elif "VRM" in extensions:
        bones = {entry.get("bone"): entry.get("node") for entry in
                 (extensions["VRM"].get("humanoid") or {}).get("humanBones") or []}
    else:
        return {}
    mapping = {}
    for bone, node in bones.items():
        if bone is None or node is None:
            continue
        if not isinstance(node, int) or not 0 <= node < node_count:
            raise InputError(source, f"VRM humanoid bone {bone!r} refers to node {node!r}, "
                                     f"but the file has {node_count} nodes")
        mapping[bone] = node
    return mapping
