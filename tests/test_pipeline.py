"""The built-in demo, end to end: every output exists, is valid and agrees with the others."""
import numpy as np
import pytest

from animacy.io.bvh import read_bvh
from animacy.io.gltf import read_gltf
from animacy.io.gltf_validate import validate_gltf
from animacy.io.video import probe
from animacy.pipeline import demo
from animacy.retarget.mapping import read_map
from animacy.retarget.transfer import human_inputs, rest_keyframe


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
    # No map given: the key frame is the lifted performer's frame closest to the character's rest pose.
    closest = rest_keyframe(human_inputs(results["human"])[0], motion.skeleton, pairs, results["chains"])
    assert 2 <= len(pairs) < 7 and keyframe == results["keyframe"] == closest


def test_demo_preview_has_one_frame_per_video_frame(demo_run):
    folder, _, results = demo_run
    preview = probe(folder / "preview.mp4")
    assert preview.frames == results["motion"].num_frames
    assert preview.width > probe(folder / "performer.mp4").width  # video and character side by side


def test_demo_preview_frames_show_their_own_video_frame(demo_run):
    # Decoding, rendering and encoding overlap in threads: each preview frame must still
    # hold its own input frame (with the skeleton) on the left, in order.
    from animacy.io.video import read_frames
    from animacy.pipeline import input_panels

    folder, _, results = demo_run
    panels = list(input_panels(folder / "performer.mp4", results["track"]))
    preview = [rgb for _, rgb in read_frames(folder / "preview.mp4")]
    assert len(preview) == len(panels) == results["motion"].num_frames
    width = panels[0].shape[1]

    def error(f, g):  # mean absolute difference of preview f's left part and panel g
        return np.abs(preview[f][:, :width].astype(float) - panels[g]).mean()

    own = np.array([error(f, f) for f in range(len(panels))])
    shifted = np.array([error(f, f - 3) for f in range(3, len(panels))])
    assert own.max() < 3.0  # H.264 at crf 23 only
    assert np.all(own[3:] < shifted)  # not a neighbouring frame
    # The character panel changes from frame to frame (the animation plays).
    right = np.array([rgb[:, width:].astype(float) for rgb in preview[::10]])
    assert np.all(np.abs(np.diff(right, axis=0)).mean(axis=(1, 2, 3)) > 1.0)
