"""Shape from shading from Python: calibrate on the GelSlim ball presses of the shared samples,
then a held-out press gives numpy height, normals and contact arrays; bad input raises."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from conftest import samples_dir

import tacflow

GELSLIM = samples_dir() / "gelslim-ball-press"
# Assumed (the source does not say): a 1/4 inch ball, 0.06 mm per px (docs/depth.md).
BALL_MM = 6.35
MM_PER_PX = 0.06


def frames():
    ref = cv2.imread(str(GELSLIM / "ref.jpg"), cv2.IMREAD_COLOR)
    assert ref is not None, f"missing {GELSLIM}/ref.jpg"
    presses = [cv2.imread(str(GELSLIM / f"sample_{k}.jpg"), cv2.IMREAD_COLOR) for k in (3, 4, 6, 8, 9, 26)]
    assert all(p is not None for p in presses)
    return ref, presses


def test_calibrate_and_measure_a_held_out_press(tmp_path):
    ref, presses = frames()
    cal, reports = tacflow.calibrate_depth(ref, presses[1:], BALL_MM, MM_PER_PX, bgr=True)
    assert len(reports) == 5 and all(r["fitted"] for r in reports), reports
    assert (cal.width, cal.height) == (427, 320)
    path = tmp_path / "gelslim.tfdepth"
    cal.save(path)
    back = tacflow.DepthCalibration.load(path)
    assert back.to_bytes() == cal.to_bytes()
    est = tacflow.DepthEstimator(back, bgr=True)
    out = est.process(presses[0])
    h = out["height_mm"]
    assert h.shape == (320, 427) and h.dtype == np.float32
    assert out["normals"].shape == (320, 427, 3)
    assert out["contact"].dtype == np.bool_ and out["contact"].sum() == out["contact_px"] > 100
    assert out["max_height_mm"] == pytest.approx(float(h.max()))
    assert np.allclose(np.linalg.norm(out["normals"], axis=2), 1.0, atol=1e-4)
    assert out["backend"] == "cpu"


def test_bad_input_raises_clear_errors(tmp_path):
    ref, presses = frames()
    cal, _ = tacflow.calibrate_depth(ref, presses, BALL_MM, MM_PER_PX, bgr=True)
    est = tacflow.DepthEstimator(cal, bgr=True)
    with pytest.raises(tacflow.InvalidInputError, match="427x320"):
        est.process(np.zeros((240, 320, 3), np.uint8))
    data = bytearray(cal.to_bytes())
    data[8] += 1
    with pytest.raises(tacflow.InvalidInputError, match="version"):
        tacflow.DepthCalibration.from_bytes(bytes(data))
    with pytest.raises(tacflow.SourceError):
        tacflow.DepthCalibration.load(tmp_path / "missing.tfdepth")
    with pytest.raises(tacflow.InvalidInputError, match="ball diameter"):
        tacflow.calibrate_depth(ref, presses, -1.0, MM_PER_PX, bgr=True)
    with pytest.raises(tacflow.InvalidInputError, match="backend"):
        tacflow.DepthEstimator(cal, backend="tpu")
