//! CPU twin of `shaders/detect.wgsl`.
//!
//! Algorithm (keep in sync with the shader's header):
//! 1. `find_candidates`: a working pixel is a dot candidate when its smoothed darkness is at
//!    least `peak_threshold` and it is the strict maximum of the square window of half-width
//!    `nms_radius` (clipped at the image edge). Ties between equal values go to the pixel with the
//!    smaller raster index, so exactly one pixel of a plateau survives. Candidates are listed in
//!    raster order; those beyond `dot_capacity` are counted as overflow, never silently dropped.
//! 2. `measure_dots`, three passes over the candidate's neighbourhood, so that dots of any size
//!    up to the search disc, and elongated ones, are measured over their own extent.
//!    Pass 1: binary moments of the dark pixels (darkness >= `area_level`) of the disc of radius
//!    `centroid_radius` give a moment ellipse (semi-axes 2 sqrt(eigenvalues of the covariance +
//!    1/12 px^2)); the window is that ellipse grown by `window_offset` on each semi-axis.
//!    Pass 2: the moments of the dark pixels of that window give the refined ellipse and window
//!    (a cut-off first guess grows to the whole dot; a stray pixel of the disc drops out).
//!    Pass 3, over the refined window: darkness-weighted moments (weight
//!    max(darkness - centroid_floor, 0)) give the sub-pixel centroid; the area is the number of
//!    dark pixels. The candidate is rejected (`contrast` 0) when the area lies outside
//!    [min_area, max_area]; when the ring (window pixels beyond the ellipse grown by
//!    `ring_offset`) has a mean darkness above `ring_level` (noise, texture: not an isolated
//!    dot); when the dark pixels' width profile along the major axis (1 px tent bins) has a waist,
//!    a bin below `dip_fraction` of the widest bins on both of its sides, each at least
//!    `min_lobe_px`, in a blob at least `min_pair_length` long (two touching dots: rejected
//!    rather than given one centroid between them; a shorter blob with a waist is one dot);
//!    when the squared axis ratio exceeds `max_elongation`; or when a pixel inside the ring and
//!    outside the candidate's non-maximum-suppression window has a higher smoothed darkness
//!    than the candidate (ties to the lower raster index: another candidate of the same large
//!    dot measures it, so one dot gives one centroid). Pass 3 sums each row's weights,
//!    weighted dx and ring darkness in [`ROW_LANES`] lanes (pixel k of the row to lane
//!    k % `ROW_LANES`) added in a fixed tree ([`lane_total`]), then the rows in order.

use super::simd::{self, multiversion};
use crate::params::{Dot, StageParams};

/// Result counts of candidate search.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CandidateCounts {
    /// Candidates found in the whole frame (may exceed the capacity).
    pub found: u32,
    /// Candidates that did not fit into the dot list.
    pub overflow: u32,
}

/// True when `s[idx]` beats every other pixel of its window (ties to the lower raster index).
#[inline(always)]
pub fn is_window_max(p: &StageParams, s: &[f32], x: usize, y: usize) -> bool {
    wins_window(p, s, x, y, false)
}

/// [`is_window_max`]; `beats_3x3` says that the pixel is known to beat its 3x3 neighbourhood
/// (the candidate search's vector test), whose tests are then left out.
#[inline(always)]
fn wins_window(p: &StageParams, s: &[f32], x: usize, y: usize, beats_3x3: bool) -> bool {
    let (w, h) = (p.width as usize, p.height as usize);
    let r = p.nms_radius as usize;
    let idx = y * w + x;
    let v = s[idx];
    // Interior pixels: the 8 neighbours inline, the cheapest rejection of a dot's flanks
    // (earlier raster index wins ties, so the 4 earlier neighbours need >= and the 4 later >).
    if !beats_3x3 && x > 0 && y > 0 && x + 1 < w && y + 1 < h {
        let (a, b) = (idx - w, idx + w);
        if s[a - 1] >= v || s[a] >= v || s[a + 1] >= v || s[idx - 1] >= v {
            return false;
        }
        if s[idx + 1] > v || s[b - 1] > v || s[b] > v || s[b + 1] > v {
            return false;
        }
    }
    // The 3x3 neighbourhood first: it rejects the flanks of every dot cheaply. It is part of the
    // window, so the answer is the same as the full test alone.
    // Then a 7x7 window: a bump on a dot's flank finds the dot's peak there and stops early.
    for k in [1, 3] {
        if k == 1 && beats_3x3 {
            continue;
        }
        if k < r && !beats_window(s, w, h, x, y, k, v, idx) {
            return false;
        }
    }
    beats_window(s, w, h, x, y, r, v, idx)
}

/// True when no pixel of the (clipped) window of half-width `r` beats `v` at raster index `idx`.
/// Rows above the centre and the pixels left of it come earlier in raster order, so they beat
/// `v` when greater or equal; the others only when greater.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn beats_window(
    s: &[f32],
    w: usize,
    h: usize,
    x: usize,
    y: usize,
    r: usize,
    v: f32,
    idx: usize,
) -> bool {
    let (x0, x1) = (x.saturating_sub(r), (x + r).min(w - 1));
    let (y0, y1) = (y.saturating_sub(r), (y + r).min(h - 1));
    // Branch-free folds over each row's span vectorise (32-bit masks, like the floats); a row
    // that beats `v` stops the scan.
    let any_ge = |span: &[f32]| span.iter().fold(0u32, |a, &q| a | (q >= v) as u32) != 0;
    let any_gt = |span: &[f32]| span.iter().fold(0u32, |a, &q| a | (q > v) as u32) != 0;
    // Rows of a window that fits one [`SHORT_ROW`] block are tested as the whole block, the
    // lanes past the span masked off: a fixed trip count, no remainder loop.
    let n = x1 - x0 + 1;
    let live = (n <= SHORT_ROW).then(|| live_lanes::<SHORT_ROW>(n));
    let block = |yy: usize| Some((live?, short_row(s, yy * w + x0, n)?));
    let block_ge = |(live, b): (&[i32; SHORT_ROW], &[f32; SHORT_ROW])| {
        live.iter()
            .zip(b)
            .fold(0, |a, (&m, &q)| a | (m & -((q >= v) as i32)))
            != 0
    };
    let block_gt = |(live, b): (&[i32; SHORT_ROW], &[f32; SHORT_ROW])| {
        live.iter()
            .zip(b)
            .fold(0, |a, (&m, &q)| a | (m & -((q > v) as i32)))
            != 0
    };
    for yy in y0..=y1 {
        let span = &s[yy * w + x0..=yy * w + x1];
        let beaten = match yy.cmp(&y) {
            std::cmp::Ordering::Less => block(yy).map_or_else(|| any_ge(span), block_ge),
            std::cmp::Ordering::Greater => block(yy).map_or_else(|| any_gt(span), block_gt),
            std::cmp::Ordering::Equal => {
                any_ge(&s[yy * w + x0..idx]) | any_gt(&s[idx + 1..=yy * w + x1])
            }
        };
        if beaten {
            return false;
        }
    }
    true
}

/// 1 when pixel `x` of `row` reaches the peak threshold and beats its 8 neighbours in `above`,
/// `row` and `below` (ties to the lower raster index), else 0: the threshold and the 3x3 test of
/// `is_window_max`. Branch-free, for vector code. The negated comparisons are on purpose: they
/// are the exact complements of the per-pixel test's, NaN included.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
#[inline(always)]
fn beats_neighbours(p: &StageParams, above: &[f32], row: &[f32], below: &[f32], x: usize) -> u32 {
    let v = row[x];
    let earlier =
        !(above[x - 1] >= v) & !(above[x] >= v) & !(above[x + 1] >= v) & !(row[x - 1] >= v);
    let later = !(row[x + 1] > v) & !(below[x - 1] > v) & !(below[x] > v) & !(below[x + 1] > v);
    (!(v < p.peak_threshold) & earlier & later) as u32
}

/// [`beats_neighbours`] of the `n` (<= 64) pixels `x0..x0 + n` of `row`, bit k for pixel
/// x0 + k: the portable form of [`simd::beats_3x3`].
#[inline(always)]
fn beats_neighbours_bits(
    p: &StageParams,
    above: &[f32],
    row: &[f32],
    below: &[f32],
    x0: usize,
    n: usize,
) -> u64 {
    (0..n).fold(0, |bits, k| {
        bits | u64::from(beats_neighbours(p, above, row, below, x0 + k)) << k
    })
}

/// The candidate list being built: the window test of a pixel that passed the 3x3 test, and
/// the list. Methods, not closures: a closure that is not inlined is compiled on its own,
/// without the caller's AVX2.
struct Candidates<'a> {
    p: &'a StageParams,
    smooth: &'a [f32],
    found: u32,
    out: &'a mut Vec<u32>,
}

impl Candidates<'_> {
    /// Lists pixel (x, y) when it reaches the threshold and wins its window (the negated
    /// comparison keeps the test's answer for NaN: not below the threshold).
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    #[inline(always)]
    fn test(&mut self, x: usize, y: usize) {
        let (p, w) = (self.p, self.p.width as usize);
        if !(self.smooth[y * w + x] < p.peak_threshold) && is_window_max(p, self.smooth, x, y) {
            self.list(x, y);
        }
    }

    /// Lists pixel (x, y), which reaches the threshold and beats its 3x3 neighbourhood, when it
    /// wins the rest of its window.
    #[inline(always)]
    fn test_beyond_3x3(&mut self, x: usize, y: usize) {
        if wins_window(self.p, self.smooth, x, y, true) {
            self.list(x, y);
        }
    }

    /// Counts candidate (x, y) and lists it while the list has room.
    #[inline(always)]
    fn list(&mut self, x: usize, y: usize) {
        let (p, w) = (self.p, self.p.width as usize);
        self.found += 1;
        if self.out.len() < p.dot_capacity as usize {
            self.out.push((y * w + x) as u32);
        }
    }

    /// Tests the pixels (x0 + k, y) whose bit k of `passes` is set, in increasing k: few pixels
    /// pass, so a chunk costs a test of the whole mask and one step a set bit.
    #[inline(always)]
    fn test_passes(&mut self, mut passes: u64, x0: usize, y: usize) {
        while passes != 0 {
            self.test_beyond_3x3(x0 + passes.trailing_zeros() as usize, y);
            passes &= passes - 1;
        }
    }
}

/// Pixels of a row that the candidate search tests at once (in vector code).
const CANDIDATE_CHUNK: usize = simd::CHUNK_3X3;

multiversion! {
avx512;
/// Lists candidate pixels (raster indices, raster order) into `out`, which keeps its capacity.
pub fn find_candidates(p: &StageParams, smooth: &[f32], out: &mut Vec<u32>) -> CandidateCounts {
    const CHUNK: usize = CANDIDATE_CHUNK;
    let (w, h) = (p.width as usize, p.height as usize);
    out.clear();
    let mut list = Candidates { p, smooth, found: 0, out };
    for y in 0..h {
        let row = &smooth[y * w..(y + 1) * w];
        // A row without a pixel at the peak threshold has no candidate: one vector compare a
        // few pixels skips most of the bare gel between the rows of dots.
        if row.iter().fold(1, |a, &q| a & (q < p.peak_threshold) as u32) != 0 {
            continue;
        }
        if y == 0 || y + 1 == h || w < 3 {
            for x in 0..w {
                list.test(x, y);
            }
            continue;
        }
        let above = &smooth[(y - 1) * w..y * w];
        let below = &smooth[(y + 1) * w..(y + 2) * w];
        list.test(0, y);
        for c0 in (1..w - 1).step_by(CHUNK) {
            let n = CHUNK.min(w - 1 - c0);
            // The threshold and the 3x3 test of `is_window_max` for a chunk of the row at once
            // (branch-free: vector code), one bit a pixel; most pixels fail it. A row of at
            // least CHUNK interior pixels is tested in whole chunks, the last one ending at the
            // row's last interior pixel with the bits of the pixels that the previous chunk
            // tested cleared, so that no pixel takes a scalar remainder loop.
            if w - 2 >= CHUNK {
                let start = c0 + n - CHUNK;
                let (a, r, b) = (&above[start - 1..], &row[start - 1..], &below[start - 1..]);
                let (a, r, b) = (&a[..CHUNK + 2], &r[..CHUNK + 2], &b[..CHUNK + 2]);
                let rows = [a, r, b].map(|row| row.try_into().unwrap());
                let passes = simd::beats_3x3(rows, p.peak_threshold)
                    .unwrap_or_else(|| beats_neighbours_bits(p, a, r, b, 1, CHUNK));
                // n >= 1, so the shift is below 64.
                list.test_passes(passes & !((1u64 << (CHUNK - n)) - 1), start, y);
                continue;
            }
            let passes = beats_neighbours_bits(p, above, row, below, c0, n);
            list.test_passes(passes, c0, y);
        }
        list.test(w - 1, y);
    }
    let found = list.found;
    CandidateCounts {
        found,
        overflow: found.saturating_sub(p.dot_capacity),
    }
}
}

/// Bins of the width profile along a dot's major axis, 1 working px apart, centred on the dot
/// (the touching-pair test). Longer windows pile their ends into the first and last bins.
pub const PROFILE_BINS: usize = 64;

/// Binary moments of the dark pixels (darkness >= `area_level`) of a window, relative to the
/// candidate pixel. Offsets are integers, so every sum is an exact integer in f32 (windows stay
/// below 2^24 in these sums: `centroid_radius` is capped by calibration) and both backends agree
/// bit for bit whatever the order of additions.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moments {
    /// Dark pixels.
    pub n: f32,
    /// Sums of dx, dy, dx^2, dx dy, dy^2 over them, px, px^2.
    pub sx: f32,
    pub sy: f32,
    pub sxx: f32,
    pub sxy: f32,
    pub syy: f32,
}

impl Moments {
    #[inline]
    fn add(&mut self, dx: i32, dy: i32) {
        let (fx, fy) = (dx as f32, dy as f32);
        self.n += 1.0;
        self.sx += fx;
        self.sy += fy;
        self.sxx += fx * fx;
        self.sxy += fx * fy;
        self.syy += fy * fy;
    }
}

/// A dot's measuring window: the ellipse of the dot's moments grown by `window_offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DotWindow {
    /// Centre relative to the candidate pixel, working px.
    pub centre: [f32; 2],
    /// Quadratic form (xx, xy, yy) of the window: offset v is inside when v' M v <= 1.
    pub window: [f32; 3],
    /// Quadratic form of the ring's inner edge (the ellipse grown by `ring_offset`): window pixels
    /// outside it form the surround ring; pixels inside it belong to the dot.
    pub inner: [f32; 3],
    /// Unit major axis.
    pub axis: [f32; 2],
    /// Loop half extents (x, y), working px.
    pub half: [i32; 2],
    /// Ratio of the moment ellipse's axes, squared (1 for a round dot, 9 for 3:1).
    pub elongation: f32,
    /// Length of the moment ellipse's major axis, working px.
    pub length: f32,
}

/// Pixel quantisation adds 1/12 px^2 of variance on each axis; adding it also keeps a one-pixel
/// blob's covariance invertible.
const PIXEL_VARIANCE: f32 = 1.0 / 12.0;

/// Quadratic form of the ellipse with semi-axes `a` along `e` and `b` across it.
#[inline]
fn ellipse_form(e: [f32; 2], a: f32, b: f32) -> [f32; 3] {
    let k1 = 1.0 / (a * a);
    let k2 = 1.0 / (b * b);
    let k = k1 - k2;
    [k2 + k * e[0] * e[0], k * e[0] * e[1], k2 + k * e[1] * e[1]]
}

/// v' M v for the form `m`, in a fixed order of operations (the shader's).
#[inline]
pub fn form(m: [f32; 3], vx: f32, vy: f32) -> f32 {
    vx * (m[0] * vx + m[1] * vy) + vy * (m[1] * vx + m[2] * vy)
}

/// The measuring window of a dot whose dark pixels have moments `m`; None without dark pixels.
/// The uniform ellipse with the moments' covariance C has semi-axes 2 sqrt(eigenvalues of C).
#[inline(always)]
pub fn dot_window(p: &StageParams, m: &Moments) -> Option<DotWindow> {
    if m.n <= 0.0 {
        return None;
    }
    let mx = m.sx / m.n;
    let my = m.sy / m.n;
    let cxx = m.sxx / m.n - mx * mx + PIXEL_VARIANCE;
    let cxy = m.sxy / m.n - mx * my;
    let cyy = m.syy / m.n - my * my + PIXEL_VARIANCE;
    let half_trace = 0.5 * (cxx + cyy);
    let half_diff = 0.5 * (cxx - cyy);
    let root = (half_diff * half_diff + cxy * cxy).sqrt();
    let l1 = (half_trace + root).max(PIXEL_VARIANCE);
    let l2 = (half_trace - root).max(PIXEL_VARIANCE);
    // Eigenvector of l1: (l1 - cyy, cxy) = (half_diff + root, cxy); zero when the major axis is y.
    let ex = half_diff + root;
    let len = (ex * ex + cxy * cxy).sqrt();
    let axis = if len > 0.0 {
        [ex / len, cxy / len]
    } else {
        [0.0, 1.0]
    };
    let a = 2.0 * l1.sqrt();
    let b = 2.0 * l2.sqrt();
    let (wa, wb) = (a + p.window_offset, b + p.window_offset);
    let (ra, rb) = (a + p.ring_offset, b + p.ring_offset);
    let hx = (wa * wa * axis[0] * axis[0] + wb * wb * axis[1] * axis[1]).sqrt();
    let hy = (wa * wa * axis[1] * axis[1] + wb * wb * axis[0] * axis[0]).sqrt();
    // One pixel beyond the ellipse's extent, so rounding never cuts a window pixel off; never
    // more than the search radius plus the offset (the largest dot calibration accepts).
    let cap = p.centroid_radius as f32 + p.window_offset + 1.0;
    Some(DotWindow {
        centre: [mx, my],
        window: ellipse_form(axis, wa, wb),
        inner: ellipse_form(axis, ra, rb),
        axis,
        half: [
            (hx.ceil() + 1.0).min(cap) as i32,
            (hy.ceil() + 1.0).min(cap) as i32,
        ],
        elongation: l1 / l2,
        length: 2.0 * a,
    })
}

/// Window rows are walked in chunks of at most this many pixels, so that a row's per-pixel
/// tests fill fixed-size arrays on the stack (a vectorisable loop) before the sums in order.
const ROW_CHUNK: usize = 64;

// Pass 3's blocks hold whole lanes, so that a row's chunks keep pixel k in lane k % ROW_LANES.
const _: () = assert!(ROW_CHUNK.is_multiple_of(ROW_LANES) && SHORT_ROW.is_multiple_of(ROW_LANES));

/// 0, 1, 2, ... and their squares: the offsets within a row chunk.
const OFFSETS: [i32; ROW_CHUNK] = {
    let mut t = [0; ROW_CHUNK];
    let mut k = 0;
    while k < ROW_CHUNK {
        t[k] = k as i32;
        k += 1;
    }
    t
};
const SQUARES: [i32; ROW_CHUNK] = {
    let mut t = [0; ROW_CHUNK];
    let mut k = 0;
    while k < ROW_CHUNK {
        t[k] = (k * k) as i32;
        k += 1;
    }
    t
};

/// Rows of at most this many pixels (the rows of most dots' windows) are walked as one block of
/// this size, the lanes past the row's end masked off: a fixed trip count that the compiler
/// turns into whole vectors, without the remainder loop of a row of any length.
const SHORT_ROW: usize = 32;

/// The `n` pixels of `image` from `start` as one [`SHORT_ROW`] block, when they fit one and the
/// block stays inside the image (the lanes from `n` on are other pixels, for the caller to
/// mask off).
#[inline(always)]
fn short_row(image: &[f32], start: usize, n: usize) -> Option<&[f32; SHORT_ROW]> {
    if n > SHORT_ROW {
        return None;
    }
    image.get(start..start + SHORT_ROW)?.try_into().ok()
}

/// The widest block that [`live_lanes`] masks.
const MAX_BLOCK: usize = 64;

/// -1 (all bits) for the first [`MAX_BLOCK`] entries, 0 for the next: see [`live_lanes`].
static LIVE: [i32; 2 * MAX_BLOCK] = {
    let mut t = [0; 2 * MAX_BLOCK];
    let mut k = 0;
    while k < MAX_BLOCK {
        t[k] = -1;
        k += 1;
    }
    t
};

/// The lane mask of an `N`-pixel block (`N` <= [`MAX_BLOCK`]) holding `n` (<= `N`) pixels: -1
/// (all bits) for lanes k < n, 0 after. Read from a table, a 32-bit mask a lane that the block
/// loops AND with their own masks (computing k < n in the loop widens it to 64 bits and back).
#[inline(always)]
fn live_lanes<const N: usize>(n: usize) -> &'static [i32; N] {
    LIVE[MAX_BLOCK - n..][..N].try_into().unwrap()
}

/// Largest partial sum for which f32 sums of integers are exact (2^24): below it the binary
/// moments may be summed in integers, in any order, and converted once.
const EXACT_F32_INTEGER: i64 = 1 << 24;

/// Binary moments of dark pixels, summed row span by row span. When every partial sum of the
/// window stays below 2^24 (`exact`, checked from the window's size), integer sums equal the
/// f32 sums of [`Moments::add`] in the shader's order bit for bit and vectorise; otherwise the
/// pixels are added in that order in f32.
///
/// Rows taken as one [`SHORT_ROW`] block from a fixed first offset `block_dx0`
/// ([`MomentSums::add_block_row`]) are counted per lane, with their dy and dy^2, and turned
/// into the moments once, at the end: no sum across a row's lanes per row.
struct MomentSums {
    exact: bool,
    /// n, sx, sy, sxx, sxy, syy in integers (the exact case).
    int: [i64; 6],
    /// The f32 sums (the other case).
    m: Moments,
    /// dx of lane 0 of the block rows.
    block_dx0: i32,
    /// Per lane of the block rows: dark pixels, their sum of dy, of dy^2.
    lanes: [[i32; SHORT_ROW]; 3],
}

impl MomentSums {
    /// For windows with offsets |dx| <= `hx`, |dy| <= `hy`, whose block rows start at dx
    /// `block_dx0`.
    fn new(hx: i32, hy: i32, block_dx0: i32) -> Self {
        let (hx, hy) = (i64::from(hx.max(0)), i64::from(hy.max(0)));
        let pixels = (2 * hx + 1) * (2 * hy + 1);
        Self {
            exact: pixels * hx.max(hy).max(1).pow(2) < EXACT_F32_INTEGER,
            int: [0; 6],
            m: Moments::default(),
            block_dx0,
            lanes: [[0; SHORT_ROW]; 3],
        }
    }

    /// Adds row `dy` of dark masks (-1 where dark) for the offsets from `block_dx0`, one per
    /// lane: three vertical integer adds a lane (the lanes' partial sums stay below 2^24 in
    /// the exact case, whose check bounds every sum of the window).
    #[inline(always)]
    fn add_block_row(&mut self, dy: i32, dark: &[i32; SHORT_ROW]) {
        if !self.exact {
            self.add_row(dy, self.block_dx0, dark);
            return;
        }
        let [n, sy, syy] = &mut self.lanes;
        let dy2 = dy * dy;
        for k in 0..SHORT_ROW {
            n[k] -= dark[k];
            sy[k] += dark[k] & dy;
            syy[k] += dark[k] & dy2;
        }
    }

    /// Adds the pixels of row `dy` with offsets `dx0..dx0 + dark.len()` whose `dark` mask is
    /// set (-1; 0 when not dark: 32-bit masks keep the loops in one vector width).
    #[inline]
    fn add_row(&mut self, dy: i32, dx0: i32, dark: &[i32]) {
        if !self.exact {
            for (k, _) in dark.iter().enumerate().filter(|(_, &d)| d != 0) {
                self.m.add(dx0 + k as i32, dy);
            }
            return;
        }
        // With dx = dx0 + k: sum dx = n dx0 + sum k, sum dx^2 = n dx0^2 + 2 dx0 sum k + sum k^2,
        // and the sums over k read k^2 from a table (no vector multiply).
        let (mut n, mut sk, mut skk) = (0i32, 0i32, 0i32);
        for ((&mask, &k), &kk) in dark.iter().zip(&OFFSETS).zip(&SQUARES) {
            n -= mask;
            sk += k & mask;
            skk += kk & mask;
        }
        let (n, sk, skk) = (i64::from(n), i64::from(sk), i64::from(skk));
        let (dx0, dy) = (i64::from(dx0), i64::from(dy));
        let sx = n * dx0 + sk;
        let sxx = n * dx0 * dx0 + 2 * dx0 * sk + skk;
        for (t, v) in self
            .int
            .iter_mut()
            .zip([n, sx, n * dy, sxx, sx * dy, n * dy * dy])
        {
            *t += v;
        }
    }

    fn finish(mut self) -> Moments {
        if !self.exact {
            return self.m;
        }
        // The block rows' lanes: lane k holds offset dx = block_dx0 + k.
        let [n, sy, syy] = &self.lanes;
        for k in 0..SHORT_ROW {
            let dx = i64::from(self.block_dx0 + k as i32);
            let (n, sy, syy) = (i64::from(n[k]), i64::from(sy[k]), i64::from(syy[k]));
            for (t, v) in self
                .int
                .iter_mut()
                .zip([n, n * dx, sy, n * dx * dx, sy * dx, syy])
            {
                *t += v;
            }
        }
        let [n, sx, sy, sxx, sxy, syy] = self.int.map(|v| v as f32);
        Moments {
            n,
            sx,
            sy,
            sxx,
            sxy,
            syy,
        }
    }
}

/// Largest integer s with s * s <= n (n >= 0).
fn isqrt(n: i32) -> i32 {
    let mut s = (n as f32).sqrt() as i32;
    while s * s > n {
        s -= 1;
    }
    while (s + 1) * (s + 1) <= n {
        s += 1;
    }
    s
}

/// Pass 1: moments of the dark pixels of the search disc (radius `centroid_radius`).
/// Row dy of the disc is the span |dx| <= isqrt(r^2 - dy^2): the pixels with dx^2 + dy^2 <= r^2.
#[inline(always)]
pub fn search_moments(p: &StageParams, darkness: &[f32], cx: i32, cy: i32) -> Moments {
    let (w, h) = (p.width as i32, p.height as i32);
    let r = p.centroid_radius as i32;
    // Rows that fit one block are taken whole, from the disc's first column: the disc's rows
    // are then the lanes with dx^2 + dy^2 <= r^2 (the same pixels as |dx| <= isqrt(r^2 - dy^2)).
    let (bx0, bx1) = ((-r).max(-cx), r.min(w - 1 - cx));
    let block_n = (bx1 - bx0 + 1) as usize;
    let mut sums = MomentSums::new(r, r, bx0);
    let live = (block_n <= SHORT_ROW).then(|| live_lanes::<SHORT_ROW>(block_n));
    let dx_squared: [i32; SHORT_ROW] = std::array::from_fn(|k| (bx0 + k as i32).pow(2));
    let mut dark = [0i32; ROW_CHUNK];
    for dy in (-r).max(-cy)..=r.min(h - 1 - cy) {
        let row = ((cy + dy) * w + cx) as usize;
        let reach = r * r - dy * dy;
        if let (Some(live), Some(span)) = (
            live,
            short_row(darkness, (row as i32 + bx0) as usize, block_n),
        ) {
            let mut dark = [0i32; SHORT_ROW];
            for k in 0..SHORT_ROW {
                let in_disc = -((dx_squared[k] <= reach) as i32);
                dark[k] = live[k] & in_disc & -((span[k] >= p.area_level) as i32);
            }
            sums.add_block_row(dy, &dark);
            continue;
        }
        let s = isqrt(reach);
        let (dx0, dx1) = ((-s).max(-cx), s.min(w - 1 - cx));
        for c0 in (dx0..=dx1).step_by(ROW_CHUNK) {
            let n = ((dx1 - c0 + 1) as usize).min(ROW_CHUNK);
            let span = &darkness[(row as i32 + c0) as usize..][..n];
            for (m, &d) in dark.iter_mut().zip(span) {
                *m = -((d >= p.area_level) as i32);
            }
            sums.add_row(dy, c0, &dark[..n]);
        }
    }
    sums.finish()
}

/// Pass 2: moments of the dark pixels inside a window.
#[inline(always)]
pub fn window_moments(
    p: &StageParams,
    darkness: &[f32],
    cx: i32,
    cy: i32,
    win: &DotWindow,
) -> Moments {
    let (w, h) = (p.width as i32, p.height as i32);
    let (dx0, dx1) = ((-win.half[0]).max(-cx), win.half[0].min(w - 1 - cx));
    let mut sums = MomentSums::new(win.half[0], win.half[1], dx0);
    let mut dark = [0i32; ROW_CHUNK];
    for dy in (-win.half[1]).max(-cy)..=win.half[1].min(h - 1 - cy) {
        let vy = dy as f32 - win.centre[1];
        let row = ((cy + dy) * w + cx) as usize;
        let n = (dx1 - dx0 + 1) as usize;
        if let Some(span) = short_row(darkness, (row as i32 + dx0) as usize, n) {
            let mut dark = [0i32; SHORT_ROW];
            let live = live_lanes::<SHORT_ROW>(n);
            for (k, (m, &d)) in dark.iter_mut().zip(span).enumerate() {
                let vx = (dx0 + k as i32) as f32 - win.centre[0];
                let inside = (form(win.window, vx, vy) <= 1.0) & (d >= p.area_level);
                *m = live[k] & -(inside as i32);
            }
            sums.add_block_row(dy, &dark);
            continue;
        }
        for c0 in (dx0..=dx1).step_by(ROW_CHUNK) {
            let n = ((dx1 - c0 + 1) as usize).min(ROW_CHUNK);
            let span = &darkness[(row as i32 + c0) as usize..][..n];
            for (k, (m, &d)) in dark.iter_mut().zip(span).enumerate() {
                let vx = (c0 + k as i32) as f32 - win.centre[0];
                *m = -(((form(win.window, vx, vy) <= 1.0) & (d >= p.area_level)) as i32);
            }
            sums.add_row(dy, c0, &dark[..n]);
        }
    }
    sums.finish()
}

/// True when the width profile has a waist: a bin narrower than `dip_fraction` of the widest
/// bins on both of its sides, each at least `min_lobe_px` wide. A convex dot (round, elliptic,
/// a smear) has a profile that rises then falls; two touching dots have a waist between them.
#[inline(always)]
pub fn has_waist(p: &StageParams, profile: &[f32; PROFILE_BINS]) -> bool {
    // right[k]: the widest bin at k or beyond.
    let mut right = [0.0f32; PROFILE_BINS];
    let mut widest = 0.0f32;
    for k in (0..PROFILE_BINS).rev() {
        widest = widest.max(profile[k]);
        right[k] = widest;
    }
    let mut left = 0.0f32;
    for k in 1..PROFILE_BINS - 1 {
        left = left.max(profile[k - 1]);
        let lobe = left.min(right[k + 1]);
        if lobe >= p.min_lobe_px && profile[k] < p.dip_fraction * lobe {
            return true;
        }
    }
    false
}

/// Pass 3's tests of one pixel (masks: -1, all bits, where true; 0 where false).
#[derive(Clone, Copy)]
struct PixelTerms {
    /// Centroid weight, 0 outside the window.
    weight: f32,
    /// Darkness of a ring pixel, 0 elsewhere.
    ring_d: f32,
    /// A dark pixel of the window (area, profile).
    dark: i32,
    /// A ring pixel.
    ring: i32,
    /// A pixel that beats the candidate.
    beaten: i32,
}

/// Pass 3's tests of the pixel at offset (dx, dy) from the candidate, with darkness `d` and
/// smoothed darkness `q`. Branch-free, so that the loops over a row's pixels are vector code.
/// `OWNER_TEST` false leaves out the test of pixels that beat the candidate, for windows where
/// no pixel inside the ring lies outside the candidate's non-maximum-suppression window
/// ([`ring_inside_nms`]): there it is never true.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn pixel_terms<const OWNER_TEST: bool>(
    p: &StageParams,
    win: &DotWindow,
    peak: f32,
    dx: i32,
    dy: i32,
    d: f32,
    q: f32,
) -> PixelTerms {
    let vx = dx as f32 - win.centre[0];
    let vy = dy as f32 - win.centre[1];
    let inside = form(win.window, vx, vy) <= 1.0;
    let is_dark = inside & (d >= p.area_level);
    let is_ring = inside & (form(win.inner, vx, vy) > 1.0);
    let beaten = OWNER_TEST && {
        // Another candidate on the same dot with a higher peak measures it instead (ties to
        // the lower raster index, as in the peak search, which has already compared the
        // candidate with its window): a pixel of the dot (inside the ring) outside the
        // non-maximum-suppression window beats the candidate.
        let nms = p.nms_radius as i32;
        let earlier = (dy < 0) | ((dy == 0) & (dx < 0));
        let beats = (q > peak) | ((q == peak) & earlier);
        let outside_nms = (dy > nms) | (dy < -nms) | (dx > nms) | (dx < -nms);
        inside & !is_ring & outside_nms & beats
    };
    PixelTerms {
        weight: if inside {
            (d - p.centroid_floor).max(0.0)
        } else {
            0.0
        },
        ring_d: if is_ring { d } else { 0.0 },
        dark: -(is_dark as i32),
        ring: -(is_ring as i32),
        beaten: -(beaten as i32),
    }
}

/// True when every pixel that pass 3 counts as inside the ring (the dot) lies inside the
/// candidate's non-maximum-suppression window, so that none can beat the candidate: the
/// inner ellipse's bounding box, one pixel wider on each side (more than any rounding of the
/// ellipse test), fits the window.
#[inline(always)]
fn ring_inside_nms(p: &StageParams, win: &DotWindow) -> bool {
    let [xx, xy, yy] = win.inner;
    // The ellipse v' M v <= 1 spans |vx| <= sqrt(M^-1_xx) = sqrt(yy / det), |vy| <= sqrt(xx / det).
    // A degenerate (or NaN) form gives NaN or infinite extents, which fail the comparisons.
    let det = xx * yy - xy * xy;
    let nms = p.nms_radius as f32;
    let hx = (yy / det).sqrt() + win.centre[0].abs() + 1.0;
    let hy = (xx / det).sqrt() + win.centre[1].abs() + 1.0;
    det > 0.0 && hx <= nms && hy <= nms
}

/// Pass 3 sums each row's f32 terms in this many lanes: pixel k of the row (k = dx - the row's
/// first dx) goes to lane k % ROW_LANES, each lane sums its pixels in increasing k from 0, and
/// [`lane_total`] adds the lanes in a fixed tree. One AVX2 register holds the lanes, so a row
/// costs a few vector adds instead of one serial chain of float adds a pixel; the shader sums
/// in the same order, so both give the same bits. Keep in sync with `ROW_LANES` in
/// `shaders/detect.wgsl`.
pub const ROW_LANES: usize = 8;

/// The lanes' total: ((l0 + l4) + (l2 + l6)) + ((l1 + l5) + (l3 + l7)), the order of a vector
/// register's halves, then quarters, then pairs (the shader's `lane_total`).
#[inline(always)]
pub fn lane_total(l: &[f32; ROW_LANES]) -> f32 {
    let half = [l[0] + l[4], l[1] + l[5], l[2] + l[6], l[3] + l[7]];
    (half[0] + half[2]) + (half[1] + half[3])
}

/// Pass 3's f32 sums of one row in [`ROW_LANES`] lanes.
#[derive(Default)]
struct RowSums {
    /// Centroid weights.
    w: [f32; ROW_LANES],
    /// Weight times dx, px.
    x: [f32; ROW_LANES],
    /// Ring pixels' darkness.
    ring: [f32; ROW_LANES],
}

/// Pass 3's tested pixels of a row block of `N` pixels (0 past the row's pixels).
struct Block<const N: usize> {
    weight: [f32; N],
    weight_x: [f32; N],
    ring_d: [f32; N],
    dark: [i32; N],
    ring: [i32; N],
    beaten: [i32; N],
}

impl<const N: usize> Default for Block<N> {
    fn default() -> Self {
        Self {
            weight: [0.0; N],
            weight_x: [0.0; N],
            ring_d: [0.0; N],
            dark: [0; N],
            ring: [0; N],
            beaten: [0; N],
        }
    }
}

impl<const N: usize> Block<N> {
    /// Lane `k` (offset `dx`): the terms `t` where the lane mask `live` is -1 (all bits), +0
    /// and no mask where it is 0.
    #[inline(always)]
    fn set(&mut self, k: usize, live: i32, dx: i32, t: PixelTerms) {
        let weight = f32::from_bits(t.weight.to_bits() & live as u32);
        self.weight[k] = weight;
        self.weight_x[k] = weight * dx as f32;
        self.ring_d[k] = f32::from_bits(t.ring_d.to_bits() & live as u32);
        self.dark[k] = t.dark & live;
        self.ring[k] = t.ring & live;
        self.beaten[k] = t.beaten & live;
    }
}

/// Adds the terms of a block to the lanes: term k to lane k % [`ROW_LANES`]. A fixed trip
/// count of plain vector adds.
#[inline(always)]
fn add_lanes<const N: usize>(lanes: &mut [f32; ROW_LANES], terms: &[f32; N]) {
    // The compiler's own vector code for this float loop shuffles single lanes between the
    // three sums of a row, so on x86-64 it is written with SSE (part of the x86-64 baseline):
    // two 4-lane adds a step, the same adds in the same order.
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_add_ps, _mm_loadu_ps, _mm_storeu_ps};
        const _: () = assert!(ROW_LANES == 8);
        let (sums, rest) = lanes.split_at_mut(4);
        // SAFETY: SSE is in the x86-64 baseline; every load and store reads or writes 4 f32
        // inside `lanes` (two halves of 4) or inside an 8-term chunk of `terms`.
        unsafe {
            let (mut lo, mut hi) = (_mm_loadu_ps(sums.as_ptr()), _mm_loadu_ps(rest.as_ptr()));
            for c in terms.chunks_exact(ROW_LANES) {
                lo = _mm_add_ps(lo, _mm_loadu_ps(c.as_ptr()));
                hi = _mm_add_ps(hi, _mm_loadu_ps(c[4..].as_ptr()));
            }
            _mm_storeu_ps(sums.as_mut_ptr(), lo);
            _mm_storeu_ps(rest.as_mut_ptr(), hi);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    for c in terms.chunks_exact(ROW_LANES) {
        for j in 0..ROW_LANES {
            lanes[j] += c[j];
        }
    }
}

/// Subtracts a block's masks (-1 where set) from the lanes' counts, term k from lane
/// k % [`ROW_LANES`]: each lane counts its set pixels.
#[inline(always)]
fn count_lanes<const N: usize>(lanes: &mut [i32; ROW_LANES], masks: &[i32; N]) {
    for c in masks.chunks_exact(ROW_LANES) {
        for j in 0..ROW_LANES {
            lanes[j] -= c[j];
        }
    }
}

/// Pass 3's sums over the window, but for the per-row f32 ones.
struct WindowSums {
    /// Weighted sum of dx (the rows' lane totals, in row order), px.
    sx: f32,
    /// Ring pixels' darkness (the rows' lane totals).
    ring_sum: f32,
    /// Dark pixels, ring pixels and pixels that beat the candidate, counted per lane over
    /// the whole window (integers: the order does not matter).
    dark: [i32; ROW_LANES],
    ring: [i32; ROW_LANES],
    beaten: [i32; ROW_LANES],
    /// The dark pixels' width profile along the major axis.
    profile: [f32; PROFILE_BINS],
    /// Whether the profile is needed (a blob long enough to be a pair).
    needs_profile: bool,
}

impl WindowSums {
    /// Adds a tested block of a row (offsets `c0..`, row `dy`; `c0` is the row's first offset
    /// plus a multiple of [`ROW_LANES`]) to the row's lanes `row` and the window's sums. The
    /// block is 0 past its pixels.
    ///
    /// A zero term leaves a lane unchanged bit for bit: the lanes start at +0 and their terms
    /// are never -0 (a -0 product of a zero weight adds nothing either), so the lanes past the
    /// block's pixels, and pixels outside the window, add nothing.
    #[inline(always)]
    fn add_block<const N: usize>(
        &mut self,
        win: &DotWindow,
        c0: i32,
        dy: i32,
        block: &Block<N>,
        row: &mut RowSums,
    ) {
        count_lanes(&mut self.dark, &block.dark);
        count_lanes(&mut self.ring, &block.ring);
        count_lanes(&mut self.beaten, &block.beaten);
        add_lanes(&mut row.w, &block.weight);
        add_lanes(&mut row.x, &block.weight_x);
        add_lanes(&mut row.ring, &block.ring_d);
        if !self.needs_profile {
            return;
        }
        let mid = (PROFILE_BINS / 2) as f32;
        let vy = dy as f32 - win.centre[1];
        for (k, &dark) in block.dark.iter().enumerate() {
            if dark == 0 {
                continue;
            }
            // Linear (tent) binning: pixel centres projected on an oblique axis fall unevenly
            // into 1 px bins (1 or 2 diagonals per bin at 45 degrees); shared between the two
            // nearest bins they give an even profile. `u` >= 0, so the truncation is the
            // shader's floor().
            let vx = (c0 + k as i32) as f32 - win.centre[0];
            let u =
                (vx * win.axis[0] + vy * win.axis[1] + mid).clamp(0.0, (PROFILE_BINS - 2) as f32);
            let b0 = u as usize;
            let f = u - b0 as f32;
            self.profile[b0] += 1.0 - f;
            self.profile[b0 + 1] += f;
        }
    }

    /// Adds a finished row's lane totals (its weight total is returned for the y sums).
    #[inline(always)]
    fn finish_row(&mut self, row: &RowSums) -> f32 {
        self.sx += lane_total(&row.x);
        self.ring_sum += lane_total(&row.ring);
        lane_total(&row.w)
    }
}

/// Pass 3's rows over the window `win` of the candidate (cx, cy), the rows that fit one taken
/// as one [`SHORT_ROW`] block: the window's sums into `sums`, and (sum of weights, sum of
/// weight times dy).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn window_rows<const OWNER_TEST: bool>(
    p: &StageParams,
    darkness: &[f32],
    smooth: &[f32],
    cx: i32,
    cy: i32,
    win: &DotWindow,
    peak: f32,
    sums: &mut WindowSums,
) -> (f32, f32) {
    let (w, h) = (p.width as i32, p.height as i32);
    let (mut sw, mut sy) = (0.0f32, 0.0f32);
    let (dx0, dx1) = ((-win.half[0]).max(-cx), win.half[0].min(w - 1 - cx));
    let n = (dx1 - dx0 + 1) as usize;
    // Made once: the fixed-block rows set every lane of it.
    let mut block = Block::<SHORT_ROW>::default();
    for dy in (-win.half[1]).max(-cy)..=win.half[1].min(h - 1 - cy) {
        let row = (cy + dy) * w + cx;
        // Row sums first, then into the totals (the shader's order of additions).
        let mut row_sums = RowSums::default();
        let start = (row + dx0) as usize;
        if let (Some(d_span), Some(s_span)) =
            (short_row(darkness, start, n), short_row(smooth, start, n))
        {
            // A row that fits one fixed block: every lane tested (set anew), the lanes past
            // the row's end (other pixels) masked off.
            let live = live_lanes::<SHORT_ROW>(n);
            for k in 0..SHORT_ROW {
                let dx = dx0 + k as i32;
                let t = pixel_terms::<OWNER_TEST>(p, win, peak, dx, dy, d_span[k], s_span[k]);
                block.set(k, live[k], dx, t);
            }
            sums.add_block(win, dx0, dy, &block, &mut row_sums);
        } else {
            for c0 in (dx0..=dx1).step_by(ROW_CHUNK) {
                let n = ((dx1 - c0 + 1) as usize).min(ROW_CHUNK);
                let d_span = &darkness[(row + c0) as usize..][..n];
                let s_span = &smooth[(row + c0) as usize..][..n];
                let mut chunk = Block::<ROW_CHUNK>::default();
                for (k, (&d, &q)) in d_span.iter().zip(s_span).enumerate() {
                    let dx = c0 + k as i32;
                    let t = pixel_terms::<OWNER_TEST>(p, win, peak, dx, dy, d, q);
                    chunk.set(k, -1, dx, t);
                }
                sums.add_block(win, c0, dy, &chunk, &mut row_sums);
            }
        }
        let row_w = sums.finish_row(&row_sums);
        sw += row_w;
        sy += row_w * dy as f32;
    }
    (sw, sy)
}

/// Measures one candidate: sub-pixel centroid, area and contrast (0 when rejected).
/// Pass 1 finds the dot's moment ellipse in the search disc, pass 2 refines it in that
/// ellipse's window, pass 3 measures in the refined window.
#[inline(always)]
pub fn measure_dot(p: &StageParams, darkness: &[f32], smooth: &[f32], pixel: u32) -> Dot {
    let cx = (pixel % p.width) as i32;
    let cy = (pixel / p.width) as i32;
    let rejected = Dot {
        x: cx as f32,
        y: cy as f32,
        area: 0.0,
        contrast: 0.0,
    };
    let Some(w1) = dot_window(p, &search_moments(p, darkness, cx, cy)) else {
        return rejected;
    };
    let Some(win) = dot_window(p, &window_moments(p, darkness, cx, cy, &w1)) else {
        return rejected;
    };
    let peak = smooth[pixel as usize];
    // The width profile only decides for a blob long enough to be a pair.
    let needs_profile = win.length >= p.min_pair_length;
    let mut sums = WindowSums {
        sx: 0.0,
        ring_sum: 0.0,
        dark: [0; ROW_LANES],
        ring: [0; ROW_LANES],
        beaten: [0; ROW_LANES],
        profile: [0.0; PROFILE_BINS],
        needs_profile,
    };
    let (sw, sy) = if ring_inside_nms(p, &win) {
        window_rows::<false>(p, darkness, smooth, cx, cy, &win, peak, &mut sums)
    } else {
        window_rows::<true>(p, darkness, smooth, cx, cy, &win, peak, &mut sums)
    };
    let count = |lanes: [i32; ROW_LANES]| lanes.iter().sum::<i32>() as u32;
    let (sx, ring_sum) = (sums.sx, sums.ring_sum);
    // The dark pixels' count: the f32 sum of the rows' integer counts that the shader takes
    // is exact (below 2^24), so it is this total.
    let area = count(sums.dark) as f32;
    let ring_n = count(sums.ring) as f32;
    let owner = count(sums.beaten) == 0;
    let ring_ok = ring_n == 0.0 || ring_sum <= p.ring_level * ring_n;
    let accepted = sw > 0.0
        && area >= p.min_area
        && area <= p.max_area
        && ring_ok
        && owner
        && win.elongation <= p.max_elongation
        && !(needs_profile && has_waist(p, &sums.profile));
    let (ox, oy) = if sw > 0.0 {
        (sx / sw, sy / sw)
    } else {
        (0.0, 0.0)
    };
    Dot {
        x: cx as f32 + ox,
        y: cy as f32 + oy,
        area,
        contrast: if accepted { peak } else { 0.0 },
    }
}

multiversion! {
avx512;
/// Measures every candidate into `dots` (same order), returning the number accepted.
pub fn measure_dots(
    p: &StageParams,
    darkness: &[f32],
    smooth: &[f32],
    candidates: &[u32],
    dots: &mut Vec<Dot>,
) -> u32 {
    dots.clear();
    let mut valid = 0;
    for &c in candidates {
        let d = measure_dot(p, darkness, smooth, c);
        if d.contrast > 0.0 {
            valid += 1;
        }
        dots.push(d);
    }
    valid
}
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(w: u32, h: u32) -> StageParams {
        StageParams {
            input_width: w,
            input_height: h,
            width: w,
            height: h,
            downscale: 1,
            nms_radius: 2,
            centroid_radius: 2,
            dot_capacity: 64,
            peak_threshold: 1.0,
            centroid_floor: 0.0,
            area_level: 1.0,
            min_area: 1.0,
            max_area: 100.0,
            // A dot of radius 1.5 is measured over a disc of radius about 3.2, its ring
            // beyond about 2.5.
            window_offset: 1.5,
            ring_offset: 0.75,
            ring_level: f32::MAX,
            max_elongation: 12.25,
            dip_fraction: 0.6,
            min_lobe_px: 1.0,
            min_pair_length: 0.0,
            ..bytemuck::Zeroable::zeroed()
        }
    }

    fn candidates(p: &StageParams, s: &[f32]) -> (Vec<u32>, CandidateCounts) {
        let mut out = Vec::new();
        let counts = find_candidates(p, s, &mut out);
        (out, counts)
    }

    /// A frame of noisy bumps with plateaus (ties), a NaN and values at the threshold.
    fn bumpy(w: usize, h: usize) -> Vec<f32> {
        let mut state = 0x2545_f491_u32;
        let mut s: Vec<f32> = (0..w * h)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                // Coarse levels: many equal neighbours.
                (state % 7) as f32
            })
            .collect();
        s[(h / 2) * w + w * 2 / 3] = f32::NAN;
        s[(h / 2 + 1) * w + w / 3] = 1.0;
        s
    }

    #[test]
    // The negated comparison is the search's own test (NaN is not below the threshold).
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    fn the_chunked_candidate_search_equals_the_per_pixel_test_on_wide_rows() {
        // Widths with whole chunks, a last chunk that overlaps the one before, and one below a
        // chunk (the per-pixel path), each against the per-pixel test of every pixel.
        for (w, h) in [(130usize, 9usize), (66, 7), (64, 6), (200, 11)] {
            let mut p = params(w as u32, h as u32);
            p.nms_radius = 3;
            p.dot_capacity = 4096;
            let s = bumpy(w, h);
            let (list, counts) = candidates(&p, &s);
            let expected: Vec<u32> = (0..w * h)
                .filter(|&i| {
                    let (x, y) = (i % w, i / w);
                    !(s[i] < p.peak_threshold) && is_window_max(&p, &s, x, y)
                })
                .map(|i| i as u32)
                .collect();
            assert!(!expected.is_empty(), "{w} x {h}: a frame with candidates");
            assert_eq!(list, expected, "{w} x {h}");
            assert_eq!(counts.found as usize, expected.len());
        }
    }

    #[test]
    fn the_avx2_3x3_test_equals_the_portable_one() {
        let (w, h) = (66usize, 3usize);
        let p = params(w as u32, h as u32);
        let s = bumpy(w, h);
        let rows: [&[f32; CANDIDATE_CHUNK + 2]; 3] =
            std::array::from_fn(|r| s[r * w..(r + 1) * w].try_into().unwrap());
        let portable = beats_neighbours_bits(&p, rows[0], rows[1], rows[2], 1, CANDIDATE_CHUNK);
        // The pattern makes both answers for many pixels, so equal masks test every lane.
        assert!(portable != 0 && portable != u64::MAX, "{portable:#x}");
        match simd::beats_3x3(rows, p.peak_threshold) {
            Some(vector) => assert_eq!(vector, portable, "{vector:#x} against {portable:#x}"),
            // Without AVX2 the portable loop runs instead.
            None => assert!(!simd::has_avx2()),
        }
    }

    #[test]
    fn a_plateau_keeps_only_its_first_pixel_in_raster_order() {
        let p = params(9, 7);
        let mut s = vec![0.0f32; 63];
        // A 2 x 2 plateau at (3..5, 2..4) and a single peak of the same height elsewhere.
        for (x, y) in [(3, 2), (4, 2), (3, 3), (4, 3)] {
            s[y * 9 + x] = 5.0;
        }
        s[5 * 9 + 8] = 5.0;
        let (c, n) = candidates(&p, &s);
        assert_eq!(c, vec![2 * 9 + 3, 5 * 9 + 8]);
        assert_eq!((n.found, n.overflow), (2, 0));
    }

    #[test]
    fn peaks_at_the_corners_and_edges_are_found_in_the_clipped_window() {
        let p = params(8, 6);
        let mut s = vec![0.0f32; 48];
        for (x, y, v) in [
            (0, 0, 3.0),
            (7, 0, 4.0),
            (0, 5, 2.0),
            (7, 5, 6.0),
            (4, 0, 2.5),
        ] {
            s[y * 8 + x] = v;
        }
        let (c, _) = candidates(&p, &s);
        assert_eq!(c, vec![0, 4, 7, 40, 47]);
        // The window test itself, at each corner.
        assert!(is_window_max(&p, &s, 0, 0) && is_window_max(&p, &s, 7, 5));
    }

    #[test]
    fn a_weaker_peak_inside_the_window_is_suppressed_and_below_threshold_is_ignored() {
        let mut p = params(12, 5);
        let mut s = vec![0.0f32; 60];
        s[2 * 12 + 3] = 5.0;
        s[2 * 12 + 5] = 4.0; // 2 px away: inside the nms window of the first
        s[2 * 12 + 9] = 0.5; // a local maximum below the threshold
        let (c, _) = candidates(&p, &s);
        assert_eq!(c, vec![2 * 12 + 3]);
        p.nms_radius = 1;
        let (c, _) = candidates(&p, &s);
        assert_eq!(c, vec![2 * 12 + 3, 2 * 12 + 5]);
    }

    #[test]
    fn overflow_keeps_the_first_candidates_and_counts_the_rest() {
        let mut p = params(20, 20);
        let mut s = vec![0.0f32; 400];
        let peaks: Vec<u32> = (0..4)
            .flat_map(|y| (0..4).map(move |x| (y * 5 + 2) * 20 + x * 5 + 2))
            .collect();
        for &i in &peaks {
            s[i as usize] = 3.0;
        }
        p.dot_capacity = 5;
        let (c, n) = candidates(&p, &s);
        assert_eq!(c, peaks[..5].to_vec());
        assert_eq!((n.found, n.overflow), (16, 11));
    }

    /// A darkness image with a symmetric dot of radius 1.5 centred at (cx, cy), depth 10.
    fn dot_image(w: usize, h: usize, cx: f32, cy: f32) -> Vec<f32> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                let r2 = (x - cx).powi(2) + (y - cy).powi(2);
                if r2 <= 2.25 {
                    10.0
                } else {
                    0.0
                }
            })
            .collect()
    }

    #[test]
    fn a_symmetric_dot_has_its_centre_as_centroid_and_its_disc_as_area() {
        let p = params(11, 11);
        let d = dot_image(11, 11, 5.0, 5.0);
        let dot = measure_dot(&p, &d, &d, 5 * 11 + 5);
        assert_eq!((dot.x, dot.y), (5.0, 5.0));
        assert_eq!(dot.area, 9.0);
        assert_eq!(dot.contrast, 10.0);
        // Weight on one side pulls the centroid there, in image axes.
        let mut d2 = d.clone();
        d2[5 * 11 + 6] = 20.0;
        let dot = measure_dot(&p, &d2, &d2, 5 * 11 + 5);
        assert!(dot.x > 5.0 && dot.y == 5.0, "{dot:?}");
    }

    #[test]
    fn a_dot_cut_by_the_frame_edge_is_measured_inside_the_frame() {
        let p = params(10, 8);
        let d = dot_image(10, 8, 0.0, 7.0);
        let dot = measure_dot(&p, &d, &d, 7 * 10);
        assert!(dot.contrast > 0.0, "{dot:?}");
        // Only the quarter disc inside the frame weighs in: the centroid moves inwards.
        assert!(
            dot.x > 0.0 && dot.x < 1.0 && dot.y < 7.0 && dot.y > 6.0,
            "{dot:?}"
        );
        assert_eq!(dot.area, 4.0);
    }

    #[test]
    fn a_dark_surround_or_a_wrong_area_rejects_a_candidate() {
        let mut p = params(11, 11);
        let mut d = dot_image(11, 11, 5.0, 5.0);
        p.ring_level = 1.0;
        assert!(
            measure_dot(&p, &d, &d, 60).contrast > 0.0,
            "bright surround"
        );
        // Texture: the surround is dark too (below the area level, so not part of the dot).
        for v in d.iter_mut().filter(|v| **v == 0.0) {
            *v = 0.8;
        }
        p.ring_level = 0.5;
        assert_eq!(measure_dot(&p, &d, &d, 60).contrast, 0.0, "dark ring");
        let d = dot_image(11, 11, 5.0, 5.0);
        p.ring_level = f32::MAX;
        p.min_area = 10.0;
        assert_eq!(measure_dot(&p, &d, &d, 60).contrast, 0.0, "too small");
        p.min_area = 1.0;
        p.max_area = 8.0;
        assert_eq!(measure_dot(&p, &d, &d, 60).contrast, 0.0, "too large");
        // Nothing above the centroid floor: no weight, rejected, centroid at the pixel.
        p.max_area = 100.0;
        p.centroid_floor = 20.0;
        let dot = measure_dot(&p, &d, &d, 60);
        assert_eq!((dot.x, dot.y, dot.contrast), (5.0, 5.0, 0.0));
    }

    #[test]
    fn measure_dots_keeps_rejected_dots_in_order_and_counts_the_accepted() {
        let p = params(11, 11);
        let d = dot_image(11, 11, 5.0, 5.0);
        let mut dots = Vec::new();
        let valid = measure_dots(&p, &d, &d, &[60, 0], &mut dots);
        assert_eq!(valid, 1);
        assert_eq!(dots.len(), 2);
        assert!(dots[0].contrast > 0.0 && dots[1].contrast == 0.0);
    }

    /// Darkness 10 inside the ellipse with semi-axes (a, b) along x and y around (cx, cy).
    fn ellipse_image(w: usize, h: usize, c: [f32; 2], a: f32, b: f32) -> Vec<f32> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 - c[0], (i / w) as f32 - c[1]);
                if (x / a).powi(2) + (y / b).powi(2) <= 1.0 {
                    10.0
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// The smoothed image of a flat dot with its peak at `pixel` (as the smoothing gives a real
    /// dot a maximum).
    fn peaked(d: &[f32], pixel: usize) -> Vec<f32> {
        let mut s = d.to_vec();
        s[pixel] += 1.0;
        s
    }

    fn wide_params(w: u32, h: u32) -> StageParams {
        StageParams {
            centroid_radius: 12,
            window_offset: 3.0,
            ring_offset: 1.5,
            min_lobe_px: 3.0,
            min_pair_length: 12.0,
            max_area: 1000.0,
            ..params(w, h)
        }
    }

    #[test]
    fn a_large_dot_is_measured_whole_and_its_window_is_its_ellipse() {
        // Radius 7: far larger than a small dot's disc; the window follows the dot.
        let p = wide_params(31, 31);
        let d = ellipse_image(31, 31, [15.3, 14.6], 7.0, 7.0);
        let dot = measure_dot(&p, &d, &peaked(&d, 15 * 31 + 15), 15 * 31 + 15);
        assert!(dot.contrast > 0.0, "{dot:?}");
        let want: f32 = d.iter().filter(|v| **v > 0.0).count() as f32;
        assert_eq!(dot.area, want);
        assert!(
            (dot.x - 15.3).abs() < 0.05 && (dot.y - 14.6).abs() < 0.05,
            "{dot:?}"
        );
        let m = search_moments(&p, &d, 15, 15);
        let win = dot_window(&p, &m).unwrap();
        assert!((win.length - 14.0).abs() < 0.5, "{win:?}");
        assert!(win.elongation < 1.05, "{win:?}");
    }

    #[test]
    fn a_3_to_1_smear_is_accepted_and_a_longer_one_rejected() {
        let p = wide_params(41, 31);
        let d = ellipse_image(41, 31, [20.0, 15.0], 9.0, 3.0);
        let dot = measure_dot(&p, &d, &peaked(&d, 15 * 41 + 20), 15 * 41 + 20);
        assert!(dot.contrast > 0.0, "3:1: {dot:?}");
        assert!((dot.x - 20.0).abs() < 0.01 && (dot.y - 15.0).abs() < 0.01);
        let d = ellipse_image(41, 31, [20.0, 15.0], 11.0, 2.0);
        let smooth = peaked(&d, 15 * 41 + 20);
        assert_eq!(
            measure_dot(&p, &d, &smooth, 15 * 41 + 20).contrast,
            0.0,
            "5.5:1"
        );
    }

    #[test]
    fn touching_dots_have_a_waist_and_are_rejected() {
        let p = wide_params(41, 21);
        let a = ellipse_image(41, 21, [15.0, 10.0], 4.5, 4.5);
        let b = ellipse_image(41, 21, [24.0, 10.0], 4.5, 4.5);
        let d: Vec<f32> = a.iter().zip(&b).map(|(x, y)| x.max(*y)).collect();
        // Either dot's candidate sees the pair, and neither gives a centroid.
        for c in [10 * 41 + 15, 10 * 41 + 24usize] {
            assert_eq!(measure_dot(&p, &d, &peaked(&d, c), c as u32).contrast, 0.0);
        }
        // The profile test alone: two lobes of 9 px with a 1 px waist, and a convex profile.
        let mut profile = [0.0f32; PROFILE_BINS];
        profile[20..29].copy_from_slice(&[3.0, 7.0, 8.0, 9.0, 1.0, 9.0, 8.0, 7.0, 3.0]);
        assert!(has_waist(&p, &profile));
        profile[24] = 8.5;
        assert!(!has_waist(&p, &profile));
    }

    #[test]
    fn a_candidate_on_the_flank_of_a_darker_peak_leaves_the_dot_to_it() {
        let p = wide_params(21, 21);
        let d = ellipse_image(21, 21, [10.0, 10.0], 4.0, 4.0);
        let mut smooth = d.clone();
        smooth[10 * 21 + 10] = 12.0;
        assert!(measure_dot(&p, &d, &smooth, 10 * 21 + 10).contrast > 0.0);
        // The same dot seen from another candidate pixel: the brighter peak owns it.
        assert_eq!(measure_dot(&p, &d, &smooth, 10 * 21 + 12).contrast, 0.0);
    }
}
