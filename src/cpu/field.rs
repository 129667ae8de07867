//! CPU twin of `shaders/field.wgsl`.
//!
//! Algorithm (keep in sync with the shader's header). For marker i with reference position X_i:
//! - Matched: displacement u_i = x_i - X_i. Over its matched lattice neighbours j (fixed table from
//!   the reference, up to `neighbor_stride`), least squares of u_j - u_i = G (X_j - X_i) gives the
//!   2x2 displacement gradient G = (sum du dX^T)(sum dX dX^T)^-1 in image axes. It needs two
//!   neighbours with a non-degenerate spread (det > 0.05 (trace/2)^2). In the sensor frame
//!   (x right, z up = -y) curl = dAz/dx - dAx/dz = G01 - G10 and divergence = G00 + G11, so a
//!   counter-clockwise rotation (as displayed) by theta gives curl 2 sin(theta), divergence
//!   2 (cos(theta) - 1).
//! - Not matched: with two or more matched neighbours the displacement is their mean (INFERRED);
//!   otherwise the position is the matcher's affine prediction (MISSING). No field either way.

use crate::params::{state, Dot, MarkerOut, NONE};

/// Field estimate of one marker.
#[allow(clippy::too_many_arguments)]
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
        let det = sxx * syy - sxy * sxy;
        let tr = 0.5 * (sxx + syy);
        if n >= 2 && det > 0.05 * tr * tr && det > 0.0 {
            let inv = 1.0 / det;
            let g = [
                (axx * syy - axy * sxy) * inv,
                (axy * sxx - axx * sxy) * inv,
                (ayx * syy - ayy * sxy) * inv,
                (ayy * sxx - ayx * sxy) * inv,
            ];
            out.grad = g;
            out.curl = g[1] - g[2];
            out.divergence = g[0] + g[3];
            out.field_valid = 1;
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
        if n >= 2 {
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
