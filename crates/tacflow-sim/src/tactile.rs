//! The tactile sensor model: gel deformation -> marker displacement field -> a warped real
//! GelSight Mini frame with noise -> the real [`MarkerTracker`] (CPU backend).
//!
//! Curl and Diff reach the controller only through the image pipeline: this module renders
//! images, the tracker measures them.
//!
//! # The displacement field
//! A pad point `r = (x, 0, z)` (pad frame, m) inside the contact patch moves with the object
//! relative to the finger: `d = u + phi x r` (the gel's offset `u` and small rotation `phi`),
//! plus a radial spread `beta * c(r) * (r - r_c)` from the local compression `c(r)` (pressure
//! over the patch: the normal compression and the tilt of the contact). Outside the patch the
//! field falls off smoothly over [`FALLOFF_M`] (the gel is one membrane). The in-plane part
//! `(d_x, d_z)` becomes image px at [`PX_PER_M`]; sensor 2 looks the other way, so its image x is
//! EE -x (the mirror the pair features undo).
//!
//! # Rendering
//! The output pixel `q` takes the reference frame's colour at `q - disp(q)` (first-order inverse
//! warp), then white noise of [`NOISE_LEVELS`] is added. The trackers are calibrated on the
//! render of the deformation in the hold (tilted) pose, so they measure the change since then.

use image::RgbImage;

use tacflow::{warp, SplitMix64, SyntheticGel};
use tacflow::{MarkerTracker, TactileFrame, TrackerConfig};

use super::world::Gel;

/// Image scale: GelSight Mini's 18.6 mm wide view over 320 px, px per m.
pub const PX_PER_M: f64 = 320.0 / 0.0186;
/// Width of the smooth fall-off of the field outside the contact patch, m.
pub const FALLOFF_M: f64 = 0.002;
/// Radial spread per metre of compression, 1/m (dimensionless strain per m): 1 mm of pressing
/// spreads the patch by 2 %.
pub const SPREAD_PER_M: f64 = 20.0;
/// Per-frame white pixel noise, intensity levels (standard deviation).
pub const NOISE_LEVELS: f64 = 1.5;

/// The no-contact frame the simulated sensors warp, and where it came from.
#[derive(Clone, Debug)]
pub struct ReferenceFrame {
    /// The frame, RGB8.
    pub image: RgbImage,
    /// Where it came from, in words (a path, or the synthetic gel).
    pub source: String,
}

impl ReferenceFrame {
    /// Path of the real GelSight Mini reference inside a samples folder (see
    /// SAMPLES.md).
    pub const GSMINI_REFERENCE: &'static str = "gsmini-press-slide/frame_0000.png";

    /// The real GelSight Mini frame [`Self::GSMINI_REFERENCE`] inside `samples_dir`; an error
    /// naming the file when it cannot be read (never a silent fallback).
    pub fn from_samples(samples_dir: &std::path::Path) -> Result<Self, tacflow_io::IoError> {
        let p = samples_dir.join(Self::GSMINI_REFERENCE);
        let image = tacflow_io::load_rgb(&p)?;
        Ok(Self {
            image,
            source: p.display().to_string(),
        })
    }

    /// The project's synthetic gel ([`SyntheticGel`]), for machines without the real samples.
    pub fn synthetic() -> Self {
        Self {
            image: SyntheticGel::default().render(0, |_, _| (0.0, 0.0)),
            source: "synthetic gel (tacflow::SyntheticGel)".into(),
        }
    }
}

/// The contact patch on one pad, pad frame, m.
#[derive(Clone, Copy, Debug)]
pub struct Patch {
    /// Half width along pad x, m.
    pub half_x: f64,
    /// Range along pad z (below, above the pad centre), m.
    pub z: [f64; 2],
}

fn smooth_inside(d_out: f64) -> f64 {
    // 1 inside (d_out <= 0), smoothstep down to 0 at FALLOFF_M outside.
    if d_out <= 0.0 {
        1.0
    } else if d_out >= FALLOFF_M {
        0.0
    } else {
        let t = 1.0 - d_out / FALLOFF_M;
        t * t * (3.0 - 2.0 * t)
    }
}

/// Displacement (image dx, dy, px) of the gel at image pixel (px, py) of sensor `sensor` (0 or
/// 1) for a gel state.
pub fn image_displacement(
    gel: &Gel,
    patch: &Patch,
    sensor: usize,
    w: f64,
    h: f64,
    px: f64,
    py: f64,
) -> (f64, f64) {
    let mirror = if sensor == 0 { 1.0 } else { -1.0 };
    let x = mirror * (px - 0.5 * w) / PX_PER_M;
    let z = -(py - 0.5 * h) / PX_PER_M;
    let dx_out = (x.abs() - patch.half_x).max(0.0);
    let dz_out = (patch.z[0] - z).max(z - patch.z[1]).max(0.0);
    let weight = smooth_inside(dx_out.hypot(dz_out));
    if weight == 0.0 {
        return (0.0, 0.0);
    }
    let u = gel.offset_m;
    let phi = gel.rotation_rad;
    // Pad frame: x along the pad, y the normal (towards the object for finger 1, away for
    // finger 2 since both pads share the EE axes), z up.
    let dxm = u.x + (phi.y * z - phi.z * 0.0);
    let dzm = u.z + (phi.x * 0.0 - phi.y * x);
    // Compression (object pushed into the pad): -u.y for finger 1, +u.y for finger 2, plus the
    // tilt's share (phi x r).y = phi.z * x - phi.x * z.
    let inward = if sensor == 0 { -1.0 } else { 1.0 };
    let c = inward * (u.y + phi.z * x - phi.x * z);
    let zc = 0.5 * (patch.z[0] + patch.z[1]);
    let spread = SPREAD_PER_M * c.max(0.0);
    let dxm = dxm + spread * x;
    let dzm = dzm + spread * (z - zc);
    (weight * mirror * dxm * PX_PER_M, -weight * dzm * PX_PER_M)
}

/// One simulated sensor: its tracker and the gel state its reference was rendered at.
pub struct TactileSensor {
    /// The real tracker, calibrated on the hold pose's render.
    pub tracker: MarkerTracker,
    sensor: usize,
    frame: TactileFrame,
}

/// Renders the sensor image for a gel state.
pub fn render(
    reference: &RgbImage,
    gel: &Gel,
    patch: &Patch,
    sensor: usize,
    rng: &mut SplitMix64,
) -> RgbImage {
    let (w, h) = (reference.width() as f64, reference.height() as f64);
    let mut img = warp(reference, |qx, qy| {
        let (dx, dy) = image_displacement(gel, patch, sensor, w, h, qx, qy);
        (qx - dx, qy - dy)
    });
    if NOISE_LEVELS > 0.0 {
        for v in img.iter_mut() {
            let n = NOISE_LEVELS * rng.normal();
            *v = (*v as f64 + n).round().clamp(0.0, 255.0) as u8;
        }
    }
    img
}

impl TactileSensor {
    /// Calibrates a tracker on the render of `gel` (the hold pose).
    pub fn new(
        reference: &RgbImage,
        gel: &Gel,
        patch: &Patch,
        sensor: usize,
        rng: &mut SplitMix64,
    ) -> tacflow::Result<Self> {
        let img = render(reference, gel, patch, sensor, rng);
        let tracker = MarkerTracker::from_image(&img, &TrackerConfig::default())?;
        Ok(Self {
            tracker,
            sensor,
            frame: TactileFrame::default(),
        })
    }

    /// Renders and tracks one frame.
    pub fn sample(
        &mut self,
        reference: &RgbImage,
        gel: &Gel,
        patch: &Patch,
        rng: &mut SplitMix64,
    ) -> tacflow::Result<&TactileFrame> {
        let img = render(reference, gel, patch, self.sensor, rng);
        self.tracker
            .process_into(img.width(), img.height(), img.as_raw(), &mut self.frame)?;
        Ok(&self.frame)
    }
}
