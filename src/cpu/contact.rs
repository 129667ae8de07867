//! CPU twin of `shaders/contact.wgsl`.
//!
//! Algorithm (keep in sync with the shader's header):
//! 1. `measure_cells`, one cell (`cell` x `cell` working px) at a time: the cell's samples (every
//!    `step`-th working pixel on both axes, read at its block's centre input pixel) off the
//!    marker dots (smoothed darkness below `dot_level` in the frame and in the reference's dot
//!    mask; in the ring around the reference's dots, below `halo_level` in the frame: a dot
//!    still there, or blurred over the ring, would darken the cell) add up the frame's R, G and
//!    B minus the reference's (exact i32 sums). A cell with at
//!    least `min_bare_px` such samples is measured: its shading
//!    change is the RMS over the three channels of the mean difference, intensity levels; it
//!    passes when that reaches `threshold` (compared as 3 T^2 px^2 <= the sum of squares, so
//!    no division decides it). The cell keeps its sum of squares and its bare samples (the state
//!    bits from 2 up); step 3 turns them into the shading change of the mask's cells only.
//! 2. `vote_cells`: a cell is in the mask when at least one and at least half of the measured
//!    cells of its (2 r + 1)^2 window (r = `vote_radius`) pass. Cells under a dot (none of their
//!    pixels is bare gel) take their surroundings' vote; a lone passing cell among bare ones is
//!    dropped.
//! 3. `reduce_contact`: the mask packed 32 cells a word, and its integer moment sums (cell
//!    column and row indices), the counts, the shading sum over the mask's measured cells.

use crate::params::{ContactParams, ContactSums, StageParams};

/// Cell state bits of step 1.
pub mod cell {
    /// The cell has enough bare gel to be measured.
    pub const MEASURED: u32 = 1;
    /// Its shading change reached the threshold.
    pub const PASSED: u32 = 2;
    /// The bits from this one up hold the number of bare samples.
    pub const BARE_SHIFT: u32 = 2;
}

/// The shading change of a measured cell: RMS over R, G, B of the mean difference, from the
/// sum of squares `ss` of its channel sums over `bare` samples, intensity levels.
#[inline(always)]
pub fn cell_shading(ss: f32, bare: u32) -> f32 {
    (ss / 3.0).sqrt() / bare as f32
}

/// Working buffers of the contact stage, allocated once per tracker.
#[derive(Debug, Clone, Default)]
pub struct ContactBuffers {
    /// Per cell: the [`cell`] bits of step 1.
    pub state: Vec<u32>,
    /// Per cell: the sum of squares of its R, G and B difference sums (0 when not measured);
    /// [`cell_shading`] turns it into the shading change.
    pub shading: Vec<f32>,
    /// Per cell: 1 when in the mask (step 2).
    pub in_mask: Vec<u32>,
    /// The packed mask, 32 cells a word.
    pub mask: Vec<u32>,
    /// Every cell's samples off the reference's dots, cell after cell: the working pixel's
    /// index, its sample's first input byte, and the reference's R, G, B there (bits 0, 8, 16)
    /// with [`RING_BIT`] set for a sample in the ring around a dot.
    samples: Vec<[u32; 3]>,
    /// Where cell k's samples start in `samples` (one more entry than cells).
    cell_start: Vec<u32>,
    /// Per cell: the reference's R, G and B summed over all its samples. A frame subtracts the
    /// reference over its bare samples only; those are nearly all, so step 1 sums the frame
    /// over the bare samples and the reference over the others, and takes the second from
    /// this (the same integers, without reading the reference at every sample).
    reference_sums: Vec<[i32; 3]>,
    /// Step 2's window counts along the rows, one per cell.
    row_sums: Vec<u32>,
    /// Step 2's window counts of one row of cells, down the columns.
    col_sums: Vec<u32>,
}

impl ContactBuffers {
    /// Buffers for the cell grid of `c`, with each cell's samples off the reference's dots
    /// (`reference_dots`, one bit per working pixel of `p`: the dots' plane, then the ring's,
    /// `c.plane_words` words each) and the reference's pixels there (`reference_rgb`, RGB8,
    /// input size).
    pub fn new(
        p: &StageParams,
        c: &ContactParams,
        reference_dots: &[u32],
        reference_rgb: &[u8],
    ) -> Self {
        let n = (c.cells_x * c.cells_y) as usize;
        let (w, f, iw) = (
            p.width as usize,
            p.downscale as usize,
            p.input_width as usize,
        );
        let (cell, step) = (c.cell as usize, c.step as usize);
        let mut samples = Vec::new();
        let mut cell_start = Vec::with_capacity(n + 1);
        let mut reference_sums = Vec::with_capacity(n);
        for k in 0..n {
            cell_start.push(samples.len() as u32);
            let mut sum = [0i32; 3];
            let (cx, cy) = (k % c.cells_x as usize, k / c.cells_x as usize);
            for y in (cy * cell + step / 2..(cy + 1) * cell).step_by(step) {
                for x in (cx * cell + step / 2..(cx + 1) * cell).step_by(step) {
                    let i = y * w + x;
                    if !bit(reference_dots, i) {
                        let ring = bit(&reference_dots[c.plane_words as usize..], i);
                        // The sample's input pixel: its block's centre pixel.
                        let o = ((y * f + f / 2) * iw + x * f + f / 2) * 3;
                        let r = &reference_rgb[o..o + 3];
                        for (s, &v) in sum.iter_mut().zip(r) {
                            *s += v as i32;
                        }
                        let packed = r[0] as u32
                            | (r[1] as u32) << 8
                            | (r[2] as u32) << 16
                            | if ring { RING_BIT } else { 0 };
                        samples.push([i as u32, o as u32, packed]);
                    }
                }
            }
            reference_sums.push(sum);
        }
        cell_start.push(samples.len() as u32);
        Self {
            state: vec![0; n],
            shading: vec![0.0; n],
            in_mask: vec![0; n],
            mask: vec![0; c.mask_words as usize],
            samples,
            cell_start,
            reference_sums,
            row_sums: vec![0; n],
            col_sums: vec![0; c.cells_x as usize],
        }
    }
}

/// Bit of a packed sample (above its reference R, G, B) set in the ring around a dot.
const RING_BIT: u32 = 1 << 24;

/// Whether working pixel `i` is a dot of the reference: bit `i % 32` of word `i / 32`.
#[inline(always)]
fn bit(words: &[u32], i: usize) -> bool {
    (words[i >> 5] >> (i & 31)) & 1 != 0
}

/// Runs the whole stage on one frame: `rgb` is the frame (RGB8, input size), `smooth` its
/// smoothed darkness (the preprocess stage's); the reference's dot mask and its pixels are in
/// `bufs`' sample lists.
pub fn contact(
    c: &ContactParams,
    rgb: &[u8],
    smooth: &[f32],
    bufs: &mut ContactBuffers,
) -> ContactSums {
    measure_cells(c, rgb, smooth, bufs);
    vote_cells(c, bufs);
    reduce_contact(c, bufs)
}

/// Step 1. The reference's dot mask does not change from frame to frame, so each cell's samples
/// off the reference's dots are listed once, with the reference's pixels there
/// ([`ContactBuffers::new`]); a frame tests only its own darkness (the same integer sums as the
/// shader's cell-by-cell loop).
pub fn measure_cells(c: &ContactParams, rgb: &[u8], smooth: &[f32], bufs: &mut ContactBuffers) {
    let thr3 = 3.0 * c.threshold * c.threshold;
    // The level a sample's frame darkness is held to: in the ring around a dot, the lower one.
    let levels = [c.dot_level, c.halo_level];
    for (k, (state, shading)) in bufs.state.iter_mut().zip(&mut bufs.shading).enumerate() {
        let list = &bufs.samples[bufs.cell_start[k] as usize..bufs.cell_start[k + 1] as usize];
        // The frame over the bare samples, the reference over the others.
        let mut frame = [0i32; 3];
        let mut covered = [0u32; 3];
        let mut bare = 0u32;
        for &[i, o, r] in list {
            if smooth[i as usize] < levels[(r >> 24) as usize] {
                let o = o as usize;
                let pa = &rgb[o..o + 3];
                frame[0] += pa[0] as i32;
                frame[1] += pa[1] as i32;
                frame[2] += pa[2] as i32;
                bare += 1;
            } else {
                covered[0] += r & 0xff;
                covered[1] += (r >> 8) & 0xff;
                covered[2] += (r >> 16) & 0xff;
            }
        }
        let reference = bufs.reference_sums[k];
        let d = [
            frame[0] - (reference[0] - covered[0] as i32),
            frame[1] - (reference[1] - covered[1] as i32),
            frame[2] - (reference[2] - covered[2] as i32),
        ];
        if bare < c.min_bare_px {
            *state = 0;
            *shading = 0.0;
            continue;
        }
        let px = bare as f32;
        let (d0, d1, d2) = (d[0] as f32, d[1] as f32, d[2] as f32);
        let ss = d0 * d0 + d1 * d1 + d2 * d2;
        *shading = ss;
        let passed = if ss >= thr3 * px * px {
            cell::PASSED
        } else {
            0
        };
        *state = cell::MEASURED | passed | (bare << cell::BARE_SHIFT);
    }
}

/// Step 2. The shader counts each window directly; here running window sums, along the rows
/// then down the columns, give every window's counts (the same integers) in a few operations a
/// cell. Counts are packed: measured in the low 16 bits, passed in the high 16 (a window holds
/// far fewer than 65536 cells: see `ContactCalibration::new`).
pub fn vote_cells(c: &ContactParams, bufs: &mut ContactBuffers) {
    let (nx, ny, r) = (
        c.cells_x as usize,
        c.cells_y as usize,
        c.vote_radius as usize,
    );
    let pack = |s: u32| (s & cell::MEASURED) | ((s & cell::PASSED) << 15);
    for (row, out) in bufs
        .state
        .chunks_exact(nx)
        .zip(bufs.row_sums.chunks_exact_mut(nx))
    {
        // The window [x - r, x + r], cut at the row's ends.
        let mut acc: u32 = row[..(r + 1).min(nx)].iter().map(|&s| pack(s)).sum();
        for x in 0..nx {
            out[x] = acc;
            if x + r + 1 < nx {
                acc += pack(row[x + r + 1]);
            }
            if x >= r {
                acc -= pack(row[x - r]);
            }
        }
    }
    let col = &mut bufs.col_sums;
    col.fill(0);
    for y in 0..(r + 1).min(ny) {
        for (c, &h) in col.iter_mut().zip(&bufs.row_sums[y * nx..(y + 1) * nx]) {
            *c += h;
        }
    }
    for y in 0..ny {
        for (out, &v) in bufs.in_mask[y * nx..(y + 1) * nx]
            .iter_mut()
            .zip(col.iter())
        {
            let (measured, passed) = (v & 0xffff, v >> 16);
            *out = (passed > 0 && 2 * passed >= measured) as u32;
        }
        if y + r + 1 < ny {
            let add = &bufs.row_sums[(y + r + 1) * nx..(y + r + 2) * nx];
            for (c, &h) in col.iter_mut().zip(add) {
                *c += h;
            }
        }
        if y >= r {
            let sub = &bufs.row_sums[(y - r) * nx..(y - r + 1) * nx];
            for (c, &h) in col.iter_mut().zip(sub) {
                *c -= h;
            }
        }
    }
}

/// Step 3: packs the mask into `bufs.mask` and sums it (the mask's cells found word by word).
pub fn reduce_contact(c: &ContactParams, bufs: &mut ContactBuffers) -> ContactSums {
    let mut s = ContactSums::default();
    let nx = c.cells_x;
    for &st in &bufs.state {
        s.measured += st & cell::MEASURED;
        s.passed += (st & cell::PASSED) >> 1;
    }
    for (j, (word, cells)) in bufs
        .mask
        .iter_mut()
        .zip(bufs.in_mask.chunks(32))
        .enumerate()
    {
        let mut bits = 0u32;
        for (b, &inside) in cells.iter().enumerate() {
            bits |= inside << b;
        }
        *word = bits;
        while bits != 0 {
            let k = j * 32 + bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let (x, y) = (k as u32 % nx, k as u32 / nx);
            s.cells += 1;
            s.sum_x += x;
            s.sum_y += y;
            s.sum_xx += x * x;
            s.sum_xy += x * y;
            s.sum_yy += y * y;
            let st = bufs.state[k];
            if st & cell::MEASURED != 0 {
                s.shaded += 1;
                s.shading_sum += cell_shading(bufs.shading[k], st >> cell::BARE_SHIFT);
            }
        }
    }
    s
}
