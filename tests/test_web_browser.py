"""End to end in a real browser: Playwright driving Debian's chromium against ``animacy serve``.

Covers upload → rig shown (a joint dragged) → a correspondence clicked → preview plays →
glb downloaded and valid, then live mode fed by chromium's fake camera (a y4m made from
a synthetic clip) receiving poses that move the character. Screenshots are written to
``bench/out/web/`` (git-ignored) for a person to look at.
"""
from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")
SHOTS = Path(__file__).resolve().parents[1] / "bench" / "out" / "web"

from playwright import sync_api as playwright_sync  # noqa: E402  (a test dependency: fail, never skip)

PlaywrightTimeout = playwright_sync.TimeoutError


def write_y4m(path: Path, frames) -> None:
    """Frames ``(H, W, 3) uint8`` RGB as a YUV4MPEG2 (4:2:0) file for chromium's fake camera."""
    import cv2

    frames = list(frames)
    h, w = frames[0].shape[:2]
    with open(path, "wb") as out:
        out.write(f"YUV4MPEG2 W{w} H{h} F30:1 Ip A1:1 C420jpeg\n".encode())
        for rgb in frames:
            out.write(b"FRAME\n")
            out.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2YUV_I420).tobytes())


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A 1-second synthetic performer clip (mp4 and y4m) and the built-in creature as .obj."""
    from animacy.io.mesh import save_mesh
    from animacy.io.video import read_frames
    from animacy.pipeline import demo_video
    from animacy.retarget.creature import make_creature

    folder = tmp_path_factory.mktemp("web_inputs")
    clip = folder / "performer.mp4"
    demo_video(clip, seconds=1.0)
    y4m = folder / "camera.y4m"
    write_y4m(y4m, (rgb for _, rgb in read_frames(clip)))
    mesh = folder / "creature.obj"
    save_mesh(mesh, *make_creature())
    return {"clip": clip, "y4m": y4m, "mesh": mesh, "folder": folder}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """``animacy serve`` in a thread on a free loopback port."""
    import uvicorn

    from animacy.web.app import STATIC_DIR, Settings, create_app

    if not (STATIC_DIR / "index.html").exists():
        pytest.fail("front end not built: cd animacy/web/frontend && npm ci && npm run build")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    app = create_app(Settings(jobs_root=tmp_path_factory.mktemp("web_jobs")))
    config = uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", ws_max_size=16 * 1024 * 1024)
    srv = uvicorn.Server(config)
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    for _ in range(200):
        if srv.started:
            break
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}"
    srv.should_exit = True
    thread.join(10)


@pytest.fixture(scope="module")
def page(server, inputs, tmp_path_factory):
    """One chromium page (new empty profile, fake camera reading the y4m)."""
    SHOTS.mkdir(parents=True, exist_ok=True)
    profile = tmp_path_factory.mktemp("chromium_profile")
    if not CHROMIUM.exists():
        pytest.fail(f"{CHROMIUM} not found: install Debian's chromium (setup.sh does)")
    with playwright_sync.sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(profile), executable_path=str(CHROMIUM), headless=True, accept_downloads=True,
            viewport={"width": 1400, "height": 760},
            args=["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run",
                  "--enable-unsafe-swiftshader",  # WebGL on the CPU (no GPU here)
                  "--use-fake-device-for-media-stream", "--use-fake-ui-for-media-stream",
                  f"--use-file-for-fake-video-capture={inputs['y4m']}"])
        context.grant_permissions(["camera"], origin=server)
        pg = context.new_page()
        errors: list[str] = []
        pg.on("pageerror", lambda err: errors.append(str(err)))
        pg.goto(server)
        yield pg
        context.close()
        assert not errors, errors


def screen_of_joint(page, joint: int) -> tuple[float, float]:
    """Page coordinates of character joint ``joint`` in the three.js view."""
    return tuple(page.evaluate("""(j) => {
        const {state, view, THREE} = window.animacy;
        const p = new THREE.Vector3().fromArray(state.skel.positions[j]).project(view.camera);
        const r = view.renderer.domElement.getBoundingClientRect();
        return [r.left + (p.x + 1) / 2 * r.width, r.top + (1 - p.y) / 2 * r.height];
    }""", joint))


def screen_of_keypoint(page, name: str, frame: int) -> tuple[float, float]:
    """Page coordinates of the tracked human joint ``name`` drawn on the video frame."""
    return tuple(page.evaluate("""([name, f]) => {
        const {state} = window.animacy;
        const j = state.track.joints.indexOf(name), p = state.track.keypoints2d[f][j];
        const c = document.getElementById('video-canvas'), r = c.getBoundingClientRect();
        const s = c.width / state.track.width;
        return [r.left + p[0] * s * r.width / c.width, r.top + p[1] * s * r.height / c.height];
    }""", [name, frame]))


def wait_motion(page, timeout_ms: float = 240_000) -> None:
    page.wait_for_function("document.body.dataset.motionReady === 'true'", timeout=timeout_ms)


def upload_and_analyse(page, inputs, shot: str | None = None) -> None:
    """Choose the clip and the mesh, start, and wait for the animation."""
    page.set_input_files("#video-file", str(inputs["clip"]))
    page.set_input_files("#mesh-file", str(inputs["mesh"]))
    page.click("#start")
    page.wait_for_selector(".task[data-task=video]")
    if shot:
        page.screenshot(path=str(SHOTS / shot))
    wait_motion(page)


def test_upload_rig_map_preview_export(page, inputs, tmp_path):
    from animacy.io.gltf import read_gltf

    upload_and_analyse(page, inputs, "01_progress.png")
    assert page.locator(".task[data-task=video][data-state=done]").count() == 1
    page.screenshot(path=str(SHOTS / "02_analysed.png"))

    # rig: the skeleton is shown; drag a leaf joint and check it moved
    page.click("#steps button[data-step=rig]")
    page.wait_for_function("window.animacy.state.skel && (window.animacy.view.spheres || []).length > 5")
    names = page.evaluate("window.animacy.state.skel.names")
    parents = page.evaluate("window.animacy.state.skel.parents")
    # the leaf that stands furthest (on screen) from every other joint, so the click cannot pick a neighbour
    screen = np.array([screen_of_joint(page, j) for j in range(len(names))])
    gaps = np.linalg.norm(screen[:, None] - screen[None], axis=-1) + np.diag(np.full(len(names), np.inf))
    leaf = max((j for j in range(len(names)) if j not in parents), key=lambda j: gaps[j].min())
    before = page.evaluate(f"window.animacy.state.skel.positions[{leaf}]")
    x, y = screen[leaf]
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 25, y - 25, steps=5)
    page.mouse.up()
    after = page.evaluate(f"window.animacy.state.skel.positions[{leaf}]")
    assert np.linalg.norm(np.subtract(after, before)) > 1e-4, "dragging did not move the joint"
    assert page.inner_text("#selected-joint") == names[leaf]
    page.screenshot(path=str(SHOTS / "03_rig_dragged.png"))
    count = len(names)
    page.click("#add-joint")  # a child of the dragged joint
    assert page.evaluate("window.animacy.state.skel.names.length") == count + 1
    added = page.evaluate("window.animacy.state.skel.names.length") - 1
    assert page.evaluate(f"window.animacy.state.skel.parents[{added}]") == leaf
    page.click("#reparent-joint")  # hang the new joint from the root instead
    root = parents.index(-1)
    page.mouse.click(*screen_of_joint(page, root))
    assert page.evaluate(f"window.animacy.state.skel.parents[{added}]") == root
    page.mouse.click(*screen_of_joint(page, added))
    page.click("#delete-joint")
    assert page.evaluate("window.animacy.state.skel.names") == names
    page.click("#revert-skeleton")
    assert page.evaluate(f"window.animacy.state.skel.positions[{leaf}]") == before

    # map: the proposal is pre-filled; one pair changed with two clicks
    page.click("#steps button[data-step=map]")
    page.wait_for_function("window.animacy.state.map && window.animacy.state.track && window.animacy.state.frames.length > 0")
    pairs = page.evaluate("window.animacy.state.map.pairs")
    assert len(pairs) == 6
    target = dict((h, c) for h, c in pairs)["right_wrist"]  # give the left wrist the joint the right one had
    key = page.evaluate("window.animacy.state.map.keyframe")
    page.mouse.click(*screen_of_keypoint(page, "left_wrist", key))
    assert page.inner_text("#map-human").startswith("left_wrist")
    page.mouse.click(*screen_of_joint(page, names.index(target)))
    page.wait_for_selector(f"#pairs li[data-pair='left_wrist:{target}']")
    page.screenshot(path=str(SHOTS / "04_map.png"))
    wait_motion(page)

    # preview: plays, the video frame and the character both advance
    page.click("#steps button[data-step=preview]")
    page.wait_for_function("window.animacy.view.mixer !== null && window.animacy.view.clips.length > 0")
    page.evaluate("window.__rest = Object.values(window.animacy.view.bones).map(b => b.quaternion.toArray())")
    page.click("#play")
    page.wait_for_function("window.animacy.state.frame >= 10", timeout=30_000)
    # the bones are posed by the render loop; on a loaded machine that can lag the frame counter
    moved = """() => Object.values(window.animacy.view.bones).some((b, i) =>
        b.quaternion.toArray().some((v, k) => Math.abs(v - window.__rest[i][k]) > 1e-3))"""
    try:
        page.wait_for_function(moved, timeout=30_000)
    except PlaywrightTimeout:
        raise AssertionError("the character does not move in the preview") from None
    page.click("#play")  # pause
    page.screenshot(path=str(SHOTS / "05_preview.png"))
    page.fill("#scrub", "3")
    page.dispatch_event("#scrub", "input")
    assert page.evaluate("window.animacy.state.frame") == 3
    page.click("#set-keyframe")  # frame 3 becomes the key frame; the motion is transferred again
    page.wait_for_function("document.getElementById('keyframe-label').textContent === '3'")
    page.wait_for_function("window.animacy.state.status.keyframe === 3 && window.animacy.state.status.motion_ready",
                           timeout=120_000)

    # export: the glb downloads and is valid
    page.click("#steps button[data-step=export]")
    with page.expect_download() as download:
        page.click("#export-glb")
    path = tmp_path / "character.glb"
    download.value.save_as(path)
    assert path.read_bytes()[:4] == b"glTF"
    rig, clips = read_gltf(path)
    assert rig.skeleton.num_joints == len(names) and len(clips) == 1
    from animacy.io.gltf_validate import ValidatorUnavailable, validate_gltf

    try:
        report = validate_gltf(path)
    except ValidatorUnavailable:
        report = None
    if report is not None:
        assert report["errors"] == 0, report["messages"][:5]
    page.screenshot(path=str(SHOTS / "06_export.png"))


def test_live_mode_with_fake_camera(page, inputs):
    """Live mode moves the character; its VMC switch streams the pose to a loopback receiver."""
    from animacy.io.vmc import SENT_BONES, VmcReceiver

    if page.evaluate("document.body.dataset.rigReady") != "true":  # run alone (or on another xdist worker)
        upload_and_analyse(page, inputs)
    page.click("#steps button[data-step=live]")
    with VmcReceiver() as receiver:
        page.fill("#live-vmc-address", receiver.address)
        page.check("#live-vmc")
        page.click("#live-start")
        try:
            page.wait_for_function("Number(document.getElementById('live-stats').dataset.poses) >= 10", timeout=120_000)
        finally:
            page.screenshot(path=str(SHOTS / "07_live.png"))
            print("live:", page.inner_text("#live-stats"), "|", page.inner_text("#live-vmc-state"), "|",
                  page.inner_text("#message"))
        stats = page.evaluate("Object.assign({}, document.getElementById('live-stats').dataset)")
        streaming_to = page.get_attribute("#live-vmc-state", "data-address")
        page.click("#live-stop")
    assert float(stats["moved"]) > 0.05, f"the character did not move: {stats}"
    assert streaming_to == receiver.address
    posed = [f for f in receiver.frames if f.bones]
    assert not receiver.errors and len(posed) >= 10
    assert all(set(f.bones) == set(SENT_BONES) for f in posed)
