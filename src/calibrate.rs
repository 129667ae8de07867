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

use crate::contact_noise::{ContactCalibration, ContactNoise};
use crate::cpu::{detect, preprocess};
use crate::error::{Result, TacflowError};
use crate::params::{Dot, StageParams, NONE};

/// Lattice neighbours kept per marker for the field stage: the 8 of a square or the 6 of a
/// hexagonal lattice, with room for one more ring on irregular gels.
pub const NEIGHBOR_STRIDE: usize = 8;
/// Neighbours are searched within this many lattice spacings: past the diagonal neighbours of a
/// square lattice (sqrt 2 = 1.41), short of the second ring (2).
pub const NEIGHBOR_RADIUS_SPACINGS: f32 = 1.6;
/// Working images smaller than this on either side are refused: a smaller frame cannot hold
/// the 2 x 2 lattice of [`MIN_MARKERS`] dots with their surround.
pub const MIN_WORKING_SIDE: u32 = 8;
/// Fewest markers a calibration accepts: a 2 x 2 lattice, the least that gives a spacing, an
/// affine motion and a gradient.
pub const MIN_MARKERS: usize = 4;

// Scale estimate (steps 1-3), on a coarse image.

/// The scale estimate runs on the frame downscaled to about this long side, px: blobs and
/// spacing come out as well as at full size, at a fraction of the cost on 3280 x 2464 frames.
const COARSE_LONG_SIDE_PX: u32 = 640;
/// The coarse background box has a half-width of 1/12 of the short side: wider than any marker
/// lattice's dots, narrow enough to follow the gel's uneven illumination.
const COARSE_BACKGROUND_DIVISOR: u32 = 12;
/// Smallest half-width of a background box, px: a box of 5 px still averages over the dot.
const MIN_BACKGROUND_RADIUS_PX: u32 = 2;
/// A frame whose darkest spot is less than this far below its surroundings (intensity levels)
/// holds no markers (blank, overexposed or marker-free gels).
const MIN_PEAK_LEVELS: f32 = 8.0;
/// The noise level is this percentile of the coarse darkness: dots cover far less than a
/// quarter of a gel, so it is the typical deviation of bare gel.
const NOISE_PERCENTILE: usize = 75;
/// Floor of the noise level, intensity levels (8-bit quantisation of a perfectly flat gel).
const MIN_NOISE_LEVELS: f32 = 0.5;
/// Blobs of fewer coarse pixels are noise, not dots.
const MIN_BLOB_AREA_PX: f32 = 3.0;
/// Blobs outside this band around the median blob area (merged dots, specks) are left out of
/// the scale estimate; it holds the dots of four times the median area of hand-made gels.
const BLOB_AREA_BAND: (f32, f32) = (0.25, 5.0);
/// Dots must stand this many noise levels out of the bare gel (median blob peak).
const MIN_BLOB_SNR: f32 = 4.0;
/// A blob's nearest-neighbour distance within this band around the median counts as lattice
/// spacing (perspective and gel stretch leave a regular lattice well inside it).
const LATTICE_SPACING_BAND: (f32, f32) = (0.7, 1.3);
/// At least this fraction of the blobs must sit at the lattice spacing...
const MIN_LATTICE_FRACTION: f32 = 0.6;
/// ...and the spacing must be this many dot diameters: touching blobs are texture, not markers.
const MIN_SPACING_DIAMETERS: f32 = 1.5;

// Stage parameters (step 4), from the dot diameter d and the spacing s in working px.

/// The smoothing sigma is the dot diameter divided by this: a sixth of the dot smooths pixel
/// noise and keeps one peak per dot without flattening it.
const DIAMETERS_PER_SIGMA: f32 = 6.0;
/// Smallest smoothing sigma, working px: below it the Gaussian is almost a single tap.
const MIN_SIGMA_PX: f32 = 0.8;
/// Half-width of the smoothing Gaussian, sigmas: 1.5 sigma keeps 87 % of the Gaussian, enough
/// to pick peaks, 2 taps cheaper than 2 sigma.
const SMOOTH_RADIUS_SIGMAS: f32 = 1.5;
/// Half-width of the background box per dot diameter: the box (3 diameters wide) sees mostly
/// bright gel around each dot, so the dot does not darken its own background.
const BACKGROUND_RADIUS_DIAMETERS: f32 = 1.5;
/// Half-width of the non-maximum-suppression window per spacing: well below half a spacing, so
/// a neighbouring dot never suppresses a dot.
const NMS_RADIUS_SPACINGS: f32 = 0.35;
/// Dots are sought within this many median dot diameters of their peak (the search disc of
/// the detect stage's first pass): a round dot of four times the median area has a radius of
/// one diameter, a 3:1 smear of twice the median area a semi-major axis of 1.22 diameters.
const SEARCH_RADIUS_DIAMETERS: f32 = 1.25;
/// The search disc stops this many working px short of a neighbour's median dot (at the
/// spacing, half a diameter wide), so a neighbour never joins a dot's first moments.
const SEARCH_CLEARANCE_PX: f32 = 1.0;
/// Smallest search radius, working px: a sub-pixel centroid needs a few pixels a side.
const MIN_SEARCH_RADIUS_PX: f32 = 2.0;
/// Largest search radius, working px: keeps the moment sums exact integers in f32 (the dot
/// size downscale keeps real gels far below it).
const MAX_SEARCH_RADIUS_PX: f32 = 40.0;
/// The dot list holds this many candidates per expected lattice dot (noise candidates, a
/// sensor with denser markers than the reference shows)...
const DOT_CAPACITY_PER_MARKER: f32 = 4.0;
/// ...plus this many for small gels...
const DOT_CAPACITY_SLACK: u32 = 64;
/// ...rounded up to a power of two, and at most this many (a 3280 x 2464 frame at its finest
/// lattice needs a few thousand).
const MAX_DOT_CAPACITY: u32 = 1 << 16;
/// A dot is measured over its moment ellipse grown by this many median diameters: a median dot
/// (radius d/2) over a disc of radius d, its blurred rim well inside.
const WINDOW_OFFSET_DIAMETERS: f32 = 0.5;
/// The surround ring starts this many median diameters beyond the dot's ellipse: a median dot's
/// ring runs from 0.75 d to d, a quarter diameter clear of the dot's edge and its blur.
const RING_OFFSET_DIAMETERS: f32 = 0.25;
/// Largest accepted axis ratio of a dot: smeared dots of worn gels run to 3:1, pixel
/// quantisation of small dots adds about 0.5.
const MAX_AXIS_RATIO: f32 = 3.5;
/// A width-profile bin below this fraction of the widest bins on both sides is a waist between
/// two touching dots (their waist is under a third of the lobes' width); a convex dot's
/// profile rises then falls, and pixel noise moves a bin by about one px.
const WAIST_FRACTION: f32 = 0.6;
/// A waist needs both lobes at least this wide, working px: narrower tips are pixel noise.
const MIN_LOBE_PX: f32 = 3.0;
/// A waist splits a blob only when the blob's moment ellipse is at least this many median
/// diameters long: two touching dots, one of at least the median area and the other of at
/// least a third, are longer; a single printed dot with a waist (GelSlim's dots have two lobes
/// about 0.6 diameters apart, 1.3 diameters long in all) is shorter.
const MIN_PAIR_LENGTH_DIAMETERS: f32 = 1.5;

// Contrast levels and area bounds, from the provisional detection passes.

/// The first provisional pass takes Otsu's level of the smoothed darkness, at least this many
/// intensity levels (a flat gel gives Otsu's level 0).
const MIN_PROVISIONAL_LEVEL: f32 = 1.0;
/// Peak threshold per median dot contrast: faint dots at the vignetted rim of a gel reach a
/// third of the median contrast or less.
const PEAK_THRESHOLD_CONTRASTS: f32 = 0.33;
/// Area level per median contrast: a bit above the peak threshold, so that a faint dot's area
/// is its core, not its blurred halo.
const AREA_LEVEL_CONTRASTS: f32 = 0.4;
/// Centroid floor per median contrast: the gel's noise below it does not pull the centroid.
const CENTROID_FLOOR_CONTRASTS: f32 = 0.15;
/// Ring level per median contrast: noise and texture leave a dark surround; a real dot sits on
/// bright gel.
const RING_LEVEL_CONTRASTS: f32 = 0.15;
/// Accepted dot areas per median area: hand-made gels have dots of a third of the median area
/// (and a dot cut by the frame edge keeps 30 %); a dot of four times the median area measures
/// up to about 4.5 at the area level (its blurred rim), and 5 leaves room for that. Merged dots
/// are caught by the waist test, not by area; dust and noise specks, a few px, stay out.
const AREA_BAND_MEDIANS: (f32, f32) = (0.3, 5.0);
/// Markers whose centroid lies within half a dot diameter plus this many working px of the
/// border are cut dots (see [`Calibration::edge`]).
const EDGE_MARGIN_PX: f32 = 1.0;

/// The search radius for a median dot diameter `d` and spacing `s` (working px): large enough
/// for the largest accepted dot, and short of the nearest neighbour's median dot.
fn search_radius(d: f32, s: f32) -> u32 {
    (SEARCH_RADIUS_DIAMETERS * d)
        .min(s - 0.5 * d - SEARCH_CLEARANCE_PX)
        .round()
        .clamp(MIN_SEARCH_RADIUS_PX, MAX_SEARCH_RADIUS_PX) as u32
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
            // Under half a spacing: a marker's search never reaches its neighbour's dot.
            match_radius_spacings: 0.4,
            // Enough pixels across a dot for a sub-pixel centroid; larger dots only cost time.
            target_dot_diameter_px: 8.0,
            downscale: None,
        }
    }
}

/// Everything the per-frame stages need, derived from the reference frame by
/// [`Calibration::from_reference`]. Read-only: every field is one of the reference's findings, and
/// an edited one would describe no reference (the stages' buffers are sized from it).
#[derive(Clone, Debug)]
pub struct Calibration {
    /// The per-frame parameters every stage reads (working size, thresholds, radii).
    pub(crate) params: StageParams,
    /// Smoothing taps, offsets -r..=r.
    pub(crate) weights: Vec<f32>,
    /// Reference marker positions, working px.
    pub(crate) reference: Vec<[f32; 2]>,
    /// `NEIGHBOR_STRIDE` neighbour indices per marker, `NONE`-padded.
    pub(crate) neighbors: Vec<u32>,
    /// Markers whose dot touches the image border (cut dots, biased centroids).
    pub(crate) edge: Vec<bool>,
    /// Dot diameter, input px.
    pub(crate) dot_diameter_px: f32,
    /// Nearest-neighbour distance of the marker lattice, input px.
    pub(crate) spacing_px: f32,
    /// The contact stage's constants, the reference's pixels and its dot mask.
    pub(crate) contact: ContactCalibration,
    /// Mean contrast of the reference's markers' dots, intensity levels.
    pub(crate) dot_contrast: f32,
}

impl Calibration {
    /// Converts a working-pixel coordinate to input pixels (pixel centres at integers).
    pub fn to_input(&self, v: f32) -> f32 {
        let f = self.params.downscale as f32;
        (v + 0.5) * f - 0.5
    }

    /// The reference markers' positions, working px (see [`Calibration::to_input`]), in the
    /// order of every result's markers.
    pub fn reference(&self) -> &[[f32; 2]] {
        &self.reference
    }

    /// Per reference marker: its dot touches the image border (a cut dot, a biased centroid).
    pub fn edge(&self) -> &[bool] {
        &self.edge
    }

    /// The reference dots' diameter, input px.
    pub fn dot_diameter_px(&self) -> f32 {
        self.dot_diameter_px
    }

    /// The nearest-neighbour distance of the marker lattice, input px.
    pub fn spacing_px(&self) -> f32 {
        self.spacing_px
    }

    /// The factor the stages downscale frames by (1: full size).
    pub fn downscale(&self) -> u32 {
        self.params.downscale
    }

    /// Width and height of the frames the stages work on, working px (the input size divided by
    /// [`Calibration::downscale`]).
    pub fn working_size(&self) -> (u32, u32) {
        (self.params.width, self.params.height)
    }

    /// Width and height every frame must have (the reference's), input px.
    pub fn input_size(&self) -> (u32, u32) {
        (self.params.input_width, self.params.input_height)
    }

    /// The noise the contact threshold was taken from (see [`Calibration::from_references`]).
    pub fn contact_noise(&self) -> ContactNoise {
        self.contact.noise
    }

    /// Calibrates from an RGB8 reference frame. The contact threshold comes from the
    /// reference's own pixel noise; [`Calibration::from_references`] takes it from more
    /// frames without contact too.
    pub fn from_reference(
        width: u32,
        height: u32,
        rgb: &[u8],
        cfg: &CalibrationConfig,
    ) -> Result<Self> {
        Self::from_references(width, height, rgb, &[], cfg)
    }

    /// Calibrates from an RGB8 reference frame and `noise_frames`, more frames of the same
    /// size without contact (e.g. the frames of a camera right after the reference): the
    /// contact threshold is [`crate::CONTACT_THRESHOLD_NOISE`] times the larger of the
    /// reference's pixel noise and the RMS shading change of these frames against the
    /// reference ([`ContactNoise`]), which holds the camera's frame-to-frame flicker and
    /// compression noise that one frame cannot show.
    pub fn from_references(
        width: u32,
        height: u32,
        rgb: &[u8],
        noise_frames: &[&[u8]],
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
        let f0 = (width.max(height) / COARSE_LONG_SIDE_PX).max(1);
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

        // (4) stage parameters from the scales; contrast levels and area bounds are set by the
        // provisional passes below.
        let sigma = (d / DIAMETERS_PER_SIGMA).max(MIN_SIGMA_PX);
        let expected = (w as f32 * h as f32) / (s * s);
        let mut p = StageParams {
            input_width: width,
            input_height: height,
            width: w,
            height: h,
            downscale: f,
            background_radius: (BACKGROUND_RADIUS_DIAMETERS * d)
                .ceil()
                .max(MIN_BACKGROUND_RADIUS_PX as f32) as u32,
            smooth_radius: (SMOOTH_RADIUS_SIGMAS * sigma).ceil() as u32,
            nms_radius: (NMS_RADIUS_SPACINGS * s).round().max(1.0) as u32,
            centroid_radius: search_radius(d, s),
            dot_capacity: ((DOT_CAPACITY_PER_MARKER * expected) as u32 + DOT_CAPACITY_SLACK)
                .next_power_of_two()
                .min(MAX_DOT_CAPACITY),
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
            window_offset: WINDOW_OFFSET_DIAMETERS * d,
            ring_offset: RING_OFFSET_DIAMETERS * d,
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

        // The provisional passes: the real detect stage on the reference with the levels set so
        // far. Otsu's level on the smoothed darkness picks the peaks, their median contrast sets
        // the contrast levels, the median area of the dots then accepted the area bounds.
        let mut detection = Detection::default();
        let t = otsu(&bufs.smooth);
        p.peak_threshold = t.max(MIN_PROVISIONAL_LEVEL);
        p.area_level = t.max(MIN_PROVISIONAL_LEVEL);
        let mut contrasts = detection.accepted(
            &p,
            &bufs,
            |d| d.contrast,
            |n| format!("only {n} dark peaks above Otsu's level {t:.1}"),
        )?;
        let c = median(&mut contrasts);
        p.peak_threshold = PEAK_THRESHOLD_CONTRASTS * c;
        p.area_level = AREA_LEVEL_CONTRASTS * c;
        p.centroid_floor = CENTROID_FLOOR_CONTRASTS * c;
        p.ring_level = RING_LEVEL_CONTRASTS * c;
        let mut areas = detection.accepted(
            &p,
            &bufs,
            |d| d.area,
            |_| format!("fewer than {MIN_MARKERS} isolated dots"),
        )?;
        let a = median(&mut areas);
        p.min_area = (AREA_BAND_MEDIANS.0 * a).max(1.0);
        p.max_area = AREA_BAND_MEDIANS.1 * a;
        let dots = detection.accepted(
            &p,
            &bufs,
            |d| *d,
            |_| format!("fewer than {MIN_MARKERS} dots after filtering"),
        )?;

        let reference: Vec<[f32; 2]> = dots.iter().map(|d| [d.x, d.y]).collect();
        // As the reduce stage measures a frame's dots.
        let dot_contrast = dots.iter().map(|d| d.contrast).sum::<f32>() / dots.len() as f32;
        p.marker_count = reference.len() as u32;
        let mut neighbors = neighbor_table(&reference, NEIGHBOR_RADIUS_SPACINGS * s);
        // Dots that touch the border are cut: their centroids are biased, so they are tracked
        // but give no curl or divergence of their own (an empty neighbour row), which keeps them
        // out of the frame means.
        // A large dot reaches further than the median one: its own radius from its area.
        let edge = dots
            .iter()
            .map(|dt| {
                let margin =
                    (0.5 * d).max((dt.area / std::f32::consts::PI).sqrt()) + EDGE_MARGIN_PX;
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
        let contact = ContactCalibration::new(&p, &weights, rgb, &bufs, d, noise_frames)?;
        Ok(Self {
            params: p,
            weights,
            reference,
            neighbors,
            edge,
            dot_diameter_px: d_in,
            spacing_px: s_in,
            contact,
            dot_contrast,
        })
    }
}

/// The buffers of the provisional detection passes, reused from pass to pass.
#[derive(Default)]
struct Detection {
    candidates: Vec<u32>,
    dots: Vec<Dot>,
}

impl Detection {
    /// One provisional pass: the detect stage on the preprocessed reference with the levels of
    /// `p`; `value` of every accepted dot, or [`TacflowError::NoMarkers`] with `too_few(n)` when
    /// fewer than [`MIN_MARKERS`] are accepted.
    fn accepted<T>(
        &mut self,
        p: &StageParams,
        bufs: &preprocess::PreprocessBuffers,
        value: impl Fn(&Dot) -> T,
        too_few: impl FnOnce(usize) -> String,
    ) -> Result<Vec<T>> {
        detect::find_candidates(p, &bufs.smooth, &mut self.candidates);
        detect::measure_dots(
            p,
            &bufs.darkness,
            &bufs.smooth,
            &self.candidates,
            &mut self.dots,
        );
        let v: Vec<T> = self
            .dots
            .iter()
            .filter(|d| d.contrast > 0.0)
            .map(value)
            .collect();
        if v.len() < MIN_MARKERS {
            return Err(TacflowError::NoMarkers(too_few(v.len())));
        }
        Ok(v)
    }
}

/// Checks that an RGB8 buffer holds exactly `width * height` pixels.
pub(crate) fn check_buffer(width: u32, height: u32, rgb: &[u8]) -> Result<()> {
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
        background_radius: (w.min(h) / COARSE_BACKGROUND_DIVISOR).max(MIN_BACKGROUND_RADIUS_PX),
        ..bytemuck::Zeroable::zeroed()
    };
    let mut bufs = preprocess::PreprocessBuffers::new(&p);
    preprocess::darkness(&p, rgb, &mut bufs);
    let dark = &bufs.darkness;

    let peak = dark.iter().cloned().fold(0.0f32, f32::max);
    if peak < MIN_PEAK_LEVELS {
        return Err(TacflowError::NoMarkers(format!(
            "the darkest spot is only {peak:.1} levels below its surroundings"
        )));
    }
    // Contrast against the noise: dots must stand well above the typical deviation, taken as the
    // 75th percentile of darkness (dots cover far less than a quarter of a gel).
    let mut dev: Vec<f32> = dark.clone();
    dev.sort_by(|a, b| a.total_cmp(b));
    let noise = dev[dev.len() * NOISE_PERCENTILE / 100].max(MIN_NOISE_LEVELS);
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
    comps.retain(|c| c.0 >= MIN_BLOB_AREA_PX);
    if comps.len() < MIN_MARKERS {
        return Err(TacflowError::NoMarkers(format!(
            "{} dark blobs found, a marker lattice needs at least {MIN_MARKERS}",
            comps.len()
        )));
    }
    let mut areas: Vec<f32> = comps.iter().map(|c| c.0).collect();
    let a = median(&mut areas);
    comps.retain(|c| c.0 >= BLOB_AREA_BAND.0 * a && c.0 <= BLOB_AREA_BAND.1 * a);
    let mut peaks: Vec<f32> = comps.iter().map(|c| c.3).collect();
    let pk = median(&mut peaks);
    if pk < MIN_BLOB_SNR * noise {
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
        .filter(|v| {
            **v >= LATTICE_SPACING_BAND.0 * spacing && **v <= LATTICE_SPACING_BAND.1 * spacing
        })
        .count() as f32
        / nn.len() as f32;
    let diameter = 2.0 * (a / std::f32::consts::PI).sqrt();
    if regular < MIN_LATTICE_FRACTION || spacing < MIN_SPACING_DIAMETERS * diameter {
        return Err(TacflowError::NoMarkers(format!(
            "the dark blobs do not form a lattice ({:.0} % at the typical spacing {spacing:.1} px, dot {diameter:.1} px)",
            regular * 100.0
        )));
    }
    Ok(Scales { diameter, spacing })
}

/// Otsu's threshold over a 256-bin histogram of the values in [0, max].
pub(crate) fn otsu(v: &[f32]) -> f32 {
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
pub(crate) fn neighbor_table(pos: &[[f32; 2]], radius: f32) -> Vec<u32> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn otsu_splits_two_populations_between_them() {
        let mut v = vec![2.0f32; 900];
        v.extend(std::iter::repeat_n(40.0f32, 100));
        let t = otsu(&v);
        // Every split in the gap separates the classes equally well; the first is taken, at
        // the centre of the lower population's bin (the histogram resolves 40 / 255 levels).
        assert!((t - 2.0).abs() <= 40.0 / 255.0 && t < 40.0, "{t}");
        assert_eq!(otsu(&[0.0; 16]), 0.0, "a flat image");
    }

    #[test]
    fn the_neighbour_table_lists_the_ring_nearest_first_and_pads_with_none() {
        // A 3 x 3 square lattice of spacing 10; the radius of the calibration (1.6 spacings)
        // takes the 4 edge and the 4 diagonal neighbours of the middle.
        let pos: Vec<[f32; 2]> = (0..9)
            .map(|i| [10.0 * (i % 3) as f32, 10.0 * (i / 3) as f32])
            .collect();
        let t = neighbor_table(&pos, NEIGHBOR_RADIUS_SPACINGS * 10.0);
        let middle = &t[4 * NEIGHBOR_STRIDE..5 * NEIGHBOR_STRIDE];
        // Equal distances in index order: the edge neighbours, then the diagonals.
        assert_eq!(middle, &[1, 3, 5, 7, 0, 2, 6, 8]);
        let corner = &t[..NEIGHBOR_STRIDE];
        assert_eq!(corner, &[1, 3, 4, NONE, NONE, NONE, NONE, NONE]);
    }

    #[test]
    fn frames_without_a_lattice_are_refused_with_no_markers() {
        let cfg = CalibrationConfig::default();
        let flat = vec![128u8; 64 * 48 * 3];
        assert!(matches!(
            Calibration::from_reference(64, 48, &flat, &cfg),
            Err(TacflowError::NoMarkers(_))
        ));
        // Two dark blobs: dark enough, but not a lattice of MIN_MARKERS.
        let mut two = flat.clone();
        for (cx, cy) in [(16usize, 24usize), (48, 24)] {
            for y in cy - 2..=cy + 2 {
                for x in cx - 2..=cx + 2 {
                    two[3 * (y * 64 + x)..3 * (y * 64 + x) + 3].fill(20);
                }
            }
        }
        assert!(matches!(
            Calibration::from_reference(64, 48, &two, &cfg),
            Err(TacflowError::NoMarkers(_))
        ));
        assert!(matches!(
            Calibration::from_reference(64, 48, &flat[3..], &cfg),
            Err(TacflowError::BufferLength { .. })
        ));
    }

    #[test]
    fn a_synthetic_lattice_gives_its_markers_and_scales() {
        let gel = crate::synth::SyntheticGel::default();
        let reference = gel.render(0, |_, _| (0.0, 0.0));
        let cal = Calibration::from_reference(
            reference.width(),
            reference.height(),
            reference.as_raw(),
            &CalibrationConfig::default(),
        )
        .expect("calibration");
        let lattice = (gel.rows * gel.cols) as usize;
        assert!(
            cal.reference.len() >= lattice,
            "{} markers",
            cal.reference.len()
        );
        assert!(
            (cal.spacing_px - gel.spacing as f32).abs() < 0.1 * gel.spacing as f32,
            "spacing {} vs {}",
            cal.spacing_px,
            gel.spacing
        );
        let p = &cal.params;
        assert_eq!(p.marker_count as usize, cal.reference.len());
        assert!(p.peak_threshold > 0.0 && p.min_area >= 1.0 && p.max_area > p.min_area);
        assert_eq!(cal.neighbors.len(), cal.reference.len() * NEIGHBOR_STRIDE);
    }
}
