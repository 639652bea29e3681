"""The web app's HTTP API (FastAPI TestClient): limits, content sniffing, names, isolation,
and one full run upload → rig → map → transfer → export on a synthetic clip."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from animacy.web.app import Settings, create_app, sniff_mesh, sniff_video

OBJ = b"# a tetrahedron\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"


@pytest.fixture()
def client(tmp_path):
    app = create_app(Settings(max_upload_bytes=64 * 1024, jobs_root=tmp_path, job_ttl=3600))
    with TestClient(app) as c:
        yield c


def new_job(client) -> str:
    r = client.post("/api/jobs")
    assert r.status_code == 200
    return r.json()["id"]


def test_sniffing_uses_content_not_names(data_dir):
    assert sniff_mesh(OBJ, len(OBJ)) == ".obj"
    assert sniff_mesh(b"ply\nformat ascii 1.0\n", 30) == ".ply"
    assert sniff_mesh(b"OFF\n4 4 0\n", 20) == ".off"
    glb = (data_dir / "rigged" / "CesiumMan.glb").read_bytes()
    assert sniff_mesh(glb[:4096], len(glb)) == ".glb"
    binary_stl = b"\0" * 80 + (2).to_bytes(4, "little") + b"\0" * 100
    assert sniff_mesh(binary_stl, len(binary_stl)) == ".stl"
    assert sniff_mesh(b"\x89PNG\r\n\x1a\n" + b"\0" * 100, 108) is None
    assert sniff_mesh(b"hello world, not a mesh", 23) is None
    named_avi = (data_dir / "video" / "openpose_video.avi").read_bytes()[:4096]
    assert sniff_video(named_avi) == ".mp4"  # named .avi, but an MP4 container inside
    assert sniff_video(b"RIFF\x10\0\0\0AVI LIST") == ".avi"
    mp4 = (data_dir / "video" / "mmhuman3d_single_person_demo.mp4").read_bytes()[:4096]
    assert sniff_video(mp4) == ".mp4"
    assert sniff_video(OBJ) is None


def test_upload_limit_is_enforced_while_streaming(client):
    job = new_job(client)
    big = b"v 0 0 0\n" * (80 * 1024 // 8)  # 80 KB > the 64 KB limit

    def chunks():  # no Content-Length: the server must count as it reads
        for k in range(0, len(big), 8192):
            yield big[k:k + 8192]

    r = client.put(f"/api/jobs/{job}/mesh", content=chunks())
    assert r.status_code == 413
    r = client.put(f"/api/jobs/{job}/mesh", content=big)  # with Content-Length
    assert r.status_code == 413
    assert not list(client.app.state.store.get(job).folder.iterdir()), "a rejected upload left a file behind"


def test_wrong_content_is_rejected_whatever_the_name(client):
    job = new_job(client)
    r = client.put(f"/api/jobs/{job}/mesh", content=b"\x89PNG\r\n\x1a\n" + b"\0" * 200,
                   headers={"X-Filename": "character.obj"})
    assert r.status_code == 415
    r = client.put(f"/api/jobs/{job}/video", content=OBJ)
    assert r.status_code == 415
    r = client.put(f"/api/jobs/{job}/video", content=b"\0\0\0\x18ftypmp42" + b"\0" * 100)  # mp4 magic, no video inside
    assert r.status_code == 415
    r = client.put(f"/api/jobs/{job}/mesh", content=b"")
    assert r.status_code == 400


def test_uploaded_names_are_never_paths(client, tmp_path):
    job = new_job(client)
    for name in ("../../evil.obj", "/etc/passwd", "..\\..\\x.obj"):
        r = client.put(f"/api/jobs/{job}/mesh", content=OBJ, headers={"X-Filename": name,
                       "Content-Disposition": f'attachment; filename="{name}"'})
        assert r.status_code == 200
        assert r.json()["stored"] == "mesh.obj"
    folder = client.app.state.store.get(job).folder
    assert sorted(p.name for p in folder.iterdir()) == ["mesh.obj"]
    assert not (tmp_path / "evil.obj").exists()
    # job ids are looked up, never joined into paths
    for bad in ("..", "..%2F..%2Fetc", "x" * 20, job + "%2F..%2F.."):
        assert client.get(f"/api/jobs/{bad}").status_code == 404
    r = client.get(f"/api/jobs/{job}/frames/..%2F..%2Fmesh.jpg")
    assert r.status_code in (404, 422)


def test_jobs_are_isolated_and_expire(tmp_path):
    app = create_app(Settings(jobs_root=tmp_path, job_ttl=3600))
    with TestClient(app) as client:
        a, b = new_job(client), new_job(client)
        assert a != b and len(a) >= 16
        assert client.put(f"/api/jobs/{a}/mesh", content=OBJ).status_code == 200
        store = client.app.state.store
        assert store.get(a).folder != store.get(b).folder
        assert store.get(b).mesh_path is None
        assert client.get(f"/api/jobs/{b}").json()["has_mesh"] is False
        folder = store.get(a).folder
        removed = store.sweep(now=time.monotonic() + 7200)
        assert set(removed) == {a, b}
        assert not folder.exists()
        assert client.get(f"/api/jobs/{a}").status_code == 404


def test_job_count_is_capped_until_idle_jobs_expire(tmp_path):
    app = create_app(Settings(jobs_root=tmp_path, job_ttl=3600, max_jobs=3))
    with TestClient(app) as client:
        for _ in range(3):
            new_job(client)
        refused = client.post("/api/jobs")
        assert refused.status_code == 503 and "3 jobs" in refused.json()["detail"]
        assert len(list(client.app.state.store.root.iterdir())) == 3
        client.app.state.store.sweep(now=time.monotonic() + 7200)
        assert client.post("/api/jobs").status_code == 200


def test_cors_off_by_default(client):
    r = client.post("/api/jobs", headers={"Origin": "http://evil.example"})
    assert "access-control-allow-origin" not in r.headers


def test_bad_skeleton_and_map_are_rejected(client):
    job = new_job(client)
    assert client.post(f"/api/jobs/{job}/example", json={"mesh": "../../etc/passwd"}).status_code == 400
    assert client.post(f"/api/jobs/{job}/example", json={"video": "nope"}).status_code == 400
    assert client.post(f"/api/jobs/{job}/example", content=b"[1, 2]").status_code == 400
    assert client.put(f"/api/jobs/{job}/map", json={"pairs": [["head", "j1"]]}).status_code == 400
    assert client.put(f"/api/jobs/{job}/skeleton", json={"joints": []}).status_code in (400, 409)
    assert client.post(f"/api/jobs/{job}/start").status_code == 400
    assert client.post(f"/api/jobs/{job}/start", json={"lifter": "bogus"}).status_code == 400


def _wait(client, job, done, timeout=300.0):
    """Poll the job status until ``done(status)``; fails on a failed task."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        status = client.get(f"/api/jobs/{job}").json()
        failed = {k: v for k, v in status["tasks"].items() if v["state"] == "failed"}
        assert not failed, failed
        if done(status):
            return status
        time.sleep(0.2)
    raise AssertionError(f"job did not finish: {status}")


@pytest.fixture(scope="module")
def performer_clip(tmp_path_factory) -> Path:
    from animacy.pipeline import demo_video

    path = tmp_path_factory.mktemp("clip") / "upload_me.mp4"
    demo_video(path, seconds=1.0)
    return path


def test_full_run_upload_rig_map_preview_export(client, performer_clip, tmp_path):
    from animacy.io.gltf import read_gltf
    from animacy.io.mesh import save_mesh
    from animacy.retarget.creature import make_creature

    client.app.state.settings.max_upload_bytes = 50 * 1024 * 1024
    vertices, faces = make_creature()
    mesh = tmp_path / "creature.ply"
    save_mesh(mesh, vertices, faces)
    job = new_job(client)
    r = client.put(f"/api/jobs/{job}/video", content=performer_clip.read_bytes())
    assert r.status_code == 200, r.text
    assert r.json()["stored"] == "video.mp4" and r.json()["width"] == 640
    assert client.put(f"/api/jobs/{job}/mesh", content=mesh.read_bytes()).json()["stored"] == "mesh.ply"
    assert client.post(f"/api/jobs/{job}/start").status_code == 200
    assert client.post(f"/api/jobs/{job}/start").status_code == 409  # no double start

    # the event stream reports progress
    with client.stream("GET", f"/api/jobs/{job}/events") as events:
        line = next(l for l in events.iter_lines() if l.startswith("data:"))
        assert "tasks" in json.loads(line[5:])

    status = _wait(client, job, lambda s: s["motion_ready"])
    assert status["tasks"]["video"]["state"] == "done" and status["frames"] == 30
    rig = client.get(f"/api/jobs/{job}/rig").json()
    names = [j["name"] for j in rig["skeleton"]["joints"]]
    assert len(names) >= 10 and rig["skinned"]
    track = client.get(f"/api/jobs/{job}/track").json()
    assert len(track["keypoints2d"]) == 30 and len(track["keypoints2d"][0]) == 19
    assert client.get(f"/api/jobs/{job}/frames/0.jpg").content[:2] == b"\xff\xd8"
    assert client.get(f"/api/jobs/{job}/frames/30.jpg").status_code == 404

    # the proposal: six pairs for this two-armed, four-legged creature's ends, head and chest
    m = client.get(f"/api/jobs/{job}/map").json()
    assert m["pairs"] == m["proposed"] and len(m["pairs"]) == 6
    # keyed, as `animacy animate` is, on the frame closest to the character's rest pose
    from animacy.retarget.transfer import human_inputs, rest_keyframe

    job_state = client.app.state.store.get(job)
    assert m["keyframe"] == rest_keyframe(human_inputs(job_state.human)[0], job_state.rig.skeleton,
                                          job_state.pairs, job_state.chains)
    assert m["transfer"] is None  # the body type's default
    # swap the wrists (one correction = two clicks in the page) and move the key frame
    pairs = [[{"left_wrist": "right_wrist", "right_wrist": "left_wrist"}.get(h, h), c] for h, c in m["pairs"]]
    r = client.put(f"/api/jobs/{job}/map", json={"pairs": pairs, "keyframe": 5})
    assert r.status_code == 200, r.text
    _wait(client, job, lambda s: s["motion_ready"] and s["tasks"]["transfer"]["state"] == "done")
    assert client.get(f"/api/jobs/{job}/map").json()["keyframe"] == 5
    assert client.put(f"/api/jobs/{job}/map", json={"pairs": pairs, "keyframe": 99}).status_code == 400
    assert client.put(f"/api/jobs/{job}/map", json={"pairs": [["nose", names[1]]]}).status_code == 400

    glb = client.get(f"/api/jobs/{job}/export/glb")
    assert glb.status_code == 200 and glb.content[:4] == b"glTF"
    assert "attachment" in glb.headers["content-disposition"]
    out = tmp_path / "down.glb"
    out.write_bytes(glb.content)
    rig_back, clips = read_gltf(out)
    assert rig_back.num_vertices == len(vertices)
    clip = next(iter(clips.values()))
    assert clip.num_frames == 30
    angles = np.linalg.norm(np.diff(clip.rotations, axis=0), axis=-1).max()
    assert angles > 1e-3, "the exported character does not move"
    bvh = client.get(f"/api/jobs/{job}/export/bvh")
    assert bvh.status_code == 200 and bvh.text.startswith("HIERARCHY")
    fbx = client.get(f"/api/jobs/{job}/export/fbx")  # Blender converts (setup.sh installs it)
    assert fbx.status_code == 200 and fbx.content.startswith(b"Kaydara FBX Binary")

    # edit the skeleton: move a leaf, delete another, re-skin
    sk = rig["skeleton"]
    children = {j["parent"] for j in sk["joints"]}
    leaves = [j for j in sk["joints"] if j["name"] not in children and j["parent"] is not None]
    leaves[0]["position"][1] += 0.01
    removed = leaves[1]["name"]
    edited = {"joints": [j for j in sk["joints"] if j["name"] != removed]}
    assert client.put(f"/api/jobs/{job}/skeleton", json=edited).status_code == 200
    assert client.get(f"/api/jobs/{job}").json()["rig_ready"] is False
    cyclic = {"joints": [{"name": "a", "parent": "b", "position": [0, 0, 0]}, {"name": "b", "parent": "a", "position": [0, 1, 0]}]}
    assert client.put(f"/api/jobs/{job}/skeleton", json=cyclic).status_code == 400
    assert client.post(f"/api/jobs/{job}/reskin").status_code == 200
    _wait(client, job, lambda s: s["rig_ready"] and s["motion_ready"])
    rig2 = client.get(f"/api/jobs/{job}/rig").json()
    assert removed not in [j["name"] for j in rig2["skeleton"]["joints"]]
    assert all(c != removed for _, c in client.get(f"/api/jobs/{job}/map").json()["pairs"])


@pytest.mark.slow
def test_built_in_examples_run(client):
    job = new_job(client)
    assert client.post(f"/api/jobs/{job}/example", json={"video": "walk", "mesh": "creature"}).status_code == 200
    assert client.post(f"/api/jobs/{job}/start").status_code == 200
    status = _wait(client, job, lambda s: s["motion_ready"])
    assert status["frames"] == 90
    assert client.get(f"/api/jobs/{job}/export/glb").content[:4] == b"glTF"


def test_concurrent_jobs_keep_their_own_results(client, performer_clip, tmp_path):
    """Two jobs rigging at once (a creature and the same creature twice as big) each get
    the skeleton of their own mesh."""
    from animacy.io.mesh import save_mesh
    from animacy.retarget.creature import make_creature

    client.app.state.settings.max_upload_bytes = 50 * 1024 * 1024
    vertices, faces = make_creature()
    jobs = {}
    for scale in (1.0, 2.0):
        path = tmp_path / f"creature_{scale:g}.obj"
        save_mesh(path, vertices * scale, faces)
        job = new_job(client)
        assert client.put(f"/api/jobs/{job}/mesh", content=path.read_bytes()).status_code == 200
        assert client.put(f"/api/jobs/{job}/video", content=performer_clip.read_bytes()).status_code == 200
        jobs[scale] = job
    for job in jobs.values():
        assert client.post(f"/api/jobs/{job}/start").status_code == 200
    heights = {}
    for scale, job in jobs.items():
        _wait(client, job, lambda s: s["rig_ready"])
        joints = client.get(f"/api/jobs/{job}/rig").json()["skeleton"]["joints"]
        heights[scale] = np.ptp([j["position"][1] for j in joints])
    assert heights[2.0] == pytest.approx(2 * heights[1.0], rel=0.05)
    assert client.get(f"/api/jobs/{jobs[1.0]}/character.glb").content != client.get(f"/api/jobs/{jobs[2.0]}/character.glb").content


def test_failed_task_names_the_file_not_the_server_folder(client, performer_clip):
    client.app.state.settings.max_upload_bytes = 50 * 1024 * 1024
    job = new_job(client)
    flat = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"  # one triangle: no volume to rig
    assert client.put(f"/api/jobs/{job}/mesh", content=flat).status_code == 200
    assert client.put(f"/api/jobs/{job}/video", content=performer_clip.read_bytes()).status_code == 200
    assert client.post(f"/api/jobs/{job}/start").status_code == 200
    end = time.monotonic() + 300
    failed = {}
    while not failed and time.monotonic() < end:
        tasks = client.get(f"/api/jobs/{job}").json()["tasks"]
        failed = {k: v for k, v in tasks.items() if v["state"] == "failed"}
        time.sleep(0.2)
    assert failed, "rigging a single triangle should fail"
    message = next(iter(failed.values()))["message"]
    assert "flat" in message
    assert str(client.app.state.store.root) not in message and "/" not in message.split(":")[0]


def _live_pose(ws, frame_id: int, jpeg: bytes, replies: list) -> dict:
    """Send one frame to the live websocket and read messages up to its pose (or drop);
    other messages go to ``replies``."""
    ws.send_bytes(frame_id.to_bytes(4, "little") + jpeg)
    while True:
        msg = ws.receive_json()
        if msg["type"] in ("pose", "dropped") and msg["id"] == frame_id:
            return msg
        replies.append(msg)


def test_live_vmc_switch_streams_every_tracked_frame(client, performer_clip):
    """The live websocket's ``{"type": "vmc"}`` command: each tracked frame reaches a loopback
    VMC receiver as one bundle of 19 Unity bones (before the page gets its pose); a remote
    or unreachable receiver is refused with one line and tracking goes on; null stops it."""
    import cv2

    from conftest import closed_udp_port

    from animacy.io.video import read_frames
    from animacy.io.vmc import SENT_BONES, VmcReceiver

    client.app.state.settings.max_upload_bytes = 50 * 1024 * 1024
    job = new_job(client)
    assert client.put(f"/api/jobs/{job}/video", content=performer_clip.read_bytes()).status_code == 200
    assert client.post(f"/api/jobs/{job}/example", json={"mesh": "creature"}).status_code == 200
    assert client.post(f"/api/jobs/{job}/start").status_code == 200
    _wait(client, job, lambda s: s["rig_ready"])
    jpegs = [cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))[1].tobytes() for _, rgb in read_frames(performer_clip)]

    replies: list[dict] = []
    with client.websocket_connect(f"/api/live?job={job}") as ws:
        assert ws.receive_json()["type"] == "ready"
        for bad, problem in (("203.0.113.5:39539", "not a loopback address"),
                             (f"127.0.0.1:{closed_udp_port()}", "nothing is listening"), (39539, "expected HOST:PORT")):
            ws.send_json({"type": "vmc", "address": bad})
            reply = ws.receive_json()
            assert reply["type"] == "vmc" and reply["address"] is None and problem in reply["error"], reply
            assert "\n" not in reply["error"]
        with VmcReceiver() as receiver:
            ws.send_json({"type": "vmc", "address": receiver.address})
            assert ws.receive_json() == {"type": "vmc", "address": receiver.address}
            poses = [_live_pose(ws, k, jpegs[k], replies) for k in range(12)]
            ws.send_json({"type": "vmc", "address": None})
            assert ws.receive_json() == {"type": "vmc", "address": None}
            poses += [_live_pose(ws, k, jpegs[k], replies) for k in range(12, 15)]  # tracked, not streamed
    assert not replies, replies
    assert [p["type"] for p in poses] == ["pose"] * 15
    frames = receiver.frames[1:]  # after the sender's reachability probe
    assert not receiver.errors and len(frames) == 12
    assert [bool(f.bones) for f in frames] == [p["detected"] for p in poses[:12]]
    posed = [f for f in frames if f.bones]
    assert len(posed) >= 10 and all(set(f.bones) == set(SENT_BONES) for f in posed)
    assert [f.time for f in frames] == sorted(f.time for f in frames)

