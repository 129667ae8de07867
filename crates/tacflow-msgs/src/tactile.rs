//! tacflow's own messages, the ROS package `tacflow_msgs` (`ros/tacflow_msgs/msg/*.msg`). Keep every
//! struct in sync with its `.msg` file: same fields, same order, same types (a test checks).

use serde::{Deserialize, Serialize};

use crate::schema::message;
use crate::std_msgs::Header;

/// `tacflow_msgs/msg/TactileFeatures`: one frame's features, as one line of `tacflow
/// features`. Sensor frame x right, z up; unknown values NaN (see `flags`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TactileFeatures {
    /// stamp: capture time (s, monotonic clock); frame_id: the sensor.
    pub header: Header,
    /// The frame's name in its source.
    pub frame: String,
    /// The frame's position in its source's stream, from 0.
    pub sequence: u64,
    /// Frames lost right before this one.
    pub dropped_before: u64,
    /// Markers found in the reference frame.
    pub markers_reference: u32,
    /// Dots accepted by detection in this frame.
    pub markers_detected: u32,
    /// Markers matched to a dot of this frame.
    pub matched: u32,
    /// Markers placed by their matched neighbours' motion.
    pub inferred: u32,
    /// Markers neither matched nor inferred.
    pub missing: u32,
    /// Mean displacement of the matched markers `[dx, dz]`, px; NaN when none.
    pub mean_displacement_px: [f32; 2],
    /// The same in mm of gel; NaN without a scale.
    pub mean_displacement_mm: [f32; 2],
    /// mm of gel per px; NaN without a scale.
    pub mm_per_px: f64,
    /// Mean curl (the paper's Curl), dimensionless; NaN without a field.
    pub curl: f32,
    /// Mean divergence, dimensionless; NaN without a field.
    pub divergence: f32,
    /// Anything touches the gel (with hysteresis over the stream).
    pub in_contact: bool,
    /// Contact area, px² of the input frame; 0 without contact.
    pub contact_area_px2: f32,
    /// Contact area, mm²; NaN without a scale or a contact.
    pub contact_area_mm2: f32,
    /// Contact centroid `[x, y]`, image px (x right, y down); NaN without contact.
    pub contact_centroid_px: [f32; 2],
    /// Share of the contact's markers that follow the stick motion, 0 to 1; NaN when unknown.
    pub stick_ratio: f32,
    /// The footprint's slide against the gel, px; NaN when unknown.
    pub slip_px: f32,
    /// The stick share fell below its threshold.
    pub partial_slip: bool,
    /// The contact slides against the gel.
    pub gross_slip: bool,
    /// The names of the set flags; empty for a clear frame.
    pub flags: Vec<String>,
    /// Wall time of the tracker on this frame, ms.
    pub elapsed_ms: f64,
    /// From the frame's receipt to its features, ms.
    pub latency_ms: f64,
}
message!(
    TactileFeatures,
    "tacflow_msgs/msg/TactileFeatures",
    "../../ros/tacflow_msgs/msg/TactileFeatures.msg",
    [Header]
);

/// `tacflow_msgs/msg/Marker`: one reference marker in one frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// Position in the reference frame, px, image axes (x right, y down).
    pub reference_px: [f32; 2],
    /// Position in this frame, px, image axes.
    pub position_px: [f32; 2],
    /// Displacement `[dx, dz]`, px, sensor frame.
    pub displacement_px: [f32; 2],
    /// [`Marker::MATCHED`], [`Marker::INFERRED`] or [`Marker::MISSING`].
    pub state: u8,
    /// The dot touches the image border in the reference.
    pub edge: bool,
    /// Local curl, dimensionless; NaN without enough matched neighbours.
    pub curl: f32,
    /// Local divergence, dimensionless; NaN as `curl`.
    pub divergence: f32,
}
message!(
    Marker,
    "tacflow_msgs/msg/Marker",
    "../../ros/tacflow_msgs/msg/Marker.msg",
    []
);

impl Marker {
    /// `state`: matched to a dot of this frame.
    pub const MATCHED: u8 = 0;
    /// `state`: placed by its matched neighbours' motion.
    pub const INFERRED: u8 = 1;
    /// `state`: neither matched nor inferred.
    pub const MISSING: u8 = 2;
}

/// `tacflow_msgs/msg/MarkerField`: every reference marker of one frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkerField {
    /// As in [`TactileFeatures`].
    pub header: Header,
    /// The frame's position in its source's stream.
    pub sequence: u64,
    /// The markers, in the reference's order.
    pub markers: Vec<Marker>,
}
message!(
    MarkerField,
    "tacflow_msgs/msg/MarkerField",
    "../../ros/tacflow_msgs/msg/MarkerField.msg",
    [Header, Marker]
);

/// `tacflow_msgs/msg/PairFeatures`: two sensors' Diff and Curl, in the left sensor's frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PairFeatures {
    /// stamp: the mean of the two capture times; frame_id: the pair node's.
    pub header: Header,
    /// Diff (eq. 4): mean dz of the left sensor minus the right's, px; NaN when unknown.
    pub diff_px: f32,
    /// Diff in mm; NaN when either sensor has no scale.
    pub diff_mm: f32,
    /// Mean of the two curls (the right's mirrored when asked), dimensionless.
    pub curl: f32,
    /// The left sensor's curl.
    pub curl_left: f32,
    /// The right sensor's curl in the left's frame.
    pub curl_right: f32,
    /// Left capture time minus right, ms.
    pub skew_ms: f64,
    /// The left frame's sequence number.
    pub sequence_left: u64,
    /// The right frame's sequence number.
    pub sequence_right: u64,
    /// The left frame's flags.
    pub flags_left: Vec<String>,
    /// The right frame's flags.
    pub flags_right: Vec<String>,
    /// The left sensor's contact slides against its gel.
    pub gross_slip_left: bool,
    /// The right sensor's contact slides against its gel.
    pub gross_slip_right: bool,
}
message!(
    PairFeatures,
    "tacflow_msgs/msg/PairFeatures",
    "../../ros/tacflow_msgs/msg/PairFeatures.msg",
    [Header]
);

/// `tacflow_msgs/msg/PlacingState`: the placing controller node's state, per control step.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlacingState {
    /// stamp: the step's time.
    pub header: Header,
    /// "hold", "descend", "place", "release", "done" or "fault".
    pub state: String,
    /// Why the step commanded no motion, empty when it moved.
    pub fault: String,
    /// The kinds of input refused so far.
    pub refused_kinds: Vec<String>,
    /// How many of each kind, as `refused_kinds`.
    pub refused_counts: Vec<u64>,
    /// Steps since the node started.
    pub steps: u64,
}
message!(
    PlacingState,
    "tacflow_msgs/msg/PlacingState",
    "../../ros/tacflow_msgs/msg/PlacingState.msg",
    [Header]
);

/// `tacflow_msgs/msg/NodeState`: a node's counters of what it took, published and could not
/// use.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NodeState {
    /// stamp: when the state was taken.
    pub header: Header,
    /// "sensor" or "pair".
    pub node: String,
    /// Frames or messages taken in.
    pub taken: u64,
    /// Messages published on the main topic.
    pub published: u64,
    /// The kinds of input that could not be used.
    pub problem_kinds: Vec<String>,
    /// How many of each kind, as `problem_kinds`.
    pub problem_counts: Vec<u64>,
    /// The newest problem, in words.
    pub last_problem: String,
}
message!(
    NodeState,
    "tacflow_msgs/msg/NodeState",
    "../../ros/tacflow_msgs/msg/NodeState.msg",
    [Header]
);
