"""The Ray Data example (examples/ray_curl.py) in local mode gives a plain loop's rows, exactly.

Needs `ray[data]` in the test environment (.ci/run installs it); the test fails without it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from conftest import gsmini

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ray_curl.py"


def make_recordings(root: Path) -> None:
    # Three recordings cut from the real press-and-slide sequence (links, not copies).
    for name, frames in [("a", range(0, 100, 4)), ("b", range(50, 150, 4)), ("c", range(140, 219, 4))]:
        d = root / name
        d.mkdir()
        for i in frames:
            os.symlink(gsmini(i), d / f"frame_{i:04d}.png")


def test_ray_data_equals_the_plain_loop(tmp_path):
    import ray  # noqa: F401  (fails here, loudly, when ray is not installed)

    make_recordings(tmp_path)
    sys.path.insert(0, str(EXAMPLE.parent))
    try:
        import ray_curl
    finally:
        sys.path.pop(0)
    plain = ray_curl.run_plain(tmp_path)
    env = dict(os.environ, RAY_ADDRESS="")
    env.pop("RAY_ADDRESS")
    out = subprocess.run(
        [sys.executable, str(EXAMPLE), str(tmp_path)],
        check=True, capture_output=True, text=True, env=env, timeout=600,
    ).stdout
    rayed = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert len(plain) == 24 + 24 + 19
    assert rayed == plain
    assert any(r["curl"] not in (None, 0.0) for r in plain)
