//! One-time calibration from the reference frame: dot size, lattice spacing, contrast, and the
//! reference markers with their lattice neighbours. Runs on the CPU once per tracker; every
//! per-frame stage then uses the constants found here on either backend.
//!
//! Steps: (1) a coarse darkness image (background box filter of 1/12 of the frame's short side);
//! (2) Otsu's threshold and connected components give blob areas and centroids; (3) the median
//! blob area gives the dot diameter, the median nearest-neighbour distance the spacing, and a
//! lattice-regularity check rejects frames without a marker lattice; (4) the stage parameters are
//! set from these scales, the reference is run through the real preprocess and detect stages, and
//! its accepted dots become the markers.

use crate::cpu::{detect, preprocess};
use crate::error::{Result, TacflowError};
use crate::params::{Dot, StageParams, NONE};

/// Lattice neighbours kept per marker for the field stage.
pub const NEIGHBOR_STRIDE: usize = 8;
/// Neighbours are searched within this many lattice spacings.
pub const NEIGHBOR_RADIUS_SPACINGS: f32 = 1.6;
/// Working images smaller than this on either side are refused.
pub const MIN_WORKING_SIDE: u32 = 8;

/// Smallest accepted dot area as a fraction of the median: a dot of a third of the median area
/// (hand-made gels) passes, while dust and noise specks, a few px, stay out.
pub const MIN_AREA_FRACTION: f32 = 0.3;
/// Largest accepted dot area in median areas: a dot of four times the median area measures up
/// to about 4.5 at the area level (its blurred rim), and 5 leaves room for that.
pub const MAX_AREA_FACTOR: f32 = 5.0;
/// Largest accepted axis ratio of a dot (smeared dots of worn gels run to 3:1; pixel
/// quantisation of small dots adds about 0.5).
pub const MAX_AXIS_RATIO: f32 = 3.5;
/// A width-profile bin below this fraction of the widest bins on both sides is a waist between
/// two touching dots; a convex dot's profile rises then falls, pixel noise moves a bin by 1 px.
pub const WAIST_FRACTION: f32 = 0.6;
/// A waist needs both lobes at least this wide, working px (3 px: a dot of a third of the median
/// area at the smallest working dot size; narrower tips are pixel noise).
pub const MIN_LOBE_PX: f32 = 3.0;
/// A waist splits a blob only when the blob is at least this many median diameters long: two
/// touching dots of a third of the median area or more, one of them at least the median, are
/// longer, while a single printed dot with a waist (GelSlim's dots have two lobes about 0.6
/// diameters apart, 1.3 diameters long in all) is shorter.
pub const MIN_PAIR_LENGTH_DIAMETERS: f32 = 1.5;
/// Dots are sought within this many median dot diameters of their peak: a round dot of four
/// times the median area has a radius of one diameter, a 3:1 smear of twice the median area a
/// semi-major axis of 1.22 diameters.
pub const SEARCH_RADIUS_DIAMETERS: f32 = 1.25;
/// Upper bound of the search radius, working px: keeps the moment sums exact integers in f32.
pub const MAX_SEARCH_RADIUS_PX: u32 = 40;

/// The search radius for a median dot diameter `d` and spacing `s` (working px): large enough
/// for the largest accepted dot, and short of the nearest neighbour's median dot.
fn search_radius(d: f32, s: f32) -> u32 {
    (SEARCH_RADIUS_DIAMETERS * d)
        .min(s - 0.5 * d - 1.0)
        .round()
        .clamp(2.0, MAX_SEARCH_RADIUS_PX as f32) as u32
}

/// Tunable fractions of the calibration. The defaults suit GelSight Mini and GelSlim gels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationConfig {
    /// Lone-frame match radius as a fraction of the spacing.
    pub match_radius_spacings: f32,
    /// Target dot diameter after downscaling, working px; larger dots are downscaled towards it.
    pub target_dot_diameter_px: f32,
    /// Force a downscale factor instead of choosing one from the dot size.
    pub downscale: Option<u32>,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self {
            match_radius_spacings: 0.4,
            target_dot_diameter_px: 8.0,
            downscale: None,
        }
    }
}

/// Everything the per-frame stages need, derived from the reference frame.
#[derive(Clone, Debug)]
pub struct Calibration {
    /// The per-frame parameters every stage reads (working size, thresholds, radii).
    pub params: StageParams,
    /// Smoothing taps, offsets -r..=r.
    pub weights: Vec<f32>,
    /// Reference marker positions, working px.
    pub reference: Vec<[f32; 2]>,
    /// Reference dots (area, contrast), working px.
    pub reference_dots: Vec<Dot>,
    /// `NEIGHBOR_STRIDE` neighbour indices per marker, `NONE`-padded.
    pub neighbors: Vec<u32>,
    /// Markers whose dot touches the image border (cut dots, biased centroids).
    pub edge: Vec<bool>,
    /// Dot diameter and lattice spacing, input px.
    pub dot_diameter_px: f32,
    /// Nearest-neighbour distance of the marker lattice, input px.
    pub spacing_px: f32,
}

impl Calibration {
    /// Converts a working-pixel coordinate to input pixels (pixel centres at integers).
    pub fn to_input(&self, v: f32) -> f32 {
        let f = self.params.downscale as f32;
        (v + 0.5) * f - 0.5
    }

    /// Converts an input-pixel coordinate to working pixels.
    pub fn to_working(&self, v: f32) -> f32 {
        let f = self.params.downscale as f32;
        (v + 0.5) / f - 0.5
    }

    /// Calibrates from an RGB8 reference frame.
    pub fn from_reference(
        width: u32,
        height: u32,
        rgb: &[u8],
        cfg: &CalibrationConfig,
    ) -> Result<Self> {
        check_buffer(width, height, rgb)?;
        if width < MIN_WORKING_SIDE || height < MIN_WORKING_SIDE {
            return Err(TacflowError::FrameTooSmall {
                width,
                height,
                min: MIN_WORKING_SIDE,
            });
        }
        // (1)-(3) coarse scales.
        let f0 = (width.max(height) / 640).max(1);
        let scales = estimate_scales(width, height, rgb, f0)?;
        let d_in = scales.diameter * f0 as f32;
        let s_in = scales.spacing * f0 as f32;
        let f = cfg
            .downscale
            .unwrap_or_else(|| ((d_in / cfg.target_dot_diameter_px).floor() as u32).max(1))
            .max(1);
        let (w, h) = (width / f, height / f);
        if w < MIN_WORKING_SIDE || h < MIN_WORKING_SIDE {
            return Err(TacflowError::FrameTooSmall {
                width,
                height,
                min: MIN_WORKING_SIDE * f,
            });
        }
        let d = d_in / f as f32;
        let s = s_in / f as f32;

        // (4) stage parameters from the scales; contrast levels are set after a provisional pass.
        let sigma = (d / 6.0).max(0.8);
        let expected = (w as f32 * h as f32) / (s * s);
        let mut p = StageParams {
            input_width: width,
            input_height: height,
            width: w,
            height: h,
            downscale: f,
            background_radius: (1.5 * d).ceil().max(2.0) as u32,
            // 1.5 sigma keeps 87 % of the Gaussian: enough to pick peaks, 2 taps cheaper.
            smooth_radius: (1.5 * sigma).ceil() as u32,
            nms_radius: (0.35 * s).round().max(1.0) as u32,
            centroid_radius: search_radius(d, s),
            dot_capacity: ((4.0 * expected) as u32 + 64)
                .next_power_of_two()
                .min(1 << 16),
            marker_count: 0,
            neighbor_stride: NEIGHBOR_STRIDE as u32,
            smooth_sigma: sigma,
            peak_threshold: 0.0,
            centroid_floor: 0.0,
            area_level: 0.0,
            min_area: 1.0,
            max_area: f32::MAX,
            match_radius: cfg.match_radius_spacings * s,
            spacing: s,
            // A median dot (radius d/2) is measured over a disc of radius d, its ring starting
            // at 0.75 d: the surround a quarter diameter clear of the dot's edge.
            window_offset: 0.5 * d,
            ring_offset: 0.25 * d,
            ring_level: f32::MAX,
            max_elongation: MAX_AXIS_RATIO * MAX_AXIS_RATIO,
            dip_fraction: WAIST_FRACTION,
            min_lobe_px: MIN_LOBE_PX,
            min_pair_length: MIN_PAIR_LENGTH_DIAMETERS * d,
            _pad: 0,
        };
        let weights = preprocess::gaussian_weights(p.smooth_sigma, p.smooth_radius);
        let mut bufs = preprocess::PreprocessBuffers::new(&p);
        preprocess::preprocess(&p, &weights, rgb, &mut bufs);

        // Provisional pass: Otsu on the smoothed darkness picks the peaks; their median contrast
        // sets the real levels.
        let t = otsu(&bufs.smooth);
        p.peak_threshold = t.max(1.0);
        p.area_level = t.max(1.0);
        let mut cand = Vec::new();
        let mut dots = Vec::new();
        detect::find_candidates(&p, &bufs.smooth, &mut cand);
        detect::measure_dots(&p, &bufs.darkness, &bufs.smooth, &cand, &mut dots);
        let mut contrasts: Vec<f32> = dots
            .iter()
            .map(|d| d.contrast)
            .filter(|&c| c > 0.0)
            .collect();
        if contrasts.len() < 4 {
            return Err(TacflowError::NoMarkers(format!(
                "only {} dark peaks above Otsu's level {t:.1}",
                contrasts.len()
            )));
        }
        let c = median(&mut contrasts);
        // Faint dots at the vignetted rim of a gel reach a third of the median contrast or less.
        p.peak_threshold = 0.33 * c;
        p.area_level = 0.4 * c;
        p.centroid_floor = 0.15 * c;
        // Noise and texture leave a dark surround; a real dot sits on bright gel.
        p.ring_level = 0.15 * c;
        detect::find_candidates(&p, &bufs.smooth, &mut cand);
        detect::measure_dots(&p, &bufs.darkness, &bufs.smooth, &cand, &mut dots);
        let mut areas: Vec<f32> = dots
            .iter()
            .filter(|d| d.contrast > 0.0)
            .map(|d| d.area)
            .collect();
        if areas.len() < 4 {
            return Err(TacflowError::NoMarkers("fewer than 4 isolated dots".into()));
        }
        let a = median(&mut areas);
        p.min_area = (MIN_AREA_FRACTION * a).max(1.0);
        p.max_area = MAX_AREA_FACTOR * a;
        detect::find_candidates(&p, &bufs.smooth, &mut cand);
        detect::measure_dots(&p, &bufs.darkness, &bufs.smooth, &cand, &mut dots);
        dots.retain(|d| d.contrast > 0.0);
        if dots.len() < 4 {
            return Err(TacflowError::NoMarkers(
                "fewer than 4 dots after filtering".into(),
            ));
        }

        let reference: Vec<[f32; 2]> = dots.iter().map(|d| [d.x, d.y]).collect();
        p.marker_count = reference.len() as u32;
        let mut neighbors = neighbor_table(&reference, NEIGHBOR_RADIUS_SPACINGS * s);
        // Dots that touch the border are cut: their centroids are biased, so they are tracked
        // but give no curl or divergence of their own (an empty neighbour row), which keeps them
        // out of the frame means.
        // A large dot reaches further than the median one: its own radius from its area.
        let edge = dots
            .iter()
            .map(|dt| {
                let margin = (0.5 * d).max((dt.area / std::f32::consts::PI).sqrt()) + 1.0;
                dt.x < margin
                    || dt.y < margin
                    || dt.x > w as f32 - 1.0 - margin
                    || dt.y > h as f32 - 1.0 - margin
            })
            .collect::<Vec<bool>>();
        for (i, e) in edge.iter().enumerate() {
            if *e {
                neighbors[i * NEIGHBOR_STRIDE..(i + 1) * NEIGHBOR_STRIDE].fill(NONE);
            }
        }
        Ok(Self {
            params: p,
            weights,
            reference,
            reference_dots: dots,
            neighbors,
            edge,
            dot_diameter_px: d_in,
            spacing_px: s_in,
        })
    }
}

/// Checks that an RGB8 buffer holds exactly `width * height` pixels.
pub fn check_buffer(width: u32, height: u32, rgb: &[u8]) -> Result<()> {
    let want = width as usize * height as usize * 3;
    if rgb.len() != want {
        return Err(TacflowError::BufferLength {
            got: rgb.len(),
            want,
            width,
            height,
        });
    }
    Ok(())
}

struct Scales {
    diameter: f32,
    spacing: f32,
}

/// Coarse dot diameter and spacing (in units of the coarse image, downscale `f0`).
fn estimate_scales(width: u32, height: u32, rgb: &[u8], f0: u32) -> Result<Scales> {
    let (w, h) = (width / f0, height / f0);
    let p = StageParams {
        input_width: width,
        input_height: height,
        width: w,
        height: h,
        downscale: f0,
        background_radius: (w.min(h) / 12).max(2),
        ..bytemuck::Zeroable::zeroed()
    };
    let mut bufs = preprocess::PreprocessBuffers::new(&p);
    preprocess::downscale_intensity(&p, rgb, &mut bufs.intensity_sum);
    let isum = bufs.intensity_sum.clone();
    preprocess::background_rows(&p, &isum, &mut Vec::new(), &mut bufs.row_sum);
    let mut acc = vec![0u32; w as usize];
    let rs = bufs.row_sum.clone();
    preprocess::background_cols_darkness(&p, &isum, &rs, &mut acc, &mut bufs.darkness);
    let dark = &bufs.darkness;

    let peak = dark.iter().cloned().fold(0.0f32, f32::max);
    if peak < 8.0 {
        return Err(TacflowError::NoMarkers(format!(
            "the darkest spot is only {peak:.1} levels below its surroundings"
        )));
    }
    // Contrast against the noise: dots must stand well above the typical deviation, taken as the
    // 75th percentile of darkness (dots cover far less than a quarter of a gel).
    let mut dev: Vec<f32> = dark.clone();
    dev.sort_by(|a, b| a.total_cmp(b));
    let noise = dev[dev.len() * 3 / 4].max(0.5);
    let t = otsu(dark);

    // Connected components (4-connected) of darkness > t.
    let (wu, hu) = (w as usize, h as usize);
    let mut label = vec![u32::MAX; wu * hu];
    let mut stack = Vec::new();
    let mut comps: Vec<(f32, f32, f32, f32)> = Vec::new(); // area, cx, cy, peak
    for start in 0..wu * hu {
        if dark[start] <= t || label[start] != u32::MAX {
            continue;
        }
        let id = comps.len() as u32;
        let (mut n, mut sx, mut sy, mut pk) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
        label[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            let (x, y) = (i % wu, i / wu);
            n += 1.0;
            sx += x as f32;
            sy += y as f32;
            pk = pk.max(dark[i]);
            let mut visit = |j: usize| {
                if dark[j] > t && label[j] == u32::MAX {
                    label[j] = id;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < wu {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - wu);
            }
            if y + 1 < hu {
                visit(i + wu);
            }
        }
        comps.push((n, sx / n, sy / n, pk));
    }
    comps.retain(|c| c.0 >= 3.0);
    if comps.len() < 4 {
        return Err(TacflowError::NoMarkers(format!(
            "{} dark blobs found, a marker lattice needs at least 4",
            comps.len()
        )));
    }
    let mut areas: Vec<f32> = comps.iter().map(|c| c.0).collect();
    let a = median(&mut areas);
    comps.retain(|c| c.0 >= MIN_AREA_FRACTION * a && c.0 <= MAX_AREA_FACTOR * a);
    let mut peaks: Vec<f32> = comps.iter().map(|c| c.3).collect();
    let pk = median(&mut peaks);
    if pk < 4.0 * noise {
        return Err(TacflowError::NoMarkers(format!(
            "dark blobs ({pk:.1} levels) do not stand out of the noise ({noise:.1} levels)"
        )));
    }
    let mut nn: Vec<f32> = comps
        .iter()
        .enumerate()
        .map(|(i, c)| {
            comps
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, o)| ((o.1 - c.1).powi(2) + (o.2 - c.2).powi(2)).sqrt())
                .fold(f32::MAX, f32::min)
        })
        .collect();
    let spacing = median(&mut nn.clone());
    let regular = nn
        .iter_mut()
        .filter(|v| **v >= 0.7 * spacing && **v <= 1.3 * spacing)
        .count() as f32
        / nn.len() as f32;
    let diameter = 2.0 * (a / std::f32::consts::PI).sqrt();
    if regular < 0.6 || spacing < 1.5 * diameter {
        return Err(TacflowError::NoMarkers(format!(
            "the dark blobs do not form a lattice ({:.0} % at the typical spacing {spacing:.1} px, dot {diameter:.1} px)",
            regular * 100.0
        )));
    }
    Ok(Scales { diameter, spacing })
}

/// Otsu's threshold over a 256-bin histogram of the values in [0, max].
pub fn otsu(v: &[f32]) -> f32 {
    let max = v.iter().cloned().fold(0.0f32, f32::max);
    if max <= 0.0 {
        return 0.0;
    }
    let mut hist = [0u64; 256];
    for &x in v {
        let b = ((x / max) * 255.0).clamp(0.0, 255.0) as usize;
        hist[b] += 1;
    }
    let total = v.len() as f64;
    let sum_all: f64 = hist
        .iter()
        .enumerate()
        .map(|(i, &c)| i as f64 * c as f64)
        .sum();
    let (mut w0, mut sum0, mut best, mut best_t) = (0.0f64, 0.0f64, -1.0f64, 0usize);
    for (i, &c) in hist.iter().enumerate() {
        w0 += c as f64;
        if w0 == 0.0 || w0 == total {
            continue;
        }
        sum0 += i as f64 * c as f64;
        let m0 = sum0 / w0;
        let m1 = (sum_all - sum0) / (total - w0);
        let between = w0 * (total - w0) * (m0 - m1) * (m0 - m1);
        if between > best {
            best = between;
            best_t = i;
        }
    }
    (best_t as f32 + 0.5) / 255.0 * max
}

fn median(v: &mut [f32]) -> f32 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Up to `NEIGHBOR_STRIDE` nearest other markers within `radius`, nearest first, NONE-padded.
pub fn neighbor_table(pos: &[[f32; 2]], radius: f32) -> Vec<u32> {
    let mut table = vec![NONE; pos.len() * NEIGHBOR_STRIDE];
    let mut near: Vec<(f32, u32)> = Vec::new();
    for (i, a) in pos.iter().enumerate() {
        near.clear();
        for (j, b) in pos.iter().enumerate() {
            let d2 = (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
            if j != i && d2 <= radius * radius {
                near.push((d2, j as u32));
            }
        }
        near.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        for (k, &(_, j)) in near.iter().take(NEIGHBOR_STRIDE).enumerate() {
            table[i * NEIGHBOR_STRIDE + k] = j;
        }
    }
    table
}
