"""Body types and limb pairs on real characters (bench/body_types.py --quick) and the
RigNet set; multiped maps; a declared up axis."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from animacy.io.gltf import read_gltf
from animacy.io.rignet import read_rig_txt
from animacy.retarget.chains import detect_chains, mirror_plane, vertex_areas
from animacy.retarget.mapping import validate_pairs
from animacy.skeleton import Skeleton

ROOT = Path(__file__).resolve().parents[1]

#: Body types of the 12 RigNet test characters (1347, a winged creature on two splayed
#: legs, was "legless" and 17872, a bird, "biped" before limbs were paired by topology).
RIGNET_BODIES = {
    "11814": "legless", "1347": "biped", "15446": "quadruped", "17364": "biped", "17872": "bird",
    "2982": "quadruped", "3318": "quadruped", "8184": "legless", "8210": "biped", "8330": "biped",
    "8338": "quadruped", "9000": "legless",
}


@pytest.fixture(scope="module")
def quick_rows():
    sys.path.insert(0, str(ROOT / "bench"))
    import body_types

    return {row.name: (row, body_types.target(row)) for row in body_types.main(quick=True)}


@pytest.mark.parametrize("name", ["Horse.glb", "spider.obj", "CesiumMan.glb", "creature", "libigl_horse_quad.obj",
                                  "libigl_elephant.obj", "Parrot.glb"])
def test_quick_targets(quick_rows, name):
    row, (goal, met) = quick_rows[name]
    assert met, f"{name}: {row.chains.body}, {[(c.kind, c.side) for c in row.chains.chains]} (target {goal})"


def test_spider_legs_alternate_wrists_and_feet(quick_rows):
    """Leg pairs front to back: wrists, feet, wrists, feet, each on its own side; so one
    human wrist drives two leg chains and the map still validates."""
    row, _ = quick_rows["spider.obj"]
    driver = {c: h for h, c in row.pairs}
    legs = row.chains.legs
    assert sorted(c.index for c in legs) == sorted(list(range(len(legs) // 2)) * 2)
    for chain in legs:
        assert driver[row.skeleton.names[chain.end]] == f"{chain.side}_{'wrist' if chain.index % 2 == 0 else 'foot'}"
    assert [h for h, _ in row.pairs].count("left_wrist") >= 2
    assert validate_pairs(row.pairs, row.skeleton) == row.pairs


def test_horse_faces_its_head_with_fore_legs_first(quick_rows):
    row, _ = quick_rows["Horse.glb"]
    assert row.chains.forward[2] > 0.9  # the Horse is modelled facing +z
    assert [left.kind for left, _ in row.chains.pairs] == ["front_leg", "hind_leg"]
    rest = row.skeleton.rest_positions
    for left, right in row.chains.pairs:  # left legs on the horse's left (+x when facing +z)
        assert rest[left.joints[1:], 0].mean() > rest[right.joints[1:], 0].mean()


def test_turned_horse_faces_its_head_with_fore_legs_first(quick_rows):
    """libigl's horse (head turned to its left) faces -x: fore legs at -x, driven by the
    wrists, its left legs on +z; the turned neck is its head chain, not a lone limb."""
    row, _ = quick_rows["libigl_horse_quad.obj"]
    assert row.chains.forward[0] < -0.95
    rest = row.skeleton.rest_positions
    front, hind = (np.mean([rest[c.end, 0] for c in row.chains.of_kind(k)]) for k in ("front_leg", "hind_leg"))
    assert front < hind
    for left, right in row.chains.pairs:
        assert rest[left.end, 2] > rest[right.end, 2]
    head = row.chains.of_kind("head")[0]
    assert rest[head.end, 0] < rest[:, 0].min() + 0.1 * np.ptp(rest[:, 0])  # at the front end
    assert not row.chains.notes


def test_a_turned_neck_stays_the_head(quick_rows):
    """The creature with its neck turned 50° to one side from the neck's base (the mesh
    left symmetric, so the plane is the same): the neck is still its head chain and the
    creature still faces its head (a lone side limb before: the tail was taken for the
    head and the creature faced backwards)."""
    from animacy.retarget.creature import make_creature

    row, _ = quick_rows["creature"]
    vertices, faces = make_creature()
    head = row.chains.of_kind("head")[0]
    base = row.skeleton.rest_positions[head.joints[1]]
    turn = Rotation.from_euler("y", 50, degrees=True).as_matrix()
    rest = row.skeleton.rest_positions.copy()
    rest[head.joints[2:]] = base + (rest[head.joints[2:]] - base) @ turn.T
    turned = detect_chains(Skeleton(row.skeleton.names, row.skeleton.parents, rest), vertices, faces=faces)
    assert turned.of_kind("head")[0].end == head.end
    assert turned.forward @ row.chains.forward > 0.99
    assert [(c.kind, c.joints) for c in turned.chains if c.kind != "head"] == [
        (c.kind, c.joints) for c in row.chains.chains if c.kind != "head"]


def test_elephant_limbs_end_at_mirrored_hands_and_feet(quick_rows):
    """libigl's elephant stands on two legs, arms out; its extracted right arm runs on
    into the ear: each pair's chains end where the other's mirror image ends."""
    row, _ = quick_rows["libigl_elephant.obj"]
    rest, chains = row.skeleton.rest_positions, row.chains
    normal, center = chains.mirror_normal, chains.center
    for left, right in chains.pairs:
        mirrored = rest[left.end] - 2.0 * ((rest[left.end] - center) @ normal) * normal
        length = np.linalg.norm(np.diff(rest[right.joints], axis=0), axis=1).sum()
        assert np.linalg.norm(mirrored - rest[right.end]) < 0.25 * length, (left.kind, left.joints, right.joints)


def test_parrot_wings_are_driven_by_the_wrists(quick_rows):
    row, _ = quick_rows["Parrot.glb"]
    driver = {c: h for h, c in row.pairs}
    for wing in row.chains.of_kind("wing"):
        assert driver[row.skeleton.names[wing.end]] == f"{wing.side}_wrist"
        assert np.sign(row.skeleton.rest_positions[wing.end] @ np.cross([0, 1.0, 0], row.chains.forward)) == (
            1 if wing.side == "left" else -1)


def test_mirror_plane_weighs_the_surface_not_the_vertices(data_dir):
    """libigl's horse has its vertices crowded on its turned head: counted per vertex the
    best plane is 20° off the body's (normal z); weighted by area it is within 5°."""
    mesh = trimesh.load(data_dir / "meshes" / "libigl_horse_quad.obj", process=False)
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    off = lambda normal: np.degrees(np.arccos(abs(normal[2])))  # noqa: E731
    assert off(mirror_plane(vertices, vertex_areas(vertices, faces))[0]) < 5.0
    assert off(mirror_plane(vertices)[0]) > 10.0


def test_vertex_areas_sum_to_the_surface():
    box = trimesh.creation.box((1.0, 2.0, 3.0))
    areas = vertex_areas(box.vertices, box.faces)
    assert areas.shape == (8,) and np.isclose(areas.sum(), box.area)


@pytest.mark.parametrize("ident, body", sorted(RIGNET_BODIES.items()))
def test_rignet_body_types(data_dir, ident, body):
    vertices = np.asarray(trimesh.load(data_dir / "rignet" / f"{ident}_ori.obj", process=False).vertices)
    skeleton, _ = read_rig_txt(data_dir / "rignet" / f"{ident}_ori_rig.txt")
    assert detect_chains(skeleton, vertices).body == body


def test_declared_up_axis(data_dir):
    """CesiumMan turned z-up gives the same chains when the asset says so."""
    rig, _ = read_gltf(data_dir / "rigged" / "CesiumMan.glb")
    turn = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # +y → +z
    sk = rig.skeleton
    turned = Skeleton(sk.names, sk.parents, sk.rest_positions @ turn.T)
    upright = detect_chains(sk, rig.vertices)
    lying = detect_chains(turned, rig.vertices @ turn.T, up=(0, 0, 1))
    assert lying.body == upright.body == "biped"
    assert [(c.kind, c.side, c.joints) for c in lying.chains] == [(c.kind, c.side, c.joints) for c in upright.chains]
    np.testing.assert_allclose(lying.forward, turn @ upright.forward, atol=1e-6)
