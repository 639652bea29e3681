"""Tracking real video files: rotation metadata, timestamps, gaps, CLI."""
from __future__ import annotations

import json

import numpy as np
import pytest

from animacy.capture.tracking import read_image, track_video
from animacy.cli import main
from animacy.io.video import probe, read_frames


def _write(path, frames, fps=30.0, rotation=None):
    import av

    with av.open(str(path), "w") as c:
        s = c.add_stream("libx264", rate=int(fps))
        h, w = frames[0].shape[:2]
        s.width, s.height, s.pix_fmt = w, h, "yuv420p"
        if rotation is not None:
            s.set_display_rotation(rotation)
        for f in frames:
            for p in s.encode(av.VideoFrame.from_ndarray(f, format="rgb24")):
                c.mux(p)
        for p in s.encode():
            c.mux(p)


def test_display_rotation_is_applied(tmp_path):
    img = np.zeros((32, 64, 3), np.uint8)
    img[:, :16] = 255  # white strip on the left
    path = tmp_path / "rot.mp4"
    _write(path, [img] * 3, rotation=-90)  # a phone held upright: shown turned clockwise
    info = probe(path)
    assert (info.width, info.height, info.rotation) == (32, 64, 90)
    _, frame = next(read_frames(path))
    assert frame.shape == (64, 32, 3)
    assert frame[:8].mean() > 200 and frame[-8:].mean() < 60  # the left strip is now on top


@pytest.fixture(scope="module")
def gap_video(tmp_path_factory, data_dir):
    """A person for 6 frames, 3 frames of noise (0.1 s), the person for 6 more."""
    rgb = read_image(data_dir / "images" / "COCO_val2014_000000000474.jpg")[:500, :332]
    noise = np.random.default_rng(0).integers(0, 255, rgb.shape, dtype=np.uint8)
    path = tmp_path_factory.mktemp("gap") / "gap.mp4"
    _write(path, [rgb] * 6 + [noise] * 3 + [rgb] * 6)
    return path


def test_track_video_interpolates_short_gap(gap_video):
    track = track_video(gap_video)
    assert track.num_frames == 15 and (track.width, track.height) == (332, 500)
    assert np.allclose(np.diff(track.times), 1 / 30, atol=1e-3)
    assert track.detected[:6].all() and track.detected[9:].all() and not track.detected[6:9].any()
    assert track.interpolated[6:9].all() and track.interpolated.sum() == 3
    assert np.isfinite(track.keypoints2d[6:9]).all()
    assert track.meta["warnings"] == []


def test_cli_track_writes_json(gap_video, tmp_path):
    out = tmp_path / "track.json"
    assert main(["track", str(gap_video), "-o", str(out), "--2d-only"]) == 0
    data = json.loads(out.read_text())
    assert len(data["frames"]) == 15 and data["joints"][0] == "pelvis"
    assert data["frames"][7]["interpolated"] and not data["frames"][7]["detected"]
    assert len(data["frames"][0]["keypoints2d"]) == 19


def test_cli_track_bad_input(tmp_path):
    assert main(["track", str(tmp_path / "missing.mp4"), "-o", str(tmp_path / "o.json")]) == 2
    assert main(["track", "-o", str(tmp_path / "o.json")]) == 2  # neither file nor camera
    assert main(["track", str(tmp_path / "x.mp4"), "-o", str(tmp_path / "o.txt")]) == 2
    assert main(["track", "--camera", "0", "--person", "12", "-o", str(tmp_path / "o.json")]) == 2
    assert not (tmp_path / "o.json").exists()
