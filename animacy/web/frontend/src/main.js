// animacy web app: upload → rig → map → preview → export, and live webcam mode.
// One job per tab (its id lives only in this page), all results come from the server.
import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";
import "./style.css";

const $ = (id) => document.getElementById(id);
const state = {
  job: null,          // {id, ...} from POST /api/jobs
  status: null,       // last status from the server
  step: "input",
  track: null,        // GET /track
  frames: [],         // Image per video frame
  skel: null,         // editable skeleton {names, parents, positions}
  savedSkel: null,    // as last received from the server
  root: null,
  selected: -1,
  reparenting: false,
  map: null,          // {pairs, proposed, keyframe, transfer, human_joints}
  humanPick: null,    // human joint chosen in the map step
  frame: 0,
  playing: false,
  glbVersion: 0,
};

function say(text, isError = false) {
  const m = $("message");
  m.textContent = text;
  m.style.color = isError ? "#ff8a80" : "#ffd479";
}

async function api(method, path, body, raw = false) {
  const options = { method, headers: {} };
  if (body !== undefined) {
    if (raw) options.body = body;
    else { options.body = JSON.stringify(body); options.headers["Content-Type"] = "application/json"; }
  }
  const r = await fetch(`/api/jobs/${state.job.id}${path}`, options);
  if (!r.ok) {
    let detail = r.statusText;
    try { detail = (await r.json()).detail || detail; } catch (e) { /* not JSON */ }
    const err = new Error(detail);
    err.status = r.status;
    throw err;
  }
  return r.json();
}

// ------------------------------------------------------------------ three.js view
const view = {};
window.animacy = { state, view, THREE }; // for the browser tests and for curious users
function setupView() {
  const el = $("view3d");
  view.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  view.renderer.setPixelRatio(window.devicePixelRatio);
  el.appendChild(view.renderer.domElement);
  view.scene = new THREE.Scene();
  view.scene.background = new THREE.Color(0xe9edf1);
  view.camera = new THREE.PerspectiveCamera(40, 1, 0.01, 1000);
  view.camera.position.set(2, 1.5, 3);
  view.controls = new OrbitControls(view.camera, view.renderer.domElement);
  view.scene.add(new THREE.HemisphereLight(0xffffff, 0x8899aa, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(3, 6, 4);
  view.scene.add(sun);
  view.grid = new THREE.GridHelper(10, 20, 0xaab4bf, 0xcfd6dd);
  view.scene.add(view.grid);
  view.joints = new THREE.Group();     // editable joint spheres and bone lines
  view.scene.add(view.joints);
  view.raycaster = new THREE.Raycaster();
  view.controls.addEventListener("change", redraw);
  const resize = () => {
    const w = el.clientWidth, h = el.clientHeight;
    view.renderer.setSize(w, h);
    view.camera.aspect = w / Math.max(h, 1);
    view.camera.updateProjectionMatrix();
    redraw();
  };
  new ResizeObserver(resize).observe(el);
  resize();
  setupPicking();
  let last = performance.now();
  const loop = (now) => {
    tick((now - last) / 1000);
    last = now;
    if (view.dirty) {  // render only when something changed
      view.dirty = false;
      view.renderer.render(view.scene, view.camera);
      view.renders = (view.renders || 0) + 1;
    }
    requestAnimationFrame(loop);
  };
  requestAnimationFrame(loop);
}

function redraw() { view.dirty = true; }

const loader = new GLTFLoader();
async function loadCharacter(url) {
  const gltf = await loader.loadAsync(`${url}?v=${++state.glbVersion}`);
  if (view.model) view.scene.remove(view.model);
  view.model = gltf.scene;
  view.clips = gltf.animations;
  view.skinned = null;
  view.model.traverse((o) => {
    if (o.isSkinnedMesh || o.isMesh) {
      view.skinned = view.skinned || o;
      o.material = new THREE.MeshStandardMaterial({ color: 0xc8a070, roughness: 0.7, transparent: true, opacity: 1 });
    }
  });
  view.bones = {};
  view.model.traverse((o) => { if (o.isBone) view.bones[o.name] = o; });
  view.restQuaternions = Object.fromEntries(Object.entries(view.bones).map(([n, b]) => [n, b.quaternion.clone()]));
  view.scene.add(view.model);
  view.mixer = null;
  if (view.clips.length) {
    view.mixer = new THREE.AnimationMixer(view.model);
    view.action = view.mixer.clipAction(view.clips[0]);
    view.action.play();
    view.action.paused = true;
  }
  frameCamera();
  redraw();
  return gltf;
}

function frameCamera() {
  const box = new THREE.Box3().setFromObject(view.model);
  const size = box.getSize(new THREE.Vector3()).length() || 1;
  const center = box.getCenter(new THREE.Vector3());
  view.size = size;
  view.controls.target.copy(center);
  view.camera.position.copy(center).add(new THREE.Vector3(0.55, 0.35, 1).normalize().multiplyScalar(size * 1.5));
  view.camera.near = size / 100;
  view.camera.far = size * 100;
  view.camera.updateProjectionMatrix();
  view.grid.position.y = box.min.y;
  view.grid.scale.setScalar(size / 4);
}

function setModelOpacity(opacity) {
  if (!view.skinned) return;
  view.skinned.material.opacity = opacity;
  view.skinned.material.depthWrite = opacity > 0.99;
  redraw();
}

// ------------------------------------------------------------------ skeleton drawing and editing
const COLORS = { joint: 0x2f6fd0, selected: 0xffc400, mapped: 0xe0457b, root: 0x333333 };

function drawSkeleton() {
  redraw();
  view.joints.clear();
  view.spheres = [];
  if (!state.skel || state.step === "preview" || state.step === "live") return;
  const r = (view.size || 1) * 0.012;
  const mapped = new Set((state.map?.pairs || []).map((p) => p[1]));
  const geo = new THREE.SphereGeometry(r, 16, 12);
  state.skel.positions.forEach((p, j) => {
    let color = COLORS.joint;
    if (state.skel.names[j] === state.root || state.skel.parents[j] < 0) color = COLORS.root;
    if (state.step === "map" && mapped.has(state.skel.names[j])) color = COLORS.mapped;
    if (j === state.selected) color = COLORS.selected;
    const m = new THREE.Mesh(geo, new THREE.MeshBasicMaterial({ color, depthTest: false, transparent: true }));
    m.position.fromArray(p);
    m.renderOrder = 2;
    m.userData.joint = j;
    view.joints.add(m);
    view.spheres.push(m);
  });
  const points = [];
  state.skel.parents.forEach((p, j) => {
    if (p >= 0) points.push(...state.skel.positions[p], ...state.skel.positions[j]);
  });
  const lines = new THREE.BufferGeometry();
  lines.setAttribute("position", new THREE.Float32BufferAttribute(points, 3));
  const seg = new THREE.LineSegments(lines, new THREE.LineBasicMaterial({ color: 0x1b3c73, depthTest: false, transparent: true }));
  seg.renderOrder = 1;
  view.joints.add(seg);
  if (state.step === "map") {  // label the mapped joints with their human joint
    for (const [h, c] of state.map?.pairs || []) {
      const j = state.skel.names.indexOf(c);
      if (j >= 0) view.joints.add(label(h, state.skel.positions[j], r));
    }
  }
}

function label(text, position, r) {
  const c = document.createElement("canvas");
  c.width = 256; c.height = 48;
  const g = c.getContext("2d");
  g.font = "bold 28px sans-serif";
  g.fillStyle = "#b0124f";
  g.fillText(text, 4, 34);
  const s = new THREE.Sprite(new THREE.SpriteMaterial({ map: new THREE.CanvasTexture(c), depthTest: false }));
  s.scale.set(r * 16, r * 3, 1);
  s.position.fromArray(position).add(new THREE.Vector3(r * 8, r * 2, 0));
  s.renderOrder = 3;
  return s;
}

function jointAt(event) {
  const rect = view.renderer.domElement.getBoundingClientRect();
  const ndc = new THREE.Vector2(((event.clientX - rect.left) / rect.width) * 2 - 1,
    -((event.clientY - rect.top) / rect.height) * 2 + 1);
  view.raycaster.setFromCamera(ndc, view.camera);
  const hits = view.raycaster.intersectObjects(view.spheres || [], false);
  return { joint: hits.length ? hits[0].object.userData.joint : -1, ndc };
}

function setupPicking() {
  const canvas = view.renderer.domElement;
  let drag = null;
  canvas.addEventListener("pointerdown", (event) => {
    if (!state.skel || !["rig", "map"].includes(state.step)) return;
    const { joint } = jointAt(event);
    if (joint < 0) return;
    if (state.step === "map") { pickCharacterJoint(joint); return; }
    if (state.reparenting && state.selected >= 0) { reparent(state.selected, joint); return; }
    state.selected = joint;
    $("selected-joint").textContent = state.skel.names[joint];
    const normal = view.camera.getWorldDirection(new THREE.Vector3());
    drag = { joint, plane: new THREE.Plane().setFromNormalAndCoplanarPoint(normal, new THREE.Vector3().fromArray(state.skel.positions[joint])) };
    view.controls.enabled = false;
    canvas.setPointerCapture(event.pointerId);
    drawSkeleton();
  });
  canvas.addEventListener("pointermove", (event) => {
    if (!drag) return;
    const { ndc } = jointAt(event);
    view.raycaster.setFromCamera(ndc, view.camera);
    const p = new THREE.Vector3();
    if (view.raycaster.ray.intersectPlane(drag.plane, p)) {
      state.skel.positions[drag.joint] = p.toArray();
      markEdited();
      drawSkeleton();
    }
  });
  const end = () => { drag = null; view.controls.enabled = true; };
  canvas.addEventListener("pointerup", end);
  canvas.addEventListener("pointercancel", end);
}

function markEdited() {
  $("rig-info").textContent = "edited, not saved: press \"Save and re-skin\"";
}

function addJoint() {
  const s = state.skel, j = state.selected;
  if (j < 0) return say("select the parent joint first", true);
  let k = s.names.length, name;
  do { name = `joint_${k++}`; } while (s.names.includes(name));
  const offset = (view.size || 1) * 0.05;
  s.names.push(name);
  s.parents.push(j);
  s.positions.push([s.positions[j][0], s.positions[j][1] + offset, s.positions[j][2]]);
  state.selected = s.names.length - 1;
  $("selected-joint").textContent = name;
  markEdited();
  drawSkeleton();
}

function deleteJoint() {
  const s = state.skel, j = state.selected;
  if (j < 0) return say("select a joint first", true);
  if (s.parents[j] < 0) return say("the root joint cannot be deleted", true);
  const parent = s.parents[j];
  const parents = s.parents.map((p) => (p === j ? parent : p));  // children move to the deleted joint's parent
  const keep = s.names.map((_, k) => k).filter((k) => k !== j);
  const newIndex = new Map(keep.map((k, i) => [k, i]));
  state.skel = {
    names: keep.map((k) => s.names[k]),
    parents: keep.map((k) => (parents[k] < 0 ? -1 : newIndex.get(parents[k]))),
    positions: keep.map((k) => s.positions[k]),
  };
  state.selected = -1;
  $("selected-joint").textContent = "none";
  markEdited();
  drawSkeleton();
}

function isAncestor(a, j) {  // is a an ancestor of (or equal to) j?
  for (let k = j; k >= 0; k = state.skel.parents[k]) if (k === a) return true;
  return false;
}

function reparent(j, parent) {
  state.reparenting = false;
  $("reparent-joint").classList.remove("on");
  if (state.skel.parents[j] < 0) return say("the root has no parent", true);
  if (isAncestor(j, parent)) return say("a joint cannot hang from itself or its own descendant", true);
  state.skel.parents[j] = parent;
  say(`${state.skel.names[j]} now hangs from ${state.skel.names[parent]}`);
  markEdited();
  drawSkeleton();
}

function skeletonToJson(s) {
  return { joints: s.names.map((name, j) => ({ name, parent: s.parents[j] < 0 ? null : s.names[s.parents[j]], position: s.positions[j] })) };
}

function skeletonFromJson(data) {
  const names = data.joints.map((j) => j.name);
  return {
    names,
    parents: data.joints.map((j) => (j.parent === null ? -1 : names.indexOf(j.parent))),
    positions: data.joints.map((j) => j.position.slice()),
  };
}

async function saveSkeleton() {
  try {
    await api("PUT", "/skeleton", skeletonToJson(state.skel));
    await api("POST", "/reskin");
    $("rig-info").textContent = "saved; re-skinning…";
  } catch (e) { say(e.message, true); }
}

async function loadRig() {
  const rig = await api("GET", "/rig");
  state.savedSkel = rig.skeleton;
  state.skel = skeletonFromJson(rig.skeleton);
  state.root = rig.root;
  $("rig-info").textContent = `${state.skel.names.length} joints; body: ${rig.body || "?"}` +
    (rig.skinned ? "" : " (skin weights out of date)");
  await loadCharacter(`/api/jobs/${state.job.id}/character.glb`);
  drawSkeleton();
}

// ------------------------------------------------------------------ video pane (frames with the 2D track)
async function loadTrack() {
  state.track = await api("GET", "/track");
  state.frames = [];
  const loads = [];
  for (let f = 0; f < state.track.frames; f++) {
    const img = new Image();
    loads.push(new Promise((ok) => { img.onload = ok; img.onerror = ok; }));
    img.src = `/api/jobs/${state.job.id}/frames/${f}.jpg`;
    state.frames.push(img);
  }
  await Promise.all(loads);
  $("scrub").max = String(Math.max(0, state.track.frames - 1));
}

function drawVideo(frame, keypoints) {
  const c = $("video-canvas"), g = c.getContext("2d");
  const img = state.frames[frame];
  if (img && img.naturalWidth && (c.width !== img.naturalWidth || c.height !== img.naturalHeight)) {
    c.width = img.naturalWidth; c.height = img.naturalHeight;
  }
  g.fillStyle = "#20262e";
  g.fillRect(0, 0, c.width, c.height);
  if (img && img.naturalWidth) g.drawImage(img, 0, 0);
  if (!state.track) return;
  const kp = keypoints || state.track.keypoints2d[frame];
  if (!kp) return;
  const s = c.width / state.track.width;
  const parents = state.track.parents;
  g.lineWidth = 3;
  g.strokeStyle = "#ff5a3c";
  kp.forEach((p, j) => {
    const q = kp[parents[j]];
    if (parents[j] < 0 || p[0] === null || q[0] === null) return;
    g.beginPath(); g.moveTo(q[0] * s, q[1] * s); g.lineTo(p[0] * s, p[1] * s); g.stroke();
  });
  const mapped = new Set((state.map?.pairs || []).map((p) => p[0]));
  kp.forEach((p, j) => {
    if (p[0] === null) return;
    const name = state.track.joints[j];
    g.fillStyle = name === state.humanPick ? "#ffc400" : mapped.has(name) ? "#e0457b" : "#ffe600";
    g.beginPath(); g.arc(p[0] * s, p[1] * s, name === state.humanPick ? 8 : 5, 0, 2 * Math.PI); g.fill();
  });
}

function setupVideoPicking() {
  $("video-canvas").addEventListener("click", (event) => {
    if (state.step !== "map" || !state.track) return;
    const c = $("video-canvas"), rect = c.getBoundingClientRect();
    const x = ((event.clientX - rect.left) / rect.width) * c.width;
    const y = ((event.clientY - rect.top) / rect.height) * c.height;
    const s = c.width / state.track.width;
    const kp = state.track.keypoints2d[state.map.keyframe];
    let best = -1, bestD = 20 * (c.width / rect.width);  // 20 screen pixels
    kp.forEach((p, j) => {
      if (p[0] === null || state.track.joints[j] === "pelvis") return;
      const d = Math.hypot(p[0] * s - x, p[1] * s - y);
      if (d < bestD) { best = j; bestD = d; }
    });
    if (best < 0) return;
    state.humanPick = state.track.joints[best];
    $("map-human").textContent = `${state.humanPick} → now click a character joint`;
    drawVideo(state.map.keyframe);
  });
}

// ------------------------------------------------------------------ map
async function loadMap() {
  state.map = await api("GET", "/map");
  renderPairs();
}

function renderPairs() {
  const ul = $("pairs");
  ul.innerHTML = "";
  for (const [h, c] of state.map.pairs) {
    const li = document.createElement("li");
    li.innerHTML = `<span>${h} → ${c}</span>`;
    const x = document.createElement("button");
    x.textContent = "×";
    x.title = "remove this pair";
    x.onclick = () => sendMap(state.map.pairs.filter((p) => !(p[0] === h && p[1] === c)));
    li.appendChild(x);
    li.dataset.pair = `${h}:${c}`;
    ul.appendChild(li);
  }
  $("keyframe-label").textContent = String(state.map.keyframe);
  $("transfer").value = state.map.transfer || "";
}

async function sendMap(pairs, keyframe = state.map.keyframe) {
  try {
    await api("PUT", "/map", { pairs, keyframe, transfer: state.map.transfer || null });
    state.map.pairs = pairs;
    state.map.keyframe = keyframe;
    renderPairs();
    drawSkeleton();
    if (state.step === "map") drawVideo(keyframe);
    say("map applied; transferring the motion…");
  } catch (e) { say(e.message, true); }
}

function mirrorName(name) {
  if (name.startsWith("left_")) return `right_${name.slice(5)}`;
  if (name.startsWith("right_")) return `left_${name.slice(6)}`;
  return name;
}

function pickCharacterJoint(j) {
  const c = state.skel.names[j];
  if (!state.humanPick) { say("click a human joint on the video frame first", true); return; }
  if (c === state.root) { say("the character's root always follows the pelvis", true); return; }
  const pairs = state.map.pairs.filter((p) => p[1] !== c);
  pairs.push([state.humanPick, c]);
  state.humanPick = null;
  $("map-human").textContent = "none";
  sendMap(pairs);
}

// ------------------------------------------------------------------ preview
function showFrame(f) {
  state.frame = f;
  $("scrub").value = String(f);
  $("frame-label").textContent = `frame ${f} / ${Math.max(0, (state.track?.frames || 1) - 1)}`;
  drawVideo(f);
  if (view.mixer && state.track) {
    view.action.time = Math.min(f / state.track.fps, view.clips[0].duration);
    view.mixer.update(0);
    redraw();
  }
}

let playClock = 0;
function tick(dt) {
  if (state.step === "preview" && state.playing && state.track) {
    playClock += dt;
    const f = Math.floor(playClock * state.track.fps) % Math.max(1, state.track.frames);
    if (f !== state.frame) showFrame(f);
  }
}

async function enterPreview() {
  if (!state.status?.motion_ready) { say("no animation yet: it appears when tracking and rigging are done", true); return; }
  await loadCharacter(`/api/jobs/${state.job.id}/animated.glb`);
  setModelOpacity(1);
  showFrame(state.frame);
}

// ------------------------------------------------------------------ live
const live = { ws: null, stream: null, next: 0, sent: new Map(), shots: new Map(), latencies: [], times: [], poses: 0, moved: 0 };

async function startLive() {
  if (!state.status?.rig_ready) { say("rig a character first (step 1)", true); return; }
  try {
    live.stream = await navigator.mediaDevices.getUserMedia({ video: { width: 640, height: 480 }, audio: false });
  } catch (e) { say(`camera: ${e.message}`, true); return; }
  const video = $("camera");
  video.srcObject = live.stream;
  await video.play();
  await loadCharacter(`/api/jobs/${state.job.id}/character.glb`);
  setModelOpacity(1);
  const proto = location.protocol === "https:" ? "wss" : "ws";
  live.ws = new WebSocket(`${proto}://${location.host}/api/live?job=${encodeURIComponent(state.job.id)}`);
  live.ws.binaryType = "arraybuffer";
  live.ws.onmessage = (event) => onLiveMessage(JSON.parse(event.data));
  live.ws.onclose = () => { $("live-stats").textContent += " (closed)"; onVmcMessage({ address: null }); };
  live.grab = document.createElement("canvas");
  live.grab.width = 640; live.grab.height = 480;
}

function stopLive() {
  if (live.ws) live.ws.close();
  if (live.stream) live.stream.getTracks().forEach((t) => t.stop());
  live.ws = null; live.stream = null; live.sent.clear();
  for (const shot of live.shots.values()) shot.close();
  live.shots.clear();
}

function sendLiveFrame() {
  if (!live.ws || live.ws.readyState !== WebSocket.OPEN || live.sent.size >= 2) return;
  const video = $("camera");
  if (video.readyState < 2) return;
  const g = live.grab.getContext("2d");
  g.drawImage(video, 0, 0, 640, 480);
  const id = live.next++;
  live.sent.set(id, performance.now());
  createImageBitmap(live.grab).then((b) => live.shots.set(id, b));  // to draw the pose over its own frame
  live.grab.toBlob(async (blob) => {
    const body = new Uint8Array(4 + blob.size);
    new DataView(body.buffer).setUint32(0, id, true);
    body.set(new Uint8Array(await blob.arrayBuffer()), 4);
    if (live.ws && live.ws.readyState === WebSocket.OPEN) live.ws.send(body);
  }, "image/jpeg", 0.8);
}

// The VMC switch: the server streams the tracked human pose to a loopback VMC receiver.
function sendVmc() {
  if (!live.ws || live.ws.readyState !== WebSocket.OPEN) return;
  const address = $("live-vmc").checked ? $("live-vmc-address").value.trim() : null;
  live.ws.send(JSON.stringify({ type: "vmc", address }));
}

function onVmcMessage(msg) {
  const stateLine = $("live-vmc-state");
  stateLine.dataset.address = msg.address || "";
  if (msg.error) {
    $("live-vmc").checked = false;
    say(`VMC: ${msg.error}`, true);
  }
  stateLine.textContent = msg.address ? `streaming to VMC ${msg.address}` : `not streaming${msg.error ? `: ${msg.error}` : ""}`;
}

function onLiveMessage(msg) {
  if (msg.type === "error") { say(`live: ${msg.message}`, true); return; }
  if (msg.type === "ready") { say("live: connected"); if ($("live-vmc").checked) sendVmc(); pumpLive(); return; }
  if (msg.type === "vmc") { onVmcMessage(msg); return; }
  if (msg.type === "dropped") { live.sent.delete(msg.id); return; }
  if (msg.type !== "pose") return;
  const start = live.sent.get(msg.id);
  live.sent.delete(msg.id);
  const now = performance.now();
  if (start !== undefined) live.latencies.push(now - start);
  live.times.push(now);
  while (live.times.length && now - live.times[0] > 2000) live.times.shift();
  if (live.latencies.length > 60) live.latencies.shift();
  if (msg.detected) {
    live.poses++;
    const names = state.status ? Object.keys(view.bones) : [];
    let moved = 0;
    msg.rotations.forEach((q, j) => {
      const bone = view.bones[state.liveJoints?.[j]];
      if (!bone) return;
      bone.quaternion.set(q[0], q[1], q[2], q[3]);
      moved = Math.max(moved, bone.quaternion.angleTo(view.restQuaternions[bone.name]));
    });
    live.moved = Math.max(live.moved, moved);
    redraw();
    if (names.length === 0) say("live: the character has no bones", true);
    drawLiveVideo(msg.id, msg.keypoints);
  }
  for (const [id, shot] of live.shots) if (id <= msg.id) { shot.close(); live.shots.delete(id); }
  const sorted = [...live.latencies].sort((a, b) => a - b);
  const median = sorted.length ? sorted[Math.floor(sorted.length / 2)] : 0;
  const fps = live.times.length > 1 ? (live.times.length - 1) / ((now - live.times[0]) / 1000) : 0;
  const stats = $("live-stats");
  stats.dataset.poses = String(live.poses);
  stats.dataset.moved = live.moved.toFixed(3);
  stats.dataset.fps = fps.toFixed(1);
  stats.dataset.latency = median.toFixed(0);
  stats.textContent = `${live.poses} poses · ${fps.toFixed(1)} poses/s · frame→pose ${median.toFixed(0)} ms (median) · server ${msg.server_ms.toFixed(0)} ms`;
  pumpLive();
}

function drawLiveVideo(id, keypoints) {
  const c = $("video-canvas"), g = c.getContext("2d");
  if (c.width !== 640) { c.width = 640; c.height = 480; }
  g.drawImage(live.shots.get(id) || $("camera"), 0, 0, 640, 480);
  if (!keypoints) return;
  g.fillStyle = "#ffe600";
  for (const p of keypoints) { g.beginPath(); g.arc(p[0], p[1], 4, 0, 2 * Math.PI); g.fill(); }
}

function pumpLive() {
  sendLiveFrame();
  if (live.ws) setTimeout(pumpLive, 10);
}

// ------------------------------------------------------------------ steps, uploads, progress
async function showStep(step) {
  if (step !== "live" && live.ws) stopLive();
  state.step = step;
  for (const b of document.querySelectorAll("#steps button")) b.classList.toggle("active", b.dataset.step === step);
  for (const s of document.querySelectorAll("#panel section")) s.hidden = s.dataset.panel !== step;
  $("video-pane").hidden = step === "rig" || step === "export";
  state.playing = false;
  $("play").textContent = "Play";
  try {
    if (step === "rig" || step === "map") {
      if (!state.status?.skeleton_ready) { say("the character is not rigged yet", true); return; }
      if (!state.skel || !view.model || view.clips?.length) await loadRig();
      setModelOpacity(0.45);
      if (step === "map") {
        await loadMap();
        if (state.status.frames) { if (!state.track) await loadTrack(); drawVideo(state.map.keyframe); }
      }
      drawSkeleton();
    } else if (step === "preview") {
      drawSkeleton();
      if (!state.track && state.status?.frames) await loadTrack();
      if (!state.map) await loadMap();
      await enterPreview();
    } else if (step === "export") {
      renderExport();
    } else if (step === "live") {
      drawSkeleton();
    }
  } catch (e) { say(e.message, true); }
}

function renderExport() {
  const ready = state.status?.motion_ready;
  for (const fmt of ["glb", "bvh", "fbx"]) {
    const a = $(`export-${fmt}`);
    a.href = `/api/jobs/${state.job?.id}/export/${fmt}`;
    a.classList.toggle("disabled", !ready || (fmt === "fbx" && !state.job?.fbx));
  }
  $("export-info").textContent = !ready ? "no animation yet (it is being made, or tracking/rigging is not done)" :
    state.job?.fbx ? "" : "fbx export needs Blender, which this server does not have (glb and bvh work)";
}

function renderTasks(status) {
  const box = $("tasks");
  box.innerHTML = "";
  const names = { video: "video: tracking and 3D lifting", character: "character: skeleton and skin", skin: "re-skinning", transfer: "motion transfer" };
  for (const [name, t] of Object.entries(status.tasks)) {
    const div = document.createElement("div");
    div.className = `task ${t.state}`;
    div.dataset.task = name;
    div.dataset.state = t.state;
    const pct = t.total ? Math.round((100 * t.done) / t.total) : 0;
    div.innerHTML = `<div>${names[name] || name}: <b>${t.state}</b></div>
      <div class="bar"><div style="width:${t.state === "running" ? pct : 100}%"></div></div>
      <div class="msg"></div>`;
    div.querySelector(".msg").textContent = `${t.message}${t.total && t.state === "running" ? ` (${t.done}/${t.total})` : ""}`;
    box.appendChild(div);
  }
}

function onStatus(status) {
  const before = state.status;
  state.status = status;
  renderTasks(status);
  const failed = Object.entries(status.tasks).find(([, t]) => t.state === "failed");
  if (failed) say(`${failed[0]}: ${failed[1].message}`, true);
  const skinDone = status.tasks.skin?.state === "done" && before?.tasks.skin?.state === "running";
  if (skinDone && (state.step === "rig" || state.step === "map")) {
    loadRig().then(() => { setModelOpacity(0.45); if (state.step === "map") loadMap(); }).catch((e) => say(e.message, true));
  }
  if (state.step === "input") {  // show the results as they come in
    if (status.rig_ready && !before?.rig_ready) loadRig().catch((e) => say(e.message, true));
    if (status.tasks.video?.state === "done" && before?.tasks.video?.state !== "done") {
      loadTrack().then(() => drawVideo(0)).catch((e) => say(e.message, true));
    }
  }
  const motionNew = status.motion_ready && !before?.motion_ready;
  if (motionNew) {
    say("animation ready: see Preview");
    if (state.step === "preview") enterPreview();
  }
  if (state.step === "export") renderExport();
  const busy = ["video", "character"].some((t) => status.tasks[t]?.state === "running");
  $("start").disabled = busy;  // new inputs may be analysed again in the same job
  $("start").textContent = status.motion_ready ? "Upload and analyse again" : "Upload and analyse";
  document.body.dataset.motionReady = String(status.motion_ready);
  document.body.dataset.rigReady = String(status.rig_ready);
}

function upload(kind, file) {
  if (file.size > state.job.max_upload_bytes) throw new Error(`${kind}: the file is larger than the upload limit`);
  renderUpload(kind, 0, file.size);
  return new Promise((resolve, reject) => {
    const xhr = new XMLHttpRequest();
    xhr.open("PUT", `/api/jobs/${state.job.id}/${kind}`);
    xhr.upload.onprogress = (e) => renderUpload(kind, e.loaded, e.total);
    xhr.onload = () => {
      if (xhr.status >= 200 && xhr.status < 300) { renderUpload(kind, file.size, file.size); resolve(JSON.parse(xhr.responseText)); return; }
      let detail = xhr.statusText;
      try { detail = JSON.parse(xhr.responseText).detail || detail; } catch (e) { /* not JSON */ }
      reject(new Error(`${kind}: ${detail}`));
    };
    xhr.onerror = () => reject(new Error(`${kind}: upload failed`));
    xhr.send(file);
  });
}

function renderUpload(kind, done, total) {
  let div = document.querySelector(`.task[data-task=upload-${kind}]`);
  if (!div) {
    div = document.createElement("div");
    div.className = "task";
    div.dataset.task = `upload-${kind}`;
    div.innerHTML = `<div>upload ${kind}</div><div class="bar"><div></div></div>`;
    $("uploads").appendChild(div);
  }
  div.querySelector(".bar div").style.width = `${total ? (100 * done) / total : 0}%`;
}

async function start() {
  $("start").disabled = true;
  try {
    const videoFile = $("video-file").files[0], meshFile = $("mesh-file").files[0];
    const example = {};
    if ($("video-example").checked) example.video = "walk";
    else if (!videoFile) throw new Error("choose a video or the example performer");
    if ($("mesh-example").checked) example.mesh = "creature";
    else if (!meshFile) throw new Error("choose a mesh or the example creature");
    say("uploading…");
    if (!example.video) await upload("video", videoFile);
    if (!example.mesh) await upload("mesh", meshFile);
    if (example.video || example.mesh) await api("POST", "/example", example);
    await api("POST", "/start");
    say("analysing…");
    if (!state.events) {
      state.events = new EventSource(`/api/jobs/${state.job.id}/events`);
      state.events.onmessage = (e) => onStatus(JSON.parse(e.data));
    }
  } catch (e) {
    say(e.message, true);
    $("start").disabled = false;
  }
}

async function init() {
  setupView();
  setupVideoPicking();
  const r = await fetch("/api/jobs", { method: "POST" });
  state.job = await r.json();
  for (const b of document.querySelectorAll("#steps button")) b.onclick = () => showStep(b.dataset.step);
  $("start").onclick = start;
  $("add-joint").onclick = addJoint;
  $("delete-joint").onclick = deleteJoint;
  $("reparent-joint").onclick = () => {
    if (state.selected < 0) return say("select the joint to move first", true);
    state.reparenting = !state.reparenting;
    $("reparent-joint").classList.toggle("on", state.reparenting);
    say(state.reparenting ? "now click the new parent joint" : "");
  };
  $("save-skeleton").onclick = saveSkeleton;
  $("revert-skeleton").onclick = () => { state.skel = skeletonFromJson(state.savedSkel); state.selected = -1; drawSkeleton(); $("rig-info").textContent = "reverted"; };
  $("map-reset").onclick = () => sendMap(state.map.proposed.map((p) => p.slice()));
  $("map-swap").onclick = () => sendMap(state.map.pairs.map(([h, c]) => [mirrorName(h), c]));
  $("play").onclick = () => {
    state.playing = !state.playing;
    playClock = state.frame / (state.track?.fps || 30);
    $("play").textContent = state.playing ? "Pause" : "Play";
  };
  $("scrub").oninput = () => { state.playing = false; $("play").textContent = "Play"; showFrame(Number($("scrub").value)); };
  $("set-keyframe").onclick = async () => {
    const pairs = state.map.pairs;
    await sendMap(pairs, state.frame);
  };
  $("transfer").onchange = async () => {
    state.map.transfer = $("transfer").value || null;
    await sendMap(state.map.pairs);
  };
  $("live-start").onclick = async () => {
    state.liveJoints = (await api("GET", "/rig")).skeleton.joints.map((j) => j.name);
    startLive();
  };
  $("live-stop").onclick = stopLive;
  $("live-key").onclick = () => { if (live.ws) live.ws.send(JSON.stringify({ type: "keypose" })); };
  $("live-vmc").onchange = sendVmc;
  $("live-vmc-address").onchange = () => { if ($("live-vmc").checked) sendVmc(); };
  say("ready: choose the inputs");
}

init();
