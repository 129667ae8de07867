//! The raw per-tracker and per-frame records of the stages: plain-old-data structs shared by the
//! CPU twins and the WGSL shaders, byte for byte.
//!
//! Most users never see them: [`crate::MarkerTracker`] turns them into [`crate::TactileFrame`]
//! (input px, sensor frame). They appear in [`crate::Calibration::params`] and in the advanced
//! API of the GPU pipeline ([`MarkerOut`] and [`FrameSums`] are what `GpuPipeline` reads back),
//! all in *working* px (input px divided by the downscale) and image axes (x right, y down).
//!
//! Keep in sync with `shaders/common.wgsl`: every struct here has a WGSL twin with the same
//! field order and types, and a size assert below (the shader tests compare both sizes). nalgebra
//! stays out of these structs on purpose: they are copied byte for byte to the GPU.

use bytemuck::{Pod, Zeroable};

/// Per-tracker constants, derived once from the reference frame by calibration.
///
/// All lengths are in *working* pixels: input pixels divided by `downscale`.
/// Keep in sync with `struct Params` in `shaders/common.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct StageParams {
    /// Input frame width, px.
    pub input_width: u32,
    /// Input frame height, px.
    pub input_height: u32,
    /// Working image width, px (input / downscale, rounded down).
    pub width: u32,
    /// Working image height, px (input / downscale, rounded down).
    pub height: u32,
    /// Integer block size of the area-average downscale (1 = none).
    pub downscale: u32,
    /// Half-width of the box filter that estimates the local background, working px.
    pub background_radius: u32,
    /// Half-width of the Gaussian that smooths the darkness image, working px.
    pub smooth_radius: u32,
    /// Half-width of the square non-maximum-suppression window, working px.
    pub nms_radius: u32,
    /// Radius of the disc in which a candidate's dot is first sought (the largest accepted dot
    /// fits in it), working px.
    pub centroid_radius: u32,
    /// Capacity of the dot list; candidates beyond it are counted as overflow.
    pub dot_capacity: u32,
    /// Number of reference markers.
    pub marker_count: u32,
    /// Maximum number of lattice neighbours per marker (the stride of the neighbour table).
    pub neighbor_stride: u32,
    /// Standard deviation of the smoothing Gaussian, working px.
    pub smooth_sigma: f32,
    /// A dot candidate needs smoothed darkness at least this (intensity levels, 0-255 scale).
    pub peak_threshold: f32,
    /// Darkness below this level does not weigh in the centroid (intensity levels).
    pub centroid_floor: f32,
    /// Darkness at or above this level counts towards a dot's area (intensity levels).
    pub area_level: f32,
    /// Smallest accepted dot area, working px^2.
    pub min_area: f32,
    /// Largest accepted dot area, working px^2.
    pub max_area: f32,
    /// Search radius of the matcher around a marker's prediction, working px.
    pub match_radius: f32,
    /// Marker lattice spacing estimated from the reference, working px.
    pub spacing: f32,
    /// Window pixels more than this beyond the dot's moment ellipse form its surround ring, working px.
    pub ring_offset: f32,
    /// A candidate whose ring has a mean darkness above this is not an isolated dot (intensity levels).
    pub ring_level: f32,
    /// A dot is measured over its moment ellipse grown by this on each semi-axis, working px.
    pub window_offset: f32,
    /// Largest accepted ratio of the moment ellipse's axes, squared (dimensionless).
    pub max_elongation: f32,
    /// A width-profile bin narrower than this fraction of the widest bins on both sides is the
    /// waist between two touching dots (dimensionless).
    pub dip_fraction: f32,
    /// Both sides of a waist must be at least this wide to count, working px.
    pub min_lobe_px: f32,
    /// A waist only splits a blob whose moment ellipse is at least this long, working px.
    pub min_pair_length: f32,
    /// Padding to the WGSL struct's 16-byte alignment.
    pub _pad: u32,
}

/// One detected dot, in working pixels. Keep in sync with `struct Dot` in `shaders/common.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Dot {
    /// Sub-pixel centroid x, working px (x right; pixel centres at integers).
    pub x: f32,
    /// Sub-pixel centroid y, working px (y down).
    pub y: f32,
    /// Pixels whose darkness is at least `area_level`, working px^2.
    pub area: f32,
    /// Smoothed darkness at the peak, intensity levels. Zero marks a rejected candidate.
    pub contrast: f32,
}

/// Match state of a marker. Keep in sync with the `STATE_*` constants in `shaders/common.wgsl`.
pub mod state {
    /// Matched to a detected dot this frame.
    pub const MATCHED: u32 = 0;
    /// Not matched; position inferred from the motion of matched lattice neighbours.
    pub const INFERRED: u32 = 1;
    /// Not matched and no neighbours to infer from; the position is the matcher's prediction.
    pub const MISSING: u32 = 2;
}

/// Per-marker result of the match and field stages, working px.
/// Keep in sync with `struct MarkerOut` in `shaders/common.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct MarkerOut {
    /// Current position x, working px (x right).
    pub x: f32,
    /// Current position y, working px (y down).
    pub y: f32,
    /// Index of the matched dot, or `u32::MAX`.
    pub dot: u32,
    /// Match state: 0 matched, 1 inferred, 2 missing (the `state` constants of this crate, the
    /// `STATE_*` ones of `shaders/common.wgsl`).
    pub state: u32,
    /// Displacement-gradient entries d(ux)/dx, d(ux)/dy, d(uy)/dx, d(uy)/dy, image axes, dimensionless.
    pub grad: [f32; 4],
    /// Curl in the sensor frame (x right, z up), dimensionless; valid when `field_valid` is 1.
    pub curl: f32,
    /// Divergence in the sensor frame, dimensionless; valid when `field_valid` is 1.
    pub divergence: f32,
    /// 1 when the marker has a least-squares gradient, else 0.
    pub field_valid: u32,
    /// Padding to 16 bytes.
    pub _pad: u32,
}

/// Frame-level sums and counts, the output of the reduce stage.
/// Keep in sync with `struct FrameSums` in `shaders/common.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct FrameSums {
    /// Dot candidates found (before area/contrast filtering).
    pub candidates: u32,
    /// Accepted dots.
    pub dots_valid: u32,
    /// Candidates lost to the dot list's capacity.
    pub dot_overflow: u32,
    /// Markers matched.
    pub matched: u32,
    /// Markers inferred from their neighbours.
    pub inferred: u32,
    /// Markers with a valid field estimate.
    pub field_valid: u32,
    /// Mean contrast of the accepted dots, intensity levels (0 without dots): a blurred frame's
    /// dots are fainter.
    pub mean_dot_contrast: f32,
    /// Padding to the WGSL struct's 16-byte alignment.
    pub _pad: u32,
    /// Mean x displacement of matched markers, working px, image axes (x right).
    pub mean_ux: f32,
    /// Mean y displacement of matched markers, working px, image axes (y down).
    pub mean_uy: f32,
    /// Mean curl over markers with a valid field, dimensionless, sensor frame.
    pub mean_curl: f32,
    /// Mean divergence over markers with a valid field, dimensionless, sensor frame.
    pub mean_divergence: f32,
}

/// The matcher's global motion model: q = A p + b, working px.
/// Keep in sync with `struct Affine` in `shaders/common.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Affine {
    /// Row-major 2x2 matrix a00, a01, a10, a11.
    pub a: [f32; 4],
    /// Translation b, working px.
    pub b: [f32; 2],
    /// Number of pairs the fit used.
    pub pairs: u32,
    /// Padding to 32 bytes.
    pub _pad: u32,
}

impl Affine {
    /// No motion (the model without pairs).
    pub const IDENTITY: Affine = Affine {
        a: [1.0, 0.0, 0.0, 1.0],
        b: [0.0, 0.0],
        pairs: 0,
        _pad: 0,
    };

    /// Applies the model to a point.
    pub fn apply(&self, x: f32, y: f32) -> (f32, f32) {
        (
            self.a[0] * x + self.a[1] * y + self.b[0],
            self.a[2] * x + self.a[3] * y + self.b[1],
        )
    }
}

/// No dot / no neighbour.
pub const NONE: u32 = u32::MAX;

const _: () = assert!(std::mem::size_of::<StageParams>() == 112);
const _: () = assert!(std::mem::size_of::<Dot>() == 16);
const _: () = assert!(std::mem::size_of::<MarkerOut>() == 48);
const _: () = assert!(std::mem::size_of::<FrameSums>() == 48);
const _: () = assert!(std::mem::size_of::<Affine>() == 32);

/// Per-tracker constants of the contact stage, derived once from the reference frame (and its
/// noise) by calibration. Cells are squares of `cell` x `cell` working px in raster order,
/// `cells_x` x `cells_y` of them (a partial cell at the right or bottom edge is left out).
/// Keep in sync with `struct ContactParams` in `shaders/contact.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct ContactParams {
    /// Cell edge, working px.
    pub cell: u32,
    /// Cells per row.
    pub cells_x: u32,
    /// Cell rows.
    pub cells_y: u32,
    /// Words of the packed contact mask: 32 cells a word, cell `i` at bit `i % 32` of word
    /// `i / 32`.
    pub mask_words: u32,
    /// Sample step inside a cell, working px: the cell is read at working pixels
    /// `cell * c + step * k + step / 2` on both axes (every `step`-th pixel; the gel's shading is
    /// smooth over a cell, so fewer samples cost less and change little but the noise).
    pub step: u32,
    /// A cell is measured when at least this many of its samples are off the dots.
    pub min_bare_px: u32,
    /// Half-width of the vote window, cells: a cell is in the mask when at least half of the
    /// measured cells of its (2 r + 1)^2 window pass (which fills the cells under a dot and
    /// removes lone specks).
    pub vote_radius: u32,
    /// Words of one bit plane of the reference's dot mask (one bit per working px): the
    /// buffer holds the dots' plane, then the plane of the ring around them.
    pub plane_words: u32,
    /// A working pixel whose smoothed darkness reaches this, in the frame or the reference, is a
    /// marker dot (or its rim) and left out, intensity levels.
    pub dot_level: f32,
    /// A cell passes when its shading change reaches this, intensity levels (0-255 scale).
    pub threshold: f32,
    /// In the ring around a reference dot, a working pixel whose smoothed darkness in the frame
    /// reaches this is left out too (the dot is still there, or blurred over the ring),
    /// intensity levels.
    pub halo_level: f32,
    /// Padding to 16 bytes.
    pub _pad2: f32,
}

/// The contact stage's frame result: integer moment sums of the mask's cells (exact on both
/// backends) and the shading sum. Cell coordinates are the cell's column and row index.
/// Keep in sync with `struct ContactSums` in `shaders/contact.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ContactSums {
    /// Cells in the mask.
    pub cells: u32,
    /// Sum of the mask cells' column indices.
    pub sum_x: u32,
    /// Sum of their row indices.
    pub sum_y: u32,
    /// Sum of column index squared.
    pub sum_xx: u32,
    /// Sum of column times row index.
    pub sum_xy: u32,
    /// Sum of row index squared.
    pub sum_yy: u32,
    /// Cells that were measured (enough bare gel).
    pub measured: u32,
    /// Measured cells whose shading change passed the threshold (before the window vote).
    pub passed: u32,
    /// Mask cells that were measured (the ones with a shading change of their own).
    pub shaded: u32,
    /// Sum of the shaded mask cells' shading change, intensity levels.
    pub shading_sum: f32,
    /// Padding to 16 bytes.
    pub _pad: [u32; 2],
}

/// What a backend hands back of the contact stage for one frame: its sums and the packed mask.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ContactOut {
    /// The stage's sums.
    pub sums: ContactSums,
    /// The packed mask, [`ContactParams::mask_words`] words.
    pub mask: Vec<u32>,
}

impl ContactOut {
    /// Copies `other` into `self`, reusing the mask's capacity (no allocation once sized).
    #[cfg_attr(not(feature = "gpu"), allow(dead_code))]
    pub fn copy_from(&mut self, other: &ContactOut) {
        self.sums = other.sums;
        self.mask.clear();
        self.mask.extend_from_slice(&other.mask);
    }
}

const _: () = assert!(std::mem::size_of::<ContactParams>() == 48);
const _: () = assert!(std::mem::size_of::<ContactSums>() == 48);
