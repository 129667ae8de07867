//! CPU twin of `shaders/preprocess.wgsl`.
//!
//! Algorithm (keep in sync with the shader's header):
//! 1. `downscale_intensity`: sum R+G+B over each `downscale` x `downscale` block of the input
//!    into one working pixel (an exact integer, so both backends agree bit for bit).
//! 2. `background_rows` / `background_cols_darkness`: a separable box filter of half-width
//!    `background_radius` (edges clamped) estimates the local background of the uneven, coloured
//!    illumination; darkness = max(background - intensity, 0) in intensity levels (0-255 scale).
//!    Box sums are integer sums, exact on both backends.
//! 3. `smooth_rows` / `smooth_cols`: a separable Gaussian (sigma `smooth_sigma`, half-width
//!    `smooth_radius`, edges clamped) smooths the darkness for peak finding.

use crate::params::StageParams;

/// Working buffers of the preprocess stage, allocated once per tracker.
#[derive(Debug, Default, Clone)]
pub struct PreprocessBuffers {
    /// Block sums of R+G+B, one per working pixel.
    pub intensity_sum: Vec<u32>,
    /// Horizontal box sums of `intensity_sum`.
    pub row_sum: Vec<u32>,
    /// Darkness, intensity levels.
    pub darkness: Vec<f32>,
    /// Horizontally smoothed darkness.
    pub row_smooth: Vec<f32>,
    /// Smoothed darkness, intensity levels.
    pub smooth: Vec<f32>,
    /// Column accumulator of the vertical box filter.
    col_acc: Vec<u32>,
    /// One edge-replicated row, for the row filters' clamp-free inner loops.
    row_pad_u32: Vec<u32>,
    row_pad_f32: Vec<f32>,
}

impl PreprocessBuffers {
    pub fn new(p: &StageParams) -> Self {
        let n = (p.width * p.height) as usize;
        Self {
            intensity_sum: vec![0; n],
            row_sum: vec![0; n],
            darkness: vec![0.0; n],
            row_smooth: vec![0.0; n],
            smooth: vec![0.0; n],
            col_acc: vec![0; p.width as usize],
            row_pad_u32: Vec::with_capacity(
                p.width as usize + 2 * p.background_radius as usize + 2,
            ),
            row_pad_f32: Vec::with_capacity(p.width as usize + 2 * p.smooth_radius as usize + 1),
        }
    }
}

/// Normalised Gaussian taps for offsets -r..=r. Both backends use these exact f32 values
/// (the GPU gets them in a storage buffer).
pub fn gaussian_weights(sigma: f32, radius: u32) -> Vec<f32> {
    let r = radius as i32;
    let mut w: Vec<f32> = (-r..=r)
        .map(|k| (-(k * k) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f32 = w.iter().sum();
    for v in &mut w {
        *v /= sum;
    }
    w
}

/// Runs the whole stage: input RGB8 (row-major, `input_width` x `input_height`) to `bufs.smooth`.
pub fn preprocess(p: &StageParams, weights: &[f32], rgb: &[u8], bufs: &mut PreprocessBuffers) {
    downscale_intensity(p, rgb, &mut bufs.intensity_sum);
    background_rows(
        p,
        &bufs.intensity_sum,
        &mut bufs.row_pad_u32,
        &mut bufs.row_sum,
    );
    background_cols_darkness(
        p,
        &bufs.intensity_sum,
        &bufs.row_sum,
        &mut bufs.col_acc,
        &mut bufs.darkness,
    );
    smooth_rows(
        p,
        weights,
        &bufs.darkness,
        &mut bufs.row_pad_f32,
        &mut bufs.row_smooth,
    );
    smooth_cols(p, weights, &bufs.row_smooth, &mut bufs.smooth);
}

/// Working pixel (x, y) = sum of R+G+B over the input block [x*f, x*f+f) x [y*f, y*f+f).
pub fn downscale_intensity(p: &StageParams, rgb: &[u8], out: &mut [u32]) {
    let (w, h, f) = (p.width as usize, p.height as usize, p.downscale as usize);
    let iw = p.input_width as usize;
    if f == 1 {
        // Four pixels (12 bytes) at a time: a shape the compiler turns into vector code.
        let (out4, rest) = out[..w * h].split_at_mut(w * h / 4 * 4);
        for (o, px) in out4.chunks_exact_mut(4).zip(rgb.chunks_exact(12)) {
            let b: &[u8; 12] = px.try_into().unwrap_or(&[0; 12]);
            o[0] = b[0] as u32 + b[1] as u32 + b[2] as u32;
            o[1] = b[3] as u32 + b[4] as u32 + b[5] as u32;
            o[2] = b[6] as u32 + b[7] as u32 + b[8] as u32;
            o[3] = b[9] as u32 + b[10] as u32 + b[11] as u32;
        }
        let done = out4.len();
        for (o, px) in rest.iter_mut().zip(rgb[done * 3..].chunks_exact(3)) {
            *o = px[0] as u32 + px[1] as u32 + px[2] as u32;
        }
        return;
    }
    for y in 0..h {
        let row_out = &mut out[y * w..(y + 1) * w];
        row_out.fill(0);
        for dy in 0..f {
            let row_in = &rgb[((y * f + dy) * iw) * 3..((y * f + dy) * iw + w * f) * 3];
            for (x, o) in row_out.iter_mut().enumerate() {
                let block = &row_in[x * f * 3..(x * f + f) * 3];
                let mut s = 0u32;
                for &v in block {
                    s += v as u32;
                }
                *o += s;
            }
        }
    }
}

/// Horizontal box sum of half-width `background_radius`, edges clamped (replicated).
/// `pad` is scratch space (its capacity is reused).
pub fn background_rows(p: &StageParams, input: &[u32], pad: &mut Vec<u32>, out: &mut [u32]) {
    let (w, h) = (p.width as usize, p.height as usize);
    let r = p.background_radius as usize;
    for y in 0..h {
        let row = &input[y * w..(y + 1) * w];
        let o = &mut out[y * w..(y + 1) * w];
        // pad[k] = row[clamp(k - r - 1)], so the window of x is pad[x + 1..=x + 2r + 1].
        pad.clear();
        pad.resize(r + 1, row[0]);
        pad.extend_from_slice(row);
        pad.resize(w + 2 * r + 1, row[w - 1]);
        // Running sum: exact in integers, so it equals the shader's direct sum.
        let mut s: u32 = pad[1..2 * r + 2].iter().sum();
        o[0] = s;
        for ((ox, &add), &sub) in o.iter_mut().zip(&pad[2 * r + 1..]).zip(&pad[..]).skip(1) {
            s = s + add - sub;
            *ox = s;
        }
    }
}

/// Vertical box sum of `row_sum`, then darkness = max(background - intensity, 0).
pub fn background_cols_darkness(
    p: &StageParams,
    intensity_sum: &[u32],
    row_sum: &[u32],
    col_acc: &mut [u32],
    darkness: &mut [f32],
) {
    let (w, h) = (p.width as usize, p.height as usize);
    let r = p.background_radius as isize;
    let last = h as isize - 1;
    let n = (2 * r + 1) as f32;
    let f2 = (p.downscale * p.downscale) as f32;
    let bg_scale = 1.0 / (3.0 * f2 * n * n);
    let i_scale = 1.0 / (3.0 * f2);
    col_acc.fill(0);
    for k in -r..=r {
        let row = &row_sum[k.clamp(0, last) as usize * w..][..w];
        for (a, &v) in col_acc.iter_mut().zip(row) {
            *a += v;
        }
    }
    for y in 0..h as isize {
        if y > 0 {
            let add = &row_sum[(y + r).min(last) as usize * w..][..w];
            let sub = &row_sum[(y - r - 1).max(0) as usize * w..][..w];
            for ((a, &ad), &sb) in col_acc.iter_mut().zip(add).zip(sub) {
                *a = *a + ad - sb;
            }
        }
        let yu = y as usize;
        let i_row = &intensity_sum[yu * w..(yu + 1) * w];
        let d_row = &mut darkness[yu * w..(yu + 1) * w];
        for ((d, &a), &i) in d_row.iter_mut().zip(col_acc.iter()).zip(i_row) {
            *d = darkness_of(a, i, bg_scale, i_scale);
        }
    }
}

/// Darkness of one pixel from its box sum and its own intensity sum (shared with the shader).
#[inline]
pub fn darkness_of(box_sum: u32, intensity_sum: u32, bg_scale: f32, i_scale: f32) -> f32 {
    (box_sum as f32 * bg_scale - intensity_sum as f32 * i_scale).max(0.0)
}

/// Horizontal Gaussian, edges clamped. Sums taps in increasing offset, as the shader does.
/// `pad` is scratch space (its capacity is reused).
pub fn smooth_rows(
    p: &StageParams,
    weights: &[f32],
    input: &[f32],
    pad: &mut Vec<f32>,
    out: &mut [f32],
) {
    let (w, h) = (p.width as usize, p.height as usize);
    let r = p.smooth_radius as usize;
    for y in 0..h {
        let row = &input[y * w..(y + 1) * w];
        let o = &mut out[y * w..(y + 1) * w];
        // pad[k] = row[clamp(k - r)]: tap k of pixel x is pad[x + k].
        pad.clear();
        pad.resize(r, row[0]);
        pad.extend_from_slice(row);
        pad.resize(w + 2 * r, row[w - 1]);
        o.fill(0.0);
        // Tap-outer loops vectorise; the per-pixel summation order is unchanged.
        for (k, &wk) in weights.iter().enumerate() {
            for (ov, &sv) in o.iter_mut().zip(&pad[k..k + w]) {
                *ov += wk * sv;
            }
        }
    }
}

/// Vertical Gaussian, edges clamped.
pub fn smooth_cols(p: &StageParams, weights: &[f32], input: &[f32], out: &mut [f32]) {
    let (w, h) = (p.width as usize, p.height as usize);
    let r = p.smooth_radius as isize;
    let last = h as isize - 1;
    for y in 0..h as isize {
        let o = &mut out[y as usize * w..(y as usize + 1) * w];
        o.fill(0.0);
        for (k, &wk) in weights.iter().enumerate() {
            let yi = (y + k as isize - r).clamp(0, last) as usize;
            let src = &input[yi * w..(yi + 1) * w];
            for (ov, &sv) in o.iter_mut().zip(src) {
                *ov += wk * sv;
            }
        }
    }
}
