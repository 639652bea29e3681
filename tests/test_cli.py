import subprocess
import sys


def run(*args):
    return subprocess.run([sys.executable, "-m", "animacy.cli", *args], capture_output=True, text=True)


def test_version_and_help():
    out = run("--version")
    assert out.returncode == 0 and out.stdout.startswith("animacy ")
    help_text = run("--help").stdout
    for command in ("convert", "rig", "skin", "track", "synth", "retarget", "animate", "demo", "serve"):
        assert command in help_text


def test_missing_argument_is_a_usage_error():
    out = run("rig")
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
