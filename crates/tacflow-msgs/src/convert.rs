//! tacflow's results as messages: a [`FeatureRecord`] (one line of `tacflow features`) as
//! [`TactileFeatures`], a frame's markers as [`MarkerField`], two sensors' features as
//! [`PairFeatures`] (through [`tacflow::pair_features`], the one Diff of every face).

use tacflow::{FeatureRecord, FrameInfo, MarkerState, TactileFrame};

use crate::std_msgs::{Header, Time};
use crate::tactile::{Marker, MarkerField, PairFeatures, TactileFeatures};

/// A value unknown for this frame, in a message.
const UNKNOWN: f32 = f32::NAN;

/// The header of a frame captured at `timestamp_s` (s; 0 when unknown or not representable),
/// in the frame `frame_id`.
pub fn header(timestamp_s: Option<f64>, frame_id: &str) -> Header {
    Header {
        stamp: timestamp_s.and_then(Time::from_seconds).unwrap_or_default(),
        frame_id: frame_id.to_string(),
    }
}

/// `record` as a message in the frame `frame_id`: the same numbers, unknown ones NaN.
pub fn features_of_record(record: &FeatureRecord<'_>, frame_id: &str) -> TactileFeatures {
    let pair = |p: Option<[f32; 2]>| p.unwrap_or([UNKNOWN; 2]);
    let count = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
    TactileFeatures {
        header: header(record.source.timestamp_s, frame_id),
        frame: record.frame.clone(),
        sequence: record.source.sequence.unwrap_or(record.index),
        dropped_before: record.source.dropped_before.unwrap_or(0),
        markers_reference: count(record.markers_reference),
        markers_detected: count(record.markers_detected),
        matched: count(record.matched),
        inferred: count(record.inferred),
        missing: count(record.missing),
        mean_displacement_px: pair(record.mean_displacement_px),
        mean_displacement_mm: pair(record.mean_displacement_mm),
        mm_per_px: record.mm_per_px.unwrap_or(f64::NAN),
        curl: record.curl.unwrap_or(UNKNOWN),
        divergence: record.divergence.unwrap_or(UNKNOWN),
        in_contact: record.in_contact,
        contact_area_px2: record.contact_area_px2,
        contact_area_mm2: record.contact_area_mm2.map_or(UNKNOWN, |a| a as f32),
        contact_centroid_px: pair(record.contact_centroid_px),
        stick_ratio: record.stick_ratio.unwrap_or(UNKNOWN),
        slip_px: record.slip_px.unwrap_or(UNKNOWN),
        partial_slip: record.partial_slip,
        gross_slip: record.gross_slip,
        flags: record.flags.iter().map(|f| f.to_string()).collect(),
        elapsed_ms: record.elapsed_ms,
        latency_ms: record.source.latency_ms.unwrap_or(f64::NAN),
    }
}

/// The markers of `frame` (captured as `info` says) in the frame `frame_id`.
pub fn marker_field_of_frame(
    info: &FrameInfo,
    frame: &TactileFrame,
    frame_id: &str,
) -> MarkerField {
    MarkerField {
        header: header(Some(info.timestamp_s), frame_id),
        sequence: info.sequence,
        markers: frame
            .markers
            .iter()
            .map(|m| Marker {
                reference_px: m.reference_px,
                position_px: m.position_px,
                displacement_px: m.displacement_px,
                state: match m.state {
                    MarkerState::Matched => Marker::MATCHED,
                    MarkerState::Inferred => Marker::INFERRED,
                    MarkerState::Missing => Marker::MISSING,
                },
                edge: m.edge,
                curl: m.curl.unwrap_or(UNKNOWN),
                divergence: m.divergence.unwrap_or(UNKNOWN),
            })
            .collect(),
    }
}

/// What [`tacflow::pair_features`] needs of a sensor's message: its mean displacement and
/// curl, `None` where NaN.
fn as_frame(f: &TactileFeatures) -> TactileFrame {
    let known = |v: f32| (!v.is_nan()).then_some(v);
    let d = f.mean_displacement_px;
    TactileFrame {
        mean_displacement_px: (!d[0].is_nan() && !d[1].is_nan()).then_some(d),
        curl: known(f.curl),
        ..TactileFrame::default()
    }
}

/// The pair features of the `left` (sensor 1) and `right` (sensor 2) frames, in the frame
/// `frame_id`, the right sensor's curl mirrored when `mirror_right` (it faces the left one).
/// Diff in mm is the two sensors' mm displacements subtracted, NaN when either has no scale.
pub fn pair_message(
    left: &TactileFeatures,
    right: &TactileFeatures,
    mirror_right: bool,
    frame_id: &str,
) -> PairFeatures {
    let p = tacflow::pair_features(&as_frame(left), &as_frame(right), mirror_right);
    let (tl, tr) = (left.header.stamp.seconds(), right.header.stamp.seconds());
    let diff_mm = left.mean_displacement_mm[1] - right.mean_displacement_mm[1];
    PairFeatures {
        header: header(Some(0.5 * (tl + tr)), frame_id),
        diff_px: p.diff_px.unwrap_or(UNKNOWN),
        diff_mm,
        curl: p.curl.unwrap_or(UNKNOWN),
        curl_left: p.curl_first.unwrap_or(UNKNOWN),
        curl_right: p.curl_second.unwrap_or(UNKNOWN),
        skew_ms: (tl - tr) * 1e3,
        sequence_left: left.sequence,
        sequence_right: right.sequence,
        flags_left: left.flags.clone(),
        flags_right: right.flags.clone(),
        gross_slip_left: left.gross_slip,
        gross_slip_right: right.gross_slip,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensor(dz: f32, curl: f32, t: f64) -> TactileFeatures {
        TactileFeatures {
            header: header(Some(t), "s"),
            mean_displacement_px: [0.1, dz],
            mean_displacement_mm: [UNKNOWN; 2],
            curl,
            ..TactileFeatures::default()
        }
    }

    #[test]
    fn pairs_are_left_minus_right_with_the_right_curl_mirrored() {
        let p = pair_message(
            &sensor(2.0, 0.02, 1.0),
            &sensor(0.5, 0.01, 1.004),
            true,
            "pair",
        );
        assert_eq!(p.diff_px, 1.5);
        assert_eq!(p.curl_right, -0.01);
        assert!((p.curl - 0.005).abs() < 1e-7);
        assert!((p.skew_ms + 4.0).abs() < 1e-6);
        assert!(p.diff_mm.is_nan(), "no scale: no Diff in mm");
        let unknown = pair_message(
            &sensor(f32::NAN, f32::NAN, 1.0),
            &sensor(0.5, 0.01, 1.0),
            false,
            "pair",
        );
        assert!(unknown.diff_px.is_nan());
        assert_eq!(unknown.curl, 0.01);
    }
}
