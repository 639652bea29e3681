"""VMC protocol streaming (animacy.io.vmc, animacy.stream.live): messages, frames, loopback, bad addresses."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from animacy import human, rotations
from animacy.capture.rotations_from_joints import human_skeleton
from animacy.cli import main
from animacy.errors import InputError
from animacy.io.vmc import (BONE_ADDRESS, SENT_BONES, UNITY_BONES, VmcReceiver, VmcSender, decode_frame, encode_frame,
                            parse_address, pose_from_frame)

from conftest import closed_udp_port, load_bench

SKELETON = human_skeleton(np.array([0.52, 0.21, 0.36, 0.25, 0.29, 0.25, 0.43, 0.42, 0.19]))


def random_pose(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    local = Rotation.from_rotvec(rng.normal(scale=0.6, size=(SKELETON.num_joints, 3))).as_quat()
    return rotations.normalize(local), SKELETON.rest_positions[0] + rng.normal(scale=0.2, size=3)


def test_a_frame_is_one_bundle_of_the_spec_messages():
    local, root = random_pose()
    frame = decode_frame(encode_frame(SKELETON, local, root, 1.25))
    assert frame.messages == 2 + len(SENT_BONES) + 1  # root, 19 bones, OK, T
    assert set(frame.bones) == set(SENT_BONES) == set(UNITY_BONES.values())
    assert frame.ok == 1 and frame.time == pytest.approx(1.25)
    assert np.allclose(frame.root[0], 0.0) and np.allclose(frame.root[1], [0, 0, 0, 1])
    hips = frame.bones["Hips"][0]
    assert np.allclose(hips, root * [-1, 1, 1], atol=1e-6)  # Unity's x is the mirror of animacy's
    empty = decode_frame(encode_frame(None, None, None, 2.0))  # nobody in view: OK and T only
    assert empty.bones == {} and empty.root is None and empty.ok == 1 and empty.messages == 2


def test_received_rotations_rebuild_the_pose():
    for seed in range(5):
        local, root = random_pose(seed)
        back, back_root = pose_from_frame(decode_frame(encode_frame(SKELETON, local, root, 0.0)), SKELETON)
        want, want_pos = SKELETON.forward_kinematics(local, root)
        got, got_pos = SKELETON.forward_kinematics(back, back_root)
        assert np.degrees(rotations.angle(rotations.multiply(rotations.inverse(want), got))).max() < 1e-3
        assert np.abs(got_pos - want_pos).max() < 1e-5


def test_unity_rotations_move_the_mirrored_bones_the_same_way():
    """A left upper arm lowered from the T-pose (rotation about animacy's z) must point down
    in Unity too, from Unity's rest direction for that bone (−x: the avatar's left)."""
    local = rotations.identity((SKELETON.num_joints,))
    arm = human.JOINTS.index("left_shoulder")
    local[arm] = Rotation.from_euler("z", -90, degrees=True).as_quat()
    frame = decode_frame(encode_frame(SKELETON, local, SKELETON.rest_positions[0], 0.0))
    unity_rotation = frame.bones["LeftUpperArm"][1]
    assert np.allclose(Rotation.from_quat(unity_rotation).apply([-1.0, 0, 0]), [0, -1, 0], atol=1e-6)
    assert np.allclose(Rotation.from_quat(local[arm]).apply([1.0, 0, 0]), [0, -1, 0], atol=1e-6)


def test_addresses():
    assert parse_address("127.0.0.1:39539") == ("127.0.0.1", 39539)
    assert parse_address("localhost") == ("127.0.0.1", 39539)
    assert parse_address(":40000") == ("127.0.0.1", 40000)
    with pytest.raises(InputError, match="not a loopback address.*--vmc-allow-remote"):
        parse_address("192.0.2.7:39539")
    assert parse_address("192.0.2.7:39539", allow_remote=True) == ("192.0.2.7", 39539)
    for bad, problem in (("127.0.0.1:0", "out of range"), ("127.0.0.1:70000", "out of range"),
                         ("127.0.0.1:port", "not a number"), ("no-such-host.invalid:1", "cannot resolve")):
        with pytest.raises(InputError, match=problem):
            parse_address(bad)


def test_sender_to_a_loopback_receiver():
    with VmcReceiver() as receiver:
        with VmcSender(receiver.address) as sender:
            for seed in range(4):
                sender.send(SKELETON, *random_pose(seed))
            sender.send(None, None, None)
    assert not receiver.errors
    frames = receiver.frames
    assert len(frames) == 1 + 4 + 1  # the reachability probe, four poses, one empty frame
    assert [len(f.bones) for f in frames] == [0, 19, 19, 19, 19, 0]
    times = [f.time for f in frames]
    assert times == sorted(times)
    back, _ = pose_from_frame(frames[3], SKELETON)
    want = random_pose(2)[0]
    assert np.degrees(rotations.angle(rotations.multiply(rotations.inverse(want), back))).max() < 1e-3


def test_unreachable_port_is_an_error():
    with pytest.raises(InputError, match="nothing is listening"):
        VmcSender(f"127.0.0.1:{closed_udp_port()}")


def test_malformed_datagrams_are_reported():
    with pytest.raises(ValueError, match="not an OSC datagram"):
        decode_frame(b"\x00garbage")
    from pythonosc.osc_message_builder import OscMessageBuilder

    wrong = OscMessageBuilder(BONE_ADDRESS)
    wrong.add_arg("Hips")
    wrong.add_arg(1)
    with pytest.raises(ValueError, match="expected a name and 7 floats"):
        decode_frame(wrong.build().dgram)


@pytest.mark.parametrize("address, problem", [
    ("203.0.113.5:39539", "not a loopback address"),
    ("127.0.0.1:99999", "out of range"),
    (None, "nothing is listening"),
])
def test_cli_bad_receiver_is_one_line_exit_2(tmp_path, capsys, address, problem):
    video = tmp_path / "clip.mp4"
    video.write_bytes(b"not read: the address is checked first")
    code = main(["stream", str(video), "--vmc", address or f"127.0.0.1:{closed_udp_port()}"])
    err = capsys.readouterr().err
    assert code == 2 and problem in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_track_streams_from_the_camera_only(tmp_path, capsys):
    code = main(["track", str(tmp_path / "clip.mp4"), "--vmc", "127.0.0.1:39539"])
    assert code == 2 and "animacy stream" in capsys.readouterr().err
    code = main(["track", str(tmp_path / "clip.mp4")])
    assert code == 2 and "give the output file" in capsys.readouterr().err


def test_track_camera_streams_every_tracked_frame(monkeypatch, capsys, data_dir):
    from animacy.capture import tracking
    from animacy.io.video import read_frames

    clip = data_dir / "video" / "mmhuman3d_single_person_demo.mp4"
    monkeypatch.setattr(tracking, "camera_frames", lambda index, max_frames=None: itertools.islice(read_frames(clip), max_frames))
    with VmcReceiver() as receiver:
        code = main(["track", "--camera", "0", "--frames", "12", "--vmc", receiver.address])
    out = capsys.readouterr().err
    assert code == 0, out
    frames = receiver.frames[1:]  # after the reachability probe
    assert len(frames) == 12 and "sent 12 VMC frames" in out
    posed = [f for f in frames if f.bones]
    assert len(posed) >= 10 and all(set(f.bones) == set(SENT_BONES) for f in posed)


def test_bench_quick_streams_every_frame():
    result = load_bench("vmc").main(["--quick"])
    assert result["frames_tracked"] == result["frames_received"] == result["frames_with_person"] == 30
    assert result["well_formed"] and result["receive_errors"] == 0
    assert result["bones_per_frame_min"] == 19
    assert result["max_angle_error_deg"] <= 0.5
