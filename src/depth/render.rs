//! Ground-truth frames for depth: a gel pressed by a known shape, rendered with a shading
//! model, so that a height map can be checked against the shape that made it.
//!
//! Reflectance (stated): Lambertian with ambient light, per colour channel `c`,
//! `I_c = 255 * albedo(x, y) * (ambient_c + sum_l colour_l,c * max(0, n . L_l))`, with `n` the
//! unit normal of the pressed gel (camera frame: x right, y down, z into the gel; toward the
//! camera), three directional lights `L_l` at 120 degrees apart in azimuth and
//! [`LIGHT_ELEVATION_DEG`] above the gel plane, each of a mixed colour (red, green and blue
//! LEDs bleed into the other channels), and a smooth albedo falling off by
//! [`VIGNETTE`] toward the corners. Each pixel averages 3 x 3 samples of the shading (the
//! camera's pixel area). Black marker dots are drawn on top (a fixed square lattice,
//! anti-aliased discs that keep [`DOT_BRIGHTNESS`] of the light), then Gaussian camera noise of
//! `noise_levels` and 8-bit rounding.

use image::{Rgb, RgbImage};

use crate::SplitMix64;

/// Elevation of the three lights above the gel plane, degrees: GelSight-style lights graze the
/// gel, so a slope changes the shading strongly.
pub const LIGHT_ELEVATION_DEG: f64 = 35.0;
/// Albedo at the frame's corners relative to its centre is `1 - VIGNETTE`.
pub const VIGNETTE: f64 = 0.25;
/// A marker dot lets this fraction of the light through.
pub const DOT_BRIGHTNESS: f64 = 0.2;

/// The shape pressed into the gel, in the gel's plane (image axes, px for positions, mm for
/// sizes and depths).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Indenter {
    /// Nothing (the reference).
    None,
    /// A ball of `radius_mm` whose lowest point is `depth_mm` into the gel at `center_px`.
    Sphere {
        /// Centre in the image, px.
        center_px: [f64; 2],
        /// Ball radius, mm.
        radius_mm: f64,
        /// How far it presses in, mm.
        depth_mm: f64,
    },
    /// A cylinder of `radius_mm` lying on the gel, its axis through `center_px` at
    /// `axis_angle_rad` from image x (toward image y), pressed `depth_mm` in; infinitely long.
    Cylinder {
        /// A point of the axis, px.
        center_px: [f64; 2],
        /// Axis direction from image x toward image y, rad.
        axis_angle_rad: f64,
        /// Cylinder radius, mm.
        radius_mm: f64,
        /// How far it presses in, mm.
        depth_mm: f64,
    },
    /// A flat plate over the whole gel, tilted: height `depth_mm + slope_x * X + slope_y * Y`
    /// (X, Y in mm from the frame's centre), everywhere at least 0.
    Plate {
        /// Depth at the frame's centre, mm.
        depth_mm: f64,
        /// dh/dx, mm per mm.
        slope_x: f64,
        /// dh/dy, mm per mm.
        slope_y: f64,
    },
}

/// A rendered gel: frame size, scale, lights, dots and noise.
#[derive(Debug, Clone, PartialEq)]
pub struct ShadedGel {
    /// Frame width, px.
    pub width: u32,
    /// Frame height, px.
    pub height: u32,
    /// Pixel size on the gel, mm per px.
    pub mm_per_px: f64,
    /// Marker lattice spacing, px (0: no markers).
    pub dot_spacing_px: f64,
    /// Marker dot radius, px.
    pub dot_radius_px: f64,
    /// Camera noise, standard deviation in 8-bit levels.
    pub noise_levels: f64,
    /// Ambient light per channel.
    pub ambient: [f64; 3],
    /// Azimuth of light 0 from image x (toward image y), degrees; the others follow at +120
    /// and +240.
    pub light_azimuth_deg: f64,
    /// RGB colour of the three lights.
    pub light_colours: [[f64; 3]; 3],
    /// Noise seed.
    pub seed: u64,
}

impl Default for ShadedGel {
    /// A GelSight Mini-like frame: 320 x 240 px of 0.0581 mm (18.6 mm wide), markers every
    /// 25 px of 3.5 px radius, noise of 1.5 levels.
    fn default() -> Self {
        Self {
            width: 320,
            height: 240,
            mm_per_px: 18.6 / 320.0,
            dot_spacing_px: 25.0,
            dot_radius_px: 3.5,
            noise_levels: 1.5,
            ambient: [0.25, 0.25, 0.25],
            light_azimuth_deg: -90.0,
            light_colours: [[0.75, 0.12, 0.08], [0.1, 0.7, 0.15], [0.08, 0.15, 0.8]],
            seed: 1,
        }
    }
}

impl Indenter {
    /// Height (mm, positive into the gel) and its gradient (mm per mm, image axes) at image
    /// point `(x, y)` px of a frame `w` x `h` px of `s` mm per px.
    pub fn surface(&self, x: f64, y: f64, w: u32, h: u32, s: f64) -> (f64, [f64; 2]) {
        match *self {
            Indenter::None => (0.0, [0.0, 0.0]),
            Indenter::Sphere {
                center_px,
                radius_mm,
                depth_mm,
            } => {
                let (dx, dy) = ((x - center_px[0]) * s, (y - center_px[1]) * s);
                let d2 = dx * dx + dy * dy;
                let r2 = radius_mm * radius_mm;
                let base = radius_mm - depth_mm;
                if d2 >= r2 {
                    return (0.0, [0.0, 0.0]);
                }
                let z = (r2 - d2).sqrt();
                let hgt = z - base;
                if hgt <= 0.0 {
                    (0.0, [0.0, 0.0])
                } else {
                    (hgt, [-dx / z, -dy / z])
                }
            }
            Indenter::Cylinder {
                center_px,
                axis_angle_rad,
                radius_mm,
                depth_mm,
            } => {
                let (dx, dy) = ((x - center_px[0]) * s, (y - center_px[1]) * s);
                // Signed distance from the axis, along its normal (-sin, cos).
                let (sn, cs) = axis_angle_rad.sin_cos();
                let u = -dx * sn + dy * cs;
                let r2 = radius_mm * radius_mm;
                if u * u >= r2 {
                    return (0.0, [0.0, 0.0]);
                }
                let z = (r2 - u * u).sqrt();
                let hgt = z - (radius_mm - depth_mm);
                if hgt <= 0.0 {
                    (0.0, [0.0, 0.0])
                } else {
                    let dhdu = -u / z;
                    (hgt, [dhdu * -sn, dhdu * cs])
                }
            }
            Indenter::Plate {
                depth_mm,
                slope_x,
                slope_y,
            } => {
                let (dx, dy) = (
                    (x - (w as f64 - 1.0) / 2.0) * s,
                    (y - (h as f64 - 1.0) / 2.0) * s,
                );
                let hgt = depth_mm + slope_x * dx + slope_y * dy;
                if hgt <= 0.0 {
                    (0.0, [0.0, 0.0])
                } else {
                    (hgt, [slope_x, slope_y])
                }
            }
        }
    }
}

impl ShadedGel {
    /// The true height map of `indenter` at pixel centres, mm, row-major.
    pub fn height_mm(&self, indenter: &Indenter) -> Vec<f32> {
        let mut out = Vec::with_capacity((self.width * self.height) as usize);
        for y in 0..self.height {
            for x in 0..self.width {
                let (hgt, _) =
                    indenter.surface(x as f64, y as f64, self.width, self.height, self.mm_per_px);
                out.push(hgt as f32);
            }
        }
        out
    }

    /// The frame of `indenter` pressed into the gel; `frame` seeds the noise (with
    /// [`ShadedGel::seed`]).
    pub fn render(&self, indenter: &Indenter, frame: u64) -> RgbImage {
        self.render_shapes(std::slice::from_ref(indenter), frame)
    }

    /// The frame of several shapes pressed at once (at each point the deepest one shapes the
    /// gel).
    pub fn render_shapes(&self, shapes: &[Indenter], frame: u64) -> RgbImage {
        let (w, h) = (self.width, self.height);
        let el = LIGHT_ELEVATION_DEG.to_radians();
        let lights: Vec<[f64; 3]> = (0..3)
            .map(|k| {
                let az = (self.light_azimuth_deg + 120.0 * k as f64).to_radians();
                // Toward the light: in the gel plane by the azimuth, toward the camera (-z).
                [el.cos() * az.cos(), el.cos() * az.sin(), -el.sin()]
            })
            .collect();
        let mut rng = SplitMix64(self.seed.wrapping_mul(0x9E37_79B9).wrapping_add(frame));
        let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        let corner2 = cx * cx + cy * cy;
        let mut img = RgbImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let mut rgb = [0.0f64; 3];
                for sy in 0..3 {
                    for sx in 0..3 {
                        let (px, py) = (
                            x as f64 + (sx as f64 - 1.0) / 3.0,
                            y as f64 + (sy as f64 - 1.0) / 3.0,
                        );
                        let [gx, gy] = deepest(shapes, px, py, w, h, self.mm_per_px);
                        let norm = (1.0 + gx * gx + gy * gy).sqrt();
                        let n = [gx / norm, gy / norm, -1.0 / norm];
                        for (l, col) in lights.iter().zip(&self.light_colours) {
                            let nl = (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]).max(0.0);
                            for c in 0..3 {
                                rgb[c] += col[c] * nl / 9.0;
                            }
                        }
                    }
                }
                let (dx, dy) = (x as f64 - cx, y as f64 - cy);
                let albedo = 1.0 - VIGNETTE * (dx * dx + dy * dy) / corner2;
                let dot = self.dot_coverage(x as f64, y as f64);
                let shade = albedo * (1.0 - dot * (1.0 - DOT_BRIGHTNESS));
                let mut p = [0u8; 3];
                for c in 0..3 {
                    let v = 255.0 * shade * (self.ambient[c] + rgb[c])
                        + self.noise_levels * rng.normal();
                    p[c] = v.round().clamp(0.0, 255.0) as u8;
                }
                img.put_pixel(x, y, Rgb(p));
            }
        }
        img
    }

    /// Fraction of pixel `(x, y)` covered by a marker dot (linear ramp over one pixel at the
    /// dot's edge).
    fn dot_coverage(&self, x: f64, y: f64) -> f64 {
        if self.dot_spacing_px <= 0.0 {
            return 0.0;
        }
        let s = self.dot_spacing_px;
        // Lattice offset by half a spacing, so dots sit inside the frame.
        let fx = (x - s / 2.0).rem_euclid(s);
        let fy = (y - s / 2.0).rem_euclid(s);
        let dx = fx.min(s - fx);
        let dy = fy.min(s - fy);
        let d = (dx * dx + dy * dy).sqrt();
        (self.dot_radius_px + 0.5 - d).clamp(0.0, 1.0)
    }
}

/// The gradient of the deepest of `shapes` at `(x, y)`.
fn deepest(shapes: &[Indenter], x: f64, y: f64, w: u32, h: u32, s: f64) -> [f64; 2] {
    let mut best = (0.0, [0.0, 0.0]);
    for sh in shapes {
        let v = sh.surface(x, y, w, h, s);
        if v.0 > best.0 {
            best = v;
        }
    }
    best.1
}
