"""The ``animacy`` command line.

Each command is a thin wrapper over a stage function; heavy modules are imported inside
the commands so that ``animacy --help`` stays fast. Errors the project raises on purpose
(:class:`animacy.errors.AnimacyError`) print as one line and exit with code 2; ``--debug``
shows the traceback instead.
"""
from __future__ import annotations

import signal
import sys
import warnings
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console

from animacy import __version__
from animacy.errors import AnimacyError

app = typer.Typer(
    name="animacy",
    help="Bring any 3D character to life with the motion of a person filmed by one camera.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console(stderr=True)
_state = {"debug": False}


def _version(value: bool) -> None:
    if value:
        print(f"animacy {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version and exit."),
    debug: bool = typer.Option(False, "--debug", help="Show full tracebacks on errors."),
    progress_lines: bool = typer.Option(False, "--progress-lines", help="Print 'stage: NAME' and 'progress: DONE/TOTAL WHAT' lines instead of live progress displays (for programs that run animacy)."),
) -> None:
    _state["debug"] = debug
    if progress_lines:
        from animacy import pipeline

        pipeline.PROGRESS_LINES = True


def not_yet(command: str) -> None:
    """Report a command whose stage has not landed yet."""
    console.print(f"[yellow]animacy {command}: not yet available[/yellow]")
    raise typer.Exit(1)


@app.command()
def convert(
    source: Path = typer.Argument(..., help="Input mesh, rig or motion file."),
    target: Path = typer.Argument(..., help="Output file; its suffix picks the format."),
    mesh: Optional[Path] = typer.Option(None, "--mesh", help="Mesh skinned by a RigNet .txt SOURCE, to write a skinned .glb."),
) -> None:
    """Convert a mesh, rig or motion between formats (obj ply stl off glb gltf, rig txt tgf json, bvh)."""
    from animacy.io.convert import convert_file

    for line in convert_file(source, target, mesh):
        console.print(line, highlight=False, soft_wrap=True)


CHARACTER_NAMES_HELP = ("Bone names of a humanoid character's skeleton: mixamo, unreal, unity or vrm "
                        "(bones it lacks are added at rest; default: its own names).")


@app.command()
def rig(
    mesh: Path = typer.Argument(..., help="Character mesh (obj, ply, stl, off, glb, gltf)."),
    output: Path = typer.Option(..., "-o", "--output", help="Output .txt (RigNet, with skin lines), .glb (skinned), .json or .tgf (skeleton only)."),
    method: str = typer.Option("default", "--method", help="'default' (volumetric curve skeleton) or 'paper' (surface decomposition and node merging, ICIG 2015)."),
    names: Optional[str] = typer.Option(None, "--names", help=CHARACTER_NAMES_HELP),
) -> None:
    """Extract a skeleton from an unrigged mesh and bind the mesh to it."""
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from animacy.rigging.skeleton_extraction import rig_mesh_file

    with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(), console=console, transient=True) as bar:
        task = bar.add_task("rig", total=None)
        skeleton = rig_mesh_file(mesh, output, method=method, progress=lambda name: bar.update(task, description=name),
                                 names=names)
    console.print(f"wrote {output}: {skeleton.num_joints} joints", highlight=False, soft_wrap=True)


@app.command()
def skin(
    mesh: Path = typer.Argument(..., help="Character mesh."),
    skeleton: Path = typer.Option(..., "--skeleton", help="Skeleton: RigNet .txt, .tgf or .json."),
    output: Path = typer.Option(..., "-o", "--output", help="Output .txt (RigNet) or .glb."),
    max_influences: int = typer.Option(4, "--max-influences", help="Most joints per vertex (4 is glTF's limit)."),
) -> None:
    """Compute skin weights for a mesh and a given skeleton (bone heat)."""
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from animacy.rigging.skinning import skin_mesh_file

    with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(), console=console, transient=True) as bar:
        task = bar.add_task("skin", total=None)
        weights = skin_mesh_file(mesh, skeleton, output, max_influences=max_influences,
                                 progress=lambda name: bar.update(task, description=name))
    console.print(f"wrote {output}: {weights.shape[0]} vertices, {weights.shape[1]} joints", highlight=False, soft_wrap=True)


LIFTER_HELP = ("3D prior of the lifting: 'learned' (a network trained on CMU mocap, on the 2D keypoints) or "
               "'mediapipe' (MediaPipe's world landmarks).")


@app.command()
def track(
    source: Optional[Path] = typer.Argument(None, help="Video file or image."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Output .json (tracking schema), .bvh or .fbx (optional with --vmc)."),
    camera: Optional[int] = typer.Option(None, "--camera", help="Track live from webcam N instead of a file."),
    person: Optional[str] = typer.Option(None, "--person", help="Follow the person nearest x,y (pixels) at the start."),
    two_d_only: bool = typer.Option(False, "--2d-only", help="Skip 3D lifting (JSON output only)."),
    height: float = typer.Option(1.70, "--height", help="Performer's height in metres (3D scale)."),
    max_frames: Optional[int] = typer.Option(None, "--frames", help="With --camera: stop after this many frames."),
    vmc: Optional[str] = typer.Option(None, "--vmc", help="With --camera: stream each frame's pose to a VMC receiver HOST:PORT (VSeeFace, EVMC4U, VMC4B)."),
    vmc_allow_remote: bool = typer.Option(False, "--vmc-allow-remote", help="Allow a --vmc host that is not loopback."),
    names: Optional[str] = typer.Option(None, "--names", help="Bone names of a .bvh/.fbx: mixamo, unreal, unity or vrm (default: animacy's schema names)."),
    root_motion: Optional[str] = typer.Option(None, "--root-motion", help="Translation of a .bvh/.fbx: in-place, root-bone (on an added root bone) or object (.fbx: on the armature object); default on the hips."),
    lifter: str = typer.Option("learned", "--lifter", help=LIFTER_HELP),
) -> None:
    """Track one person's pose in a video, image or webcam stream."""
    from animacy.capture.cli_track import run_track

    run_track(source, output, camera=camera, person=person, two_d_only=two_d_only, height=height,
              max_frames=max_frames, console=console, vmc=vmc, vmc_allow_remote=vmc_allow_remote,
              names=names, root_motion=root_motion, lifter=lifter)


@app.command()
def stream(
    video: Path = typer.Argument(..., help="Video of a person, played at its own rate."),
    vmc: str = typer.Option(..., "--vmc", help="VMC receiver HOST:PORT (VSeeFace, EVMC4U, VMC4B; port 39539 by default)."),
    vmc_allow_remote: bool = typer.Option(False, "--vmc-allow-remote", help="Allow a host that is not loopback."),
    person: Optional[str] = typer.Option(None, "--person", help="Follow the person nearest x,y (pixels) at the start."),
    height: float = typer.Option(1.70, "--height", help="Performer's height in metres."),
    lifter: str = typer.Option("learned", "--lifter", help=LIFTER_HELP + " Live: the causal network."),
) -> None:
    """Stream a video's tracked pose live over the VMC protocol (as a camera would)."""
    from animacy.capture.cli_track import parse_point
    from animacy.stream.live import run_stream

    run_stream(video, vmc, vmc_allow_remote, parse_point(person), height, console=console, lifter=lifter)


@app.command()
def synth(
    motion: Path = typer.Argument(..., help="Motion capture .bvh, or a generated motion: walk, turn, wave, jump, crouch."),
    output: Path = typer.Option(..., "-o", "--output", help="Output folder for video.mp4 and truth.json."),
    seed: int = typer.Option(0, "--seed", help="Scene, outfit and (without --camera) camera."),
    camera: Optional[str] = typer.Option(None, "--camera", help="azimuth,elevation,distance,fov (degrees, metres; distance 'auto' frames the body)."),
    size: str = typer.Option("640x480", "--size", help="WIDTHxHEIGHT (even numbers)."),
    fps: float = typer.Option(30.0, "--fps", help="Output frame rate; the motion is resampled."),
    frames: Optional[str] = typer.Option(None, "--frames", help="START:STOP source frames of the motion."),
    background: str = typer.Option("gradient", "--background", help="plain, gradient, noise, or an image file."),
    seconds: float = typer.Option(6.0, "--seconds", help="Length of a generated motion."),
) -> None:
    """Render a mocap clip to a video with exact 2D/3D truth."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    from animacy.synth.clip import synthesize

    with Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  console=console, transient=True) as bar:
        task = bar.add_task("rendering", total=None)
        clip = synthesize(motion, output, seed=seed, camera=camera, size=size, fps=fps, frames=frames,
                          background=background, seconds=seconds,
                          progress=lambda done, total: bar.update(task, completed=done, total=total))
    spec = clip.scene.spec
    console.print(f"wrote {output / 'video.mp4'} and {output / 'truth.json'}: {clip.truth.num_frames} frames, "
                  f"camera azimuth {spec.azimuth:.0f}°, elevation {spec.elevation:.0f}°, distance {spec.distance:.2f} m, "
                  f"fov {spec.fov:.0f}°; {clip.frames_out_of_view} frames with a joint out of view", highlight=False)


@app.command()
def retarget(
    motion: Path = typer.Argument(..., help="Human motion: .bvh, an animated humanoid .glb/.gltf/.vrm/.fbx, or tracking .json."),
    character: Path = typer.Argument(..., help="Character (.glb .gltf .vrm, .fbx, .obj ...; rigged or not), or a mesh with --rig."),
    output: Path = typer.Option(..., "-o", "--output", help="Output .glb (the character with the clip added) or .fbx."),
    rig_file: Optional[Path] = typer.Option(None, "--rig", help="RigNet rig .txt for a plain mesh."),
    map_file: Optional[Path] = typer.Option(None, "--map", help="MAP.json correspondences (proposed if omitted)."),
    write_map_file: Optional[Path] = typer.Option(None, "--write-map", help="Write the map used to this file."),
    keyframe: Optional[int] = typer.Option(None, "--keyframe", help="Frame matched to the rest pose (default: the map's, else the frame closest to the rest pose)."),
    bvh: Optional[Path] = typer.Option(None, "--bvh", help="Also write the character motion as BVH."),
    rerig: bool = typer.Option(False, "--rerig", help="Extract a new skeleton even if the character has a skin."),
    replace_animations: bool = typer.Option(False, "--replace-animations", help="Drop the character's own clips from the output."),
    transfer: Optional[str] = typer.Option(None, "--transfer", help="'direction' (bones point as the performer's) or 'keyframe' (change since the key frame); default the map's, else direction for bipeds, keyframe for other bodies."),
    clip: Optional[str] = typer.Option(None, "--clip", help="The clip of an animated .glb/.gltf/.vrm/.fbx MOTION (default: the first)."),
    names: Optional[str] = typer.Option(None, "--names", help=CHARACTER_NAMES_HELP),
    preview: Optional[Path] = typer.Option(None, "--preview", help="Preview .mp4 of the animated character."),
) -> None:
    """Transfer a human motion to a character (its own skin kept; rigged first when it has none)."""
    from animacy.pipeline import retarget_file

    log = retarget_file(motion, character, output, rig_file, map_file, write_map_file, keyframe, bvh, console=console,
                        rerig=rerig, replace_animations=replace_animations, transfer=transfer, clip=clip, names=names,
                        preview=preview)
    console.print(log.table())


@app.command()
def animate(
    video: Optional[Path] = typer.Argument(None, help="Video of a person (or use --camera)."),
    mesh: Optional[Path] = typer.Argument(None, help="Character: .glb .gltf .vrm, .fbx, .obj ... (its own skin is kept)."),
    output: Path = typer.Option(..., "-o", "--output", help="Output .glb (the character with the clip added) or .fbx."),
    map_file: Optional[Path] = typer.Option(None, "--map", help="MAP.json correspondences (proposed if omitted)."),
    write_map_file: Optional[Path] = typer.Option(None, "--write-map", help="Write the map used to this file."),
    bvh: Optional[Path] = typer.Option(None, "--bvh", help="Also write the character motion as BVH."),
    preview: Optional[Path] = typer.Option(None, "--preview", help="Side-by-side preview .mp4."),
    keyframe: Optional[int] = typer.Option(None, "--keyframe", help="Frame matched to the rest pose (default: the map's, else the frame closest to the rest pose)."),
    transfer: Optional[str] = typer.Option(None, "--transfer", help="'direction' (bones point as the performer's) or 'keyframe' (change since the key frame); default the map's, else direction for bipeds, keyframe for other bodies."),
    camera: Optional[int] = typer.Option(None, "--camera", help="Record from webcam N instead of a video file."),
    seconds: float = typer.Option(10.0, "--seconds", help="Recording length with --camera."),
    height: float = typer.Option(1.70, "--height", help="Performer height in metres."),
    rerig: bool = typer.Option(False, "--rerig", help="Extract a new skeleton even if the character has a skin."),
    replace_animations: bool = typer.Option(False, "--replace-animations", help="Drop the character's own clips from the output."),
    lifter: str = typer.Option("learned", "--lifter", help=LIFTER_HELP),
    names: Optional[str] = typer.Option(None, "--names", help=CHARACTER_NAMES_HELP),
) -> None:
    """Video + mesh → animated character, end to end."""
    from animacy.errors import InputError
    from animacy.pipeline import animate as run_animate, record_camera

    if mesh is None:  # `animate --camera 0 MESH`: the only positional is the mesh
        video, mesh = None, video
    if mesh is None:
        raise InputError("mesh", "give the character mesh")
    if camera is not None:
        if video is not None:
            raise InputError("--camera", "give either a video file or --camera, not both")
        video = record_camera(camera, output.with_name(output.stem + "_camera.mp4"), seconds, console=console)
    if video is None:
        raise InputError("video", "give a video file (or --camera N)")
    log, _ = run_animate(video, mesh, output, map_file, bvh, preview, keyframe, write_map_file, height, console=console,
                         rerig=rerig, replace_animations=replace_animations, transfer=transfer, lifter=lifter, names=names)
    console.print(log.table())


@app.command()
def demo(output: Path = typer.Option(Path("demo_out"), "-o", "--output", help="Output folder.")) -> None:
    """Run the whole pipeline on built-in inputs (no files needed)."""
    from animacy.pipeline import demo as run_demo

    log, _ = run_demo(output, console=console)
    console.print(log.table())


@app.command()
def batch(
    manifest: Optional[Path] = typer.Argument(None, help="CSV, JSON or YAML list of jobs: video, character, map, keyframe, transfer, name."),
    output: Path = typer.Option(..., "-o", "--output", help="Output folder: the outputs, the cache, report.json and report.html."),
    videos: Optional[Path] = typer.Option(None, "--videos", help="Instead of a manifest: every video in this folder ..."),
    characters: Optional[Path] = typer.Option(None, "--characters", help="... onto every mesh in this folder."),
    address: Optional[str] = typer.Option(None, "--address", help="Run on this Ray cluster (paths must be the same on every node); default: Ray on this machine."),
    workers: Optional[int] = typer.Option(None, "--workers", help="CPUs of the local Ray (default: all)."),
    resume: bool = typer.Option(False, "--resume", help="Keep what an earlier run into OUTPUT made from unchanged inputs; redo only what changed."),
    preview: bool = typer.Option(True, "--preview/--no-preview", help="Write each job's preview video and thumbnail."),
    height: float = typer.Option(1.70, "--height", help="Performer height in metres."),
) -> None:
    """Animate many clips onto many characters on Ray: each clip tracked once, each character rigged once."""
    from animacy.batch import pair_jobs, read_manifest, run_batch
    from animacy.errors import InputError

    if (manifest is None) == (videos is None or characters is None):
        raise InputError("batch", "give a MANIFEST or both --videos DIR and --characters DIR")
    if workers is not None and (workers < 1 or address is not None):
        raise InputError("--workers", "must be at least 1, and is for the local Ray only (not with --address)")
    jobs = read_manifest(manifest) if manifest is not None else pair_jobs(videos, characters)
    report = run_batch(jobs, output, address=address, workers=workers, resume=resume, preview=preview,
                       height=height, console=console)
    for record in report.jobs:
        if record.status == "failed":
            console.print(f"[bold red]error:[/bold red] {record.name}: {record.error}", highlight=False, soft_wrap=True)
    counts = ", ".join(f"{report.count(s)} {s}" for s in ("done", "cached", "failed") if report.count(s))
    console.print(f"{len(report.jobs)} jobs ({counts}) in {report.seconds:.1f} s; report: {output / 'report.html'}",
                  highlight=False, soft_wrap=True)
    if report.count("failed"):
        raise typer.Exit(2)


@app.command()
def serve(
    host: str = typer.Option("127.0.0.1", help="Address to bind (loopback only unless you change it)."),
    port: int = typer.Option(8000, help="Port to listen on."),
    max_upload_mb: float = typer.Option(500.0, "--max-upload-mb", help="Largest accepted upload, in MB."),
    job_ttl: float = typer.Option(3600.0, "--job-ttl", help="Seconds a job's files are kept after its last use."),
    workers: int = typer.Option(2, "--workers", help="Threads for pipeline tasks."),
    cors: Optional[list[str]] = typer.Option(None, "--cors", help="Allow this origin by CORS (repeatable; off by default)."),
) -> None:
    """Serve the web app (upload, rig, map, preview, export, live webcam)."""
    import ipaddress

    import uvicorn

    from animacy.errors import InputError
    from animacy.web.app import Settings, create_app

    if max_upload_mb <= 0:
        raise InputError("--max-upload-mb", "must be positive")
    if job_ttl <= 0:
        raise InputError("--job-ttl", "must be positive")
    try:
        loopback = host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = False
    if not loopback:
        console.print(f"[yellow]warning: binding {host}: anyone who can reach this address can upload files and "
                      "use the server's CPU; there is no authentication[/yellow]", highlight=False)
    settings = Settings(max_upload_bytes=int(max_upload_mb * 1024 * 1024), job_ttl=job_ttl, workers=workers,
                        cors_origins=tuple(cors or ()))
    console.print(f"animacy web app on http://{host}:{port}/", highlight=False)
    uvicorn.run(create_app(settings), host=host, port=port, log_level="warning", ws_max_size=16 * 1024 * 1024)


@app.command("blender-addon")
def blender_addon(
    output: Path = typer.Option(Path("animacy_blender.zip"), "-o", "--output", help="Output .zip."),
) -> None:
    """Write the Blender add-on (3.4 and 4.x) as a zip: Edit → Preferences → Add-ons → Install."""
    import zipfile
    from importlib import resources

    from animacy.blender_addon import ADDON_NAME
    from animacy.io.atomic import atomic_output

    sources = sorted(f for f in resources.files("animacy.blender_addon").iterdir() if f.name.endswith(".py"))
    with atomic_output(output) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as archive:
        for source in sources:
            archive.writestr(f"{ADDON_NAME}/{source.name}", source.read_bytes())
    console.print(f"wrote {output}: Blender add-on {ADDON_NAME} ({len(sources)} files); it runs "
                  f"the animacy command (set its path in the add-on's preferences)", highlight=False, soft_wrap=True)


def _terminate(signum: int, _frame) -> None:
    # SystemExit unwinds through atomic_output, which removes partial files.
    raise SystemExit(128 + signum)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    # A warning a reader raises about the user's file (a UserWarning) is one line, not a
    # source listing; numerical RuntimeWarnings from libraries mean nothing to a user.
    if issubclass(category, UserWarning) or _state["debug"]:
        console.print(f"[yellow]warning:[/yellow] {message}", highlight=False, soft_wrap=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``animacy`` script; returns the exit code."""
    signal.signal(signal.SIGTERM, _terminate)
    warnings.showwarning = _show_warning
    try:
        result = app(args=argv, standalone_mode=False)
        return int(result or 0)
    except AnimacyError as err:
        if _state["debug"]:
            raise
        console.print(f"[bold red]error:[/bold red] {err}", highlight=False, soft_wrap=True)
        return 2
    except typer.Exit as done:
        return int(done.exit_code)
    except typer.Abort:
        console.print("aborted")
        return 130
    except KeyboardInterrupt:
        console.print("interrupted")
        return 130
    except typer.TyperException as err:  # usage errors: missing or bad arguments
        if hasattr(err, "show"):
            err.show()
            return int(getattr(err, "exit_code", 2))
        raise


if __name__ == "__main__":
    sys.exit(main())
