"""The web server under load and attack on loopback (issue 10, part 5).

    .venv/bin/python bench/load.py [--clients 20] [--timeout 600]

Starts ``animacy serve`` (a real process, 127.0.0.1, a free port, 1 MB upload limit),
then ``--clients`` threads at once each: create a job, upload a performer clip and a
capsule mesh of its own vertex count, start tracking and rigging, poll until both
finish, and fetch the rig, the track and the rest-pose glTF, checking they are its own
(no cross-job leakage: the glTF's vertex count is the uploaded mesh's, the rig's height
its capsule's). Each client also attacks: a body over the limit, a huge declared
length, wrong content under a mesh or video upload, a browser file name with ``../``,
job ids with path traversal, a frame index outside the video. All of these must be
refused with a 4xx and leave no file outside the job folders. A sampler records the
server's RSS (psutil). Prints a table; exit code 1 on any failed check.
"""
from __future__ import annotations

import argparse
import http.client
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Client:
    """A tiny HTTP client on one keep-alive connection (stdlib only)."""

    def __init__(self, port: int, timeout: float = 60.0):
        self.port, self.timeout = port, timeout
        self.conn = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)

    def request(self, method: str, path: str, body: bytes | None = None, headers: dict | None = None):
        for attempt in range(2):
            try:
                self.conn.request(method, path, body=body, headers=headers or {})
                response = self.conn.getresponse()
                return response.status, response.read()
            except (ConnectionError, http.client.HTTPException):
                # The server may close a connection after refusing a body; reconnect once.
                self.conn.close()
                self.conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=self.timeout)
                if attempt:
                    raise
        raise AssertionError("unreachable")

    def json(self, method: str, path: str, body=None) -> tuple[int, dict]:
        data = None if body is None else json.dumps(body).encode()
        status, raw = self.request(method, path, data, {"Content-Type": "application/json"} if data else None)
        try:
            return status, json.loads(raw or b"null")
        except json.JSONDecodeError:
            return status, {"raw": raw[:200].decode("latin-1")}


def capsule_obj(k: int) -> tuple[bytes, int, float]:
    """A capsule standing on y with a vertex count and height unique to client ``k``."""
    import trimesh

    height = 0.8 + 0.04 * k
    capsule = trimesh.creation.capsule(height=height, radius=0.1, count=[12 + k, 8])
    capsule.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    capsule.apply_translation([0.0, -capsule.vertices[:, 1].min(), 0.0])  # stand on y = 0
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in capsule.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in capsule.faces]
    return ("\n".join(lines) + "\n").encode(), len(capsule.vertices), height + 0.2


def glb_vertex_count(data: bytes) -> int:
    """POSITION count of the first primitive of a GLB."""
    length = int.from_bytes(data[12:16], "little")
    doc = json.loads(data[20:20 + length])
    accessor = doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    return int(doc["accessors"][accessor]["count"])


def run_client(k: int, port: int, clip: bytes, limit: int, deadline: float, report: dict) -> None:
    failures, refusals, timings = [], {}, {}
    client = Client(port)
    mesh, vertex_count, capsule_height = capsule_obj(k)

    def expect(name: str, status: int, allowed) -> None:
        refusals[name] = status
        if status not in allowed:
            failures.append(f"{name}: HTTP {status}, expected {sorted(allowed)}")

    try:
        start = time.monotonic()
        status, job = client.json("POST", "/api/jobs")
        assert status == 200, status
        jid = job["id"]
        # ---- attacks first (the job has nothing in it yet)
        expect("oversize body", client.request("PUT", f"/api/jobs/{jid}/video", b"\0" * (limit + 4096),
                                               {"Content-Type": "video/mp4"})[0], {413})
        expect("declared length over the limit", client.request(
            "PUT", f"/api/jobs/{jid}/mesh", b"v 0 0 0\n", {"Content-Length": str(10 * limit)})[0], {413})
        client.conn.close()  # the body above was shorter than declared: start a fresh connection
        client = Client(port)
        expect("text as mesh", client.request("PUT", f"/api/jobs/{jid}/mesh", b"hello, not a mesh\n" * 10,
                                             {"Content-Type": "model/obj"})[0], {415})
        expect("mesh as video", client.request("PUT", f"/api/jobs/{jid}/video", mesh, {"Content-Type": "video/mp4"})[0], {415})
        expect("json content type on video", client.request("PUT", f"/api/jobs/{jid}/video", b'{"a": 1}',
                                                           {"Content-Type": "application/json"})[0], {415})
        expect("empty upload", client.request("PUT", f"/api/jobs/{jid}/mesh", b"")[0], {400})
        for name, path in [("job id ../", "/api/jobs/..%2F..%2Fetc%2Fpasswd"), ("job id ..", "/api/jobs/../../etc/passwd"),
                           ("frame ../", f"/api/jobs/{jid}/frames/..%2F..%2Fvideo.jpg"),
                           ("frame out of range", f"/api/jobs/{jid}/frames/99999.jpg"),
                           ("unknown job", "/api/jobs/AAAAAAAAAAAAAAAAAAAAAA"),
                           ("export format ../", f"/api/jobs/{jid}/export/..%2F..%2Fetc")]:
            expect(name, client.request("GET", path)[0], {400, 404, 405, 422})
        # ---- the real work; the browser's file name is a path: it must not be used
        status, body = client.request("PUT", f"/api/jobs/{jid}/mesh", mesh,
                                      {"Content-Disposition": f'attachment; filename="../../../evil_{k}.obj"',
                                       "X-File-Name": f"../../evil_{k}.obj"})
        expect("mesh upload (../ file name)", status, {200})
        status, _ = client.request("PUT", f"/api/jobs/{jid}/video", clip, {"Content-Type": "video/mp4"})
        expect("video upload", status, {200})
        status, _ = client.json("POST", f"/api/jobs/{jid}/start")
        expect("start", status, {200})
        summary = {}
        while time.monotonic() < deadline:
            status, summary = client.json("GET", f"/api/jobs/{jid}")
            states = {name: t["state"] for name, t in summary.get("tasks", {}).items()}
            if states and all(s != "running" for s in states.values()) and {"video", "character"} <= set(states):
                break
            time.sleep(0.5)
        else:
            failures.append("timed out waiting for tracking and rigging")
        timings["work"] = time.monotonic() - start
        tasks = summary.get("tasks", {})
        for name in ("video", "character"):
            if tasks.get(name, {}).get("state") != "done":
                failures.append(f"task {name}: {tasks.get(name)}")
        if summary.get("rig_ready"):
            status, glb = client.request("GET", f"/api/jobs/{jid}/character.glb")
            if status != 200 or glb_vertex_count(glb) != vertex_count:
                failures.append(f"character.glb: HTTP {status}, not this client's mesh ({vertex_count} vertices)")
            status, rig = client.json("GET", f"/api/jobs/{jid}/rig")
            top = max(j["position"][1] for j in rig["skeleton"]["joints"])
            if not 0.5 * capsule_height < top <= capsule_height + 1e-6:
                failures.append(f"rig: top joint at {top:.3f} m, outside this client's {capsule_height:.2f} m capsule")
        status, track = client.json("GET", f"/api/jobs/{jid}/track")
        if status != 200 or track.get("frames") != 10 or (track.get("width"), track.get("height")) != (320, 240):
            failures.append(f"track: HTTP {status}, frames {track.get('frames')}")
    except Exception as err:  # a crashed or hung server shows up here
        failures.append(f"client error: {type(err).__name__}: {err}")
    report[k] = {"failures": failures, "refusals": refusals, "timings": timings}


def bad_job(port: int, corpus_dir: Path, deadline: float, mesh_kind: str = "mesh with NaN vertices",
            video_kind: str = "video with no person (noise)", failing=("video", "character")) -> list[str]:
    """A job whose uploads pass the content sniffing but cannot be used (by default NaN
    vertices and a video with nobody in it): the ``failing`` tasks must end "failed" with
    a one-line reason."""
    from bad_inputs.corpus import MAKERS

    client = Client(port)
    _, job = client.json("POST", "/api/jobs")
    jid = job["id"]
    problems = []
    for kind, what in ((mesh_kind, "mesh"), (video_kind, "video")):
        status, _ = client.request("PUT", f"/api/jobs/{jid}/{what}", MAKERS[kind](corpus_dir).read_bytes())
        if status != 200:
            problems.append(f"bad job: {what} upload HTTP {status}")
    client.json("POST", f"/api/jobs/{jid}/start")
    while time.monotonic() < deadline:
        _, summary = client.json("GET", f"/api/jobs/{jid}")
        tasks = summary.get("tasks", {})
        if {"video", "character"} <= set(tasks) and all(t["state"] != "running" for t in tasks.values()):
            break
        time.sleep(0.5)
    for name in failing:
        task = tasks.get(name, {})
        message = task.get("message", "")
        if task.get("state") != "failed" or "\n" in message or "internal error" in message:
            problems.append(f"bad job: task {name} ended {task}")
        print(f"unusable uploads: task {name} {task.get('state')}: {message}")
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=20)
    parser.add_argument("--timeout", type=float, default=600.0, help="Bound on the whole run (seconds).")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--flood", type=int, default=1000, help="Empty jobs created in a burst after the clients.")
    args = parser.parse_args()
    import psutil

    from bad_inputs.corpus import MAKERS

    work = Path(tempfile.mkdtemp(prefix="animacy-load-"))
    clip = MAKERS["variable frame rate"](work).read_bytes()  # one performer, 10 frames, 320x240
    port, limit = free_port(), 1024 * 1024
    jobs_root = work / "jobs"
    jobs_root.mkdir()
    env = dict(os.environ, TMPDIR=str(jobs_root))
    server = subprocess.Popen([sys.executable, "-m", "animacy.cli", "serve", "--port", str(port), "--max-upload-mb", "1",
                               "--workers", str(args.workers)], cwd=work, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    rss, stop = [], threading.Event()
    try:
        for _ in range(300):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                time.sleep(0.1)
        proc = psutil.Process(server.pid)
        idle = proc.memory_info().rss

        def sample() -> None:
            while not stop.is_set():
                try:
                    rss.append(proc.memory_info().rss)
                except psutil.Error:
                    return
                stop.wait(0.25)

        threading.Thread(target=sample, daemon=True).start()
        start = time.monotonic()
        deadline = start + args.timeout
        report: dict = {}
        threads = [threading.Thread(target=run_client, args=(k, port, clip, limit, deadline, report)) for k in range(args.clients)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(max(deadline - time.monotonic(), 0) + 30)
        elapsed = time.monotonic() - start
        bad = bad_job(port, work, deadline + 60)
        bad += bad_job(port, work, deadline + 60, mesh_kind="glTF buffer pointing outside its folder",
                       video_kind="variable frame rate", failing=("character",))
        before_flood = proc.memory_info().rss
        flooder = Client(port)
        flood_codes, flooded = {}, []
        for _ in range(args.flood):
            code, body = flooder.json("POST", "/api/jobs")
            flood_codes[code] = flood_codes.get(code, 0) + 1
            if code == 200:
                flooded.append(body["id"])
        flood_rss = proc.memory_info().rss - before_flood
        flood_folders = len(list(jobs_root.rglob("job-*")))
        # still serving after the burst: a job made in it answers, and a new one is made or
        # refused with 503 (the cap on live jobs), nothing else
        after = Client(port)
        alive = (server.poll() is None and bool(flooded) and after.json("GET", f"/api/jobs/{flooded[0]}")[0] == 200
                 and after.json("POST", "/api/jobs")[0] in (200, 503))
    finally:
        stop.set()
        server.terminate()
        try:
            _, server_err = server.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            _, server_err = server.communicate()
    escaped = [p for p in work.rglob("evil_*")] + [p for p in Path("/tmp").glob("evil_*")]
    failures = [f"client {k}: {f}" for k, r in sorted(report.items()) for f in r["failures"]]
    failures += [f"client {k}: never finished" for k in range(args.clients) if k not in report]
    failures += bad
    if escaped:
        failures.append(f"files written outside the job folders: {escaped}")
    if not alive:
        failures.append("the server is not answering after the run")
    if "Traceback" in server_err:
        failures.append("the server logged a traceback:\n" + server_err[-2000:])
    works = sorted(r["timings"].get("work", float("nan")) for r in report.values())
    refusal_codes = {}
    for r in report.values():
        for name, code in r["refusals"].items():
            refusal_codes.setdefault(name, set()).add(code)
    print(f"animacy serve on 127.0.0.1:{port}, {args.workers} workers, {args.clients} concurrent clients, 1 MB upload limit")
    print(f"{'clients':>7s} {'wall s':>7s} {'job s median':>12s} {'job s max':>9s} {'RSS idle MiB':>11s} {'RSS peak MiB':>11s} "
          f"{'RSS end MiB':>10s} {'failures':>8s}")
    print(f"{args.clients:7d} {elapsed:7.1f} {np.median(works):12.1f} {max(works):9.1f} {idle / 2**20:11.1f} "
          f"{max(rss) / 2**20:11.1f} {rss[-1] / 2**20:10.1f} {len(failures):8d}")
    print(f"job flood: {args.flood} POST /api/jobs -> {flood_codes}; server RSS +{flood_rss / 2**20:.1f} MiB, "
          f"{flood_folders} job folders on disk")
    print("request                        HTTP status (all clients)")
    for name, codes in refusal_codes.items():
        print(f"  {name:28s} {' '.join(str(c) for c in sorted(codes))}")
    for failure in failures:
        print("FAIL", failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
