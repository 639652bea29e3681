"""Tracking-schema JSON: streamed writing gives exactly the dictionary's JSON and reads back."""
import json

import numpy as np
import pytest

from animacy import human
from animacy.io.posetrack_json import posetrack_to_dict, read_posetrack, write_posetrack, write_posetrack_sections
from animacy.posetrack import PoseTrack

from conftest import assert_refused


def sample_track() -> PoseTrack:
    rng = np.random.default_rng(0)
    frames, joints = 5, len(human.JOINTS)
    kp = np.concatenate([rng.random((frames, joints, 2)) * 640, rng.random((frames, joints, 1))], axis=-1)
    detected = np.array([True, True, False, True, True])
    kp[~detected] = np.nan
    j3 = rng.normal(size=(frames, joints, 3))
    j3[2] = np.nan
    return PoseTrack(fps=30.0, width=640, height=480, joints=human.JOINTS, times=np.arange(frames) / 30.0,
                     detected=detected, keypoints2d=kp, joints3d=j3,
                     meta={"camera": {"fx": 500.0}, "frame_extras": [{"occluded": [i % 2 == 0] * joints} for i in range(frames)]})


def test_streamed_file_equals_the_dictionary_json(tmp_path):
    track = sample_track()
    path = tmp_path / "t.json"
    write_posetrack(track, path)
    assert path.read_text() == json.dumps(posetrack_to_dict(track), separators=(",", ":"))


def test_round_trip_keeps_values_flags_and_extras(tmp_path):
    track = sample_track()
    path = tmp_path / "t.json"
    write_posetrack(track, path)
    back = read_posetrack(path)
    np.testing.assert_array_equal(back.detected, track.detected)
    np.testing.assert_allclose(back.keypoints2d, np.round(track.keypoints2d, 3), equal_nan=True)
    np.testing.assert_allclose(back.joints3d, np.round(track.joints3d, 5), equal_nan=True)
    assert back.meta["camera"] == {"fx": 500.0}
    assert back.meta["frame_extras"][1]["occluded"][0] is False


@pytest.mark.parametrize("text,problem", [
    ("", "not valid JSON"),
    ("[1, 2]", "top level is not an object"),
    ('{"fps": 30, "width": 640, "height": 480, "joints": ["a"]}', "missing or bad field"),
])
def test_bad_tracking_files(tmp_path, text, problem):
    path = tmp_path / "bad.json"
    path.write_text(text)
    assert_refused(read_posetrack, path, problem)


def test_sections_write_the_same_file_as_the_whole_track(tmp_path):
    track = sample_track()  # with per-frame extras, which each section carries for its frames
    whole, parts = tmp_path / "whole.json", tmp_path / "parts.json"
    write_posetrack(track, whole)
    sections = [track.section(0, 2), track.section(2, 3), track.section(3, 5)]
    write_posetrack_sections(sections, parts, meta=lambda: dict(track.meta))
    assert parts.read_text() == whole.read_text()
    assert PoseTrack.concatenate(sections).meta["frame_extras"] == track.meta["frame_extras"]


def test_a_failing_stream_leaves_no_file_and_keeps_the_previous_one(tmp_path):
    track = sample_track()
    path = tmp_path / "t.json"
    path.write_text("previous")

    def sections():
        yield track.section(0, 2)
        raise RuntimeError("decoder died")

    with pytest.raises(RuntimeError):
        write_posetrack_sections(sections(), path)
    assert path.read_text() == "previous"
    assert list(tmp_path.iterdir()) == [path]
