"""The real server under concurrent clients and attacks (issue 10, part 5), small version.

``python bench/load.py`` runs 20 clients and prints the figures; this runs 4.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_four_concurrent_clients_and_attacks():
    result = subprocess.run([sys.executable, str(ROOT / "bench" / "load.py"), "--clients", "4", "--timeout", "300"],
                            capture_output=True, text=True, cwd=ROOT)
    print(result.stdout)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "FAIL" not in result.stdout
