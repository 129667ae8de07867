//! CPU twin of `shaders/poisson.wgsl`: the height map whose finite differences best match a
//! gradient field (least squares), i.e. the Poisson equation with Neumann boundaries, solved
//! exactly by a discrete cosine transform.
//!
//! Algorithm (keep in sync with the shader's header):
//! 1. `divergence`: the gradient `(gx, gy)` is given at pixel centres (px per px); its value
//!    between two pixels is their mean. The least-squares height `h` minimises
//!    `sum (h[x+1] - h[x] - gx[x+1/2])^2 + sum (h[y+1] - h[y] - gy[y+1/2])^2` over the
//!    differences inside the frame; its normal equations are `A h = b` with
//!    `b[x, y] = gx[x-1/2] - gx[x+1/2] + gy[y-1/2] - gy[y+1/2]` (a term outside the frame is
//!    0) and `A` the negative Laplacian with Neumann boundaries (2 on the diagonal per axis, 1
//!    at the frame's edge).
//! 2. `A` is diagonal in the DCT-II basis `cos(pi k (2n + 1) / (2N))` with eigenvalues
//!    `lambda_k = 2 - 2 cos(pi k / N)` per axis: `B = DCT2(b)` (rows, then columns), `H = B /
//!    (lambda_kx + lambda_ky)`, mode (0, 0) set to 0 (the height's mean is free; it becomes 0).
//! 3. `h = DCT3(H) * 4 / (W H)` with the k = 0 terms halved (the inverse of the unnormalised
//!    DCT-II).
//!
//! This twin computes the transforms with rustdct (FFT based, O(N log N) per line); the shader
//! multiplies by the cosine matrices (O(N) per coefficient). Both solve the same equation, so
//! they agree to float rounding; the GPU tests state the tolerance.

use std::sync::Arc;

use rustdct::{DctPlanner, TransformType2And3};

use crate::cpu::simd::multiversion;

/// The DCT eigenvalue of mode `k` of the 1-D Neumann operator on `n` samples.
pub fn eigenvalue(k: usize, n: usize) -> f32 {
    (2.0 - 2.0 * (std::f64::consts::PI * k as f64 / n as f64).cos()) as f32
}

multiversion! {
    /// Step 1: `b` from the gradients at pixel centres (row-major, `w` x `h`): per row, the x
    /// terms (`+ gx[x-1/2] - gx[x+1/2]`), then `+ gy[y-1/2]` and `- gy[y+1/2]`, each a whole-row
    /// pass (so that the compiler vectorises it); per pixel the same additions in the same order
    /// as the shader's.
    pub fn divergence(gx: &[f32], gy: &[f32], w: usize, h: usize, b: &mut [f32]) {
        assert!(gx.len() == w * h && gy.len() == w * h && b.len() == w * h);
        for y in 0..h {
            let r = y * w;
            let (gxr, gyr) = (&gx[r..r + w], &gy[r..r + w]);
            let br = &mut b[r..r + w];
            if w == 1 {
                br[0] = 0.0;
            } else {
                br[0] = 0.0 - 0.5 * (gxr[0] + gxr[1]);
                for (o, t) in br[1..w - 1].iter_mut().zip(gxr.windows(3)) {
                    *o = 0.5 * (t[0] + t[1]) - 0.5 * (t[1] + t[2]);
                }
                br[w - 1] = 0.5 * (gxr[w - 2] + gxr[w - 1]);
            }
            if y > 0 {
                for ((o, u), g) in br.iter_mut().zip(&gy[r - w..r]).zip(gyr) {
                    *o += 0.5 * (u + g);
                }
            }
            if y + 1 < h {
                for ((o, g), d) in br.iter_mut().zip(gyr).zip(&gy[r + w..r + 2 * w]) {
                    *o -= 0.5 * (g + d);
                }
            }
        }
    }
}

/// The DCT Poisson solver of one frame size: plans and scratch made once, reused every frame
/// (no allocation per solve).
pub struct PoissonSolver {
    w: usize,
    h: usize,
    rows: Arc<dyn TransformType2And3<f32>>,
    cols: Arc<dyn TransformType2And3<f32>>,
    scratch: Vec<f32>,
    /// The frame transposed (`w` rows of `h`).
    transposed: Vec<f32>,
    /// `4 / (W H) / (lambda_kx + lambda_ky)` in the transposed layout (index `kx * h + ky`), 0
    /// at (0, 0).
    inverse_eigen: Vec<f32>,
}

impl std::fmt::Debug for PoissonSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PoissonSolver")
            .field("w", &self.w)
            .field("h", &self.h)
            .finish_non_exhaustive()
    }
}

impl PoissonSolver {
    /// A solver for `w` x `h` frames (both at least 1).
    pub fn new(w: usize, h: usize) -> Self {
        let mut planner = DctPlanner::new();
        let rows = planner.plan_dct2(w);
        let cols = planner.plan_dct2(h);
        let scratch_len = rows.get_scratch_len().max(cols.get_scratch_len());
        // rustdct's DCT3 of a DCT2 is N / 2 times the input per axis: the 4 / (W H) that undoes
        // it is folded in here, so the solve has no scaling pass.
        let scale = 4.0 / (w * h) as f32;
        let mut inverse_eigen = vec![0.0; w * h];
        for kx in 0..w {
            let lx = eigenvalue(kx, w);
            for ky in 0..h {
                let l = lx + eigenvalue(ky, h);
                inverse_eigen[kx * h + ky] = if kx == 0 && ky == 0 { 0.0 } else { scale / l };
            }
        }
        Self {
            w,
            h,
            rows,
            cols,
            scratch: vec![0.0; scratch_len],
            transposed: vec![0.0; w * h],
            inverse_eigen,
        }
    }

    /// Steps 2-3: replaces `b` (from [`divergence`]) by the zero-mean height, px.
    pub fn solve_in_place(&mut self, b: &mut [f32]) {
        let (w, h) = (self.w, self.h);
        assert_eq!(b.len(), w * h, "poisson: buffer of another frame size");
        for row in b.chunks_exact_mut(w) {
            self.rows.process_dct2_with_scratch(row, &mut self.scratch);
        }
        transpose(b, &mut self.transposed, w, h);
        for (col, inv) in self
            .transposed
            .chunks_exact_mut(h)
            .zip(self.inverse_eigen.chunks_exact(h))
        {
            self.cols.process_dct2_with_scratch(col, &mut self.scratch);
            for (c, e) in col.iter_mut().zip(inv) {
                *c *= e;
            }
            self.cols.process_dct3_with_scratch(col, &mut self.scratch);
        }
        transpose(&self.transposed, b, h, w);
        for row in b.chunks_exact_mut(w) {
            self.rows.process_dct3_with_scratch(row, &mut self.scratch);
        }
    }

    /// Steps 1-3: the zero-mean least-squares height (px) of the gradient `(gx, gy)` (px per
    /// px), into `height`.
    pub fn solve(&mut self, gx: &[f32], gy: &[f32], height: &mut [f32]) {
        divergence(gx, gy, self.w, self.h, height);
        self.solve_in_place(height);
    }
}

/// `dst` (`w` rows of `h`) = `src` (`h` rows of `w`) transposed, in cache-sized blocks.
fn transpose(src: &[f32], dst: &mut [f32], w: usize, h: usize) {
    const BLOCK: usize = 16;
    for y0 in (0..h).step_by(BLOCK) {
        for x0 in (0..w).step_by(BLOCK) {
            for y in y0..(y0 + BLOCK).min(h) {
                for x in x0..(x0 + BLOCK).min(w) {
                    dst[x * h + y] = src[y * w + x];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The least-squares residual of `height` against forward differences of the gradient.
    fn normal_equation_residual(gx: &[f32], gy: &[f32], hgt: &[f32], w: usize, h: usize) -> f32 {
        // A h - b must vanish: A h = sum over neighbours of (h_i - h_j).
        let mut b = vec![0.0; w * h];
        divergence(gx, gy, w, h, &mut b);
        let mut worst = 0.0f32;
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let mut a = 0.0;
                if x > 0 {
                    a += hgt[i] - hgt[i - 1];
                }
                if x + 1 < w {
                    a += hgt[i] - hgt[i + 1];
                }
                if y > 0 {
                    a += hgt[i] - hgt[i - w];
                }
                if y + 1 < h {
                    a += hgt[i] - hgt[i + w];
                }
                worst = worst.max((a - b[i]).abs());
            }
        }
        worst
    }

    #[test]
    fn a_uniform_gradient_integrates_to_a_plane() {
        let (w, h) = (40, 30);
        let gx = vec![0.25f32; w * h];
        let gy = vec![-0.1f32; w * h];
        let mut height = vec![0.0; w * h];
        PoissonSolver::new(w, h).solve(&gx, &gy, &mut height);
        let (cx, cy) = ((w - 1) as f32 / 2.0, (h - 1) as f32 / 2.0);
        for y in 0..h {
            for x in 0..w {
                let want = 0.25 * (x as f32 - cx) - 0.1 * (y as f32 - cy);
                let got = height[y * w + x];
                assert!((got - want).abs() < 1e-4, "({x}, {y}): {got} vs {want}");
            }
        }
    }

    #[test]
    fn the_solution_satisfies_the_normal_equations_and_has_zero_mean() {
        let (w, h) = (37, 23);
        let mut rng = crate::SplitMix64(5);
        let gx: Vec<f32> = (0..w * h).map(|_| rng.normal() as f32).collect();
        let gy: Vec<f32> = (0..w * h).map(|_| rng.normal() as f32).collect();
        let mut height = vec![0.0; w * h];
        PoissonSolver::new(w, h).solve(&gx, &gy, &mut height);
        let r = normal_equation_residual(&gx, &gy, &height, w, h);
        assert!(r < 1e-3, "normal equations residual {r}");
        let mean = height.iter().map(|&v| v as f64).sum::<f64>() / (w * h) as f64;
        assert!(mean.abs() < 1e-4, "mean {mean}");
    }

    #[test]
    fn the_gradient_of_a_smooth_surface_gives_the_surface_back() {
        let (w, h) = (64, 48);
        let surf = |x: f32, y: f32| ((x - 30.0).powi(2) + (y - 20.0).powi(2)) * -0.01;
        let mut gx = vec![0.0; w * h];
        let mut gy = vec![0.0; w * h];
        let mut truth = vec![0.0; w * h];
        for y in 0..h {
            for x in 0..w {
                let (xf, yf) = (x as f32, y as f32);
                gx[y * w + x] = -0.02 * (xf - 30.0);
                gy[y * w + x] = -0.02 * (yf - 20.0);
                truth[y * w + x] = surf(xf, yf);
            }
        }
        let mean = truth.iter().sum::<f32>() / (w * h) as f32;
        let mut height = vec![0.0; w * h];
        PoissonSolver::new(w, h).solve(&gx, &gy, &mut height);
        for (g, t) in height.iter().zip(&truth) {
            assert!((g - (t - mean)).abs() < 1e-3, "{g} vs {}", t - mean);
        }
    }
}
