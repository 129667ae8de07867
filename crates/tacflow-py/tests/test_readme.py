"""README's Python quick start runs as printed, on a folder and on a video, and prints the CLI's Curl."""

from __future__ import annotations

import re
import subprocess
import sys

from conftest import REPO_ROOT
from test_io_sources import FRAMES, cli_features, frames_dir, mjpeg_avi

# The quick start is the first ```python block after this line of README.md.
ANCHOR = "Curl of every frame of a folder or a video"


def quick_start() -> str:
    text = (REPO_ROOT / "README.md").read_text()
    assert ANCHOR in text, f"README.md lost its Python quick start ({ANCHOR!r})"
    block = re.search(r"```python\n(.*?)```", text[text.index(ANCHOR):], re.S)
    assert block, "no ```python block after the quick start's heading"
    code = block.group(1)
    assert len(code.strip().splitlines()) <= 10, "the quick start is meant to be ten lines"
    return code


def run_quick_start(tmp_path, source) -> list[str]:
    script = tmp_path / "quick_start.py"
    script.write_text(quick_start())
    out = subprocess.run([sys.executable, str(script), str(source)], check=True,
                         capture_output=True, text=True).stdout
    return out.splitlines()


def curls(lines: list[str]) -> list[str]:
    return [re.fullmatch(r".*: Curl (\S+).*", line).group(1) for line in lines]


def cli_curls(*args: str) -> list[str]:
    return ["n/a" if r["curl"] is None else f"{r['curl']:+.5f}" for r in cli_features(*args)]


def test_quick_start_on_a_folder(tmp_path):
    folder = frames_dir(tmp_path)
    lines = run_quick_start(tmp_path, folder)
    assert len(lines) == len(FRAMES) - 1
    # The same Curl as `tacflow features -r FIRST FOLDER` (the reference left out).
    assert curls(lines) == cli_curls("-r", str(folder / "f_0.png"), str(folder))
    assert any(c not in ("n/a", "+0.00000", "-0.00000") for c in curls(lines))


def test_quick_start_on_a_video(tmp_path):
    video = mjpeg_avi(tmp_path)
    lines = run_quick_start(tmp_path, video)
    assert len(lines) == len(FRAMES) - 1
    assert [line.split(":")[0] for line in lines] == [f"{video}#{k}" for k in range(1, len(FRAMES))]
    # The CLI calibrates on the same first frame (and also tracks it, as frame 0).
    assert curls(lines) == cli_curls(str(video))[1:]
