"""Type stubs of the Rust extension module ``tacflow._tacflow`` (re-exported by ``tacflow``)."""

from __future__ import annotations

import os
from typing import Any, Iterator, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

#: ``TactileFrame.state`` codes.
MATCHED: int
INFERRED: int
MISSING: int

ImageArray = npt.NDArray[np.uint8]
"""An (H, W, 3) uint8 frame, RGB (or BGR where ``bgr=True``): what tacflow returns."""

ImageInput = npt.ArrayLike
"""A frame tacflow takes, as the stubs type it: an array-like, so that OpenCV's ``cv2.Mat`` /
``MatLike`` and ``ndarray[integer]`` pass mypy. At run time it must be a numpy array (a
``cv2.Mat`` is one) of shape (H, W, 3) and dtype uint8, not masked: anything else raises
InvalidInputError, as the stubs cannot state a dtype."""

FloatArray = npt.NDArray[np.float64]

class MarkerTracker:
    """Tracks the markers of one tactile sensor against its reference (no-contact) frame.

    ``reference``: (H, W, 3) uint8, RGB or (``bgr=True``) BGR, contiguous or a strided view.
    ``backend``: "cpu", "gpu" or "auto". ``track``: follow each frame from the previous one.
    Raises InvalidInputError (a ValueError) for a wrong array or a frame without a marker
    lattice, TacflowError for a GPU that cannot be opened.
    """

    def __init__(
        self,
        reference: ImageInput,
        backend: str = "cpu",
        track: bool = True,
        bgr: bool = False,
    ) -> None: ...
    def process(
        self, frame: ImageInput, meta: Optional[Mapping[str, Any]] = None
    ) -> TactileFrame:
        """One frame of the reference's size and channel order; releases the GIL."""
    def reset(self) -> None:
        """Forget the sequence; the next frame is index 0, matched against the reference."""
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def bgr(self) -> bool: ...
    @property
    def marker_count(self) -> int:
        """Reference markers found by calibration."""
    @property
    def dot_diameter_px(self) -> float:
        """Marker dot diameter, input px."""
    @property
    def spacing_px(self) -> float:
        """Marker lattice spacing (nearest-neighbour distance), input px."""
    @property
    def downscale(self) -> int: ...
    @property
    def backend(self) -> str:
        """"cpu" or "gpu"."""
    @property
    def backend_notice(self) -> Optional[str]: ...
    @property
    def adapter(self) -> Optional[str]: ...
    @property
    def reference_px(self) -> FloatArray:
        """(N, 2) reference marker positions, px, image axes (x right, y down)."""

class TactileFrame:
    """The features of one frame. Displacements px, sensor frame (x right, z up); positions px,
    image axes; curl and divergence dimensionless."""

    @property
    def index(self) -> int: ...
    @property
    def curl(self) -> Optional[float]:
        """Mean curl (the paper's Curl), None without a valid field."""
    @property
    def divergence(self) -> Optional[float]: ...
    @property
    def mean_displacement_px(self) -> Optional[FloatArray]:
        """(2,) [dx, dz] px, None when no marker matched."""
    @property
    def matched(self) -> int: ...
    @property
    def inferred(self) -> int: ...
    @property
    def missing(self) -> int: ...
    @property
    def markers_reference(self) -> int: ...
    @property
    def markers_detected(self) -> int: ...
    @property
    def field_markers(self) -> int: ...
    @property
    def flags(self) -> list[str]:
        """Names of what is wrong with this frame, a subset of "no_markers", "low_match",
        "no_field", "dot_overflow", "tracking_lost", "foreign_pattern", "shading_changed",
        "faint_dots", "mirrored", "image_damaged"; empty when the frame can be acted on."""
    @property
    def is_clear(self) -> bool: ...
    @property
    def timestamp_s(self) -> Optional[float]:
        """Capture time (s, monotonic) when the frame came from a source."""
    @property
    def name(self) -> Optional[str]: ...
    @property
    def backend(self) -> Optional[str]: ...
    @property
    def elapsed_ms(self) -> float: ...
    @property
    def reference_px(self) -> FloatArray:
        """(N, 2) px, image axes."""
    @property
    def position_px(self) -> FloatArray:
        """(N, 2) px, image axes."""
    @property
    def displacement_px(self) -> FloatArray:
        """(N, 2) [dx, dz] px, sensor frame."""
    @property
    def state(self) -> npt.NDArray[np.uint8]:
        """(N,) MATCHED, INFERRED or MISSING."""
    @property
    def edge(self) -> npt.NDArray[np.bool_]: ...
    @property
    def marker_curl(self) -> FloatArray:
        """(N,) local curl, NaN where none."""
    @property
    def marker_divergence(self) -> FloatArray:
        """(N,) local divergence, NaN where none."""
    @property
    def in_contact(self) -> bool:
        """Something touches the gel (a mask of a lattice cell or more, no bad-frame flag)."""
    @property
    def contact_area_px2(self) -> float:
        """Area of the contact mask, px^2."""
    @property
    def contact_centroid_px(self) -> Optional[FloatArray]:
        """(2,) [x, y] px, image axes; None without a mask."""
    @property
    def contact_axes_px(self) -> Optional[FloatArray]:
        """(2,) [major, minor] semi-axes of the mask's ellipse, px."""
    @property
    def contact_orientation_rad(self) -> Optional[float]:
        """Major axis direction, rad, counter-clockwise (sensor frame); None when round."""
    @property
    def contact_shading(self) -> Optional[float]:
        """Mean shading change inside the mask, intensity levels (0-255)."""
    @property
    def contact_markers(self) -> int: ...
    @property
    def stick_ratio(self) -> Optional[float]:
        """Fraction of the contact's markers following the stick motion; None under 4."""
    @property
    def slip_score(self) -> Optional[float]:
        """RMS residual from the stick motion, lattice spacings."""
    @property
    def stick_rotation_rad(self) -> Optional[float]: ...
    @property
    def stick_translation_px(self) -> Optional[FloatArray]:
        """(2,) [dx, dz] px, sensor frame, at the contact's centroid."""
    @property
    def slip_px(self) -> Optional[float]:
        """Slide of the contact's footprint against the gel, px (sequences only)."""
    @property
    def partial_slip(self) -> bool: ...
    @property
    def gross_slip(self) -> bool: ...
    @property
    def contact_curl(self) -> Optional[float]: ...
    @property
    def contact_divergence(self) -> Optional[float]: ...
    @property
    def contact_mask(self) -> npt.NDArray[np.bool_]:
        """(rows, columns) of cells of ``contact_cell_px`` px."""
    @property
    def contact_cell_px(self) -> int: ...
    def to_dict(self, frame: Optional[str] = None, markers: bool = True) -> dict[str, Any]:
        """One line of ``tacflow features --markers`` as a dict."""
    def __len__(self) -> int: ...

class PairFeatures:
    """Two sensors' features in sensor 1's tactile frame."""

    @property
    def diff_px(self) -> Optional[float]:
        """Mean z-displacement of sensor 1 minus sensor 2, px (paper eq. 4)."""
    @property
    def curl(self) -> Optional[float]: ...
    @property
    def curl_first(self) -> Optional[float]: ...
    @property
    def curl_second(self) -> Optional[float]: ...
    @property
    def frames_clear(self) -> bool: ...
    @property
    def gross_slip(self) -> bool:
        """Either frame reported gross slip."""
    def to_dict(self) -> dict[str, Optional[float]]: ...

def pair_features(
    first: TactileFrame, second: TactileFrame, mirror_second: bool = True
) -> PairFeatures: ...
def annotate(
    frame: ImageInput,
    features: TactileFrame,
    *,
    name: str = "",
    arrow_scale: float = 8.0,
    bgr: bool = False,
) -> ImageArray:
    """The CLI's drawing (arrows on the frame, features and name in a band below it) as a new
    (H + band, W, 3) uint8 array; its top H rows are the frame with the arrows."""
def annotate_pair(
    left: ImageInput,
    left_features: TactileFrame,
    right: ImageInput,
    right_features: TactileFrame,
    pair: PairFeatures,
    *,
    mirror_right: bool = True,
    arrow_scale: float = 8.0,
    left_name: str = "",
    right_name: str = "",
    bgr: bool = False,
) -> ImageArray: ...

Vector = Union[Sequence[float], FloatArray]

class Command:
    """What one controller step commands."""

    @property
    def twist_ee(self) -> FloatArray:
        """(6,) vx, vy, vz m/s, wx, wy, wz rad/s, EE frame."""
    @property
    def twist_base(self) -> FloatArray: ...
    @property
    def open_gripper(self) -> bool: ...
    @property
    def gripper(self) -> str:
        """"open" or "closed"."""
    @property
    def state(self) -> str: ...
    @property
    def stop_reason(self) -> Optional[str]:
        """Why motion is stopped (a fault or the tactile watchdog), in words, or None."""
    @property
    def stop_kind(self) -> Optional[str]:
        """The Rust ``StopReason`` variant, e.g. "NonUnitRotation", "StaleFt", or None."""
    @property
    def is_fault(self) -> bool: ...
    @property
    def refused(self) -> Optional[str]:
        """Why this step's tactile sample was refused (not used), in words, or None."""
    @property
    def refused_kind(self) -> Optional[str]:
        """The Rust ``SampleRefusal`` variant ("FromTheFuture", "Stale", "OutOfOrder",
        "NotUsable", "Implausible", "Frozen"), or None."""
    @property
    def transitions(self) -> list[Tuple[str, str, float, str]]: ...
    @property
    def time_s(self) -> float: ...
    @property
    def residual(self) -> Optional[Tuple[float, float]]: ...
    def to_dict(self) -> dict[str, Any]: ...

class PlacingController:
    """The stable-placing controller; ``source`` "tactile" (Curl/Diff) or "ft" (baseline).

    Inputs reach the Rust controller as given, never repaired: it refuses from Python exactly
    what it refuses from Rust, with the same fault."""

    UNIT_QUATERNION_TOLERANCE: float
    """1e-6: the controller's tolerance on ``| |q| - 1 |`` for ``ee_in_base``, applied to a
    quaternion's norm and, for a 3x3 matrix, to the square root of each singular value."""

    def __init__(
        self,
        source: str = "tactile",
        *,
        control_rate_hz: Optional[float] = None,
        hold_duration_s: Optional[float] = None,
        descend_speed_m_s: Optional[float] = None,
        contact_force_n: Optional[float] = None,
        target_force_n: Optional[float] = None,
        place_timeout_s: Optional[float] = None,
        curl_to_torque_nm: Optional[float] = None,
        diff_to_torque_nm_per_px: Optional[float] = None,
        max_tactile_age_s: Optional[float] = None,
        stop_on_gross_slip: bool = False,
    ) -> None:
        """``stop_on_gross_slip``: a tactile sample (a ``PairFeatures``) whose frames report
        gross slip stops Descend or Place with a latched fault ("GrossSlip")."""
    def step(
        self,
        ee_in_base: Union[Vector, Sequence[Sequence[float]], npt.NDArray[np.float64]],
        ft_raw: Vector,
        tactile: Union[
            None,
            PairFeatures,
            Tuple[PairFeatures, float],
            Tuple[float, float],
            Tuple[float, float, float],
        ] = None,
        dt: Optional[float] = None,
        time_s: Optional[float] = None,
        ft_stamp_s: Optional[float] = None,
    ) -> Command:
        """``ee_in_base`` quaternion (x, y, z, w) or 3x3 matrix (columns the EE axes in the
        base frame), taken as given: a quaternion is not normalised, a matrix not
        orthonormalised. Either is refused (Fault "ee_in_base is not a unit quaternion (norm
        N)", ``stop_kind`` "NonUnitRotation") unless it is a rotation within
        ``UNIT_QUATERNION_TOLERANCE``: ``| |q| - 1 | <= 1e-6``; for a matrix, the square root
        of each singular value within 1e-6 of 1 (singular values within about 1 +- 2e-6) and
        det > 0, well outside forward kinematics' rounding (1e-15 in float64, 1e-7 in
        float32). A matrix reports the norm of the quaternion that scales alike: sqrt(k) for a
        rotation scaled by k; 0 for a zero, singular or reflected matrix; its worst axis's for
        a shear.

        ``ft_raw`` (fx, fy, fz, tx, ty, tz) N, N m; ``tactile`` a PairFeatures, (PairFeatures,
        captured_s) or (curl, diff_px[, captured_s]) (Curl and Diff are float32 in the
        controller); ``time_s`` the step's time, s on a monotonic clock (default: previous step
        + ``dt``, ``dt`` defaulting to ``nominal_dt_s``; not both); ``ft_stamp_s`` when
        ``ft_raw`` was measured (default ``time_s``); a tactile sample without a capture time
        is taken as captured at ``time_s``. Numbers must be real (int, float, numpy integer or
        float): a bool, complex, string or wrongly shaped array raises InvalidInputError.
        NaN, infinities, non-rotations and stale, out-of-order or frozen data never raise: the
        controller stops with a reason."""
    def reset(self) -> None: ...
    @property
    def state(self) -> str: ...
    @property
    def time_s(self) -> float: ...
    @property
    def nominal_dt_s(self) -> float: ...
    @property
    def source(self) -> str: ...

class FrameSource:
    """Iterator of ``(frame, meta)`` over a frame source (see ``tacflow.open``).

    ``meta``: ``name`` (str), ``sequence`` (int), ``timestamp_s`` (float, s),
    ``dropped_before`` (int), ``skipped_before`` (list of ``(sequence, reason)``)."""

    def __iter__(self) -> FrameSource: ...
    def __next__(self) -> Tuple[ImageArray, dict[str, Any]]:
        """The next frame; waits for it in short slices, so that Ctrl-C raises
        ``KeyboardInterrupt`` and ``close()`` from another thread ends the wait."""
    def __len__(self) -> int:
        """Frames left (image files only; TypeError for other sources and once closed)."""
    @property
    def skipped(self) -> list[Tuple[int, str]]:
        """``(sequence, reason)`` of every frame skipped so far (corrupt, truncated, resized)."""
    @property
    def gaps(self) -> list[Tuple[float, str]]:
        """``(gap_s, reason)`` of every interruption so far (a camera that went away), s."""
    @property
    def description(self) -> str:
        """What the source reads."""
    @property
    def notes(self) -> list[str]:
        """How the source was read (a recording without its index read by scanning, a damaged
        index); empty for a whole file."""
    @property
    def is_live(self) -> bool:
        """Whether frames come from a live camera."""
    @property
    def fps(self) -> Optional[float]:
        """Nominal frame rate, frames/s, when the source states one."""
    def close(self) -> None:
        """Stops the source (ends ffmpeg, releases a camera); iteration ends, also a ``next``
        waiting in another thread."""
    def __enter__(self) -> FrameSource: ...
    def __exit__(self, *args: Any) -> None: ...

#: Camera preset names (``"gelsight-mini"``).
PRESETS: Tuple[str, ...]

def open_source(
    paths: Sequence[Union[str, os.PathLike[str]]],
    camera: Optional[str] = None,
    bgr: bool = False,
    scale: int = 1,
    preset: Optional[str] = None,
    realtime: bool = False,
    exclude: Optional[Union[str, os.PathLike[str]]] = None,
    stdin_rgb: Optional[Tuple[int, int]] = None,
    topic: Optional[str] = None,
) -> FrameSource: ...
def is_camera_name(spec: str) -> bool:
    """Whether a positional source names a camera (a ``/dev/`` path, ``videoN`` or a preset
    name, optionally ``PRESET=DEVICE``) rather than a file: no file or folder of that name
    exists."""
def monotonic_s() -> float:
    """Seconds on tacflow's monotonic clock (CLOCK_MONOTONIC since its first use)."""

class DepthCalibration:
    """A depth calibration: the lookup table from colour change to surface gradient of one
    sensor. Made by ``calibrate_depth``, ``DepthCalibration.load`` or ``from_bytes``."""

    @staticmethod
    def load(path: Union[str, os.PathLike[str]]) -> DepthCalibration:
        """Reads a ``.tfdepth`` file; other format versions and damaged files raise
        InvalidInputError, an unreadable file SourceError."""
    @staticmethod
    def from_bytes(data: bytes) -> DepthCalibration: ...
    def save(self, path: Union[str, os.PathLike[str]]) -> None:
        """Writes the calibration (replacing a file there)."""
    def to_bytes(self) -> bytes: ...
    @property
    def width(self) -> int:
        """Frame width, px."""
    @property
    def height(self) -> int:
        """Frame height, px."""
    @property
    def mm_per_px(self) -> float: ...
    @property
    def ball_diameter_mm(self) -> float: ...
    @property
    def presses(self) -> list[dict[str, Any]]:
        """The fitted presses: ``center_px`` (x, y), ``contact_radius_px``, ``depth_mm``."""

def calibrate_depth(
    reference: ImageInput,
    presses: Sequence[ImageInput],
    ball_diameter_mm: float,
    mm_per_px: float,
    lut_bins: int = 32,
    bgr: bool = False,
) -> Tuple[DepthCalibration, list[dict[str, Any]]]:
    """Calibrates depth from a reference frame and ball presses; returns the calibration and
    one report dict per press (``fitted`` True with ``center_px``, ``contact_radius_px``,
    ``depth_mm``, or False with ``refused``: the reason)."""

class DepthEstimator:
    """Height maps of frames of a calibrated sensor (all per-frame work on ``backend``)."""

    def __init__(
        self, calibration: DepthCalibration, backend: str = "cpu", bgr: bool = False
    ) -> None: ...
    def process(self, frame: ImageInput) -> dict[str, Any]:
        """``height_mm`` (H, W) float32 mm (positive into the gel), ``normals`` (H, W, 3)
        float32 (camera frame x right, y down, z into the gel; toward the camera),
        ``contact`` (H, W) bool, ``max_height_mm``, ``noise_mm``, ``contact_px``,
        ``backend``."""
    @property
    def backend_notice(self) -> Optional[str]: ...
