"""tacflow: marker tracking for GelSight-style tactile sensors, from numpy.

Frames are ``(H, W, 3)`` ``uint8`` arrays (RGB; ``bgr=True`` for OpenCV's BGR). A
:class:`MarkerTracker` calibrates on a reference (no-contact) frame and turns each frame into a
:class:`TactileFrame`: per-marker displacements and the frame's Curl and divergence. Two sensors
give Diff through :func:`pair_features`; :class:`PlacingController` turns them into end-effector
velocities. Units: px of the input frame; displacements in the sensor frame (x right, z up);
curl and divergence dimensionless; times in s.

Example::

    import tacflow
    frames = tacflow.open("recording.avi")       # or a folder of frames, an MP4, a camera
    first, _ = next(frames)
    tracker = tacflow.MarkerTracker(first)       # the first frame as the reference
    for frame, meta in frames:
        print(meta["name"], tracker.process(frame, meta).curl)
"""

from __future__ import annotations

import os as _os
from typing import Iterable, Union

from ._errors import InvalidInputError, SourceError, TacflowError
from ._tacflow import (
    INFERRED,
    MATCHED,
    MISSING,
    PRESETS,
    Command,
    DepthCalibration,
    DepthEstimator,
    FrameSource,
    MarkerTracker,
    PairFeatures,
    PlacingController,
    TactileFrame,
    __version__,
    annotate,
    annotate_pair,
    calibrate_depth,
    monotonic_s,
    pair_features,
)
from ._tacflow import is_camera_name as _is_camera_name
from ._tacflow import open_source as _open_source

__all__ = [
    "Command",
    "DepthCalibration",
    "DepthEstimator",
    "FrameSource",
    "INFERRED",
    "InvalidInputError",
    "MATCHED",
    "MISSING",
    "PRESETS",
    "MarkerTracker",
    "PairFeatures",
    "PlacingController",
    "SourceError",
    "TacflowError",
    "TactileFrame",
    "__version__",
    "annotate",
    "annotate_pair",
    "calibrate_depth",
    "monotonic_s",
    "open",
    "pair_features",
]

#: File name endings of the still-image formats `open` reads.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")

PathLike = Union[str, "_os.PathLike[str]"]


def open(
    source: PathLike | Iterable[PathLike] | None = None,
    *,
    camera: str | None = None,
    bgr: bool = False,
    scale: int = 1,
    preset: str | None = None,
    realtime: bool = False,
    exclude: PathLike | None = None,
    stdin_rgb: tuple[int, int] | None = None,
    topic: str | None = None,
) -> FrameSource:
    """Opens frames for ``for frame, meta in tacflow.open(source)`` (the CLI's frame sources).

    ``source`` is one of:

    - an image file, a folder (its PNG/JPEG files in natural order: ``f_3`` before ``f_29``),
      a pattern with ``*`` or ``?`` in its file name, or a list of these;
    - an MJPEG AVI (read natively; a tacflow recording, i.e. an AVI with
      ``NAME.timestamps.csv`` beside it, replays its recorded sequence numbers and timestamps),
      a raw MJPEG stream (``.mjpg``, ``.mjpeg``), or any other video (MP4, ...) through the
      ``ffmpeg`` program (a :class:`SourceError` says what to install when it is missing);
    - a ROS 2 MCAP recording (``.mcap``: ``tacflow record --out NAME.mcap``, or a bag of a
      ``sensor_msgs/msg/CompressedImage`` or ``Image`` topic written by another tool;
      ``topic=`` picks the topic when it has several), each frame stamped with its message's
      header stamp;
    - ``"-"``: JPEG images on stdin (or raw RGB frames of ``stdin_rgb=(width, height)`` px);
    - a camera: a device path (``/dev/video0``, ``/dev/v4l/by-id/...``), ``videoN``, or a
      preset (``"gelsight-mini"`` or ``"gelsight-mini=/dev/video2"``: 3280 x 2464 MJPEG at
      25 frames/s, decoded at 1/8 DCT scale and cropped to the gel). ``camera=`` takes the
      same and also a part of a ``/dev/v4l/by-id`` name (e.g. ``"GelSight"``).

    Options: ``bgr`` gives BGR arrays (OpenCV); ``scale`` (1, 2, 4, 8) decodes JPEG frames at
    that fraction of their size in the DCT (other images are box-averaged alike); ``preset``
    decodes any source as that camera does (its scale and crop; excludes ``scale``);
    ``realtime`` replays recordings and videos at their recorded rate instead of as fast as
    they are read; ``exclude`` leaves that file (the reference frame) out of folders and
    patterns; ``topic`` is the image topic of an MCAP recording.

    Each item is ``(frame, meta)``: ``frame`` an ``(H, W, 3)`` ``uint8`` array, ``meta`` a dict
    with ``name`` (the file, or ``SOURCE#SEQUENCE``), ``sequence`` (from 0), ``timestamp_s``
    (capture time, s: when a camera's buffer was dequeued and the read time for image files,
    both on the :func:`monotonic_s` clock; the recorded time for a recording; the presentation
    time from the start for a video file), ``dropped_before`` (frames skipped or lost right
    before this one) and ``skipped_before`` (``(sequence, reason)`` of the frames skipped
    right before this one). A corrupt or truncated frame of a stream is skipped (never
    half-decoded) and reported there and in :attr:`FrameSource.skipped`; an unreadable image
    file the caller named raises :class:`InvalidInputError`. A missing file or device raises
    :class:`SourceError` (an ``OSError``).
    """
    if camera is not None:
        if source is not None:
            raise InvalidInputError("give either a source or camera=..., not both")
        return _open_source([], camera, bgr, scale, preset, realtime, _fs(exclude), stdin_rgb, topic)
    if source is None:
        raise InvalidInputError("no source given (a path, a list of paths, or camera=...)")
    if isinstance(source, (str, bytes)) or hasattr(source, "__fspath__"):
        paths = [_fs(source)]
    else:
        paths = [_fs(p) for p in source]
    if len(paths) == 1 and _is_camera_name(paths[0]):
        return _open_source([], paths[0], bgr, scale, preset, realtime, _fs(exclude), stdin_rgb, topic)
    return _open_source(paths, None, bgr, scale, preset, realtime, _fs(exclude), stdin_rgb, topic)


def _fs(p):
    return None if p is None else _os.fsdecode(_os.fspath(p))
