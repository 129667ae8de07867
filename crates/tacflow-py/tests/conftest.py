"""Shared fixtures: the real samples, the tacflow CLI (the Rust API's numbers), frames.

The samples are found through TACFLOW_SAMPLES or ../shared/samples beside the repository root;
the CLI through TACFLOW_CLI or target/{release,debug}/tacflow under the repository root (or
CARGO_TARGET_DIR). Tests that need them FAIL when they are missing: CI always has both.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import tacflow

REPO_ROOT = Path(__file__).resolve().parents[3]


def samples_dir() -> Path:
    env = os.environ.get("TACFLOW_SAMPLES")
    d = Path(env) if env else REPO_ROOT.parent / "shared" / "samples"
    marker = d / "gsmini-press-slide" / "frame_0000.png"
    assert marker.is_file(), (
        f"real samples not found at {d} (set TACFLOW_SAMPLES to the folder holding "
        "gsmini-press-slide/ and gelslim-ball-press/)"
    )
    return d


def cli_path() -> Path:
    env = os.environ.get("TACFLOW_CLI")
    candidates = [Path(env)] if env else []
    target = os.environ.get("CARGO_TARGET_DIR")
    for base in ([Path(target)] if target else []) + [REPO_ROOT / "target"]:
        candidates += [base / "release" / "tacflow", base / "debug" / "tacflow"]
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c
    raise AssertionError(
        "the tacflow CLI was not found (build it with `cargo build -p tacflow-cli` or set "
        f"TACFLOW_CLI); looked at {[str(c) for c in candidates]}"
    )


def run_features(reference: Path, frames: list[Path], *extra: str) -> list[dict]:
    """The Rust API's result: `tacflow features --markers`, one dict per frame."""
    cmd = [str(cli_path()), "features", "--markers", "-r", str(reference), *extra]
    cmd += [str(f) for f in frames]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.strip()]


def gsmini(i: int) -> Path:
    return samples_dir() / "gsmini-press-slide" / f"frame_{i:04d}.png"


def load(path: Path) -> np.ndarray:
    """One frame through tacflow's own reader, RGB."""
    frame, _ = next(iter(tacflow.open(path)))
    return frame


@pytest.fixture(scope="session")
def samples() -> Path:
    return samples_dir()


@pytest.fixture(scope="session")
def gsmini_ref() -> np.ndarray:
    return load(gsmini(0))


@pytest.fixture(scope="session")
def gsmini_press() -> np.ndarray:
    # Frame 100: the indenter presses and slides (mean marker motion of a few px).
    return load(gsmini(100))
