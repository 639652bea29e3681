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


def _image_extent(camera, vertices):
    """Pixel bounding box ``(x0, y0, x1, y1)`` of ``vertices`` seen by ``camera``."""
    pixels = camera.project(vertices)
    return (*pixels.min(axis=0), *pixels.max(axis=0))


def test_preview_framing_fills_the_panel_with_a_thin_character():
    """An 80:1 rod lying across the view: every vertex inside the 5 % margin (10 pixels of
    200 across, 5 of 100 down), and the rod reaching that margin."""
    import trimesh

    from animacy.pipeline import follow_cameras

    rod = trimesh.creation.cylinder(radius=0.0125, height=2.0, sections=12)
    rod.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1]))  # along X
    camera = follow_cameras(rod.vertices[None], 200, 100)[0]
    x0, y0, x1, y1 = _image_extent(camera, rod.vertices)
    assert x0 >= 10 - 1e-6 and y0 >= 5 - 1e-6 and x1 <= 190 + 1e-6 and y1 <= 95 + 1e-6
    assert min(x0, 200 - x1) < 10.5 or min(y0, 100 - y1) < 5.5  # touches the margin somewhere


def test_preview_camera_follows_without_lag_and_zooms_slowly():
    """A box sliding at constant speed is followed with no lag (its centre stays at the
    image centre); when it shrinks to half its size for 20 frames the camera comes in
    gradually, and never so close that the box leaves the frame."""
    from animacy.pipeline import follow_cameras

    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-1.0, 1.0) for z in (-0.2, 0.2)])
    frames = np.stack([corners + [0.1 * f, 0, 0] for f in range(60)])
    frames[20:40] = (frames[20:40] - frames[20:40].mean(axis=1, keepdims=True)) / 2 + frames[20:40].mean(axis=1, keepdims=True)
    cameras = follow_cameras(frames, 100, 100, zoom_window=11)
    for f in (25, 35):  # away from the clip's ends, where the smoothing holds the ends still
        centre = frames[f].min(axis=0) / 2 + frames[f].max(axis=0) / 2
        np.testing.assert_allclose(cameras[f].project(centre[None])[0], [50, 50], atol=1e-6)
    distances = np.array([np.linalg.norm(c.position - [0.1 * f, 0, 0]) for f, c in enumerate(cameras)])
    assert distances[30] < distances[10]  # nearer for the narrow frame...
    assert np.abs(np.diff(distances)).max() < 0.25 * (distances[10] - distances[30])  # ...but not in one jump
    for f, camera in enumerate(cameras):
        x0, y0, x1, y1 = _image_extent(camera, frames[f])
        assert min(x0, y0) >= 5 - 1e-6 and max(x1, y1) <= 95 + 1e-6
