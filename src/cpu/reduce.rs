//! CPU twin of `shaders/reduce.wgsl`.
//!
//! Algorithm (keep in sync with the shader's header): counts of matched, inferred and
//! field-valid markers; the mean displacement over matched markers (working px, image axes); the
//! mean curl and divergence over markers with a valid field (the paper's Curl is this mean).
//! Means of empty sets are 0 and are reported as absent by the tracker.

use crate::params::{state, FrameSums, MarkerOut};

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
