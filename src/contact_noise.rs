//! The contact stage's calibration: its cell grid, the reference's dot mask and pixels, and
//! the threshold from the reference frames' noise ([`ContactNoise`]). Below the calibration,
//! which makes it once per tracker; the per-frame analysis is `src/contact.rs`.

use crate::cpu::contact::{self as twin, ContactBuffers};
use crate::cpu::preprocess::{self, PreprocessBuffers};
use crate::error::{Result, TacflowError};
use crate::params::{ContactParams, StageParams};

/// A cell is half a dot diameter wide: it averages a dozen or more pixels of bare gel against
/// pixel noise and still draws a contact of a few lattice spacings with area errors of a few
/// per cent.
const CELL_DIAMETERS: f32 = 0.5;
/// A cell is sampled at every second working pixel on both axes (when it is at least twice
/// that wide): the gel's shading is smooth over a cell, so a quarter of the pixels measure it
/// as well but for the noise, at a quarter of the cost (the stage's CPU budget is a fifth of a
/// frame).
const SAMPLE_STEP_PX: u32 = 2;
/// Smallest cell edge, working px.
const MIN_CELL_PX: u32 = 2;
/// A cell is measured when at least half of its pixels are bare gel (off the dots).
const MIN_BARE_FRACTION: f32 = 0.5;
/// The ring around each reference dot reaches this many dot diameters (rounded up to whole
/// working px) past the dot's mask. A mildly blurred frame spreads each dot's darkness over the
/// ring (a blur the `faint_dots` flag lets through, Gaussian sigma up to about a fifth of a
/// diameter, darkens the gel out to about two sigmas past the dot's edge, of which the mask's
/// own smoothing covers about one); those pixels would darken the cells beside every dot by
/// more than the threshold and read as a contact all over the gel (a 2 px blur of the GelSight
/// Mini sample: 1000 px^2 of contact without the ring, none with it).
const HALO_DIAMETERS: f32 = 0.25;
/// In the ring, a frame pixel is left out when its smoothed darkness reaches this fraction of
/// the dots' level: a dot (still there, or blurred over the ring). A ring pixel whose dot has
/// moved away is bare gel and still measured, so the ring does not thin the cells where the
/// gel moves (a ring left out whole did: it moved a dragged ellipse's centroid 0.5 px).
const HALO_LEVEL_FRACTION: f32 = 0.5;
/// The vote window reaches this many dot diameters from a cell: past a dot's masked disc (its
/// radius, half a diameter, plus the smoothed rim), so a cell under a dot sees bare cells.
const VOTE_REACH_DIAMETERS: f32 = 0.75;
/// The cell threshold in units of the noise of the shading change: far in the tail of the
/// noise (a Gaussian's 6 sigma), where the heavy tail of real gels (texture, dot rims) still
/// rarely reaches.
pub const CONTACT_THRESHOLD_NOISE: f32 = 6.0;
/// Floor of the per-pixel noise, intensity levels: the quantisation noise of 8-bit pixels
/// (1 / sqrt 12), for frames without other noise (synthetic ones).
const QUANTISATION_NOISE: f32 = 0.288_675_13;
/// What calibration found for the contact stage.
#[derive(Clone, Debug)]
pub(crate) struct ContactCalibration {
    /// The stage's constants.
    pub(crate) params: ContactParams,
    /// The reference frame, RGB8, input size.
    pub(crate) reference_rgb: Vec<u8>,
    /// The reference's dot mask, one bit per working px: the dots' plane, then the ring's
    /// (`params.plane_words` words each).
    pub(crate) reference_dots: Vec<u32>,
    /// The noise of the shading change, intensity levels: the threshold is
    /// [`CONTACT_THRESHOLD_NOISE`] times this.
    pub(crate) noise: ContactNoise,
}

/// The noise the contact threshold is taken from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactNoise {
    /// Per-pixel noise of the reference, intensity levels (Immerkær's estimate over the bare
    /// gel, mean of R, G and B, at least the quantisation noise).
    pub pixel_sigma: f32,
    /// RMS shading change of the measured cells of the extra no-contact frames against the
    /// reference, intensity levels; `None` without such frames.
    pub frames_rms: Option<f32>,
    /// Number of extra no-contact frames.
    pub frames: usize,
    /// The shading-change noise used: `frames_rms` when there are noise frames (at least the
    /// quantisation noise), else sqrt 2 `pixel_sigma` (a difference of two frames; a cell
    /// mean is never noisier than its pixels, however correlated their noise).
    pub cell_sigma: f32,
    /// The cell threshold, intensity levels.
    pub threshold: f32,
}

impl ContactCalibration {
    /// The contact stage's calibration from the reference `rgb` (already checked), its
    /// parameters `p`, its preprocess buffers `bufs` and dot diameter `d` (working px), and
    /// `noise_frames`, more frames without contact.
    pub(crate) fn new(
        p: &StageParams,
        weights: &[f32],
        rgb: &[u8],
        bufs: &PreprocessBuffers,
        d: f32,
        noise_frames: &[&[u8]],
    ) -> Result<Self> {
        let (w, h) = (p.width, p.height);
        let mut cell = ((CELL_DIAMETERS * d).round() as u32).max(MIN_CELL_PX);
        // The moment sums are u32: cells * (cells_x - 1)^2 must stay below 2^32 (a 3280 x 2464
        // frame at its finest cells is far from it); coarser cells otherwise.
        let grid = |cell: u32| ((w / cell).max(1), (h / cell).max(1));
        while {
            let (nx, ny) = grid(cell);
            (nx as u64 * ny as u64) * (nx.max(ny) as u64).pow(2) >= 1 << 32
        } {
            cell += 1;
        }
        let (cells_x, cells_y) = grid(cell);
        let halo_px = (HALO_DIAMETERS * d).ceil() as usize;
        let reference_dots = dot_planes(p, &bufs.smooth, halo_px);
        let plane_words = (w * h).div_ceil(32);
        let step = if cell >= 2 * SAMPLE_STEP_PX {
            SAMPLE_STEP_PX
        } else {
            1
        };
        // Samples per axis: the offsets step / 2 + k step below the cell's edge.
        let samples = (cell - step / 2).div_ceil(step).pow(2);
        let vote_radius = (VOTE_REACH_DIAMETERS * d / cell as f32).ceil() as u32;
        if (2 * vote_radius + 1).pow(2) >= 1 << 15 {
            return Err(TacflowError::Config(format!(
                "a contact vote window of {vote_radius} cells"
            )));
        }
        let mut params = ContactParams {
            cell,
            cells_x,
            cells_y,
            mask_words: (cells_x * cells_y).div_ceil(32),
            step,
            min_bare_px: ((MIN_BARE_FRACTION * samples as f32).ceil() as u32).max(1),
            vote_radius,
            plane_words,
            dot_level: p.centroid_floor,
            threshold: f32::INFINITY,
            halo_level: HALO_LEVEL_FRACTION * p.centroid_floor,
            _pad2: 0.0,
        };
        let pixel_sigma = immerkaer_sigma(p, rgb, &reference_dots).max(QUANTISATION_NOISE);
        let frames_rms = frames_rms(p, weights, &params, rgb, &reference_dots, noise_frames)?;
        // Measured when there are frames to measure it on; else the bound from one frame.
        let cell_sigma = match frames_rms {
            Some(rms) => rms.max(QUANTISATION_NOISE),
            None => std::f32::consts::SQRT_2 * pixel_sigma,
        };
        params.threshold = CONTACT_THRESHOLD_NOISE * cell_sigma;
        Ok(Self {
            params,
            reference_rgb: rgb.to_vec(),
            reference_dots,
            noise: ContactNoise {
                pixel_sigma,
                frames_rms,
                frames: noise_frames.len(),
                cell_sigma,
                threshold: params.threshold,
            },
        })
    }
}

/// The reference's dot mask, two planes of one bit per working px: the dots (the pixels whose
/// smoothed darkness `smooth` reaches the centroid floor), then the ring around them (the dots
/// grown by a disc of `halo_px` working px, less the dots).
fn dot_planes(p: &StageParams, smooth: &[f32], halo_px: usize) -> Vec<u32> {
    let (w, h) = (p.width as usize, p.height as usize);
    let plane = (w * h).div_ceil(32);
    let mut words = vec![0u32; 2 * plane];
    let r = halo_px as isize;
    // The disc's half-width on each row of the structuring element.
    let reach: Vec<isize> = (-r..=r)
        .map(|dy| (((r * r - dy * dy) as f64).sqrt()) as isize)
        .collect();
    let dot = |x: usize, y: usize| smooth[y * w + x] >= p.centroid_floor;
    for y in 0..h {
        for x in 0..w {
            if !dot(x, y) {
                continue;
            }
            // Only a dot pixel beside bare gel (or the frame's edge) grows the mask; inner
            // pixels' discs lie inside their neighbours'.
            let inner = x > 0
                && y > 0
                && x + 1 < w
                && y + 1 < h
                && dot(x - 1, y)
                && dot(x + 1, y)
                && dot(x, y - 1)
                && dot(x, y + 1);
            let (x, y) = (x as isize, y as isize);
            let i = y as usize * w + x as usize;
            words[i >> 5] |= 1 << (i & 31);
            if inner {
                continue;
            }
            for (dy, &half) in (-r..=r).zip(&reach) {
                let yy = y + dy;
                if yy < 0 || yy >= h as isize {
                    continue;
                }
                for xx in (x - half).max(0)..=(x + half).min(w as isize - 1) {
                    let i = yy as usize * w + xx as usize;
                    words[plane + (i >> 5)] |= 1 << (i & 31);
                }
            }
        }
    }
    // The ring is the grown mask less the dots.
    let (dots, ring) = words.split_at_mut(plane);
    for (r, &d) in ring.iter_mut().zip(dots.iter()) {
        *r &= !d;
    }
    words
}

/// Immerkær's fast noise estimate (1996) of each channel, averaged: sqrt(pi / 2) / 6 times the
/// mean absolute response to the Laplacian difference kernel [1 -2 1; -2 4 -2; 1 -2 1], which
/// cancels the gel's smooth shading. Over input pixels whose working pixel and 3 x 3
/// neighbourhood are off the reference's dots.
fn immerkaer_sigma(p: &StageParams, rgb: &[u8], dots: &[u32]) -> f32 {
    let (iw, ih) = (p.input_width as usize, p.input_height as usize);
    let (w, h, f) = (p.width as usize, p.height as usize, p.downscale as usize);
    let dot = |x: usize, y: usize| {
        let (wx, wy) = ((x / f).min(w - 1), (y / f).min(h - 1));
        let i = wy * w + wx;
        (dots[i >> 5] >> (i & 31)) & 1 != 0
    };
    let (mut sum, mut count) = (0f64, 0u64);
    for y in 1..ih.saturating_sub(1) {
        for x in 1..iw.saturating_sub(1) {
            if dot(x - 1, y - 1) || dot(x + 1, y + 1) || dot(x + 1, y - 1) || dot(x - 1, y + 1) {
                continue;
            }
            for c in 0..3 {
                let v = |dx: usize, dy: usize| rgb[((y + dy - 1) * iw + x + dx - 1) * 3 + c] as i32;
                let r = v(0, 0) - 2 * v(1, 0) + v(2, 0) - 2 * v(0, 1) + 4 * v(1, 1) - 2 * v(2, 1)
                    + v(0, 2)
                    - 2 * v(1, 2)
                    + v(2, 2);
                sum += r.unsigned_abs() as f64;
                count += 1;
            }
        }
    }
    if count == 0 {
        return 0.0;
    }
    ((std::f64::consts::PI / 2.0).sqrt() / 6.0 * sum / count as f64) as f32
}

/// The RMS shading change of the measured cells of `frames` against the reference.
fn frames_rms(
    p: &StageParams,
    weights: &[f32],
    c: &ContactParams,
    reference: &[u8],
    dots: &[u32],
    frames: &[&[u8]],
) -> Result<Option<f32>> {
    if frames.is_empty() {
        return Ok(None);
    }
    let mut pre = PreprocessBuffers::new(p);
    let mut bufs = ContactBuffers::new(p, c, dots, reference);
    let (mut ss, mut n) = (0f64, 0u64);
    for (k, f) in frames.iter().enumerate() {
        let want = p.input_width as usize * p.input_height as usize * 3;
        if f.len() != want {
            return Err(TacflowError::Config(format!(
                "no-contact frame {k} for the contact noise has {} bytes, the reference {want}",
                f.len()
            )));
        }
        preprocess::preprocess(p, weights, f, &mut pre);
        twin::measure_cells(c, f, &pre.smooth, &mut bufs);
        for (&s, &st) in bufs.shading.iter().zip(&bufs.state) {
            if st & twin::cell::MEASURED != 0 {
                let shading = twin::cell_shading(s, st >> twin::cell::BARE_SHIFT);
                ss += (shading as f64).powi(2);
                n += 1;
            }
        }
    }
    Ok((n > 0).then(|| (ss / n as f64).sqrt() as f32))
}
