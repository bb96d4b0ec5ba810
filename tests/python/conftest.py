"""Shared helpers for the Python cross-checks: run the stokes binary."""
import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
STOKES = os.environ.get("STOKES", str(ROOT / "target" / "release" / "stokes"))


def run_stokes(*args, check=True, **kw):
    """Run `stokes ARGS…`, return the CompletedProcess (text mode)."""
    p = subprocess.run([STOKES, *map(str, args)], capture_output=True, text=True, **kw)
    if check and p.returncode != 0:
        raise AssertionError(f"stokes {' '.join(map(str, args))} failed ({p.returncode}):\n{p.stderr}")
    return p


def stokes_json(*args):
    return json.loads(run_stokes(*args).stdout)


@pytest.fixture
def root():
    return ROOT
