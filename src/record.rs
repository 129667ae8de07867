//! [`FeatureRecord`]: one line of `tacflow features` (the `serde` feature), shared by the CLI and
//! the Python package so that both write the same fields under the same names.

use serde::Serialize;

use crate::frame_info::FrameInfo;
use crate::scale::SensorScale;
use crate::tactile::{Marker, TactileFrame};
use crate::timing::StageTimings;

/// One frame's features as `tacflow features` writes them (one JSON object a line). Units as on
/// [`TactileFrame`]: px in the sensor frame (x right, z up) for displacements, curl and
/// divergence dimensionless, times in ms.
#[derive(Clone, Debug, Serialize)]
pub struct FeatureRecord<'a> {
    /// Where the frame came from (a file path, or a source's frame name).
    pub frame: String,
    /// 0-based index since the tracker was made or reset.
    pub index: u64,
    /// Markers found in the reference frame.
    pub markers_reference: usize,
    /// Dots accepted by detection in this frame.
    pub markers_detected: usize,
    /// Markers matched to a dot of this frame.
    pub matched: usize,
    /// Markers placed by their matched neighbours' motion.
    pub inferred: usize,
    /// Markers neither matched nor inferred.
    pub missing: usize,
    /// Mean displacement of matched markers, `[dx, dz]`, px, sensor frame.
    pub mean_displacement_px: Option<[f32; 2]>,
    /// `mean_displacement_px` in mm of gel; `None` without a scale ([`Self::with_scale`]).
    pub mean_displacement_mm: Option<[f32; 2]>,
    /// The scale used for the mm figures, mm of gel per frame px; `None` without one.
    pub mm_per_px: Option<f64>,
    /// Mean curl over markers with a valid field, dimensionless.
    pub curl: Option<f32>,
    /// Mean divergence over markers with a valid field, dimensionless.
    pub divergence: Option<f32>,
    /// Names of the set [`crate::FrameFlags`].
    pub flags: Vec<&'static str>,
    /// Something touches the gel ([`crate::ContactFrame::in_contact`]).
    pub in_contact: bool,
    /// Area of the contact mask, px^2 of the frame.
    pub contact_area_px2: f32,
    /// The same in mm^2 of gel; `None` without a scale.
    pub contact_area_mm2: Option<f64>,
    /// Centroid of the contact, px, image axes (x right, y down).
    pub contact_centroid_px: Option<[f32; 2]>,
    /// Semi-axes `[major, minor]` of the contact's ellipse, px.
    pub contact_axes_px: Option<[f32; 2]>,
    /// Direction of its major axis, rad, counter-clockwise from +x (sensor frame).
    pub contact_orientation_rad: Option<f32>,
    /// Mean shading change inside the contact, intensity levels (0-255).
    pub contact_shading: Option<f32>,
    /// Matched markers inside the contact.
    pub contact_markers: usize,
    /// Fraction of the contact's markers that follow its stick motion.
    pub stick_ratio: Option<f32>,
    /// RMS residual of the contact's markers from the stick motion, lattice spacings.
    pub slip_score: Option<f32>,
    /// The contact's motion against the gel since it began, px (sequences).
    pub slip_px: Option<f32>,
    /// The stick ratio is below [`crate::PARTIAL_SLIP_STICK_RATIO`].
    pub partial_slip: bool,
    /// The contact moved [`crate::GROSS_SLIP_SPACINGS`] lattice spacings against the gel.
    pub gross_slip: bool,
    /// Mean curl of the contact's markers, dimensionless.
    pub contact_curl: Option<f32>,
    /// Mean divergence of the contact's markers, dimensionless.
    pub contact_divergence: Option<f32>,
    /// `"cpu"` or `"gpu"`.
    pub backend: Option<&'static str>,
    /// The GPU adapter's name (GPU backend only).
    pub adapter: Option<&'a str>,
    /// Wall time of the whole frame, ms.
    pub elapsed_ms: f64,
    /// Wall time per stage, ms.
    pub stage_ms: &'a StageTimings,
    /// The per-marker list, when asked for (`--markers`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub markers: Option<Vec<MarkerRecord<'a>>>,
    /// Where and when the frame was captured ([`Self::with_source`]); each field is left out
    /// while unknown.
    #[serde(flatten)]
    pub source: SourceRecord,
}

/// The source's fields of a [`FeatureRecord`], from the frame's [`FrameInfo`]: each is `None`
/// (and left out of the record) while unknown, e.g. for a frame handed to the tracker without
/// its source's information.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SourceRecord {
    /// The frame's position in its source's stream, from 0 ([`FrameInfo::sequence`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sequence: Option<u64>,
    /// Capture time, s on the monotonic clock ([`FrameInfo::timestamp_s`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timestamp_s: Option<f64>,
    /// Frames lost right before this one ([`FrameInfo::dropped_before`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dropped_before: Option<u64>,
    /// From the frame's receipt ([`FrameInfo::received_s`]) to its features, ms.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latency_ms: Option<f64>,
}

impl SourceRecord {
    /// Every field of `info`, and the latency measured for it, ms.
    pub fn of(info: &FrameInfo, latency_ms: f64) -> Self {
        Self {
            sequence: Some(info.sequence),
            timestamp_s: Some(info.timestamp_s),
            dropped_before: Some(info.dropped_before),
            latency_ms: Some(latency_ms),
        }
    }
}

/// One marker of a [`FeatureRecord`]: the [`Marker`]'s fields, and its displacement in mm when
/// the record has a scale.
#[derive(Clone, Debug, Serialize)]
pub struct MarkerRecord<'a> {
    /// The marker (reference and current position, displacement in px, state, field).
    #[serde(flatten)]
    pub marker: &'a Marker,
    /// `displacement_px` in mm of gel, sensor frame; left out without a scale.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub displacement_mm: Option<[f32; 2]>,
}

impl<'a> FeatureRecord<'a> {
    /// The record of `f`, named `frame`, with or without its marker list.
    pub fn new(frame: String, f: &'a TactileFrame, with_markers: bool) -> Self {
        Self {
            frame,
            index: f.index,
            markers_reference: f.markers_reference,
            markers_detected: f.markers_detected,
            matched: f.matched,
            inferred: f.inferred,
            missing: f.missing,
            mean_displacement_px: f.mean_displacement_px,
            mean_displacement_mm: None,
            mm_per_px: None,
            curl: f.curl,
            divergence: f.divergence,
            flags: f.flags.names(),
            in_contact: f.contact.in_contact,
            contact_area_px2: f.contact.area_px2,
            contact_area_mm2: None,
            contact_centroid_px: f.contact.centroid_px,
            contact_axes_px: f.contact.axes_px,
            contact_orientation_rad: f.contact.orientation_rad,
            contact_shading: f.contact.shading,
            contact_markers: f.contact.contact_markers,
            stick_ratio: f.contact.stick_ratio,
            slip_score: f.contact.slip_score,
            slip_px: f.contact.slip_px,
            partial_slip: f.contact.partial_slip,
            gross_slip: f.contact.gross_slip,
            contact_curl: f.contact.curl,
            contact_divergence: f.contact.divergence,
            backend: f.backend.map(|b| b.as_str()),
            adapter: f.adapter.as_deref(),
            elapsed_ms: f.timings.total_ms,
            stage_ms: &f.timings,
            markers: with_markers.then(|| {
                f.markers
                    .iter()
                    .map(|marker| MarkerRecord {
                        marker,
                        displacement_mm: None,
                    })
                    .collect()
            }),
            source: SourceRecord::default(),
        }
    }

    /// The record of a frame from a source: named by `info`, with its source fields and
    /// `latency_ms`, the time from its receipt to its features, ms.
    pub fn of_frame(
        info: &FrameInfo,
        f: &'a TactileFrame,
        with_markers: bool,
        latency_ms: f64,
    ) -> Self {
        Self {
            source: SourceRecord::of(info, latency_ms),
            ..Self::new(info.name.clone(), f, with_markers)
        }
    }

    /// Adds the mm figures of `scale` (`mean_displacement_mm`, `contact_area_mm2`, `mm_per_px`,
    /// each marker's `displacement_mm`), computed from `frame`, the frame this record was made from; no
    /// change with `None`.
    pub fn with_scale(mut self, frame: &TactileFrame, scale: Option<&SensorScale>) -> Self {
        let Some(scale) = scale else { return self };
        self.mean_displacement_mm = scale.mean_displacement_mm(frame);
        self.mm_per_px = Some(scale.mm_per_px());
        self.contact_area_mm2 = Some(frame.contact.area_px2 as f64 * scale.mm_per_px().powi(2));
        if let Some(markers) = &mut self.markers {
            for m in markers {
                m.displacement_mm = Some(scale.vec_to_mm(m.marker.displacement_px));
            }
        }
        self
    }
}
