"""The built-in demo, end to end: every output exists, is valid and agrees with the others."""
import numpy as np
import pytest

from animacy.io.bvh import read_bvh
from animacy.io.gltf import read_gltf
from animacy.io.gltf_validate import validate_gltf
from animacy.io.video import probe
from animacy.pipeline import demo
from animacy.retarget.mapping import read_map
from animacy.retarget.transfer import typical_keyframe


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("demo")
    log, results = demo(folder, seconds=2.0)
    return folder, log, results


def test_demo_writes_every_output(demo_run):
    folder, log, _ = demo_run
    names = {p.name for p in folder.iterdir()}
    assert {"performer.mp4", "creature.obj", "creature.glb", "creature.bvh", "preview.mp4", "map.json"} <= names
    assert not [n for n in names if ".partial" in n]
    stages = [row[0] for row in log.rows]
    for stage in ("track", "lift", "skeleton", "skin", "map", "transfer", "write", "preview"):
        assert stage in stages


def test_demo_glb_is_valid_and_animated(demo_run):
    folder, _, results = demo_run
    report = validate_gltf(folder / "creature.glb")
    assert report["errors"] == 0, report
    rig, clips = read_gltf(folder / "creature.glb")
    assert len(clips) == 1
    clip = next(iter(clips.values()))
    performer = probe(folder / "performer.mp4")
    assert clip.num_frames == results["motion"].num_frames == round(2.0 * performer.fps)
    assert clip.fps == pytest.approx(performer.fps)
    world = clip.world_positions()
    assert np.all(np.isfinite(world))
    bones = rig.skeleton.bones()
    lengths = np.linalg.norm(world[:, bones[:, 1]] - world[:, bones[:, 0]], axis=-1)
    np.testing.assert_allclose(lengths, lengths[:1].repeat(len(lengths), 0), atol=1e-5 * np.ptp(rig.vertices, axis=0).max())
    moved = np.linalg.norm(world - world[:1], axis=-1).max()
    assert moved > 0.05 * np.ptp(rig.vertices, axis=0).max(), "the creature does not move"


def test_demo_bvh_and_map_agree_with_the_glb(demo_run):
    folder, _, results = demo_run
    bvh = read_bvh(folder / "creature.bvh")
    motion = results["motion"]
    assert bvh.num_frames == motion.num_frames
    named = [bvh.skeleton.index(n) for n in motion.skeleton.names]
    np.testing.assert_allclose(bvh.world_positions()[:, named], motion.world_positions(), atol=1e-5)
    pairs, keyframe = read_map(folder / "map.json", motion.skeleton)
    # No map given: the key frame is the lifted performer's most typical pose.
    assert 2 <= len(pairs) < 7 and keyframe == results["keyframe"] == typical_keyframe(results["human"].world_positions())


def test_demo_preview_has_one_frame_per_video_frame(demo_run):
    folder, _, results = demo_run
    preview = probe(folder / "preview.mp4")
    assert preview.frames == results["motion"].num_frames
    assert preview.width > probe(folder / "performer.mp4").width  # video and character side by side
