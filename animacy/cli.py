"""The ``animacy`` command line.

Each command is a thin wrapper over a stage function; heavy modules are imported inside
the commands so that ``animacy --help`` stays fast. Errors the project raises on purpose
(:class:`animacy.errors.AnimacyError`) print as one line and exit with code 2; ``--debug``
shows the traceback instead.
"""
from __future__ import annotations

import signal
import sys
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
) -> None:
    _state["debug"] = debug


def not_yet(command: str) -> None:
    """Report a command whose stage has not landed yet."""
    console.print(f"[yellow]animacy {command}: not yet available[/yellow]")
    raise typer.Exit(1)


@app.command()
def convert(
    source: Path = typer.Argument(..., help="Input mesh, rig or motion file."),
    target: Path = typer.Argument(..., help="Output file; its suffix picks the format."),
) -> None:
    """Convert a mesh, rig or motion between formats (obj ply stl off glb gltf, rig txt tgf json, bvh)."""
    not_yet("convert")


@app.command()
def rig(
    mesh: Path = typer.Argument(..., help="Character mesh (obj, ply, stl, off, glb, gltf)."),
    output: Path = typer.Option(..., "-o", "--output", help="Output .txt (RigNet), .json or .glb."),
) -> None:
    """Extract a skeleton from an unrigged mesh and bind the mesh to it."""
    not_yet("rig")


@app.command()
def skin(
    mesh: Path = typer.Argument(..., help="Character mesh."),
    skeleton: Path = typer.Option(..., "--skeleton", help="Skeleton: RigNet .txt, .tgf or .json."),
    output: Path = typer.Option(..., "-o", "--output", help="Output .txt (RigNet) or .glb."),
) -> None:
    """Compute skin weights for a mesh and a given skeleton (bone heat)."""
    not_yet("skin")


@app.command()
def track(
    source: Optional[Path] = typer.Argument(None, help="Video file or image."),
    output: Path = typer.Option(..., "-o", "--output", help="Output .json (tracking schema) or .bvh."),
) -> None:
    """Track one person's pose in a video, image or webcam stream."""
    not_yet("track")


@app.command()
def synth(
    motion: Path = typer.Argument(..., help="Motion capture .bvh."),
    output: Path = typer.Option(..., "-o", "--output", help="Output folder for video.mp4 and truth.json."),
) -> None:
    """Render a mocap clip to a video with exact 2D/3D truth."""
    not_yet("synth")


@app.command()
def retarget(
    motion: Path = typer.Argument(..., help="Human motion: .bvh or tracking .json."),
    character: Path = typer.Argument(..., help="Rigged .glb, or a mesh with --rig."),
    output: Path = typer.Option(..., "-o", "--output", help="Output .glb."),
) -> None:
    """Transfer a human motion to a rigged character."""
    not_yet("retarget")


@app.command()
def animate(
    video: Path = typer.Argument(..., help="Video of a person."),
    mesh: Path = typer.Argument(..., help="Unrigged character mesh."),
    output: Path = typer.Option(..., "-o", "--output", help="Output .glb."),
) -> None:
    """Video + mesh → animated character, end to end."""
    not_yet("animate")


@app.command()
def demo(output: Path = typer.Option(Path("demo_out"), "-o", "--output", help="Output folder.")) -> None:
    """Run the whole pipeline on built-in inputs (no files needed)."""
    not_yet("demo")


@app.command()
def serve(
    host: str = typer.Option("127.0.0.1", help="Address to bind."),
    port: int = typer.Option(8000, help="Port to listen on."),
) -> None:
    """Serve the web app."""
    not_yet("serve")


def _terminate(signum: int, _frame) -> None:
    # SystemExit unwinds through atomic_output, which removes partial files.
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``animacy`` script; returns the exit code."""
    signal.signal(signal.SIGTERM, _terminate)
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
