"""tacflow: marker tracking for GelSight-style tactile sensors, from numpy.

Frames are ``(H, W, 3)`` ``uint8`` arrays (RGB; ``bgr=True`` for OpenCV's BGR). A
:class:`MarkerTracker` calibrates on a reference (no-contact) frame and turns each frame into a
:class:`TactileFrame`: per-marker displacements and the frame's Curl and divergence. Two sensors
give Diff through :func:`pair_features`; :class:`PlacingController` turns them into end-effector
velocities. Units: px of the input frame; displacements in the sensor frame (x right, z up);
curl and divergence dimensionless; times in s.

Example::

    import tacflow
    frames = tacflow.open("recording/")          # a folder of PNG/JPEG frames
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
    Command,
    FrameSource,
    MarkerTracker,
    PairFeatures,
    PlacingController,
    TactileFrame,
    __version__,
    annotate,
    annotate_pair,
    monotonic_s,
    pair_features,
)
from ._tacflow import open_images as _open_images

__all__ = [
    "Command",
    "FrameSource",
    "INFERRED",
    "InvalidInputError",
    "MATCHED",
    "MISSING",
    "MarkerTracker",
    "PairFeatures",
    "PlacingController",
    "SourceError",
    "TacflowError",
    "TactileFrame",
    "__version__",
    "annotate",
    "annotate_pair",
    "monotonic_s",
    "open",
    "pair_features",
]

#: File name endings of the image formats `open` reads.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")

PathLike = Union[str, "_os.PathLike[str]"]


def open(source: PathLike | Iterable[PathLike], *, bgr: bool = False) -> FrameSource:
    """Opens frames for ``for frame, meta in tacflow.open(source)``.

    ``source``: an image file, a folder (its PNG/JPEG files sorted by name), a pattern with
    ``*`` or ``?`` in its file name, or a list of these. Frames are ``(H, W, 3)`` ``uint8``
    arrays, RGB (BGR with ``bgr=True``); ``meta`` is a dict with ``name``, ``sequence``,
    ``timestamp_s`` (s, :func:`monotonic_s` clock) and ``dropped_before``.

    Videos, tacflow recordings and cameras come with the ``tacflow-io`` frame sources; this
    build raises :class:`SourceError` for them rather than guess.
    """
    if isinstance(source, (str, bytes)) or hasattr(source, "__fspath__"):
        paths = [source]
    else:
        paths = list(source)
    resolved = []
    for p in paths:
        p = _os.fsdecode(_os.fspath(p))
        name = _os.path.basename(p)
        has_pattern = "*" in name or "?" in name
        if not has_pattern and not _os.path.isdir(p) and _os.path.exists(p):
            if not p.lower().endswith(IMAGE_SUFFIXES):
                raise SourceError(
                    f"cannot open {p}: only PNG/JPEG image files, folders of them and * patterns "
                    "are supported by this build (videos, recordings and cameras need the "
                    "tacflow-io frame sources)"
                )
        resolved.append(p)
    return _open_images(resolved, bgr)
