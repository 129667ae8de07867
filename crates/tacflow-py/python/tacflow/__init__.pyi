from __future__ import annotations

import os
from typing import Iterable, Optional, Tuple, Union

from ._errors import InvalidInputError as InvalidInputError
from ._errors import SourceError as SourceError
from ._errors import TacflowError as TacflowError
from ._tacflow import INFERRED as INFERRED
from ._tacflow import MATCHED as MATCHED
from ._tacflow import MISSING as MISSING
from ._tacflow import PRESETS as PRESETS
from ._tacflow import Command as Command
from ._tacflow import DepthCalibration as DepthCalibration
from ._tacflow import DepthEstimator as DepthEstimator
from ._tacflow import FrameSource as FrameSource
from ._tacflow import MarkerTracker as MarkerTracker
from ._tacflow import PairFeatures as PairFeatures
from ._tacflow import PlacingController as PlacingController
from ._tacflow import TactileFrame as TactileFrame
from ._tacflow import __version__ as __version__
from ._tacflow import annotate as annotate
from ._tacflow import annotate_pair as annotate_pair
from ._tacflow import calibrate_depth as calibrate_depth
from ._tacflow import monotonic_s as monotonic_s
from ._tacflow import pair_features as pair_features

IMAGE_SUFFIXES: tuple[str, ...]
PathLike = Union[str, os.PathLike[str]]

def open(
    source: Union[PathLike, Iterable[PathLike], None] = None,
    *,
    camera: Optional[str] = None,
    bgr: bool = False,
    scale: int = 1,
    preset: Optional[str] = None,
    realtime: bool = False,
    exclude: Optional[PathLike] = None,
    stdin_rgb: Optional[Tuple[int, int]] = None,
    topic: Optional[str] = None,
) -> FrameSource:
    """Frames of image files, folders, patterns, videos (MJPEG AVI, raw MJPEG, MP4 and more
    through ffmpeg), tacflow recordings, ROS 2 MCAP recordings, stdin or a camera: ``for frame, meta in open(...)``."""
