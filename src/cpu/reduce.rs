//! CPU twin of `shaders/reduce.wgsl`.
//!
//! Algorithm (keep in sync with the shader's header): counts of matched, inferred and
//! field-valid markers; the mean displacement over matched markers (working px, image axes); the
//! mean curl and divergence over markers with a valid field (the paper's Curl is this mean).
//! Means of empty sets are 0 and are reported as absent by the tracker.

use crate::params::{state, Dot, FrameSums, MarkerOut};

/// The mean contrast of the accepted dots (contrast above 0), intensity levels; 0 without any
/// (the shader's tree sum differs from this sequential one by rounding).
pub fn mean_dot_contrast(dots: &[Dot]) -> f32 {
    let (mut sum, mut n) = (0.0f32, 0u32);
    for d in dots {
        if d.contrast > 0.0 {
            sum += d.contrast;
            n += 1;
        }
    }
    if n > 0 {
        sum / n as f32
    } else {
        0.0
    }
}

/// Reduces per-marker results to frame sums. Detection counts are filled in by the caller.
pub fn reduce(reference: &[[f32; 2]], markers: &[MarkerOut]) -> FrameSums {
    let mut s = FrameSums::default();
    let (mut ux, mut uy, mut c, mut d) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
    for (m, r) in markers.iter().zip(reference) {
        match m.state {
            state::MATCHED => {
                s.matched += 1;
                ux += m.x - r[0];
                uy += m.y - r[1];
            }
            state::INFERRED => s.inferred += 1,
            _ => {}
        }
        if m.field_valid != 0 {
            s.field_valid += 1;
            c += m.curl;
            d += m.divergence;
        }
    }
    if s.matched > 0 {
        s.mean_ux = ux / s.matched as f32;
        s.mean_uy = uy / s.matched as f32;
    }
    if s.field_valid > 0 {
        s.mean_curl = c / s.field_valid as f32;
        s.mean_divergence = d / s.field_valid as f32;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn marker(x: f32, y: f32, state: u32, field: Option<(f32, f32)>) -> MarkerOut {
        MarkerOut {
            x,
            y,
            state,
            curl: field.map_or(0.0, |f| f.0),
            divergence: field.map_or(0.0, |f| f.1),
            field_valid: field.is_some() as u32,
            ..MarkerOut::default()
        }
    }

    #[test]
    fn nothing_matched_gives_zero_counts_and_zero_means() {
        let s = reduce(
            &[[1.0, 1.0], [2.0, 2.0]],
            &[marker(5.0, 5.0, state::MISSING, None); 2],
        );
        assert_eq!(s, FrameSums::default());
        assert_eq!(reduce(&[], &[]), FrameSums::default());
    }

    #[test]
    fn means_run_over_matched_markers_and_valid_fields_only() {
        let reference = [[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0]];
        let markers = [
            marker(1.0, 2.0, state::MATCHED, Some((0.1, 0.3))),
            marker(13.0, -2.0, state::MATCHED, None),
            // Inferred and missing positions do not enter the mean displacement.
            marker(50.0, 50.0, state::INFERRED, None),
            marker(90.0, 90.0, state::MISSING, Some((0.5, -0.1))),
        ];
        let s = reduce(&reference, &markers);
        assert_eq!((s.matched, s.inferred, s.field_valid), (2, 1, 2));
        assert_eq!((s.mean_ux, s.mean_uy), (2.0, 0.0));
        assert!((s.mean_curl - 0.3).abs() < 1e-6 && (s.mean_divergence - 0.1).abs() < 1e-6);
        // Detection counts are the caller's.
        assert_eq!((s.candidates, s.dots_valid, s.dot_overflow), (0, 0, 0));
    }
}
