"""OpenCV frames: BGR input with bgr=True gives the RGB result; ROI views work; annotate keeps
the channel order."""

from __future__ import annotations

import cv2
import numpy as np

import tacflow
from conftest import gsmini

TIMING = ("elapsed_ms", "stage_ms")


def strip(d):
    return {k: v for k, v in d.items() if k not in TIMING}


def test_bgr_frames_from_cv2_equal_rgb_frames_from_tacflow(gsmini_ref, gsmini_press):
    ref_bgr = cv2.imread(str(gsmini(0)), cv2.IMREAD_COLOR)
    press_bgr = cv2.imread(str(gsmini(100)), cv2.IMREAD_COLOR)
    # PNG is lossless: OpenCV's pixels are tacflow's, channels reversed.
    np.testing.assert_array_equal(ref_bgr[:, :, ::-1], gsmini_ref)
    bgr = tacflow.MarkerTracker(ref_bgr, bgr=True)
    rgb = tacflow.MarkerTracker(gsmini_ref)
    assert strip(bgr.process(press_bgr).to_dict()) == strip(rgb.process(gsmini_press).to_dict())
    # Feeding BGR to an RGB tracker is a different image, not the same numbers.
    assert bgr.marker_count == rgb.marker_count


def test_cv2_cvtcolor_and_roi_views(gsmini_ref, gsmini_press):
    ref_bgr = cv2.cvtColor(gsmini_ref, cv2.COLOR_RGB2BGR)
    press_bgr = cv2.cvtColor(gsmini_press, cv2.COLOR_RGB2BGR)
    # A region of interest of a larger OpenCV frame: a strided view, no copy on the caller's side.
    canvas = np.zeros((300, 400, 3), np.uint8)
    canvas[30:270, 40:360] = press_bgr
    roi = canvas[30:270, 40:360]
    assert not roi.flags["C_CONTIGUOUS"]
    t = tacflow.MarkerTracker(ref_bgr, bgr=True, track=False)
    a = t.process(press_bgr).to_dict()
    b = t.process(roi).to_dict()
    assert strip(a) | {"index": 0} == strip(b) | {"index": 0}


def test_annotate_keeps_bgr(gsmini_ref, gsmini_press):
    ref_bgr = gsmini_ref[:, :, ::-1].copy()
    press_bgr = gsmini_press[:, :, ::-1].copy()
    f = tacflow.MarkerTracker(ref_bgr, bgr=True).process(press_bgr)
    drawn_bgr = tacflow.annotate(press_bgr, f, bgr=True)
    drawn_rgb = tacflow.annotate(gsmini_press, f)
    np.testing.assert_array_equal(drawn_bgr[:, :, ::-1], drawn_rgb)
    ok, png = cv2.imencode(".png", drawn_bgr)
    assert ok and len(png) > 1000
