"""The ROS 2 types of tacflow's nodes as cyclonedds IDL structs, with ROS 2's DDS type names
(`pkg::msg::dds_::Name_`): what a C++ or Python node generated from the .msg files puts on the
wire. Field order and types follow ros/tacflow_msgs/msg/*.msg and the standard messages."""


from dataclasses import dataclass

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int32, sequence, uint8, uint32, uint64


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Bool(IdlStruct, typename="std_msgs::msg::dds_::Bool_"):
    data: bool


@dataclass
class CompressedImage(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
    header: Header
    format: str
    data: sequence[uint8]


@dataclass
class TruncatedImage(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
    """A malformed CompressedImage: the same type name, its `data` field missing."""

    header: Header
    format: str


@dataclass
class TactileFeatures(IdlStruct, typename="tacflow_msgs::msg::dds_::TactileFeatures_"):
    header: Header
    frame: str
    sequence: uint64
    dropped_before: uint64
    markers_reference: uint32
    markers_detected: uint32
    matched: uint32
    inferred: uint32
    missing: uint32
    mean_displacement_px: array[float32, 2]
    mean_displacement_mm: array[float32, 2]
    mm_per_px: float64
    curl: float32
    divergence: float32
    in_contact: bool
    contact_area_px2: float32
    contact_area_mm2: float32
    contact_centroid_px: array[float32, 2]
    stick_ratio: float32
    slip_px: float32
    partial_slip: bool
    gross_slip: bool
    flags: sequence[str]
    elapsed_ms: float64
    latency_ms: float64


@dataclass
class Marker(IdlStruct, typename="tacflow_msgs::msg::dds_::Marker_"):
    reference_px: array[float32, 2]
    position_px: array[float32, 2]
    displacement_px: array[float32, 2]
    state: uint8
    edge: bool
    curl: float32
    divergence: float32


@dataclass
class MarkerField(IdlStruct, typename="tacflow_msgs::msg::dds_::MarkerField_"):
    header: Header
    sequence: uint64
    markers: sequence[Marker]


@dataclass
class PairFeatures(IdlStruct, typename="tacflow_msgs::msg::dds_::PairFeatures_"):
    header: Header
    diff_px: float32
    diff_mm: float32
    curl: float32
    curl_left: float32
    curl_right: float32
    skew_ms: float64
    sequence_left: uint64
    sequence_right: uint64
    flags_left: sequence[str]
    flags_right: sequence[str]
    gross_slip_left: bool
    gross_slip_right: bool


@dataclass
class NodeState(IdlStruct, typename="tacflow_msgs::msg::dds_::NodeState_"):
    header: Header
    node: str
    taken: uint64
    published: uint64
    problem_kinds: sequence[str]
    problem_counts: sequence[uint64]
    last_problem: str


@dataclass
class PlacingState(IdlStruct, typename="tacflow_msgs::msg::dds_::PlacingState_"):
    header: Header
    state: str
    fault: str
    refused_kinds: sequence[str]
    refused_counts: sequence[uint64]
    steps: uint64


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header
    pose: Pose


@dataclass
class Wrench(IdlStruct, typename="geometry_msgs::msg::dds_::Wrench_"):
    force: Vector3
    torque: Vector3


@dataclass
class WrenchStamped(IdlStruct, typename="geometry_msgs::msg::dds_::WrenchStamped_"):
    header: Header
    wrench: Wrench


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclass
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header
    twist: Twist
