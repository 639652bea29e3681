"""Every command holds on the files users bring (issue 10, part 1).

Each row of :data:`CASES` runs one real ``animacy`` command as a subprocess on a file of
the generated bad-input corpus (:mod:`tests.bad_inputs.corpus`) and asserts the outcome
a user must see:

* ``error``: exit code 2, exactly one ``error:`` line on stderr (the last line), naming
  the file (or argument) at fault, no traceback, and nothing written to the output
  folder (no output file, no ``.partial`` leftover);
* ``ok``: exit 0 and an output that our own readers load, plus the row's own check of
  its content;
* ``warn``: as ``ok``, with a ``warning:`` line on stderr.

The commands run two at a time (they are mostly interpreter start-up and imports).
``python bench/reliability_table.py`` prints the table with timings, slow rows included.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from bad_inputs import corpus

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Case:
    """One row: ``argv`` may use ``{in}`` (the kind's file), ``{out}`` (an empty folder for
    outputs) and the good companions ``{motion}``, ``{character}``, ``{mesh}``,
    ``{skeleton}``, ``{map}``, ``{video}`` (one person, 10 frames)."""

    kind: str
    argv: tuple[str, ...]
    expect: str  # "ok", "warn" or "error"
    check: Callable | None = None  # check(out_dir, input_path, completed_process)
    names: str | None = None  # what the error line must name (default: the input's file name)
    after_work: bool = False  # the error comes after processing: earlier warning/progress lines allowed
    slow: bool = False

    @property
    def id(self) -> str:
        output = next((a for a in self.argv if a.startswith("{out}")), "{in}").split("/")[-1]
        return f"{self.kind} | {self.argv[0]} -> {output}"


# ----------------------------------------------------------------------------- output checks
def mesh_out(name: str, faces: int | None = None):
    def check(out: Path, src: Path, _run) -> None:
        from animacy.io.mesh import load_mesh

        vertices, tris = load_mesh(out / name)
        assert len(tris) >= 1 and np.isfinite(vertices).all()
        if faces is not None:
            assert len(tris) == faces
    return check


def same_mesh(name: str):
    """The converted mesh has the source's vertices and faces (up to float32 for PLY)."""
    def check(out: Path, src: Path, _run) -> None:
        from animacy.io.mesh import load_mesh

        v0, f0 = load_mesh(src)
        v1, f1 = load_mesh(out / name)
        np.testing.assert_array_equal(f1, f0)
        np.testing.assert_allclose(v1, v0, atol=1e-6)
    return check


def rig_out(min_joints: int = 2):
    def check(out: Path, src: Path, _run) -> None:
        from animacy.io.mesh import load_mesh
        from animacy.io.rignet import read_rig_txt

        vertices, _ = load_mesh(src)
        skeleton, weights = read_rig_txt(out / "rig.txt", num_vertices=len(vertices))
        assert skeleton.num_joints >= min_joints
        assert weights is not None
        np.testing.assert_allclose(np.asarray(weights.sum(axis=1)).ravel(), 1.0, atol=1e-3)
        # Joints lie within the mesh's bounding box (a little slack for the tips).
        low, high = vertices.min(axis=0), vertices.max(axis=0)
        slack = 0.05 * np.max(high - low)
        assert np.all(skeleton.rest_positions >= low - slack) and np.all(skeleton.rest_positions <= high + slack)
    return check


def skin_out(out: Path, src: Path, _run) -> None:
    from animacy.io.mesh import load_mesh
    from animacy.io.rignet import read_rig_txt

    vertices, _ = load_mesh(src)
    _, weights = read_rig_txt(out / "rig.txt", num_vertices=len(vertices))
    np.testing.assert_allclose(np.asarray(weights.sum(axis=1)).ravel(), 1.0, atol=1e-3)


def track_out(frames: int | tuple[int, int], detected_at_least: int = 0, size: tuple[int, int] | None = None,
              max_median_px: float | None = None, times: np.ndarray | None = None):
    """A valid tracking JSON; with ``max_median_px``, the tracked joints lie within that
    median distance of the rendered truth (the middle performer)."""
    def check(out: Path, src: Path, _run) -> None:
        from animacy.io.posetrack_json import read_posetrack

        track = read_posetrack(out / "track.json")
        low, high = frames if isinstance(frames, tuple) else (frames, frames)
        assert low <= track.num_frames <= high
        assert int(track.detected.sum()) >= detected_at_least
        if detected_at_least == 0:
            assert not track.detected.any()
        if size is not None:
            assert (track.width, track.height) == size
        if max_median_px is not None:
            truth = corpus.truth_pixels(src)
            error = np.linalg.norm(track.keypoints2d[..., :2] - truth, axis=-1)[track.detected]
            print(f"{src.name}: median 2D error {np.median(error):.1f} px over {track.detected.sum()} frames")
            assert np.median(error) < max_median_px
        if times is not None:
            np.testing.assert_allclose(track.times, times, atol=2e-3)
    return check


def motion_out(frames: int):
    def check(out: Path, src: Path, _run) -> None:
        from animacy.io.bvh import read_bvh

        assert read_bvh(out / "motion.bvh").num_frames == frames
    return check


def sparse_out(out: Path, src: Path, _run) -> None:
    from animacy.io.mesh import load_mesh

    vertices, _ = load_mesh(out / "mesh.obj")
    np.testing.assert_allclose(vertices, corpus.sparse_expected_vertices(), atol=1e-6)


def two_skins_out(out: Path, src: Path, run) -> None:
    from animacy.io.mesh import load_mesh

    vertices, faces = load_mesh(out / "mesh.obj")
    assert len(vertices) == len(corpus.small_rig().vertices)  # the disagreeing second skin was dropped
    assert "skin 1" in run.stderr


def glb_out(out: Path, src: Path, _run) -> None:
    from animacy.io.gltf import read_gltf

    rig, motions = read_gltf(out / "anim.glb")
    assert rig.num_vertices > 0 and motions


def character_glb(meshes: int, materials: int):
    """The converted character is a GLB with ``meshes`` meshes and ``materials`` materials."""
    def check(out: Path, src: Path, _run) -> None:
        import pygltflib

        document = pygltflib.GLTF2().load_binary(str(out / "character.glb"))
        assert (len(document.meshes), len(document.materials)) == (meshes, materials)
    return check


VFR_TIMES = np.cumsum([0.0] + [0.02 if i % 2 else 0.05 for i in range(9)])

# ----------------------------------------------------------------------------- the table
CONVERT_PLY = ("convert", "{in}", "{out}/mesh.ply")
CONVERT_OBJ = ("convert", "{in}", "{out}/mesh.obj")
CONVERT_BVH = ("convert", "{in}", "{out}/motion.bvh")
CONVERT_JSON = ("convert", "{in}", "{out}/skeleton.json")
CONVERT_GLB = ("convert", "{in}", "{out}/character.glb")
RIG = ("rig", "{in}", "-o", "{out}/rig.txt")
SKIN_MESH = ("skin", "{in}", "--skeleton", "{skeleton}", "-o", "{out}/rig.txt")
SKIN_SKELETON = ("skin", "{mesh}", "--skeleton", "{in}", "-o", "{out}/rig.txt")
TRACK = ("track", "{in}", "-o", "{out}/track.json")
TRACK_2D = ("track", "{in}", "-o", "{out}/track.json", "--2d-only")
TRACK_BVH = ("track", "{in}", "-o", "{out}/track.bvh")
RETARGET_MOTION = ("retarget", "{in}", "{character}", "-o", "{out}/anim.glb", "--map", "{map}")
RETARGET_CHARACTER = ("retarget", "{motion}", "{in}", "-o", "{out}/anim.glb")
RETARGET_MAP = ("retarget", "{motion}", "{character}", "-o", "{out}/anim.glb", "--map", "{in}")
ANIMATE_VIDEO = ("animate", "{in}", "{mesh}", "-o", "{out}/anim.glb")
ANIMATE_MESH = ("animate", "{video}", "{in}", "-o", "{out}/anim.glb")
SYNTH = ("synth", "{in}", "-o", "{out}/clip", "--size", "64x48")


CASES = [
    # any file
    Case("empty .obj", CONVERT_PLY, "error"),
    Case("empty .obj", RIG, "error"),
    Case("empty .bvh", CONVERT_BVH, "error"),
    Case("empty .bvh", RETARGET_MOTION, "error"),
    Case("empty .mp4", TRACK, "error"),
    Case("empty .mp4", ANIMATE_VIDEO, "error"),
    Case("random bytes .mp4", TRACK, "error"),
    Case("random bytes .obj", CONVERT_PLY, "error"),
    Case("random bytes .obj", SKIN_MESH, "error"),
    Case("random bytes .glb", CONVERT_OBJ, "error"),
    Case("random bytes .glb", RETARGET_CHARACTER, "error"),
    Case("random bytes .bvh", CONVERT_BVH, "error"),
    Case("random bytes .bvh", SYNTH, "error"),
    Case("random bytes .ply", CONVERT_OBJ, "error"),
    Case("random bytes .png", TRACK, "error"),
    Case("image with no person", TRACK, "warn", track_out(1)),
    Case("image with no person", TRACK_BVH, "error", after_work=True),
    Case("text renamed .mp4", TRACK, "error"),
    Case("truncated .mp4", TRACK, "error"),
    Case("truncated .avi", TRACK, "error"),
    Case("mp4 truncated after its index", TRACK_2D, "warn", track_out((10, 50))),  # of 60
    Case("video with only an audio stream", TRACK, "error"),
    Case("missing file", CONVERT_PLY, "error"),
    Case("missing file", RIG, "error"),
    Case("folder instead of a file", CONVERT_PLY, "error"),
    Case("unknown suffix", CONVERT_PLY, "error"),
    Case("output under a file (folder cannot be made)", ("convert", "{mesh}", "{in}"), "error"),
    Case("output under a file (folder cannot be made)", ("synth", "walk", "-o", "{in}", "--seconds", "0.2"), "error"),
    Case("output path that is a folder", ("convert", "{mesh}", "{in}"), "error"),
    Case("UTF-16 obj", CONVERT_PLY, "error"),
    # videos
    Case("1-frame video", TRACK_2D, "warn", track_out(1)),
    Case("video with no person (noise)", TRACK, "warn", track_out(10)),
    Case("video with no person (noise)", TRACK_BVH, "error", after_work=True),
    Case("video with no person (empty room)", TRACK, "warn", track_out(10)),
    Case("video with no person (empty room)", ANIMATE_VIDEO, "error", after_work=True),
    Case("five people", TRACK_2D, "ok", track_out(8, 8, (640, 360), max_median_px=10)),
    # ~150 px tall people: the whole-frame detector finds nobody, its tiled second look does
    Case("five people, far (6 m)", TRACK_2D, "ok", track_out(8, 8, (640, 360), max_median_px=10)),
    Case("4K clip", TRACK_2D, "ok", track_out(3, 3, (3840, 2160), max_median_px=40)),
    Case("portrait clip with rotation metadata", TRACK_2D, "ok", track_out(8, 8, (360, 640), max_median_px=10)),
    Case("variable frame rate", TRACK_2D, "ok", track_out(10, 10, (320, 240), max_median_px=10, times=VFR_TIMES)),
    # meshes
    Case("mesh with NaN vertices", CONVERT_PLY, "error"),
    Case("mesh with NaN vertices", RIG, "error"),
    Case("mesh with NaN vertices", ANIMATE_MESH, "error"),
    Case("mesh with Inf vertices", CONVERT_PLY, "error"),
    Case("mesh with Inf vertices", SKIN_MESH, "error"),
    Case("mesh with out-of-range face indices", CONVERT_PLY, "error"),
    Case("mesh with out-of-range face indices", RIG, "error"),
    Case("single triangle", CONVERT_PLY, "ok", same_mesh("mesh.ply")),
    Case("single triangle", RIG, "error"),
    Case("mesh whose faces are all zero-area", RIG, "error"),
    Case("mesh whose faces are all zero-area", SKIN_MESH, "ok", skin_out),
    Case("mesh whose faces are all zero-area", ANIMATE_MESH, "error", after_work=True),
    Case("point cloud with no faces", CONVERT_PLY, "error"),
    Case("point cloud with no faces", RIG, "error"),
    Case("non-numeric obj", CONVERT_PLY, "error"),
    Case("zero-area faces", CONVERT_PLY, "ok", same_mesh("mesh.ply")),
    Case("zero-area faces", RIG, "ok", rig_out()),
    Case("500 disconnected parts", CONVERT_PLY, "ok", mesh_out("mesh.ply", faces=10000)),
    Case("500 disconnected parts", RIG, "ok", rig_out()),
    Case("non-manifold fan", CONVERT_PLY, "ok", same_mesh("mesh.ply")),
    Case("non-manifold fan", RIG, "ok", rig_out()),
    Case("inverted normals", CONVERT_PLY, "ok", same_mesh("mesh.ply")),
    Case("inverted normals", RIG, "ok", rig_out()),
    Case("2M-face mesh", CONVERT_OBJ, "ok", mesh_out("mesh.obj", faces=1_998_000), slow=True),
    Case("2M-face mesh", RIG, "ok", rig_out(), slow=True),
    # motions
    Case("BVH with missing channels", CONVERT_BVH, "error"),
    Case("BVH with missing channels", RETARGET_MOTION, "error"),
    Case("BVH with wrong value count", CONVERT_BVH, "error"),
    Case("BVH with wrong frame count", CONVERT_BVH, "error"),
    Case("BVH with non-numeric values", CONVERT_BVH, "error"),
    Case("BVH with non-numeric values", SYNTH, "error"),
    Case("BVH nested 5000 levels deep", CONVERT_BVH, "error"),
    Case("BVH claiming a billion frames", CONVERT_BVH, "error"),
    Case("BVH with zero frame time", CONVERT_BVH, "error"),
    Case("BVH of a non-human skeleton", RETARGET_MOTION, "error"),
    Case("BVH of a non-human skeleton", CONVERT_BVH, "ok", motion_out(1)),
    Case("tracking JSON with nobody detected", RETARGET_MOTION, "error"),
    Case("tracking JSON truncated", RETARGET_MOTION, "error"),
    Case("tracking JSON with wrong shapes", RETARGET_MOTION, "error"),
    # skeletons and maps
    Case("rig txt with a cycle", CONVERT_JSON, "error"),
    Case("rig txt with a cycle", SKIN_SKELETON, "error"),
    Case("rig txt with an unknown joint", CONVERT_JSON, "error"),
    Case("rig txt with two roots", CONVERT_JSON, "error"),
    Case("rig txt with a huge vertex id", ("convert", "{in}", "{out}/rig.txt"), "error"),
    Case("TGF with a bone out of range", CONVERT_JSON, "error"),
    Case("skeleton JSON that is a list", ("convert", "{in}", "{out}/skeleton.tgf"), "error"),
    Case("skeleton JSON that is a list", SKIN_SKELETON, "error"),
    Case("map with an unknown joint", RETARGET_MAP, "error"),
    Case("map with duplicate pairs", RETARGET_MAP, "error"),
    Case("map that is not JSON", RETARGET_MAP, "error"),
    # glTF
    Case("glTF with no skin", CONVERT_OBJ, "ok", mesh_out("mesh.obj", faces=12)),
    Case("glTF with no skin", RETARGET_CHARACTER, "ok", glb_out),  # rigged by retarget itself
    Case("glTF with two skins", CONVERT_OBJ, "warn", two_skins_out),
    Case("glTF with two skins", RETARGET_CHARACTER, "warn", glb_out),
    Case("glTF accessor claiming 10^12 elements", CONVERT_OBJ, "error"),
    Case("glTF accessor claiming 10^12 elements", RETARGET_CHARACTER, "error"),
    Case("glTF buffer pointing outside its folder", CONVERT_OBJ, "error"),
    Case("glTF with sparse accessors", CONVERT_OBJ, "ok", sparse_out),
    Case("glTF with sparse accessors", RETARGET_CHARACTER, "ok", glb_out),
    # character formats (issue 17)
    Case("truncated binary .fbx", CONVERT_GLB, "error"),
    Case("FBX 6.1 ASCII", CONVERT_GLB, "error"),
    Case("OBJ whose .mtl is missing", CONVERT_GLB, "warn", character_glb(meshes=1, materials=1)),
    Case("glTF whose image is missing", CONVERT_GLB, "warn", character_glb(meshes=1, materials=1)),
    Case("glTF whose image is not an image", CONVERT_GLB, "warn", character_glb(meshes=1, materials=1)),
]

#: Every generated kind appears in at least one row (and there are at least 30 kinds).
assert len(corpus.MAKERS) >= 30
assert {c.kind for c in CASES} == set(corpus.MAKERS), set(corpus.MAKERS) ^ {c.kind for c in CASES}


def _param(case: Case):
    marks = [pytest.mark.slow] if case.slow else []
    return pytest.param(case, id=case.id, marks=marks)


# ----------------------------------------------------------------------------- running
class Runner:
    """Generates corpus files once and runs the selected rows' commands, two at a time."""

    def __init__(self, root: Path):
        self.root = root
        self.inputs = root / "inputs"
        self.inputs.mkdir()
        self._made: dict[str, Path] = {}
        self._pool = ThreadPoolExecutor(max_workers=2)
        self._futures: dict[Case, object] = {}
        self.seconds: dict[Case, float] = {}  # wall time of each command
        companions = root / "companions"
        companions.mkdir()
        skeleton = companions / "capsule_rig.txt"
        skeleton.write_text("joints base 0 0.1 0\njoints tip 0 0.6 0\nroot base\nhier base tip\n")
        self.fill = {
            "video": str(self.make("variable frame rate")),
            "motion": str(corpus.good_motion(companions)),
            "character": str(corpus.good_character(companions)),
            "mesh": str(corpus.good_mesh(companions)),
            "map": str(corpus.good_map(companions)),
            "skeleton": str(skeleton),
        }

    def make(self, kind: str) -> Path:
        if kind not in self._made:
            self._made[kind] = corpus.MAKERS[kind](self.inputs)
        return self._made[kind]

    def out_dir(self, case: Case) -> Path:
        return self.root / "out" / re.sub(r"[^A-Za-z0-9]+", "_", case.id)

    def submit(self, cases) -> None:
        todo = [c for c in cases if c not in self._futures]
        for case in todo:
            self.make(case.kind)  # in this thread: some kinds render with OpenGL
        for case in todo:
            self._futures[case] = self._pool.submit(self._run, case)

    def result(self, case: Case) -> subprocess.CompletedProcess:
        self.submit([case])
        return self._futures[case].result()

    def _run(self, case: Case) -> subprocess.CompletedProcess:
        out = self.out_dir(case)
        out.mkdir(parents=True)
        values = dict(self.fill, out=str(out))
        values["in"] = str(self._made[case.kind])
        argv = [a.format(**values) for a in case.argv]
        env = dict(os.environ, COLUMNS="200")
        start = time.perf_counter()
        result = subprocess.run([sys.executable, "-m", "animacy.cli", *argv], capture_output=True, text=True,
                                cwd=ROOT, env=env, stdin=subprocess.DEVNULL)
        self.seconds[case] = time.perf_counter() - start
        return result

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


@pytest.fixture(scope="module")
def runner(tmp_path_factory, request):
    run = Runner(tmp_path_factory.mktemp("reliability"))
    selected = [item.callspec.params["case"] for item in request.session.items
                if item.module.__name__ == __name__ and hasattr(item, "callspec") and "case" in item.callspec.params
                and not item.get_closest_marker("skip")]
    run.submit(selected)
    yield run
    run.close()


def assert_outcome(case: Case, src: Path, out: Path, result: subprocess.CompletedProcess) -> None:
    """The user-visible contract of a row (see the module docstring)."""
    stderr = result.stderr
    assert "Traceback" not in stderr and "Traceback" not in result.stdout, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    if case.expect == "error":
        assert result.returncode == 2, f"exit {result.returncode}\n{stderr}"
        errors = [line for line in lines if line.startswith("error:")]
        assert len(errors) == 1 and lines[-1] == errors[0], stderr
        if not case.after_work:
            assert len(lines) == 1, f"expected one line on stderr:\n{stderr}"
        named = case.names or src.name
        assert named in errors[0], f"the error does not name {named!r}: {errors[0]}"
        assert len(errors[0]) > len("error: ") + len(named) + 10, f"no problem stated: {errors[0]}"
        leftovers = [p for p in out.rglob("*") if p.is_file()]
        assert not leftovers, f"output written despite the error: {leftovers}"
        return
    assert result.returncode == 0, f"exit {result.returncode}\n{stderr}"
    warned = any(line.startswith("warning:") for line in lines)
    if case.expect == "warn":
        assert warned, f"expected a warning line:\n{stderr}"
    assert not list(out.rglob(".*.partial*")), "temporary file left behind"
    if case.check is not None:
        case.check(out, src, result)


@pytest.mark.parametrize("case", [_param(c) for c in CASES])
def test_command_holds_on_bad_input(runner, case):
    result = runner.result(case)
    assert_outcome(case, runner.make(case.kind), runner.out_dir(case), result)

