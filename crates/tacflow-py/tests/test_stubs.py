"""The type stubs accept what the docs show: OpenCV's frames (``cv2.typing.MatLike``, which
includes ``ndarray[integer]``) and numpy arrays, checked by mypy against the installed package's
stubs. mypy is a test dependency (``.ci/run`` installs it); this fails without it."""

from __future__ import annotations

import subprocess
import sys
import textwrap

USE = textwrap.dedent(
    """
    import cv2
    import numpy as np
    import numpy.typing as npt
    import tacflow

    def track(path: str) -> float:
        ref = cv2.imread(path, cv2.IMREAD_COLOR)
        assert ref is not None
        tracker = tacflow.MarkerTracker(ref, bgr=True)
        frame: npt.NDArray[np.integer] = np.asarray(ref)
        result = tracker.process(frame)
        picture = tacflow.annotate(ref, result, bgr=True)
        out: npt.NDArray[np.uint8] = picture
        return (result.curl or 0.0) + float(out.shape[0])
    """
)

WRONG = textwrap.dedent(
    """
    import tacflow

    tracker = tacflow.MarkerTracker(reference=object(), backend=3)
    """
)


def mypy(source: str, tmp_path, name: str) -> subprocess.CompletedProcess[str]:
    f = tmp_path / f"{name}.py"
    f.write_text(source)
    return subprocess.run(
        [sys.executable, "-m", "mypy", "--no-incremental", str(f)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )


def test_opencv_frames_and_integer_arrays_pass_mypy(tmp_path):
    r = mypy(USE, tmp_path, "use")
    assert r.returncode == 0, r.stdout + r.stderr


def test_mypy_still_refuses_what_is_not_a_frame(tmp_path):
    # The stubs accept array-likes, not anything: a wrong backend type is an error.
    r = mypy(WRONG, tmp_path, "wrong")
    assert r.returncode == 1 and "backend" in r.stdout, r.stdout + r.stderr
