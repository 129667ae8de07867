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
    // The 3x3 neighbourhood first: it rejects the flanks of every dot cheaply. It is part of the
    // window, so the answer is the same as the full test alone.
    if !beats_window(s, w, h, x, y, 1, v, idx) {
        return false;
    }
    beats_window(s, w, h, x, y, r, v, idx)
}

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
    for y in 0..h {
        let row = &smooth[y * w..(y + 1) * w];
        for (x, &v) in row.iter().enumerate() {
            // The cheap threshold test rejects almost every pixel before the window test.
            if v < p.peak_threshold || !is_window_max(p, smooth, x, y) {
                continue;
            }
            found += 1;
            if out.len() < cap {
                out.push((y * w + x) as u32);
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
    for dy in -r..=r {
        let y = cy + dy;
        if y < 0 || y >= h {
            continue;
        }
        for dx in -r..=r {
            let x = cx + dx;
            if x < 0 || x >= w || dx * dx + dy * dy > r2 {
                continue;
            }
            let d = darkness[(y * w + x) as usize];
            let wgt = (d - p.centroid_floor).max(0.0);
            sw += wgt;
            sx += wgt * dx as f32;
            sy += wgt * dy as f32;
            if d >= p.area_level {
                area += 1.0;
            }
            if (dx * dx + dy * dy) as f32 >= ring2 {
                ring_sum += d;
                ring_n += 1.0;
            }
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
