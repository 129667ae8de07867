"""The Python of README.md and docs/ runs as printed.

README's quick start runs on a folder and on a video and prints the CLI's Curl; every other
```python block of README.md and docs/*.md runs too (with a folder of real frames as its first
argument); and the shell blocks marked `<!-- docs-test: python: REASON -->` (they need this
package, so crates/tacflow-cli/tests/it/docs_commands.rs leaves them to this file) run here, with
their `replace` markers applied and `python` meaning this interpreter. The marker rules are
those of docs_commands.rs.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys

import pytest

from conftest import REPO_ROOT
from test_io_sources import FRAMES, cli_features, frames_dir, mjpeg_avi

# The quick start is the first ```python block after this line of README.md.
ANCHOR = "Curl of every frame of a folder or a video"

MARKER = "<!-- docs-test: "

PAGES = [REPO_ROOT / "README.md", *sorted((REPO_ROOT / "docs").glob("*.md"))]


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


def blocks(page):
    """(line, info, body, markers) of every fenced block of a page; markers as (kind, text)."""
    lines = page.read_text().splitlines()
    out, i = [], 0
    while i < len(lines):
        if lines[i].startswith("```"):
            info, start = lines[i][3:], i
            k = i
            while k > 0 and lines[k - 1].startswith(MARKER):
                k -= 1
            markers = []
            for m in lines[k:i]:
                body = m[len(MARKER):].removesuffix(" -->")
                kind, _, rest = body.partition(" ")
                markers.append((kind.rstrip(":"), rest))
            i += 1
            body = []
            while lines[i] != "```":
                body.append(lines[i])
                i += 1
            out.append((start + 1, info, "\n".join(body) + "\n", markers))
        i += 1
    return out


def python_blocks():
    return [pytest.param(body, id=f"{p.relative_to(REPO_ROOT)}:{line}")
            for p in PAGES for line, info, body, _ in blocks(p) if info == "python"]


def python_shell_blocks():
    return [pytest.param(body, markers, id=f"{p.relative_to(REPO_ROOT)}:{line}")
            for p in PAGES for line, info, body, markers in blocks(p)
            if info == "sh" and any(kind == "python" for kind, _ in markers)]


def test_the_docs_have_python():
    assert python_blocks() and python_shell_blocks()


@pytest.mark.parametrize("code", python_blocks())
def test_every_python_block_runs(tmp_path, code):
    script = tmp_path / "block.py"
    script.write_text(code)
    out = subprocess.run([sys.executable, str(script), str(frames_dir(tmp_path))],
                         capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip(), "the block printed nothing"


@pytest.mark.parametrize("body,markers", python_shell_blocks())
def test_every_python_command_runs(body, markers):
    for kind, rest in markers:
        if kind == "replace":
            old, new = shlex.split(rest)
            assert old in body, f"replace marker {old!r} matches nothing"
            body = body.replace(old, new)
    lines = [l.strip() for l in body.replace("\\\n", " ").splitlines()]
    commands = [l for l in lines if l and not l.startswith("#")]
    assert commands
    for line in commands:
        words = shlex.split(line, comments=True)
        if words[0] == "python":
            words[0] = sys.executable
        out = subprocess.run(words, capture_output=True, text=True, cwd=REPO_ROOT)
        assert out.returncode == 0, f"`{line}` failed:\n{out.stderr}"
        assert out.stdout.strip(), f"`{line}` printed nothing"
