//! Feature rows: a frame's [`FeatureRecord`] written as one JSON line or one CSV row, both from
//! the typed record.

use serde_json::Value;
use tacflow::{FeatureRecord, FrameInfo, SensorScale, TactileFrame};

/// How rows are written.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RowFormat {
    /// One JSON object per line.
    #[default]
    Json,
    /// CSV with a header row ([`CSV_COLUMNS`]).
    Csv,
}

/// What each row holds and how it is written.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RowOptions {
    /// JSON lines or CSV.
    pub format: RowFormat,
    /// The per-marker list (JSON only; CSV has one row a frame).
    pub markers: bool,
}

/// The record of one tracked frame from a source: its features, the source's fields, the
/// latency from receipt to now (ms), and the mm figures when a scale is known.
pub fn record<'a>(
    info: &FrameInfo,
    features: &'a TactileFrame,
    markers: bool,
    scale: Option<&SensorScale>,
) -> FeatureRecord<'a> {
    let latency_ms = info.latency_ms(tacflow_io::monotonic_s());
    FeatureRecord::of_frame(info, features, markers, latency_ms).with_scale(features, scale)
}

impl RowOptions {
    /// The row of `record`, without its line end.
    pub fn line(&self, record: &FeatureRecord<'_>) -> String {
        match self.format {
            RowFormat::Json => json_line(record),
            RowFormat::Csv => csv_cells(record).join(","),
        }
    }

    /// The header row, when the format has one.
    pub fn header(&self) -> Option<String> {
        (self.format == RowFormat::Csv).then(|| CSV_COLUMNS.join(","))
    }
}

/// `record` as a JSON object on one line. The keys come in sorted order and every number is
/// written as a JSON (f64) number, as `serde_json`'s `Value` writes them: the format
/// `tacflow features` has always had, which the CSV cells repeat.
pub fn json_line(record: &FeatureRecord<'_>) -> String {
    serde_json::to_value(record).map_or_else(|_| "null".into(), |v| v.to_string())
}

/// The CSV columns of a [`FeatureRecord`], in order. Pairs of numbers get a column each; the
/// flag list is one column, names separated by spaces. Keep in sync with [`csv_cells`] (a
/// test checks that every JSON key has a column and the cells equal the JSON values).
pub const CSV_COLUMNS: &[&str] = &[
    "frame",
    "index",
    "markers_reference",
    "markers_detected",
    "matched",
    "inferred",
    "missing",
    "mean_displacement_dx_px",
    "mean_displacement_dz_px",
    "mean_displacement_dx_mm",
    "mean_displacement_dz_mm",
    "mm_per_px",
    "curl",
    "divergence",
    "flags",
    "backend",
    "adapter",
    "elapsed_ms",
    "preprocess_ms",
    "detect_ms",
    "match_ms",
    "field_ms",
    "total_ms",
    "sequence",
    "timestamp_s",
    "dropped_before",
    "latency_ms",
    "in_contact",
    "contact_area_px2",
    "contact_area_mm2",
    "contact_centroid_x_px",
    "contact_centroid_y_px",
    "contact_major_px",
    "contact_minor_px",
    "contact_orientation_rad",
    "contact_shading",
    "contact_markers",
    "stick_ratio",
    "slip_score",
    "slip_px",
    "partial_slip",
    "gross_slip",
    "contact_curl",
    "contact_divergence",
    "contact_ms",
];

/// The cells of `record`, one per [`CSV_COLUMNS`] entry: numbers as the JSON line writes them,
/// an unknown value as an empty cell, text quoted when it needs to be.
pub fn csv_cells(r: &FeatureRecord<'_>) -> Vec<String> {
    let pair = |p: Option<[f32; 2]>, k: usize| p.map_or_else(String::new, |v| num(v[k]));
    let opt_num = |v: Option<f64>| v.map_or_else(String::new, num);
    let opt_f32 = |v: Option<f32>| v.map_or_else(String::new, num);
    let opt_int = |v: Option<u64>| v.map_or_else(String::new, |v| v.to_string());
    let t = r.stage_ms;
    vec![
        text(&r.frame),
        r.index.to_string(),
        r.markers_reference.to_string(),
        r.markers_detected.to_string(),
        r.matched.to_string(),
        r.inferred.to_string(),
        r.missing.to_string(),
        pair(r.mean_displacement_px, 0),
        pair(r.mean_displacement_px, 1),
        pair(r.mean_displacement_mm, 0),
        pair(r.mean_displacement_mm, 1),
        opt_num(r.mm_per_px),
        opt_f32(r.curl),
        opt_f32(r.divergence),
        text(&r.flags.join(" ")),
        text(r.backend.unwrap_or("")),
        text(r.adapter.unwrap_or("")),
        num(r.elapsed_ms),
        num(t.preprocess_ms),
        num(t.detect_ms),
        num(t.match_ms),
        num(t.field_ms),
        num(t.total_ms),
        opt_int(r.source.sequence),
        opt_num(r.source.timestamp_s),
        opt_int(r.source.dropped_before),
        opt_num(r.source.latency_ms),
        r.in_contact.to_string(),
        num(r.contact_area_px2),
        opt_num(r.contact_area_mm2),
        pair(r.contact_centroid_px, 0),
        pair(r.contact_centroid_px, 1),
        pair(r.contact_axes_px, 0),
        pair(r.contact_axes_px, 1),
        opt_f32(r.contact_orientation_rad),
        opt_f32(r.contact_shading),
        r.contact_markers.to_string(),
        opt_f32(r.stick_ratio),
        opt_f32(r.slip_score),
        opt_f32(r.slip_px),
        r.partial_slip.to_string(),
        r.gross_slip.to_string(),
        opt_f32(r.contact_curl),
        opt_f32(r.contact_divergence),
        num(t.contact_ms),
    ]
}

/// A number as the JSON line writes it (through `serde_json`'s `Value`: an f32 is widened to
/// f64 first); a non-finite one, which JSON writes as `null`, is an empty cell.
fn num(v: impl Into<Value>) -> String {
    match v.into() {
        Value::Null => String::new(),
        n => n.to_string(),
    }
}

/// Text as a CSV cell: quoted (quotes doubled) when it holds a comma, a quote or a line end.
pub fn text(raw: &str) -> String {
    if raw.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", raw.replace('"', "\"\""))
    } else {
        raw.to_string()
    }
}

/// One CSV cell of a JSON value (for values outside a [`FeatureRecord`], e.g. pair features):
/// numbers as JSON writes them, `null` as an empty cell, lists joined by spaces, text quoted
/// when it needs to be.
pub fn json_cell(v: Option<&Value>) -> String {
    match v {
        None | Some(Value::Null) => String::new(),
        Some(Value::String(s)) => text(s),
        Some(Value::Array(a)) => text(
            &a.iter()
                .map(|x| json_cell(Some(x)))
                .collect::<Vec<_>>()
                .join(" "),
        ),
        Some(other) => text(&other.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The JSON pointer of each CSV column's value in the JSON line.
    fn pointer(column: &str) -> String {
        let pairs = [
            ("mean_displacement_dx_px", "/mean_displacement_px/0"),
            ("mean_displacement_dz_px", "/mean_displacement_px/1"),
            ("mean_displacement_dx_mm", "/mean_displacement_mm/0"),
            ("mean_displacement_dz_mm", "/mean_displacement_mm/1"),
            ("preprocess_ms", "/stage_ms/preprocess_ms"),
            ("detect_ms", "/stage_ms/detect_ms"),
            ("match_ms", "/stage_ms/match_ms"),
            ("field_ms", "/stage_ms/field_ms"),
            ("total_ms", "/stage_ms/total_ms"),
            ("contact_ms", "/stage_ms/contact_ms"),
            ("contact_centroid_x_px", "/contact_centroid_px/0"),
            ("contact_centroid_y_px", "/contact_centroid_px/1"),
            ("contact_major_px", "/contact_axes_px/0"),
            ("contact_minor_px", "/contact_axes_px/1"),
        ];
        pairs
            .iter()
            .find(|(c, _)| *c == column)
            .map_or_else(|| format!("/{column}"), |(_, p)| p.to_string())
    }

    #[test]
    fn csv_cells_equal_the_json_values_and_every_key_has_a_column() {
        let f = TactileFrame {
            mean_displacement_px: Some([1.5, -2.1]),
            curl: Some(0.1),
            divergence: Some(f32::NAN),
            ..TactileFrame::default()
        };
        let info = FrameInfo {
            name: "a,\"b\".png".into(),
            sequence: 7,
            timestamp_s: 1.25,
            received_s: 1.0,
            dropped_before: 2,
        };
        let scale = SensorScale::new(0.1).unwrap();
        for scale in [Some(&scale), None] {
            let r = FeatureRecord::of_frame(&info, &f, false, 3.5).with_scale(&f, scale);
            let v: Value = serde_json::from_str(&json_line(&r)).unwrap();
            for key in v.as_object().unwrap().keys() {
                assert!(
                    CSV_COLUMNS
                        .iter()
                        .any(|c| pointer(c)[1..].split('/').next() == Some(key)),
                    "{key} has no CSV column"
                );
            }
            let cells = csv_cells(&r);
            assert_eq!(cells.len(), CSV_COLUMNS.len());
            for (column, cell) in CSV_COLUMNS.iter().zip(&cells) {
                let want = v.pointer(&pointer(column));
                // Without a scale the mm pair is null as a whole, so its components are absent.
                let key = pointer(column)[1..].split('/').next().unwrap().to_string();
                assert!(
                    want.is_some() || v[&key].is_null(),
                    "{column} is not in the JSON line"
                );
                assert_eq!(cell, &json_cell(want), "{column}");
            }
        }
        let r = FeatureRecord::of_frame(&info, &f, false, 3.5);
        let cells = csv_cells(&r);
        assert_eq!(cells[0], "\"a,\"\"b\"\".png\"");
        // An f32 is written widened to f64, as in the JSON line.
        assert_eq!(cells[12], "0.10000000149011612");
        assert_eq!(cells[13], "", "a NaN divergence is an empty cell");
        assert_eq!(cells[23], "7");
    }
}
