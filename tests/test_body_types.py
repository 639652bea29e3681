"""Body types and limb pairs on real characters (bench/body_types.py --quick) and the
RigNet set; multiped maps; a declared up axis."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from animacy.io.gltf import read_gltf
from animacy.io.rignet import read_rig_txt
from animacy.retarget.chains import detect_chains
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


@pytest.mark.parametrize("name", ["Horse.glb", "spider.obj", "CesiumMan.glb", "creature"])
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
