//! Depth calibration from a reference frame and ball presses (no manual step).
//!
//! Steps: (1) the reference's marker dots are found (darker than the local background by more
//! than half the darkest percent's contrast) and filled from their surroundings, giving the
//! reference colour the changes are measured against; (2) per press, the colour change
//! `press / reference - 1` (markers masked and filled) is thresholded, and its largest
//! connected component, holes filled, is the contact; a least-squares circle through its
//! outline gives centre and contact radius `r`; presses with no contact, a second contact, a
//! contact cut by the edge, one not round or one as wide as the ball are refused by name;
//! (3) inside each contact the ball's geometry gives the gradient, `-(x - cx) / sqrt(R^2 - d^2)`
//! in x (likewise y) for a ball of radius `R` px at distance `d` from the centre, and far outside
//! it the gradient is 0; (4) these samples fill the lookup table ([`super::lut`]).

use image::RgbImage;

use super::error::{DepthError, PressRefusal};
use super::lut::{Lut, Sample};
use super::raster::{box_sum, components, dilate, fill_holes, fill_masked, quantile, FillScratch};

/// Smallest frame side depth accepts, px: the marker background box and the contact search need
/// a few dozen pixels.
pub const DEPTH_MIN_SIDE_PX: u32 = 32;

/// Default cells per colour channel of the lookup table: 32^3 cells of about 3 % relative
/// colour change each, fine enough for the gradient and few enough that a handful of presses
/// fill most cells along the colour surface they span.
pub const DEFAULT_LUT_BINS: u32 = 32;
/// Fewest and most cells per channel: below 8 the gradient is quantised coarser than the noise;
/// above 128 the table (128^3 cells of 8 bytes: 16 MiB) outgrows its use.
pub const LUT_BINS_RANGE: (u32, u32) = (8, 128);

/// The background box for the marker mask has a half-width of 1/16 of the frame's short side:
/// about three marker spacings on GelSight Mini and GelSlim frames, so a dot never darkens its
/// own background by much.
const BACKGROUND_DIVISOR: usize = 16;
/// The darkest percent of the reference is the marker dots' cores.
const DOT_CORE_QUANTILE: f64 = 0.01;
/// A gel whose darkest percent is less than this far below the local background (fraction) has
/// no marker dots to mask.
const MIN_DOT_CONTRAST: f32 = 0.15;
/// Pixels darker than the background by more than this fraction of the dot cores' contrast are
/// marker pixels: the half-maximum of the dot's blurred edge.
const DOT_EDGE_FRACTION: f32 = 0.5;
/// The colour change is smoothed with a box of this half-width (px) before the contact is
/// thresholded: it averages camera noise without moving an edge by more than a pixel.
const CHANGE_SMOOTH_RADIUS: usize = 2;
/// The noise threshold is the median change plus this many robust standard deviations
/// (1.4826 MAD); one pixel in a million of Gaussian noise passes 5 sigma, a few dozen on a
/// frame pass 4: 8 leaves none.
const CONTACT_NOISE_SIGMAS: f32 = 8.0;
/// Median absolute deviation to standard deviation of a Gaussian.
const MAD_TO_SIGMA: f32 = 1.4826;
/// The contact is where the change exceeds this fraction of the press's peak change as well:
/// the rim of a ball's contact changes most; a quarter of it still joins the rim into one ring
/// around the flatter centre, and keeps the blurred halo outside the circle out.
const CONTACT_PEAK_FRACTION: f32 = 0.25;
/// The peak change of a press is this quantile: the strongest tenth of a percent, robust to a
/// few hot pixels.
const PEAK_QUANTILE: f64 = 0.999;
/// Smallest contact: a radius of 1/48 of the frame's short side (5 px on 240 px frames); less
/// is a speck, not a ball.
const MIN_CONTACT_RADIUS_DIVISOR: f32 = 48.0;
/// A second contact of at least this fraction of the largest one's area refuses the press.
const SECOND_CONTACT_FRACTION: f32 = 0.15;
/// Smallest overlap (intersection over union) of the contact region and its fitted disc for a
/// round contact: an ellipse of axes 1 : 1.5 overlaps its best circle by about 0.8, two
/// touching discs by under 0.6.
const MIN_CIRCLE_OVERLAP: f32 = 0.7;
/// The contact circle must stay this many px inside the frame.
const EDGE_MARGIN_PX: f32 = 2.0;
/// A contact radius above this fraction of the ball's is refused: the slope at the rim,
/// r / sqrt(R^2 - r^2), passes 3 there and grows without bound.
const MAX_CONTACT_TO_BALL: f32 = 0.95;
/// Inside samples stop this many px short of the contact circle (the rim pixel mixes in- and
/// outside).
const RIM_SKIP_PX: f32 = 1.0;
/// Zero-gradient samples start this fraction of the contact radius (at least 3 px) outside
/// the circle: the gel's own bend around a contact lies in between.
const OUTSIDE_GAP_FRACTION: f32 = 0.3;
/// Every third pixel in x and y outside the contacts is a zero-gradient sample: enough to pin
/// "no change" to a flat gel, few enough not to drown the contact samples' cells.
const OUTSIDE_STRIDE: usize = 3;
/// The per-frame "untouched" threshold is this quantile of the change far from the balls.
const UNTOUCHED_QUANTILE: f64 = 0.995;
/// Smallest untouched threshold (relative change summed over R, G, B): 8-bit quantisation of
/// three channels at mid brightness.
const MIN_UNTOUCHED_CHANGE: f32 = 0.01;
/// The reference colour is smoothed by a box of this half-width (px): it averages the
/// reference's fixed camera noise, which would otherwise print into every frame's gradient.
const REFERENCE_SMOOTH_RADIUS: usize = 1;

/// The key divides a channel's change by the reference's level, but by no less than this many
/// levels (of 255): a channel the lights hardly reach (a few levels) would turn its camera noise
/// into changes of several hundred percent.
pub(crate) const KEY_FLOOR_LEVELS: f32 = 32.0;

/// `1 / max(level, KEY_FLOOR_LEVELS)` per channel: the key is `(frame - reference) * this`.
pub(crate) fn key_scale(r: [f32; 3]) -> [f32; 3] {
    r.map(|v| 1.0 / v.max(KEY_FLOOR_LEVELS))
}

/// Settings of [`DepthCalibration::from_presses`].
#[derive(Debug, Clone, PartialEq)]
pub struct DepthCalibrationConfig {
    /// Diameter of the calibration ball, mm.
    pub ball_diameter_mm: f64,
    /// Size of one pixel on the gel, mm per px.
    pub mm_per_px: f64,
    /// Cells per colour channel of the lookup table ([`LUT_BINS_RANGE`]).
    pub lut_bins: u32,
}

impl DepthCalibrationConfig {
    /// The configuration of a ball of `ball_diameter_mm` on a sensor of `mm_per_px`, default
    /// table size.
    pub fn new(ball_diameter_mm: f64, mm_per_px: f64) -> Self {
        Self {
            ball_diameter_mm,
            mm_per_px,
            lut_bins: DEFAULT_LUT_BINS,
        }
    }

    fn validate(&self) -> Result<(), DepthError> {
        if !(self.ball_diameter_mm.is_finite() && self.ball_diameter_mm > 0.0) {
            return Err(DepthError::Config(format!(
                "ball diameter must be a positive number of mm, got {}",
                self.ball_diameter_mm
            )));
        }
        if !(self.mm_per_px.is_finite() && self.mm_per_px > 0.0) {
            return Err(DepthError::Config(format!(
                "mm per px must be a positive number, got {}",
                self.mm_per_px
            )));
        }
        if !(LUT_BINS_RANGE.0..=LUT_BINS_RANGE.1).contains(&self.lut_bins) {
            return Err(DepthError::Config(format!(
                "lookup table bins must be {} to {}, got {}",
                LUT_BINS_RANGE.0, LUT_BINS_RANGE.1, self.lut_bins
            )));
        }
        Ok(())
    }
}

/// One fitted ball press.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallPress {
    /// Centre of the contact circle, image x and y, px.
    pub center_px: [f32; 2],
    /// Radius of the contact circle, px.
    pub contact_radius_px: f32,
    /// How deep the ball pressed (from the contact radius and the ball's size), mm.
    pub depth_mm: f32,
}

/// What became of one press: fitted, or refused with its reason.
#[derive(Debug, Clone, PartialEq)]
pub struct PressReport {
    /// The press's position in the list given (0-based).
    pub index: usize,
    /// The fit, or why the press was not used.
    pub outcome: Result<BallPress, PressRefusal>,
}

/// A depth calibration: the reference colour, the marker mask's threshold and the lookup table
/// from colour change to gradient of one sensor. Made by [`DepthCalibration::from_presses`],
/// stored by [`DepthCalibration::to_bytes`] / [`DepthCalibration::save`] (format:
/// `docs/depth.md`).
#[derive(Debug, Clone, PartialEq)]
pub struct DepthCalibration {
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) mm_per_px: f64,
    pub(crate) ball_diameter_mm: f64,
    /// Marker-free, smoothed reference colour, levels (0-255), row-major.
    pub(crate) reference: Vec<[f32; 3]>,
    /// A pixel darker than this fraction of the reference's brightness is a marker (0: none).
    pub(crate) marker_ratio: f32,
    /// Half-width of the window markers are filled from, px.
    pub(crate) fill_radius_px: u32,
    /// Colour change (relative, summed over R, G, B) below which a pixel is untouched.
    pub(crate) untouched_change: f32,
    pub(crate) lut: Lut,
    pub(crate) presses: Vec<BallPress>,
}

/// The reference with its markers found and filled.
pub(crate) struct ReferenceModel {
    pub(crate) colour: Vec<[f32; 3]>,
    pub(crate) marker_ratio: f32,
    pub(crate) fill_radius: usize,
}

/// R + G + B of each pixel, levels.
fn intensity(img: &RgbImage) -> Vec<f32> {
    img.pixels()
        .map(|p| p.0[0] as f32 + p.0[1] as f32 + p.0[2] as f32)
        .collect()
}

/// Step 1 (see the module header).
pub(crate) fn reference_model(reference: &RgbImage) -> ReferenceModel {
    let (w, h) = (reference.width() as usize, reference.height() as usize);
    let n = w * h;
    let inten = intensity(reference);
    let r_bg = (w.min(h) / BACKGROUND_DIVISOR).max(3);
    let mut tmp = vec![0.0; n];
    let mut sum = vec![0.0; n];
    let mut cnt = vec![0.0; n];
    box_sum(&inten, w, h, r_bg, &mut tmp, &mut sum);
    box_sum(&vec![1.0; n], w, h, r_bg, &mut tmp, &mut cnt);
    let bg0: Vec<f32> = sum.iter().zip(&cnt).map(|(s, c)| s / c).collect();
    let mut ratio: Vec<f32> = inten
        .iter()
        .zip(&bg0)
        .map(|(i, b)| i / b.max(1.0))
        .collect();
    let core = quantile(&mut ratio.clone(), DOT_CORE_QUANTILE);
    let contrast = 1.0 - core;
    if contrast < MIN_DOT_CONTRAST {
        // No dots: nothing to mask; the reference is only smoothed.
        let colour = smooth_colour(reference, &vec![true; n], w, h, 1);
        return ReferenceModel {
            colour,
            marker_ratio: 0.0,
            fill_radius: 1,
        };
    }
    let marker_ratio = 1.0 - DOT_EDGE_FRACTION * contrast;
    // Second pass: the background of the bare gel only.
    let known: Vec<f32> = ratio
        .iter()
        .map(|&r| if r < marker_ratio { 0.0 } else { 1.0 })
        .collect();
    let weighted: Vec<f32> = inten.iter().zip(&known).map(|(i, k)| i * k).collect();
    box_sum(&weighted, w, h, r_bg, &mut tmp, &mut sum);
    box_sum(&known, w, h, r_bg, &mut tmp, &mut cnt);
    for i in 0..n {
        let bg = if cnt[i] > 0.5 {
            sum[i] / cnt[i]
        } else {
            bg0[i]
        };
        ratio[i] = inten[i] / bg.max(1.0);
    }
    let core_mask: Vec<bool> = ratio.iter().map(|&r| r < marker_ratio).collect();
    let mut mask = vec![false; n];
    dilate(&core_mask, w, h, &mut mask);
    // Fill radius: past the centre of a median dot (equivalent radius of its area), plus one.
    let mut areas: Vec<f32> = components(&core_mask, w, h)
        .iter()
        .map(|c| c.pixels.len() as f32)
        .collect();
    let median_area = quantile(&mut areas, 0.5);
    let dot_radius = (median_area.max(1.0) / std::f32::consts::PI).sqrt();
    let fill_radius = (dot_radius.ceil() as usize + 2).max(2);
    let known: Vec<bool> = mask.iter().map(|&m| !m).collect();
    let colour = smooth_colour(reference, &known, w, h, fill_radius);
    ReferenceModel {
        colour,
        marker_ratio,
        fill_radius,
    }
}

/// The reference colour with the unknown pixels filled (window half-width `fill_radius`) and
/// smoothed by [`REFERENCE_SMOOTH_RADIUS`].
fn smooth_colour(
    img: &RgbImage,
    known: &[bool],
    w: usize,
    h: usize,
    fill_radius: usize,
) -> Vec<[f32; 3]> {
    let n = w * h;
    let mut planes: Vec<Vec<f32>> = (0..3)
        .map(|c| img.pixels().map(|p| p.0[c] as f32).collect())
        .collect();
    let mut s = FillScratch::new(n);
    {
        let [a, b, c] = &mut planes[..] else {
            unreachable!("three planes")
        };
        fill_masked(&mut [a, b, c], known, w, h, fill_radius, 0.0, &mut s);
    }
    let mut tmp = vec![0.0; n];
    let mut cnt = vec![0.0; n];
    box_sum(
        &vec![1.0; n],
        w,
        h,
        REFERENCE_SMOOTH_RADIUS,
        &mut tmp,
        &mut cnt,
    );
    let mut out = vec![[0.0f32; 3]; n];
    let mut sum = vec![0.0; n];
    for (c, plane) in planes.iter().enumerate() {
        box_sum(plane, w, h, REFERENCE_SMOOTH_RADIUS, &mut tmp, &mut sum);
        for i in 0..n {
            // A black reference pixel would divide by zero; one level is the floor.
            out[i][c] = (sum[i] / cnt[i]).max(1.0);
        }
    }
    out
}

/// Per-pixel colour change of a frame against the reference model: the key (relative change
/// per channel, `(frame - reference) / max(reference, KEY_FLOOR_LEVELS)`) and whether the pixel is bare gel (not a marker of the frame).
pub(crate) struct Change {
    pub(crate) keys: Vec<[f32; 3]>,
    pub(crate) known: Vec<bool>,
    /// Sum of |key| over R, G, B, markers filled.
    pub(crate) raw_magnitude: Vec<f32>,
    /// The same, smoothed ([`CHANGE_SMOOTH_RADIUS`]).
    pub(crate) magnitude: Vec<f32>,
}

pub(crate) fn change(frame: &RgbImage, model: &ReferenceModel) -> Change {
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    let n = w * h;
    let mut keys = vec![[0.0f32; 3]; n];
    let mut dark = vec![false; n];
    let mut mag = vec![0.0f32; n];
    for (i, p) in frame.pixels().enumerate() {
        let r = model.colour[i];
        let f = [p.0[0] as f32, p.0[1] as f32, p.0[2] as f32];
        dark[i] = f[0] + f[1] + f[2] < model.marker_ratio * (r[0] + r[1] + r[2]);
        let q = key_scale(r);
        let k = [
            (f[0] - r[0]) * q[0],
            (f[1] - r[1]) * q[1],
            (f[2] - r[2]) * q[2],
        ];
        keys[i] = k;
        mag[i] = k[0].abs() + k[1].abs() + k[2].abs();
    }
    let mut marker = vec![false; n];
    dilate(&dark, w, h, &mut marker);
    let known: Vec<bool> = marker.iter().map(|&m| !m).collect();
    let mut s = FillScratch::new(n);
    fill_masked(
        &mut [&mut mag],
        &known,
        w,
        h,
        model.fill_radius,
        0.0,
        &mut s,
    );
    let mut tmp = vec![0.0; n];
    let mut sum = vec![0.0; n];
    let mut cnt = vec![0.0; n];
    box_sum(&mag, w, h, CHANGE_SMOOTH_RADIUS, &mut tmp, &mut sum);
    box_sum(
        &vec![1.0; n],
        w,
        h,
        CHANGE_SMOOTH_RADIUS,
        &mut tmp,
        &mut cnt,
    );
    let magnitude = sum.iter().zip(&cnt).map(|(s, c)| s / c).collect();
    Change {
        keys,
        known,
        raw_magnitude: mag,
        magnitude,
    }
}

/// The contact regions of one press (above its threshold).
struct Contacts {
    above: Vec<bool>,
    comps: Vec<Vec<usize>>,
    peak: f32,
    noise: f32,
}

fn contacts(ch: &Change, w: usize, h: usize) -> Contacts {
    let mut m = ch.magnitude.clone();
    let median = quantile(&mut m, 0.5);
    let mut dev: Vec<f32> = ch.magnitude.iter().map(|v| (v - median).abs()).collect();
    let mad = quantile(&mut dev, 0.5);
    let noise = median + CONTACT_NOISE_SIGMAS * MAD_TO_SIGMA * mad;
    let peak = quantile(&mut m, PEAK_QUANTILE);
    let thr = noise.max(CONTACT_PEAK_FRACTION * peak);
    let above: Vec<bool> = ch.magnitude.iter().map(|&v| v > thr).collect();
    let min_r = w.min(h) as f32 / MIN_CONTACT_RADIUS_DIVISOR;
    let min_area = (std::f32::consts::PI * min_r * min_r) as usize;
    let comps = components(&above, w, h)
        .into_iter()
        .map(|c| c.pixels)
        .filter(|p| p.len() >= min_area)
        .collect();
    Contacts {
        above,
        comps,
        peak,
        noise,
    }
}

/// Least-squares (Kasa) circle through points: centre and radius.
fn fit_circle(pts: &[[f32; 2]]) -> Option<([f32; 2], f32)> {
    if pts.len() < 3 {
        return None;
    }
    // Centred coordinates keep the normal equations well conditioned.
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p[0] as f64).sum::<f64>() / n;
    let my = pts.iter().map(|p| p[1] as f64).sum::<f64>() / n;
    let (mut suu, mut svv, mut suv, mut suuu, mut svvv, mut suvv, mut svuu) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for p in pts {
        let (u, v) = (p[0] as f64 - mx, p[1] as f64 - my);
        suu += u * u;
        svv += v * v;
        suv += u * v;
        suuu += u * u * u;
        svvv += v * v * v;
        suvv += u * v * v;
        svuu += v * u * u;
    }
    let det = suu * svv - suv * suv;
    if det.abs() < 1e-9 {
        return None;
    }
    let b1 = 0.5 * (suuu + suvv);
    let b2 = 0.5 * (svvv + svuu);
    let uc = (b1 * svv - b2 * suv) / det;
    let vc = (suu * b2 - suv * b1) / det;
    let r = (uc * uc + vc * vc + (suu + svv) / n).sqrt();
    Some(([(uc + mx) as f32, (vc + my) as f32], r as f32))
}

/// Step 2 for one press: its contact circle, or why not.
fn fit_press(
    ch: &Change,
    ct: &Contacts,
    w: usize,
    h: usize,
    ball_radius_px: f32,
    mm_per_px: f64,
) -> Result<BallPress, PressRefusal> {
    let Some(first) = ct.comps.first() else {
        return Err(PressRefusal::NoBall {
            peak_change: ct.peak,
            noise_change: ct.noise,
        });
    };
    if ct.peak <= ct.noise {
        return Err(PressRefusal::NoBall {
            peak_change: ct.peak,
            noise_change: ct.noise,
        });
    }
    if let Some(second) = ct.comps.get(1) {
        if second.len() as f32 >= SECOND_CONTACT_FRACTION * first.len() as f32 {
            return Err(PressRefusal::TwoContacts {
                first_px: first.len(),
                second_px: second.len(),
            });
        }
    }
    let mut region = vec![false; w * h];
    for &i in first {
        region[i] = true;
    }
    let region = fill_holes(&region, w, h);
    let mut outline = Vec::new();
    let mut touches_edge = false;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if !region[i] {
                continue;
            }
            if x == 0 || y == 0 || x + 1 == w || y + 1 == h {
                touches_edge = true;
                outline.push([x as f32, y as f32]);
                continue;
            }
            if !region[i - 1] || !region[i + 1] || !region[i - w] || !region[i + w] {
                outline.push([x as f32, y as f32]);
            }
        }
    }
    let Some((c, r)) = fit_circle(&outline) else {
        return Err(PressRefusal::NotRound {
            percent_overlap: 0.0,
        });
    };
    // The outline pixels are the region's outermost pixel centres: the edge lies half a pixel
    // further out. The region comes from the smoothed change, which spreads the rim outward;
    // the radius is then measured on the raw change (below, once the outline proved round).
    let r = r + 0.5;
    if touches_edge
        || c[0] - r < EDGE_MARGIN_PX
        || c[1] - r < EDGE_MARGIN_PX
        || c[0] + r > (w - 1) as f32 - EDGE_MARGIN_PX
        || c[1] + r > (h - 1) as f32 - EDGE_MARGIN_PX
    {
        return Err(PressRefusal::CutByEdge {
            x: c[0],
            y: c[1],
            radius_px: r,
        });
    }
    // Roundness: overlap (intersection over union) of the region and the fitted disc; an
    // area measure, so the jagged outline of a thresholded noisy region does not count.
    let (mut inter, mut disc) = (0usize, 0usize);
    let region_area = region.iter().filter(|&&v| v).count();
    for y in 0..h {
        for x in 0..w {
            let d2 = (x as f32 - c[0]).powi(2) + (y as f32 - c[1]).powi(2);
            if d2 <= r * r {
                disc += 1;
                inter += region[y * w + x] as usize;
            }
        }
    }
    let iou = inter as f32 / (region_area + disc - inter).max(1) as f32;
    if iou < MIN_CIRCLE_OVERLAP {
        return Err(PressRefusal::NotRound {
            percent_overlap: 100.0 * iou,
        });
    }
    let r = rim_radius(ch, c, r, w, h).unwrap_or(r);
    if r > MAX_CONTACT_TO_BALL * ball_radius_px {
        return Err(PressRefusal::WiderThanBall {
            contact_radius_px: r,
            ball_radius_px,
        });
    }
    let depth_px = ball_radius_px - (ball_radius_px * ball_radius_px - r * r).sqrt();
    Ok(BallPress {
        center_px: c,
        contact_radius_px: r,
        depth_mm: (depth_px as f64 * mm_per_px) as f32,
    })
}

/// Width of the radial profile's bins, px.
const PROFILE_BIN_PX: f32 = 0.5;
/// The profile reaches this many px past the smoothed region's circle.
const PROFILE_REACH_PX: f32 = 6.0;
/// The rim is where the radial profile of the raw change falls to this fraction of its maximum
/// (outward of it): the half-maximum of a blurred step is where the step sits.
const RIM_FRACTION: f32 = 0.5;

/// The contact radius from the radial profile of the raw change (bare-gel pixels) around `c`:
/// the outermost half-maximum crossing after the profile's peak; `None` if the profile has no
/// such crossing within reach.
fn rim_radius(ch: &Change, c: [f32; 2], r0: f32, w: usize, h: usize) -> Option<f32> {
    let reach = r0 + PROFILE_REACH_PX;
    let nb = (reach / PROFILE_BIN_PX).ceil() as usize + 1;
    let mut sum = vec![0.0f64; nb];
    let mut cnt = vec![0usize; nb];
    let (x0, x1) = (
        (c[0] - reach).floor().max(0.0) as usize,
        ((c[0] + reach).ceil() as usize).min(w - 1),
    );
    let (y0, y1) = (
        (c[1] - reach).floor().max(0.0) as usize,
        ((c[1] + reach).ceil() as usize).min(h - 1),
    );
    for y in y0..=y1 {
        for x in x0..=x1 {
            let i = y * w + x;
            if !ch.known[i] {
                continue;
            }
            let d = ((x as f32 - c[0]).powi(2) + (y as f32 - c[1]).powi(2)).sqrt();
            let b = (d / PROFILE_BIN_PX) as usize;
            if b < nb {
                sum[b] += ch.raw_magnitude[i] as f64;
                cnt[b] += 1;
            }
        }
    }
    let prof: Vec<Option<f32>> = sum
        .iter()
        .zip(&cnt)
        .map(|(s, &n)| (n > 0).then(|| (*s / n as f64) as f32))
        .collect();
    let (peak_bin, peak) = prof
        .iter()
        .enumerate()
        .filter_map(|(b, v)| v.map(|v| (b, v)))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    let half = RIM_FRACTION * peak;
    let mut prev = (peak_bin, peak);
    for (b, v) in prof.iter().enumerate().skip(peak_bin + 1) {
        let Some(v) = *v else { continue };
        if v < half {
            // Linear between the bin centres on either side of the crossing.
            let (pb, pv) = prev;
            let t = (pv - half) / (pv - v).max(1e-6);
            let centre = |k: usize| (k as f32 + 0.5) * PROFILE_BIN_PX;
            return Some(centre(pb) + t * (centre(b) - centre(pb)));
        }
        prev = (b, v);
    }
    None
}

impl DepthCalibration {
    /// Calibrates from a `reference` frame (nothing touching the gel) and `presses` of a ball of
    /// `config.ball_diameter_mm`, each pressed once, anywhere inside the frame. Returns the
    /// calibration and a report per press (fitted or refused, with the reason). Fails when no
    /// press fits, when a press's size differs from the reference's, or when the reference
    /// shows a contact.
    pub fn from_presses(
        reference: &RgbImage,
        presses: &[RgbImage],
        config: &DepthCalibrationConfig,
    ) -> Result<(Self, Vec<PressReport>), DepthError> {
        config.validate()?;
        let (w, h) = (reference.width() as usize, reference.height() as usize);
        let min_side = DEPTH_MIN_SIDE_PX as usize;
        if w < min_side || h < min_side {
            return Err(DepthError::Config(format!(
                "frames of {w}x{h} px are too small for depth (at least {min_side}x{min_side} px)"
            )));
        }
        if presses.is_empty() {
            return Err(DepthError::Config("give at least one ball press".into()));
        }
        for (index, p) in presses.iter().enumerate() {
            if p.dimensions() != reference.dimensions() {
                return Err(DepthError::PressSize {
                    index,
                    got_width: p.width(),
                    got_height: p.height(),
                    want_width: reference.width(),
                    want_height: reference.height(),
                });
            }
        }
        let model = reference_model(reference);
        let ball_radius_px = (config.ball_diameter_mm / 2.0 / config.mm_per_px) as f32;
        let changes: Vec<Change> = presses.iter().map(|p| change(p, &model)).collect();
        let found: Vec<Contacts> = changes.iter().map(|c| contacts(c, w, h)).collect();
        check_reference(&found, w, h)?;
        let mut reports = Vec::with_capacity(presses.len());
        let mut samples = Vec::new();
        let mut far_changes = Vec::new();
        let mut fitted = Vec::new();
        for (index, (ch, ct)) in changes.iter().zip(&found).enumerate() {
            let outcome = fit_press(ch, ct, w, h, ball_radius_px, config.mm_per_px);
            if let Ok(bp) = &outcome {
                collect_samples(ch, bp, ball_radius_px, w, h, &mut samples, &mut far_changes);
                fitted.push(*bp);
            }
            reports.push(PressReport { index, outcome });
        }
        if fitted.is_empty() {
            let reasons: Vec<String> = reports
                .iter()
                .filter_map(|r| {
                    r.outcome
                        .as_ref()
                        .err()
                        .map(|e| format!("press {}: {e}", r.index))
                })
                .collect();
            return Err(DepthError::NoUsablePress(reasons.join("; ")));
        }
        let untouched_change =
            quantile(&mut far_changes, UNTOUCHED_QUANTILE).max(MIN_UNTOUCHED_CHANGE);
        let lut = Lut::build(&samples, config.lut_bins as usize);
        Ok((
            Self {
                width: reference.width(),
                height: reference.height(),
                mm_per_px: config.mm_per_px,
                ball_diameter_mm: config.ball_diameter_mm,
                reference: model.colour,
                marker_ratio: model.marker_ratio,
                fill_radius_px: model.fill_radius as u32,
                untouched_change,
                lut,
                presses: fitted,
            },
            reports,
        ))
    }

    /// Frame size the calibration is for, px.
    pub fn frame_size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Size of one pixel on the gel, mm per px.
    pub fn mm_per_px(&self) -> f64 {
        self.mm_per_px
    }

    /// Diameter of the calibration ball, mm.
    pub fn ball_diameter_mm(&self) -> f64 {
        self.ball_diameter_mm
    }

    /// The presses the table was filled from.
    pub fn presses(&self) -> &[BallPress] {
        &self.presses
    }

    /// Cells per colour channel of the lookup table.
    pub fn lut_bins(&self) -> u32 {
        self.lut.bins as u32
    }

    /// The surface gradient `(dh/dx, dh/dy)` (mm per mm, image axes, `h` positive into the gel)
    /// the table gives for a relative colour change `frame / reference - 1` of R, G, B.
    pub fn gradient_of_change(&self, change: [f32; 3]) -> [f32; 2] {
        self.lut.lookup(change)
    }
}

/// Fails when one region changes in every press and shows beside the ball in at least one:
/// the reference, not the presses, holds that contact.
fn check_reference(found: &[Contacts], w: usize, h: usize) -> Result<(), DepthError> {
    if found.len() < 2 || !found.iter().any(|c| c.comps.len() >= 2) {
        return Ok(());
    }
    let common: Vec<bool> = (0..w * h)
        .map(|i| found.iter().all(|c| c.above[i]))
        .collect();
    let min_r = w.min(h) as f32 / MIN_CONTACT_RADIUS_DIVISOR;
    let min_area = (std::f32::consts::PI * min_r * min_r) as usize;
    if let Some(c) = components(&common, w, h).first() {
        if c.pixels.len() >= min_area {
            let n = c.pixels.len() as f32;
            let x = c.pixels.iter().map(|&i| (i % w) as f32).sum::<f32>() / n;
            let y = c.pixels.iter().map(|&i| (i / w) as f32).sum::<f32>() / n;
            return Err(DepthError::ReferenceContact {
                x,
                y,
                presses: found.len(),
            });
        }
    }
    Ok(())
}

/// Step 3 for one fitted press: samples inside the contact (the ball's gradient) and far
/// outside it (zero gradient), and the colour change far outside (for the untouched threshold).
fn collect_samples(
    ch: &Change,
    bp: &BallPress,
    ball_radius_px: f32,
    w: usize,
    h: usize,
    samples: &mut Vec<Sample>,
    far_changes: &mut Vec<f32>,
) {
    let [cx, cy] = bp.center_px;
    let r = bp.contact_radius_px;
    let inner = r - RIM_SKIP_PX;
    let outer = r + (OUTSIDE_GAP_FRACTION * r).max(3.0);
    let rr = ball_radius_px * ball_radius_px;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let (dx, dy) = (x as f32 - cx, y as f32 - cy);
            let d = (dx * dx + dy * dy).sqrt();
            if d >= outer {
                far_changes.push(ch.raw_magnitude[i]);
            }
            if !ch.known[i] {
                continue;
            }
            if d < inner {
                let z = (rr - d * d).sqrt();
                samples.push(Sample {
                    key: ch.keys[i],
                    gradient: [-dx / z, -dy / z],
                });
            } else if d >= outer && x % OUTSIDE_STRIDE == 0 && y % OUTSIDE_STRIDE == 0 {
                samples.push(Sample {
                    key: ch.keys[i],
                    gradient: [0.0, 0.0],
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::fit_circle;

    #[test]
    fn a_circle_is_fitted_through_its_points() {
        let pts: Vec<[f32; 2]> = (0..90)
            .map(|k| {
                let a = k as f32 * 0.07;
                [40.0 + 12.0 * a.cos(), 30.0 + 12.0 * a.sin()]
            })
            .collect();
        let (c, r) = fit_circle(&pts).expect("a circle");
        assert!(
            (c[0] - 40.0).abs() < 1e-3 && (c[1] - 30.0).abs() < 1e-3 && (r - 12.0).abs() < 1e-3
        );
    }
}
