//! CPU twin of `shaders/field.wgsl`.
//!
//! Algorithm (keep in sync with the shader's header). For marker i with reference position X_i:
//! - Matched: displacement u_i = x_i - X_i. Over its matched lattice neighbours j (fixed table from
//!   the reference, up to `neighbor_stride`), least squares of u_j - u_i = G (X_j - X_i) gives the
//!   2x2 displacement gradient G = (sum du dX^T)(sum dX dX^T)^-1 in image axes
//!   ([`solve_lsq_2x2`]). It needs [`FIELD_MIN_NEIGHBORS`] neighbours with a spread that is not
//!   degenerate ([`super::lsq::LSQ_MIN_SPREAD`]). In the sensor frame
//!   (x right, z up = -y) curl = dAz/dx - dAx/dz = G01 - G10 and divergence = G00 + G11, so a
//!   counter-clockwise rotation (as displayed) by theta gives curl 2 sin(theta), divergence
//!   2 (cos(theta) - 1).
//! - Not matched: with [`FIELD_MIN_NEIGHBORS`] or more matched neighbours the displacement is their mean (INFERRED);
//!   otherwise the position is the matcher's affine prediction (MISSING). No field either way.

use super::lsq::solve_lsq_2x2;
use crate::params::{state, Dot, MarkerOut, NONE};

/// A gradient needs this many matched neighbours: two independent directions determine the four
/// entries of G. An unmatched marker is inferred from as many. Keep in sync with
/// `FIELD_MIN_NEIGHBORS` in `shaders/field.wgsl`.
pub const FIELD_MIN_NEIGHBORS: u32 = 2;

/// Field estimate of one marker.
pub fn marker_field(
    i: usize,
    stride: usize,
    reference: &[[f32; 2]],
    neighbors: &[u32],
    dots: &[Dot],
    assign: &[u32],
    pred2: &[[f32; 2]],
) -> MarkerOut {
    let ri = reference[i];
    let nb = &neighbors[i * stride..(i + 1) * stride];
    let mut out = MarkerOut {
        dot: assign[i],
        ..MarkerOut::default()
    };
    if assign[i] != NONE {
        let d = &dots[assign[i] as usize];
        out.x = d.x;
        out.y = d.y;
        out.state = state::MATCHED;
        let (ux, uy) = (d.x - ri[0], d.y - ri[1]);
        let (mut n, mut sxx, mut sxy, mut syy) = (0u32, 0.0f32, 0.0f32, 0.0f32);
        let (mut axx, mut axy, mut ayx, mut ayy) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for &j in nb {
            if j == NONE || assign[j as usize] == NONE {
                continue;
            }
            let rj = reference[j as usize];
            let dj = &dots[assign[j as usize] as usize];
            let (ex, ey) = (rj[0] - ri[0], rj[1] - ri[1]);
            let (vx, vy) = ((dj.x - rj[0]) - ux, (dj.y - rj[1]) - uy);
            n += 1;
            sxx += ex * ex;
            sxy += ex * ey;
            syy += ey * ey;
            axx += vx * ex;
            axy += vx * ey;
            ayx += vy * ex;
            ayy += vy * ey;
        }
        if n >= FIELD_MIN_NEIGHBORS {
            if let Some(g) = solve_lsq_2x2([sxx, sxy, syy], [axx, axy, ayx, ayy]) {
                out.grad = g;
                out.curl = g[1] - g[2];
                out.divergence = g[0] + g[3];
                out.field_valid = 1;
            }
        }
    } else {
        let (mut n, mut sx, mut sy) = (0u32, 0.0f32, 0.0f32);
        for &j in nb {
            if j == NONE || assign[j as usize] == NONE {
                continue;
            }
            let rj = reference[j as usize];
            let dj = &dots[assign[j as usize] as usize];
            n += 1;
            sx += dj.x - rj[0];
            sy += dj.y - rj[1];
        }
        if n >= FIELD_MIN_NEIGHBORS {
            out.x = ri[0] + sx / n as f32;
            out.y = ri[1] + sy / n as f32;
            out.state = state::INFERRED;
        } else {
            out.x = pred2[i][0];
            out.y = pred2[i][1];
            out.state = state::MISSING;
        }
    }
    out
}

/// Runs the stage for every marker.
pub fn field(
    stride: usize,
    reference: &[[f32; 2]],
    neighbors: &[u32],
    dots: &[Dot],
    assign: &[u32],
    pred2: &[[f32; 2]],
    out: &mut [MarkerOut],
) {
    for (i, o) in out.iter_mut().enumerate() {
        *o = marker_field(i, stride, reference, neighbors, dots, assign, pred2);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STRIDE: usize = 8;

    /// A 3 x 3 lattice of spacing 10 (marker 4 in the middle) with a full neighbour table for
    /// the middle marker and none for the others.
    fn lattice() -> (Vec<[f32; 2]>, Vec<u32>) {
        let reference = (0..9)
            .map(|i| [10.0 * (i % 3) as f32, 10.0 * (i / 3) as f32])
            .collect();
        let mut neighbors = vec![NONE; 9 * STRIDE];
        for (k, j) in [0u32, 1, 2, 3, 5, 6, 7, 8].into_iter().enumerate() {
            neighbors[4 * STRIDE + k] = j;
        }
        (reference, neighbors)
    }

    fn dots_at(points: &[[f32; 2]]) -> Vec<Dot> {
        points
            .iter()
            .map(|&[x, y]| Dot {
                x,
                y,
                area: 9.0,
                contrast: 10.0,
            })
            .collect()
    }

    fn middle(assign: &[u32], dots: &[Dot]) -> MarkerOut {
        let (reference, neighbors) = lattice();
        let pred2 = vec![[-1.0, -2.0]; 9];
        marker_field(4, STRIDE, &reference, &neighbors, dots, assign, &pred2)
    }

    #[test]
    fn a_rotation_gives_curl_2_sin_theta_and_divergence_2_cos_theta_minus_2() {
        // Counter-clockwise as displayed (image y down): x' = c x + s y, y' = -s x + c y.
        let theta = 0.05f32;
        let (s, c) = theta.sin_cos();
        let (reference, _) = lattice();
        let moved: Vec<[f32; 2]> = reference
            .iter()
            .map(|&[x, y]| [c * x + s * y, -s * x + c * y])
            .collect();
        let all: Vec<u32> = (0..9).collect();
        let m = middle(&all, &dots_at(&moved));
        assert_eq!((m.state, m.field_valid, m.dot), (state::MATCHED, 1, 4));
        assert!((m.curl - 2.0 * s).abs() < 1e-4, "curl {}", m.curl);
        assert!(
            (m.divergence - 2.0 * (c - 1.0)).abs() < 1e-4,
            "{}",
            m.divergence
        );
        assert_eq!([m.x, m.y], moved[4]);
    }

    #[test]
    fn a_dilation_gives_divergence_2_s_and_no_curl() {
        let scale = 0.02f32;
        let (reference, _) = lattice();
        let moved: Vec<[f32; 2]> = reference
            .iter()
            .map(|&[x, y]| [(1.0 + scale) * x, (1.0 + scale) * y])
            .collect();
        let m = middle(&(0..9).collect::<Vec<u32>>(), &dots_at(&moved));
        assert!(
            (m.divergence - 2.0 * scale).abs() < 1e-4 && m.curl.abs() < 1e-5,
            "{m:?}"
        );
    }

    #[test]
    fn one_neighbour_or_collinear_neighbours_give_no_field() {
        let (reference, _) = lattice();
        let dots = dots_at(&reference);
        // Only marker 5 (to the right) and the middle one matched.
        let mut assign = vec![NONE; 9];
        assign[4] = 4;
        assign[5] = 5;
        let m = middle(&assign, &dots);
        assert_eq!((m.state, m.field_valid), (state::MATCHED, 0));
        // Left and right: two neighbours on one line, a degenerate spread.
        assign[3] = 3;
        let m = middle(&assign, &dots);
        assert_eq!((m.state, m.field_valid), (state::MATCHED, 0));
        assert_eq!((m.curl, m.divergence, m.grad), (0.0, 0.0, [0.0; 4]));
        // One off the line makes it well posed.
        assign[1] = 1;
        assert_eq!(middle(&assign, &dots).field_valid, 1);
    }

    #[test]
    fn an_unmatched_marker_is_inferred_from_two_neighbours_else_missing_at_pred2() {
        let (reference, _) = lattice();
        let shifted: Vec<[f32; 2]> = reference.iter().map(|&[x, y]| [x + 1.0, y - 2.0]).collect();
        let dots = dots_at(&shifted);
        let mut assign = vec![NONE; 9];
        assign[0] = 0;
        let m = middle(&assign, &dots);
        assert_eq!((m.state, m.dot, m.field_valid), (state::MISSING, NONE, 0));
        assert_eq!([m.x, m.y], [-1.0, -2.0], "the pass-2 prediction");
        assign[8] = 8;
        let m = middle(&assign, &dots);
        assert_eq!((m.state, m.field_valid), (state::INFERRED, 0));
        assert_eq!([m.x, m.y], [11.0, 8.0], "the neighbours' mean displacement");
    }

    #[test]
    fn field_runs_every_marker_and_markers_without_neighbours_have_no_field() {
        let (reference, neighbors) = lattice();
        let dots = dots_at(&reference);
        let all: Vec<u32> = (0..9).collect();
        let mut out = vec![MarkerOut::default(); 9];
        field(
            STRIDE,
            &reference,
            &neighbors,
            &dots,
            &all,
            &[[0.0; 2]; 9],
            &mut out,
        );
        for (i, m) in out.iter().enumerate() {
            assert_eq!(m.state, state::MATCHED, "{i}");
            assert_eq!(m.field_valid, (i == 4) as u32, "{i}");
        }
    }
}
