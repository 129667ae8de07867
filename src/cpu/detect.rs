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
    // Branch-free folds over each row's span vectorise; a row that beats `v` stops the scan.
    let any_ge = |span: &[f32]| span.iter().fold(false, |a, &q| a | (q >= v));
    let any_gt = |span: &[f32]| span.iter().fold(false, |a, &q| a | (q > v));
    for yy in y0..=y1 {
        let span = &s[yy * w + x0..=yy * w + x1];
        let beaten = match yy.cmp(&y) {
            std::cmp::Ordering::Less => any_ge(span),
            std::cmp::Ordering::Greater => any_gt(span),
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
            ring_radius: 2.0,
            ring_level: f32::MAX,
            ..bytemuck::Zeroable::zeroed()
        }
    }

    fn candidates(p: &StageParams, s: &[f32]) -> (Vec<u32>, CandidateCounts) {
        let mut out = Vec::new();
        let counts = find_candidates(p, s, &mut out);
        (out, counts)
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
        // Texture: the ring pixels (radius >= 2) are dark too.
        for (x, y) in [(3, 5), (7, 5), (5, 3), (5, 7)] {
            d[y * 11 + x] = 10.0;
        }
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
}
