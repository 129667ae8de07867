"""backend="gpu" (WGSL compute shaders through wgpu) from Python gives the CPU backend's numbers
within the tolerances the Rust GPU tests use (tacflow-test-support). CI runs it on Mesa's
lavapipe. Without a GPU adapter it FAILS, unless TACFLOW_ALLOW_NO_GPU=1 says to skip it (with a
loud notice), as the Rust GPU tests do."""

from __future__ import annotations

import os

import numpy as np
import pytest

import tacflow
from conftest import gsmini, load

POSITION_TOL_PX = 0.02  # marker positions, px
FIELD_TOL = 1e-4  # per-marker curl and divergence
MEAN_TOL = 1e-5  # frame means


def gpu_tracker(ref):
    try:
        return tacflow.MarkerTracker(ref, backend="gpu")
    except tacflow.TacflowError as e:
        if os.environ.get("TACFLOW_ALLOW_NO_GPU") == "1":
            pytest.skip(f"!!! SKIPPED: no GPU adapter ({e}); TACFLOW_ALLOW_NO_GPU=1 is set")
        raise


def test_gpu_backend_matches_cpu_on_real_frames():
    ref = load(gsmini(0))
    gpu = gpu_tracker(ref)
    cpu = tacflow.MarkerTracker(ref)
    assert gpu.backend == "gpu" and gpu.adapter
    for i in (20, 80, 120, 190):
        frame = load(gsmini(i))
        g, c = gpu.process(frame), cpu.process(frame)
        assert g.backend == "gpu" and c.backend == "cpu"
        np.testing.assert_array_equal(g.state, c.state)
        np.testing.assert_allclose(g.position_px, c.position_px, atol=POSITION_TOL_PX)
        np.testing.assert_allclose(g.marker_curl, c.marker_curl, atol=FIELD_TOL, equal_nan=True)
        assert abs(g.curl - c.curl) < MEAN_TOL and g.flags == c.flags
