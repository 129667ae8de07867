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

use super::simd::{self, multiversion};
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
    /// Column sums of one row of downscale blocks.
    block_cols: BlockColumns,
    /// Scratch space of the horizontal box filter.
    box_scratch: BoxScratch,
    /// One edge-replicated row, for the row smoothing's clamp-free inner loop.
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
            block_cols: BlockColumns::new(p),
            box_scratch: BoxScratch::new(p),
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

multiversion! {
/// Runs the whole stage: input RGB8 (row-major, `input_width` x `input_height`) to `bufs.smooth`.
pub fn preprocess(p: &StageParams, weights: &[f32], rgb: &[u8], bufs: &mut PreprocessBuffers) {
    darkness(p, rgb, bufs);
    smooth_rows(
        p,
        weights,
        &bufs.darkness,
        &mut bufs.row_pad_f32,
        &mut bufs.row_smooth,
    );
    smooth_cols(p, weights, &bufs.row_smooth, &mut bufs.smooth);
}
}

/// Steps 1 and 2: input RGB8 to `bufs.darkness` (the calibration's coarse scale estimate stops
/// here).
#[inline(always)]
pub fn darkness(p: &StageParams, rgb: &[u8], bufs: &mut PreprocessBuffers) {
    downscale_intensity(p, rgb, &mut bufs.block_cols, &mut bufs.intensity_sum);
    background_rows(
        p,
        &bufs.intensity_sum,
        &mut bufs.box_scratch,
        &mut bufs.row_sum,
    );
    background_cols_darkness(
        p,
        &bufs.intensity_sum,
        &bufs.row_sum,
        &mut bufs.col_acc,
        &mut bufs.darkness,
    );
}

/// Working pixel (x, y) = sum of R+G+B over the input block [x*f, x*f+f) x [y*f, y*f+f).
#[inline(always)]
pub fn downscale_intensity(
    p: &StageParams,
    rgb: &[u8],
    block_cols: &mut BlockColumns,
    out: &mut [u32],
) {
    let (w, h, f) = (p.width as usize, p.height as usize, p.downscale as usize);
    let iw = p.input_width as usize;
    if f == 1 {
        let (rgb, out) = (&rgb[..w * h * 3], &mut out[..w * h]);
        let done = simd::pixel_sums(rgb, out);
        pixel_sums(&rgb[done * 3..], &mut out[done..]);
        return;
    }
    // f > 1: add the block's f input rows column by column (a plain vector add over the row),
    // then each block's 3f column sums. Integer sums, so the order does not change the result.
    let row_bytes = w * f * 3;
    if f <= MAX_U16_BLOCK_ROWS {
        block_sums(rgb, iw * 3, row_bytes, f, &mut block_cols.u16, out, w);
    } else {
        block_sums(rgb, iw * 3, row_bytes, f, &mut block_cols.u32, out, w);
    }
}

/// `out[i]` = R + G + B of pixel `i` of `rgb`: the portable form of [`simd::pixel_sums`].
#[inline(always)]
fn pixel_sums(rgb: &[u8], out: &mut [u32]) {
    // Four pixels (12 bytes) at a time: a shape the compiler turns into vector code.
    let (out4, rest) = out.split_at_mut(out.len() / 4 * 4);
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
}

/// Column sums of one row of blocks, in the narrowest integer that holds them.
#[derive(Debug, Default, Clone)]
pub struct BlockColumns {
    u16: Vec<u16>,
    u32: Vec<u32>,
}

impl BlockColumns {
    fn new(p: &StageParams) -> Self {
        let (f, n) = (p.downscale as usize, (p.width * p.downscale * 3) as usize);
        let mut cols = Self::default();
        if f > 1 && f <= MAX_U16_BLOCK_ROWS {
            cols.u16.reserve_exact(n);
        } else if f > 1 {
            cols.u32.reserve_exact(n);
        }
        cols
    }
}

/// Up to this many rows of bytes (255 each) fit a u16 column sum: 257 * 255 = 65535.
const MAX_U16_BLOCK_ROWS: usize = (u16::MAX / u8::MAX as u16) as usize;

/// `out[y * w + x]` = sum of the bytes of block (x, y): `f` rows of `3 f` bytes, rows
/// `stride` bytes apart; `cols` is scratch space (its capacity is reused).
#[inline(always)]
fn block_sums<T>(
    rgb: &[u8],
    stride: usize,
    row_bytes: usize,
    f: usize,
    cols: &mut Vec<T>,
    out: &mut [u32],
    w: usize,
) where
    T: Copy + Default + From<u8> + std::ops::Add<Output = T> + std::ops::AddAssign + Into<u32>,
{
    for (y, row_out) in out.chunks_exact_mut(w).enumerate() {
        cols.clear();
        cols.resize(row_bytes, T::default());
        // Two input rows per pass over the column sums: half the loads and stores of `cols`.
        let row_in = |dy: usize| &rgb[(y * f + dy) * stride..][..row_bytes];
        for dy in (0..f - f % 2).step_by(2) {
            for ((c, &a), &b) in cols.iter_mut().zip(row_in(dy)).zip(row_in(dy + 1)) {
                *c += T::from(a) + T::from(b);
            }
        }
        if f % 2 == 1 {
            for (c, &v) in cols.iter_mut().zip(row_in(f - 1)) {
                *c += T::from(v);
            }
        }
        for (o, block) in row_out.iter_mut().zip(cols.chunks_exact(3 * f)) {
            *o = block.iter().map(|&c| c.into()).sum();
        }
    }
}

/// Horizontal box sum of half-width `background_radius`, edges clamped (replicated).
/// `scratch` is scratch space (its capacity is reused).
///
/// A running sum: each window's sum is the last one plus a step (the pixel entering the window
/// minus the one leaving it). One row's running sum is a serial chain of adds, so with AVX2 the
/// steps are prefix-summed 8 at a time in vector registers ([`simd::window_sums`]), and without
/// it several rows' chains advance together ([`grouped_background_rows`]). Integer sums, exact
/// in any order, so the result equals the shader's direct sum.
#[inline(always)]
pub fn background_rows(p: &StageParams, input: &[u32], scratch: &mut BoxScratch, out: &mut [u32]) {
    let (w, h) = (p.width as usize, p.height as usize);
    let r = p.background_radius as usize;
    let pad = &mut scratch.pad;
    if simd::has_avx2() {
        // One row at a time: within a row the vector prefix sums already overlap the work.
        for (row, o) in input[..w * h].chunks_exact(w).zip(out.chunks_exact_mut(w)) {
            let first = pad_row(row, r, pad);
            let vectorised = simd::window_sums(pad, 2 * r + 1, first, o);
            debug_assert!(vectorised, "AVX2 was detected");
        }
        return;
    }
    grouped_background_rows(p, input, scratch, out);
}

/// [`background_rows`] without vector prefix sums: [`BOX_ROWS`] rows' running sums advance
/// together, their chains independent so that the CPU overlaps them.
#[inline(always)]
fn grouped_background_rows(
    p: &StageParams,
    input: &[u32],
    scratch: &mut BoxScratch,
    out: &mut [u32],
) {
    let (w, h) = (p.width as usize, p.height as usize);
    let r = p.background_radius as usize;
    let BoxScratch { pad, steps } = scratch;
    steps.clear();
    steps.resize(BOX_ROWS * w, 0);
    for (rows, out_rows) in input[..w * h]
        .chunks(BOX_ROWS * w)
        .zip(out[..w * h].chunks_mut(BOX_ROWS * w))
    {
        let mut sums = [0u32; BOX_ROWS];
        for ((row, step), sum) in rows
            .chunks_exact(w)
            .zip(steps.chunks_exact_mut(w))
            .zip(&mut sums)
        {
            *sum = pad_row(row, r, pad);
            // step[x] takes the window of x - 1 to that of x (wrapping: the sums stay exact).
            for ((st, &add), &sub) in step.iter_mut().zip(&pad[2 * r + 1..]).zip(&pad[..]) {
                *st = add.wrapping_sub(sub);
            }
        }
        if out_rows.len() == BOX_ROWS * w {
            running_sums::<BOX_ROWS>(sums, steps, out_rows, w);
        } else {
            // The last rows of an image whose height is not a multiple of BOX_ROWS.
            for ((&sum, step), o) in sums
                .iter()
                .zip(steps.chunks_exact(w))
                .zip(out_rows.chunks_exact_mut(w))
            {
                running_sums::<1>([sum], step, o, w);
            }
        }
    }
}

/// Fills `pad` with `row` edge-replicated so that the box window of x is
/// `pad[x + 1..=x + 2r + 1]` (`pad[k] = row[clamp(k - r - 1)]`); returns the window sum of x = 0.
#[inline(always)]
fn pad_row(row: &[u32], r: usize, pad: &mut Vec<u32>) -> u32 {
    replicate_edges(row, r + 1, r, pad);
    pad[1..2 * r + 2].iter().sum()
}

/// `pad` = `left` copies of `row`'s first value, `row`, `right` copies of its last value.
#[inline(always)]
fn replicate_edges<T: Copy + Default>(row: &[T], left: usize, right: usize, pad: &mut Vec<T>) {
    // Sized once, then filled in place: `fill` becomes vector stores, `resize` a scalar loop.
    pad.resize(left + row.len() + right, T::default());
    let (start, rest) = pad.split_at_mut(left);
    let (middle, end) = rest.split_at_mut(row.len());
    start.fill(row[0]);
    middle.copy_from_slice(row);
    end.fill(row[row.len() - 1]);
}

/// `out` row k, x = `sums[k]` + `steps` row k summed over 1..=x: `N` rows of width `w` side by
/// side, the `N` independent chains advancing together.
#[inline(always)]
fn running_sums<const N: usize>(mut sums: [u32; N], steps: &[u32], out: &mut [u32], w: usize) {
    let steps: [&[u32]; N] = std::array::from_fn(|k| &steps[k * w..][..w]);
    let mut out_rows = out.chunks_exact_mut(w);
    let out: [&mut [u32]; N] = std::array::from_fn(|_| out_rows.next().unwrap_or_default());
    // Every row exactly `w` long, so the loop below needs no bounds checks.
    let out = out.map(|o| &mut o[..w]);
    for k in 0..N {
        out[k][0] = sums[k];
    }
    for x in 1..w {
        for k in 0..N {
            sums[k] = sums[k].wrapping_add(steps[k][x]);
            out[k][x] = sums[k];
        }
    }
}

/// Rows of the horizontal box filter whose running sums advance together without AVX2: 4
/// chains hide the add latency (3 took more instructions per pixel under callgrind, and more
/// rows' pointers and sums would not fit the 16 general registers).
const BOX_ROWS: usize = 4;

/// Scratch space of [`background_rows`].
#[derive(Debug, Default, Clone)]
pub struct BoxScratch {
    /// One edge-replicated row, for the clamp-free window.
    pad: Vec<u32>,
    /// Window steps of [`BOX_ROWS`] rows.
    steps: Vec<u32>,
}

impl BoxScratch {
    fn new(p: &StageParams) -> Self {
        Self {
            pad: Vec::with_capacity(p.width as usize + 2 * p.background_radius as usize + 1),
            steps: Vec::with_capacity(BOX_ROWS * p.width as usize),
        }
    }
}

/// Vertical box sum of `row_sum`, then darkness = max(background - intensity, 0).
#[inline(always)]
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
    // Box sums below 2^31 convert to f32 through i32, which vectorises (SSE2 has no u32 -> f32
    // conversion); both conversions round the same integer to the same f32, so the result equals
    // the shader's `f32(u32)` bit for bit.
    let max_box_sum = MAX_CHANNEL_SUM * u64::from(p.downscale).pow(2) * (2 * r as u64 + 1).pow(2);
    let box_fits_i32 = max_box_sum <= i32::MAX as u64;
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
        if box_fits_i32 {
            for ((d, &a), &i) in d_row.iter_mut().zip(col_acc.iter()).zip(i_row) {
                *d = (a as i32 as f32 * bg_scale - i as i32 as f32 * i_scale).max(0.0);
            }
        } else {
            for ((d, &a), &i) in d_row.iter_mut().zip(col_acc.iter()).zip(i_row) {
                *d = darkness_of(a, i, bg_scale, i_scale);
            }
        }
    }
}

/// Largest R+G+B of one input pixel: the bound that decides whether box sums fit an i32.
const MAX_CHANNEL_SUM: u64 = 3 * 255;

/// Darkness of one pixel from its box sum and its own intensity sum (shared with the shader).
#[inline]
pub fn darkness_of(box_sum: u32, intensity_sum: u32, bg_scale: f32, i_scale: f32) -> f32 {
    (box_sum as f32 * bg_scale - intensity_sum as f32 * i_scale).max(0.0)
}

/// Horizontal Gaussian, edges clamped. Sums taps in increasing offset, as the shader does.
/// `pad` is scratch space (its capacity is reused).
#[inline(always)]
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
        replicate_edges(row, r, r, pad);
        weighted_sums(weights, |k| &pad[k..][..w], o);
    }
}

/// Vertical Gaussian, edges clamped.
#[inline(always)]
pub fn smooth_cols(p: &StageParams, weights: &[f32], input: &[f32], out: &mut [f32]) {
    let (w, h) = (p.width as usize, p.height as usize);
    let r = p.smooth_radius as isize;
    let last = h as isize - 1;
    for (y, o) in out[..w * h].chunks_exact_mut(w).enumerate() {
        // Tap k of row y is row clamp(y - r + k).
        let row = |k: usize| (y as isize + k as isize - r).clamp(0, last) as usize * w;
        weighted_sums(weights, |k| &input[row(k)..][..w], o);
    }
}

/// `out[x] = sum over k of weights[k] * tap_row(k)[x]`, summed from 0 in increasing k (the
/// shader's order), in blocks of [`SMOOTH_BLOCK`] outputs that stay in vector registers over
/// all taps. The usual tap counts get their tap loop unrolled at compile time and their tap
/// rows cut into blocks once per call, which takes the tap bookkeeping and all but one bounds
/// check per block out of the inner loop; the order of the sums is the same.
#[inline(always)]
fn weighted_sums<'a>(weights: &[f32], tap_row: impl Fn(usize) -> &'a [f32], out: &mut [f32]) {
    match weights.len() {
        5 => unrolled_weighted_sums::<5>(weights, tap_row, out),
        7 => unrolled_weighted_sums::<7>(weights, tap_row, out),
        9 => unrolled_weighted_sums::<9>(weights, tap_row, out),
        11 => unrolled_weighted_sums::<11>(weights, tap_row, out),
        _ => {
            let taps = |x: usize, len: usize| {
                let tap_row = &tap_row;
                weights
                    .iter()
                    .enumerate()
                    .map(move |(k, &wk)| (wk, &tap_row(k)[x..][..len]))
            };
            weighted_blocks(
                out,
                |b| taps(b * SMOOTH_BLOCK, SMOOTH_BLOCK),
                |x| taps(x, 1),
            );
        }
    }
}

/// [`weighted_sums`] for `TAPS` taps.
#[inline(always)]
fn unrolled_weighted_sums<'a, const TAPS: usize>(
    weights: &[f32],
    tap_row: impl Fn(usize) -> &'a [f32],
    out: &mut [f32],
) {
    let n = out.len();
    // Plain loops, not `array::from_fn`: its closure stayed out of line, a call a tap a row,
    // compiled without the caller's AVX2.
    let weights: &[f32; TAPS] = weights[..TAPS].try_into().unwrap_or(&[0.0; TAPS]);
    let mut rows: [&[f32]; TAPS] = [&[]; TAPS];
    for (k, row) in rows.iter_mut().enumerate() {
        *row = &tap_row(k)[..n];
    }
    // With AVX-512 the leading blocks are summed 16 lanes a vector (the same sums in the same
    // order), and the loops below take the outputs after them.
    let done = simd::weighted_sums(weights, &rows, out);
    let out = &mut out[done..];
    let full = out.len() / SMOOTH_BLOCK * SMOOTH_BLOCK;
    let mut blocks: [&[[f32; SMOOTH_BLOCK]]; TAPS] = [&[]; TAPS];
    for (row, block) in rows.iter_mut().zip(&mut blocks) {
        *row = &row[done..];
        *block = bytemuck::cast_slice(&row[..full]);
    }
    weighted_blocks(
        out,
        |b| {
            weights
                .iter()
                .zip(blocks)
                .map(move |(&wk, row)| (wk, &row[b][..]))
        },
        |x| {
            weights
                .iter()
                .zip(rows)
                .map(move |(&wk, row)| (wk, &row[x..][..1]))
        },
    );
}

/// Runs [`weighted_block`] over `out`: `block_taps(b)` gives each tap's weight and the
/// [`SMOOTH_BLOCK`] inputs of block `b`, `pixel_taps(x)` those of the single pixel `x` past
/// the last whole block.
#[inline(always)]
fn weighted_blocks<'a, B, P>(
    out: &mut [f32],
    block_taps: impl Fn(usize) -> B,
    pixel_taps: impl Fn(usize) -> P,
) where
    B: Iterator<Item = (f32, &'a [f32])>,
    P: Iterator<Item = (f32, &'a [f32])>,
{
    let full = out.len() / SMOOTH_BLOCK * SMOOTH_BLOCK;
    let (blocks, rest) = out.split_at_mut(full);
    for (b, o) in blocks.chunks_exact_mut(SMOOTH_BLOCK).enumerate() {
        weighted_block::<SMOOTH_BLOCK, _>(block_taps(b), o);
    }
    for (i, o) in rest.chunks_exact_mut(1).enumerate() {
        weighted_block::<1, _>(pixel_taps(full + i), o);
    }
}

/// `out[j] = sum of wk * src[j]` over the taps `(wk, src)` in order, from 0, for `N` outputs.
#[inline(always)]
fn weighted_block<'a, const N: usize, T>(taps: T, out: &mut [f32])
where
    T: Iterator<Item = (f32, &'a [f32])>,
{
    let mut acc = [0.0f32; N];
    for (wk, src) in taps {
        let src: &[f32; N] = src.try_into().unwrap_or(&[0.0; N]);
        for j in 0..N {
            acc[j] += wk * src[j];
        }
    }
    out[..N].copy_from_slice(&acc);
}

/// Outputs per block of the smoothing loops: 32 floats are eight of the 16 SSE registers.
const SMOOTH_BLOCK: usize = 32;

#[cfg(test)]
mod tests {
    use super::*;

    /// Parameters of a `w` x `h` working image, downscale `f`.
    fn params(w: u32, h: u32, f: u32, background_radius: u32, smooth_radius: u32) -> StageParams {
        StageParams {
            input_width: w * f,
            input_height: h * f,
            width: w,
            height: h,
            downscale: f,
            background_radius,
            smooth_radius,
            ..bytemuck::Zeroable::zeroed()
        }
    }

    /// A deterministic RGB8 test pattern.
    fn pattern(w: u32, h: u32) -> Vec<u8> {
        (0..w * h * 3)
            .map(|i| ((i * 37 + i / 7) % 251) as u8)
            .collect()
    }

    fn clamp(v: i64, n: usize) -> usize {
        v.clamp(0, n as i64 - 1) as usize
    }

    #[test]
    fn downscale_sums_every_block_exactly_including_the_last_partial_chunk() {
        // 7 x 3: 21 pixels, not a multiple of the 4-pixel portable or 8-pixel AVX2 blocks;
        // 5 x 1: fewer pixels than one AVX2 block; 37 x 5: many blocks and a tail.
        // 258: past the 257 rows a u16 column sum holds.
        let sizes = [
            (7u32, 3u32, 1u32),
            (5, 1, 1),
            (37, 5, 1),
            (7, 3, 2),
            (7, 3, 3),
            (2, 1, 258),
        ];
        for (w, h, f) in sizes {
            let p = params(w, h, f, 1, 1);
            let (iw, ih) = (w * f, h * f);
            let rgb = pattern(iw, ih);
            let mut out = vec![0u32; (w * h) as usize];
            downscale_intensity(&p, &rgb, &mut BlockColumns::new(&p), &mut out);
            for y in 0..h as usize {
                for x in 0..w as usize {
                    let mut want = 0u32;
                    for dy in 0..f as usize {
                        for dx in 0..f as usize {
                            let px = (y * f as usize + dy) * iw as usize + x * f as usize + dx;
                            want += rgb[3 * px..3 * px + 3]
                                .iter()
                                .map(|&v| v as u32)
                                .sum::<u32>();
                        }
                    }
                    assert_eq!(out[y * w as usize + x], want, "f {f} ({x}, {y})");
                }
            }
            if f == 1 {
                // The portable sums alone (what CPUs without AVX2 run) agree too.
                let mut portable = vec![0u32; (w * h) as usize];
                pixel_sums(&rgb, &mut portable);
                assert_eq!(portable, out, "portable {w} x {h}");
            }
        }
    }

    #[test]
    fn box_sums_clamp_at_the_edges_even_past_the_whole_row() {
        // A radius wider than the image: every window reaches past both edges. Heights below,
        // at and past the 4 rows whose running sums advance together without AVX2, with
        // leftover rows.
        let cases = [
            (1u32, 6usize, 5usize),
            (4, 6, 5),
            (9, 6, 5),
            (2, 7, 3),
            (3, 5, 8),
            (16, 40, 9),
        ];
        // Widths 1 and 9 (8-lane vector blocks: none, one and a tail), 17 and 25.
        let cases = cases
            .into_iter()
            .chain([(2, 1, 3), (3, 9, 2), (5, 17, 4), (16, 25, 6)]);
        for (r, w, h) in cases {
            let p = params(w as u32, h as u32, 1, r, 1);
            let input: Vec<u32> = (0..(w * h) as u32).map(|i| i * 7 % 23).collect();
            let mut rows = vec![0u32; w * h];
            background_rows(&p, &input, &mut BoxScratch::default(), &mut rows);
            // The path of CPUs without AVX2 (the line above takes the AVX2 one where it can).
            let mut grouped = vec![0u32; w * h];
            grouped_background_rows(&p, &input, &mut BoxScratch::default(), &mut grouped);
            assert_eq!(grouped, rows, "r {r} {w} x {h}");
            let mut dark = vec![0f32; w * h];
            background_cols_darkness(&p, &input, &rows, &mut vec![0; w], &mut dark);
            let (n, ri) = ((2 * r + 1) as f32, r as i64);
            for y in 0..h {
                for x in 0..w {
                    let row: u32 = (-ri..=ri)
                        .map(|k| input[y * w + clamp(x as i64 + k, w)])
                        .sum();
                    assert_eq!(rows[y * w + x], row, "r {r} row sum ({x}, {y})");
                    let boxed: u32 = (-ri..=ri)
                        .map(|k| rows[clamp(y as i64 + k, h) * w + x])
                        .sum();
                    let want = darkness_of(boxed, input[y * w + x], 1.0 / (3.0 * n * n), 1.0 / 3.0);
                    assert_eq!(dark[y * w + x], want, "r {r} darkness ({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn a_uniform_gel_has_no_darkness_and_a_dark_dot_has_its_depth() {
        let (w, h) = (15u32, 11u32);
        let p = params(w, h, 1, 3, 1);
        let mut rgb = vec![200u8; (w * h * 3) as usize];
        let mut bufs = PreprocessBuffers::new(&p);
        darkness(&p, &rgb, &mut bufs);
        assert!(bufs.darkness.iter().all(|&d| d == 0.0));
        // One pixel 150 levels darker than the gel: its box (49 px) mean drops by 150 / 49.
        let c = (5 * w + 7) as usize;
        rgb[3 * c..3 * c + 3].fill(50);
        darkness(&p, &rgb, &mut bufs);
        let want = 150.0 - 150.0 / 49.0;
        assert!(
            (bufs.darkness[c] - want).abs() < 1e-3,
            "{}",
            bufs.darkness[c]
        );
        // Brighter than their background (which holds the dark pixel): clamped to 0.
        assert_eq!(bufs.darkness[c + 1], 0.0);
    }

    #[test]
    fn gaussian_taps_are_symmetric_and_sum_to_one() {
        for (sigma, r) in [(0.8f32, 2u32), (1.7, 3), (3.0, 5)] {
            let taps = gaussian_weights(sigma, r);
            assert_eq!(taps.len(), 2 * r as usize + 1);
            assert!((taps.iter().sum::<f32>() - 1.0).abs() < 1e-6);
            for k in 0..taps.len() {
                assert_eq!(taps[k], taps[taps.len() - 1 - k]);
            }
            assert!(taps[r as usize] > taps[0]);
        }
    }

    #[test]
    fn the_avx512_tap_sums_equal_the_portable_ones_bit_for_bit() {
        // Values that a reordered or fused sum would round differently, a subnormal, -0, an
        // infinity and a NaN; lengths below one block, one block, and blocks with a tail.
        let special = [
            1e-3f32,
            3.0e7,
            -2.5e7,
            1e-40,
            -0.0,
            f32::INFINITY,
            f32::NAN,
            0.1,
        ];
        let taps = gaussian_weights(1.3, 3);
        let taps: &[f32; 7] = taps[..].try_into().unwrap();
        for n in [0usize, 5, 32, 33, 64, 97] {
            let rows: Vec<Vec<f32>> = (0..7)
                .map(|k| {
                    (0..n)
                        .map(|i| match (i * 7 + k * 3) % 23 {
                            j if j < special.len() => special[j],
                            j => j as f32 * 0.37 + k as f32,
                        })
                        .collect()
                })
                .collect();
            let rows: [&[f32]; 7] = std::array::from_fn(|k| &rows[k][..]);
            let mut vector = vec![7.0f32; n];
            let done = simd::weighted_sums(taps, &rows, &mut vector);
            let mut portable = vec![0.0f32; n];
            for (x, o) in portable.chunks_exact_mut(1).enumerate() {
                weighted_block::<1, _>(taps.iter().zip(rows).map(|(&t, r)| (t, &r[x..][..1])), o);
            }
            if simd::has_avx512() {
                assert_eq!(
                    done,
                    n / simd::WEIGHTED_BLOCK * simd::WEIGHTED_BLOCK,
                    "n {n}"
                );
            } else {
                // Without AVX-512 nothing is written: the portable loops run instead.
                assert_eq!(done, 0, "n {n}");
            }
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&vector[..done]), bits(&portable[..done]), "n {n}");
            assert!(
                vector[done..].iter().all(|&v| v == 7.0),
                "n {n}: past the blocks"
            );
        }
    }

    #[test]
    fn smoothing_equals_the_clamped_convolution_in_tap_order_bit_for_bit() {
        // Radii 1 and 6 take the general tap loop, 2..=5 the unrolled ones; width 9 is less
        // than one block of outputs, 70 two blocks and a tail.
        let cases = [
            (3usize, 9usize, 7usize),
            (1, 70, 5),
            (2, 70, 9),
            (3, 70, 6),
            (4, 33, 12),
        ];
        let cases = cases.into_iter().chain([(5, 70, 4), (6, 64, 13)]);
        for (r, w, h) in cases {
            let p = params(w as u32, h as u32, 1, 1, r as u32);
            let taps = gaussian_weights(0.5 * r as f32, r as u32);
            let input: Vec<f32> = (0..w * h).map(|i| ((i * 13) % 17) as f32 * 0.37).collect();
            let mut rows = vec![0f32; w * h];
            smooth_rows(&p, &taps, &input, &mut Vec::new(), &mut rows);
            let mut cols = vec![0f32; w * h];
            smooth_cols(&p, &taps, &rows, &mut cols);
            for y in 0..h {
                for x in 0..w {
                    let (mut a, mut b) = (0.0f32, 0.0f32);
                    for (k, &t) in taps.iter().enumerate() {
                        let o = k as i64 - r as i64;
                        a += t * input[y * w + clamp(x as i64 + o, w)];
                        b += t * rows[clamp(y as i64 + o, h) * w + x];
                    }
                    assert_eq!(rows[y * w + x], a, "r {r} rows ({x}, {y})");
                    assert_eq!(cols[y * w + x], b, "r {r} cols ({x}, {y})");
                }
            }
            // A constant image stays constant (up to the taps' rounding), edges included.
            let flat = vec![10.0f32; w * h];
            smooth_rows(&p, &taps, &flat, &mut Vec::new(), &mut rows);
            assert!(rows.iter().all(|&v| (v - 10.0).abs() < 1e-4), "r {r}");
        }
    }
}
