"""Shared fixtures: the read-only real data beside the repository."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

#: ../shared/data from the repository root (never copied into the repository).
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    if not DATA.is_dir():
        pytest.fail(f"real test data not found at {DATA}")
    return DATA


def assert_refused(read, path: Path, problem: str) -> None:
    """``read(path)`` raises the project's InputError naming ``path`` and saying ``problem``."""
    from animacy.errors import InputError

    with pytest.raises(InputError) as info:
        read(path)
    assert info.value.source == str(path)
    assert problem in info.value.problem


def closed_udp_port() -> int:
    """A loopback UDP port nobody listens on (bound once, then released)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def load_bench(name: str):
    """The module ``bench/NAME.py`` (benches are scripts, not a package), for their ``--quick`` tests."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "bench" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # a dataclass in it looks its module up
    spec.loader.exec_module(module)
    return module
