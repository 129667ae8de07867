#!/usr/bin/env python3
"""Writes the JPEG fixtures of tacflow-io's 1/8 DC decoder test
(crates/tacflow-io/tests/fixtures/jpeg-dc/): the bundled synthetic frame
samples/synthetic/frame_0005.png cropped to odd sizes and encoded by OpenCV (libjpeg) with
every sampling a camera writes, grey, and restart intervals; the decoder must equal
jpeg-decoder's 1/8 output on each. Needs opencv-python (cv2 >= 4.5.5).

usage: scripts/jpeg_dc_fixtures.py
"""
import pathlib

import cv2

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "crates/tacflow-io/tests/fixtures/jpeg-dc"
src = cv2.imread(str(ROOT / "samples/synthetic/frame_0005.png"), cv2.IMREAD_COLOR)
# A colour gradient across the gel so that the chroma planes vary.
h, w = src.shape[:2]
for y in range(h):
    src[y, :, 0] = (src[y, :, 0].astype(int) // 2 + y * 100 // h).clip(0, 255)
for x in range(w):
    src[:, x, 2] = (src[:, x, 2].astype(int) // 2 + x * 100 // w).clip(0, 255)

SAMPLINGS = {
    "444": cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444,
    "422": cv2.IMWRITE_JPEG_SAMPLING_FACTOR_422,
    "420": cv2.IMWRITE_JPEG_SAMPLING_FACTOR_420,
    "440": cv2.IMWRITE_JPEG_SAMPLING_FACTOR_440,
}
SIZES = [(333, 251), (64, 48), (17, 9), (8, 8), (9, 23)]
OUT.mkdir(parents=True, exist_ok=True)
for old in OUT.glob("*.jpg"):
    old.unlink()
for (cw, ch) in SIZES:
    crop = src[:ch, :cw]
    for name, factor in SAMPLINGS.items():
        for rst in (0, 1, 3):
            params = [cv2.IMWRITE_JPEG_QUALITY, 90, cv2.IMWRITE_JPEG_SAMPLING_FACTOR, factor]
            if rst:
                params += [cv2.IMWRITE_JPEG_RST_INTERVAL, rst]
            cv2.imwrite(str(OUT / f"{cw}x{ch}-{name}-rst{rst}.jpg"), crop, params)
    grey = cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY)
    cv2.imwrite(str(OUT / f"{cw}x{ch}-grey-rst0.jpg"), grey, [cv2.IMWRITE_JPEG_QUALITY, 90])
    cv2.imwrite(str(OUT / f"{cw}x{ch}-grey-rst2.jpg"), grey,
                [cv2.IMWRITE_JPEG_QUALITY, 90, cv2.IMWRITE_JPEG_RST_INTERVAL, 2])
    # Progressive: left to the general decoder (the test checks that it is).
    cv2.imwrite(str(OUT / f"{cw}x{ch}-progressive.jpg"), crop,
                [cv2.IMWRITE_JPEG_QUALITY, 90, cv2.IMWRITE_JPEG_PROGRESSIVE, 1])
print(f"{len(list(OUT.glob('*.jpg')))} fixtures in {OUT}")
