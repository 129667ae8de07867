//! CPU twin of `shaders/detect.wgsl`.
//!
//! Algorithm (keep in sync with the shader's header):
//! 1. `find_candidates`: a working pixel is a dot candidate when its smoothed darkness is at
//!    least `peak_threshold` and it is the strict maximum of the square window of half-width
//!    `nms_radius` (clipped at the image edge). Ties between equal values go to the pixel with the
//!    smaller raster index, so exactly one pixel of a plateau survives. Candidates are listed in
//!    raster order; those beyond `dot_capacity` are counted as overflow, never silently dropped.
//! 2. `measure_dots`: for each candidate, darkness-weighted moments over the disc of radius
//!    `centroid_radius` give the sub-pixel centroid (weight = max(darkness - centroid_floor, 0));
//!    the area is the number of pixels in the disc with darkness >= `area_level`. A candidate
//!    whose area lies outside [min_area, max_area], or whose surround ring (disc pixels at radius
//!    at least `ring_radius`) has a mean darkness above `ring_level`, is not an isolated dot
//!    (noise, texture, merged blobs) and is rejected: its `contrast` is set to 0.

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
#[inline]
pub fn is_window_max(p: &StageParams, s: &[f32], x: usize, y: usize) -> bool {
    let (w, h) = (p.width as usize, p.height as usize);
    let r = p.nms_radius as usize;
    let idx = y * w + x;
    let v = s[idx];
    // Interior pixels: the 8 neighbours inline, the cheapest rejection of a dot's flanks
    // (earlier raster index wins ties, so the 4 earlier neighbours need >= and the 4 later >).
    if x > 0 && y > 0 && x + 1 < w && y + 1 < h {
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
#[inline]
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
    for yy in y0..=y1 {
        let row = &s[yy * w..yy * w + w];
        for (xx, &q) in row.iter().enumerate().take(x1 + 1).skip(x0) {
            let qi = yy * w + xx;
            if q > v || (q == v && qi < idx) {
                return false;
            }
        }
    }
    true
}

/// Lists candidate pixels (raster indices, raster order) into `out`, which keeps its capacity.
pub fn find_candidates(p: &StageParams, smooth: &[f32], out: &mut Vec<u32>) -> CandidateCounts {
    let (w, h) = (p.width as usize, p.height as usize);
    let cap = p.dot_capacity as usize;
    out.clear();
    let mut found = 0u32;
    const CHUNK: usize = 16;
    for y in 0..h {
        let row = &smooth[y * w..(y + 1) * w];
        for (c, chunk) in row.chunks(CHUNK).enumerate() {
            // Most of a gel is below the threshold: skip whole chunks with one vector compare.
            if !chunk
                .iter()
                .fold(false, |a, &v| a | (v >= p.peak_threshold))
            {
                continue;
            }
            for (k, &v) in chunk.iter().enumerate() {
                let x = c * CHUNK + k;
                if v < p.peak_threshold || !is_window_max(p, smooth, x, y) {
                    continue;
                }
                found += 1;
                if out.len() < cap {
                    out.push((y * w + x) as u32);
                }
            }
        }
    }
    CandidateCounts {
        found,
        overflow: found.saturating_sub(cap as u32),
    }
}

/// Measures one candidate: sub-pixel centroid, area and contrast (0 when rejected).
pub fn measure_dot(p: &StageParams, darkness: &[f32], smooth: &[f32], pixel: u32) -> Dot {
    let (w, h) = (p.width as i32, p.height as i32);
    let cx = (pixel % p.width) as i32;
    let cy = (pixel / p.width) as i32;
    let r = p.centroid_radius as i32;
    let r2 = r * r;
    let ring2 = p.ring_radius * p.ring_radius;
    let (mut sw, mut sx, mut sy, mut area) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
    let (mut ring_sum, mut ring_n) = (0.0f32, 0.0f32);
    for dy in (-r).max(-cy)..=r.min(h - 1 - cy) {
        // The disc's span on this row, clipped to the frame, and the span inside the ring
        // radius: the same pixels, in the same order, as a per-pixel disc test.
        let (mut half, mut inner) = (0i32, -1i32);
        while (half + 1) * (half + 1) + dy * dy <= r2 {
            half += 1;
        }
        while (((inner + 1) * (inner + 1) + dy * dy) as f32) < ring2 && inner < half {
            inner += 1;
        }
        let (lo, hi) = ((-half).max(-cx), half.min(w - 1 - cx));
        if lo > hi {
            continue;
        }
        let row = ((cy + dy) * w + cx) as isize;
        let span = &darkness[(row + lo as isize) as usize..=(row + hi as isize) as usize];
        let mut fx = lo as f32;
        let (mut row_w, mut row_a) = (0.0f32, 0u32);
        for &d in span {
            let wgt = (d - p.centroid_floor).max(0.0);
            row_w += wgt;
            sx += wgt * fx;
            fx += 1.0;
            row_a += (d >= p.area_level) as u32;
        }
        sw += row_w;
        sy += row_w * dy as f32;
        area += row_a as f32;
        // Ring pixels: |dx| > inner, the left part then the right part (raster order).
        let left = ((-inner).min(hi + 1) - lo).max(0) as usize;
        let right_start = ((inner + 1).max(lo) - lo) as usize;
        for &d in span[..left]
            .iter()
            .chain(&span[right_start.max(left).min(span.len())..])
        {
            ring_sum += d;
            ring_n += 1.0;
        }
    }
    let ring_ok = ring_n == 0.0 || ring_sum <= p.ring_level * ring_n;
    let accepted = sw > 0.0 && area >= p.min_area && area <= p.max_area && ring_ok;
    let (ox, oy) = if sw > 0.0 {
        (sx / sw, sy / sw)
    } else {
        (0.0, 0.0)
    };
    Dot {
        x: cx as f32 + ox,
        y: cy as f32 + oy,
        area,
        contrast: if accepted {
            smooth[pixel as usize]
        } else {
            0.0
        },
    }
}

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
