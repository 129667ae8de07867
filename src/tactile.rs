//! The results of the per-frame stages: [`TactileFrame`] (one frame's features), its
//! [`Marker`]s and [`FrameFlags`], and which backend ran it ([`BackendKind`]). The bottom of the
//! crate beside the stage parameters: the tracker fills these, the backends name their kind,
//! and nothing here depends on either.

use crate::timing::StageTimings;

/// The backend that actually ran a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize),
    serde(rename_all = "lowercase")
)]
pub enum BackendKind {
    /// The CPU twins.
    Cpu,
    /// The WGSL stages on a wgpu adapter.
    Gpu,
}

impl BackendKind {
    /// `"cpu"` or `"gpu"`, as in the JSON output.
    pub fn as_str(self) -> &'static str {
        match self {
            BackendKind::Cpu => "cpu",
            BackendKind::Gpu => "gpu",
        }
    }
}

/// Match state of one marker in one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize),
    serde(rename_all = "lowercase")
)]
pub enum MarkerState {
    /// Matched to a dot detected in this frame.
    Matched,
    /// Not detected; position inferred from the motion of matched lattice neighbours.
    Inferred,
    /// Not detected and nothing to infer from (torn gel, off the edge, occluded).
    Missing,
}

/// One reference marker in one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Marker {
    /// Position in the reference frame, input px, image axes (x right, y down).
    pub reference_px: [f32; 2],
    /// Position in this frame, input px, image axes. For `Missing` markers it is a prediction.
    pub position_px: [f32; 2],
    /// Displacement `[dx, dz]`, input px, sensor frame (x right, z up).
    pub displacement_px: [f32; 2],
    /// Whether the marker was matched, inferred or missing.
    pub state: MarkerState,
    /// The dot touches the image border in the reference (cut dot; its centroid is biased).
    pub edge: bool,
    /// Local curl (dimensionless, sensor frame). `None` when the marker or too few of its
    /// lattice neighbours were matched for a least-squares gradient (a torn or occluded gel, the
    /// frame edge): a number there would be a guess.
    pub curl: Option<f32>,
    /// Local divergence (dimensionless, sensor frame); `None` as for `curl`.
    pub divergence: Option<f32>,
}

/// What is wrong with a frame's result, if anything. A flagged frame still carries every number
/// that could be computed; a controller should not act on it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct FrameFlags {
    /// No marker was matched (black, white, blank or marker-free frame).
    pub no_markers: bool,
    /// Fewer than half of the reference markers were matched (occlusion, tearing, a wrong frame).
    pub low_match: bool,
    /// No marker had enough matched neighbours for curl and divergence.
    pub no_field: bool,
    /// More dot candidates than the dot list holds; some were not considered.
    pub dot_overflow: bool,
    /// The marker assignment failed the slip checks: two matched lattice neighbours disagree
    /// by half a lattice step ([`HALF_LATTICE_STEP`]) beyond what the local displacement
    /// gradient explains, or (sequence tracking) the markers jumped [`JUMP_SPACINGS`] from the
    /// last trusted frame. A sequence tracker predicts only from clear frames: after a bad frame
    /// it matches from the last clear one and, when that is not clear either, once more
    /// anchored on the reference; every frame stays flagged until one passes.
    ///
    /// [`HALF_LATTICE_STEP`]: crate::HALF_LATTICE_STEP
    /// [`JUMP_SPACINGS`]: crate::JUMP_SPACINGS
    pub tracking_lost: bool,
    /// The dots do not form the reference's lattice (another sensor's frame, a resized or
    /// foreign image): the median matched neighbour pair moved apart by
    /// [`FOREIGN_PAIR_SPACINGS`], or most accepted dots match no marker while most markers
    /// found none.
    ///
    /// [`FOREIGN_PAIR_SPACINGS`]: crate::FOREIGN_PAIR_SPACINGS
    pub foreign_pattern: bool,
    /// The whole gel's shading changed: more than [`GLOBAL_CHANGE_FRACTION`] of the contact
    /// stage's measured cells differ from the reference (lighting, exposure, a frame of another
    /// gel). Such a frame is never in contact.
    ///
    /// [`GLOBAL_CHANGE_FRACTION`]: crate::GLOBAL_CHANGE_FRACTION
    pub shading_changed: bool,
    /// The dots are faint: their mean contrast is under [`BLUR_CONTRAST_FRACTION`] of the
    /// reference's (a blurred, out-of-focus or fogged frame). Never a contact.
    ///
    /// [`BLUR_CONTRAST_FRACTION`]: crate::BLUR_CONTRAST_FRACTION
    pub faint_dots: bool,
    /// The frame is the reference's mirror image (left-right, top-bottom or both): its
    /// illumination matches the reference's mirrored far better than as it is
    /// (`tacflow::integrity`). A mirrored lattice still matches, with the curl's sign and
    /// the displacements wrong. Never a contact.
    pub mirrored: bool,
    /// The frame's pixels are damaged beyond what marker motion explains: blocks of one value
    /// where the reference has dots, or the block seams of a JPEG decoded from damaged data
    /// (`tacflow::integrity`). Never a contact.
    pub image_damaged: bool,
}

impl FrameFlags {
    /// True when no flag is set.
    pub fn is_clear(&self) -> bool {
        !(self.no_markers
            || self.low_match
            || self.no_field
            || self.dot_overflow
            || self.tracking_lost
            || self.foreign_pattern
            || self.shading_changed
            || self.faint_dots
            || self.mirrored
            || self.image_damaged)
    }

    /// The names of the set flags.
    pub fn names(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        for (on, name) in [
            (self.no_markers, "no_markers"),
            (self.low_match, "low_match"),
            (self.no_field, "no_field"),
            (self.dot_overflow, "dot_overflow"),
            (self.tracking_lost, "tracking_lost"),
            (self.foreign_pattern, "foreign_pattern"),
            (self.shading_changed, "shading_changed"),
            (self.faint_dots, "faint_dots"),
            (self.mirrored, "mirrored"),
            (self.image_damaged, "image_damaged"),
        ] {
            if on {
                v.push(name);
            }
        }
        v
    }
}

/// The tactile features of one frame.
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct TactileFrame {
    /// 0-based index of the frame since the tracker was made (or reset).
    pub index: u64,
    /// One entry per reference marker, in the reference's order.
    pub markers: Vec<Marker>,
    /// Markers found in the reference frame.
    pub markers_reference: usize,
    /// Dots accepted by detection in this frame.
    pub markers_detected: usize,
    /// Dot candidates before filtering.
    pub candidates: usize,
    /// Candidates lost to the dot list's capacity.
    pub dot_overflow: usize,
    /// Markers matched to a dot of this frame.
    pub matched: usize,
    /// Markers not detected, placed by their matched neighbours' motion.
    pub inferred: usize,
    /// Markers neither matched nor inferred.
    pub missing: usize,
    /// Markers with a valid local curl and divergence.
    pub field_markers: usize,
    /// Mean displacement of matched markers, `[dx, dz]`, input px, sensor frame.
    pub mean_displacement_px: Option<[f32; 2]>,
    /// Mean curl over markers with a valid field (the paper's Curl), dimensionless. `None` when
    /// no marker had a valid field (see [`FrameFlags::no_field`]): there is no Curl to act on.
    pub curl: Option<f32>,
    /// Mean divergence over markers with a valid field, dimensionless.
    pub divergence: Option<f32>,
    /// What is wrong with this frame, if anything; act only on clear frames.
    pub flags: FrameFlags,
    /// Where the object touches the gel, how large the contact is, and whether it slips.
    pub contact: ContactFrame,
    /// Wall time per stage, ms.
    pub timings: StageTimings,
    /// The backend that ran the frame.
    pub backend: Option<BackendKind>,
    /// Name of the GPU adapter that ran the frame (GPU backend only).
    pub adapter: Option<String>,
}

/// The contact cells of one frame: a grid of `cells_x` x `cells_y` square cells of `cell_px`
/// input px from the top-left corner of the frame, cell (x, y) at bit `i % 32` of word
/// `i / 32`, `i = y * cells_x + x`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct ContactMask {
    /// Cells per row.
    pub cells_x: u32,
    /// Cell rows.
    pub cells_y: u32,
    /// Cell edge, input px.
    pub cell_px: u32,
    /// The packed cells.
    pub words: Vec<u32>,
}

impl ContactMask {
    /// Whether cell (`x`, `y`) is in the contact (false outside the grid).
    pub fn get(&self, x: u32, y: u32) -> bool {
        if x >= self.cells_x || y >= self.cells_y {
            return false;
        }
        let i = (y * self.cells_x + x) as usize;
        self.words
            .get(i >> 5)
            .is_some_and(|w| (w >> (i & 31)) & 1 != 0)
    }
}

/// Contact and slip of one frame (see the crate's docs for units and axes).
///
/// The contact is where the frame's shading differs from the reference's, the marker dots
/// left out, by more than a threshold taken from the reference frames' noise
/// ([`crate::ContactNoise`]). Its geometry is that of the mask's cells even when the frame is
/// not `in_contact` (a mask smaller than [`CONTACT_ON_LATTICE_CELLS`], or a flagged frame).
///
/// [`CONTACT_ON_LATTICE_CELLS`]: crate::CONTACT_ON_LATTICE_CELLS
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct ContactFrame {
    /// Something touches the gel: the mask covers [`CONTACT_ON_LATTICE_CELLS`] lattice cells
    /// (spacing^2) and the frame carries none of the flags `no_markers`, `low_match`,
    /// `dot_overflow`, `foreign_pattern`, `shading_changed`, `faint_dots`. In a sequence it stays set until
    /// the mask falls below [`CONTACT_OFF_LATTICE_CELLS`] (hysteresis).
    ///
    /// [`CONTACT_ON_LATTICE_CELLS`]: crate::CONTACT_ON_LATTICE_CELLS
    /// [`CONTACT_OFF_LATTICE_CELLS`]: crate::CONTACT_OFF_LATTICE_CELLS
    pub in_contact: bool,
    /// Area of the contact mask, input px^2.
    pub area_px2: f32,
    /// Centroid of the mask, input px, image axes (x right, y down).
    pub centroid_px: Option<[f32; 2]>,
    /// Semi-axes `[major, minor]` of the ellipse with the mask's second moments, input px.
    pub axes_px: Option<[f32; 2]>,
    /// Direction of the major axis, rad, sensor frame (counter-clockwise from +x as displayed),
    /// in (-pi/2, pi/2]; `None` for a mask without a direction (a circle).
    pub orientation_rad: Option<f32>,
    /// Mean shading change over the mask's measured cells (RMS over R, G, B of the mean
    /// difference to the reference), intensity levels (0-255): a proxy of the indentation's
    /// depth and slope.
    pub shading: Option<f32>,
    /// Matched markers whose position lies in the mask.
    pub contact_markers: usize,
    /// Fraction of the contact's markers that follow the stick motion (the affine motion most
    /// of them follow: the object's motion and the gel's spread under the press) within [`STICK_TOLERANCE_SPACINGS`] lattice spacings; `None` with fewer
    /// than [`MIN_CONTACT_MARKERS`] contact markers.
    ///
    /// [`STICK_TOLERANCE_SPACINGS`]: crate::STICK_TOLERANCE_SPACINGS
    /// [`MIN_CONTACT_MARKERS`]: crate::MIN_CONTACT_MARKERS
    pub stick_ratio: Option<f32>,
    /// RMS residual of the contact's markers from the stick motion, lattice spacings
    /// (dimensionless): 0 for a contact that sticks, growing with slip.
    pub slip_score: Option<f32>,
    /// Rotation of the stick motion, rad, sensor frame (counter-clockwise positive).
    pub stick_rotation_rad: Option<f32>,
    /// Displacement of the stick motion at the contact's centroid, `[dx, dz]`, input px, sensor
    /// frame.
    pub stick_translation_px: Option<[f32; 2]>,
    /// How far the contact's footprint slid against the gel since the contact began, input px:
    /// the part of the mask's change, against its earlier footprint carried by the stick
    /// motion, that a translation explains (growth and shrinking are no slide; see
    /// docs/output-fields.md, "Contact and slip"). Sequences only; `None` on a frame without a
    /// stick motion.
    pub slip_px: Option<f32>,
    /// The stick ratio is below [`PARTIAL_SLIP_STICK_RATIO`].
    ///
    /// [`PARTIAL_SLIP_STICK_RATIO`]: crate::PARTIAL_SLIP_STICK_RATIO
    pub partial_slip: bool,
    /// The contact slid [`GROSS_SLIP_SPACINGS`] lattice spacings against the gel (`slip_px`):
    /// the object slides over the gel. A contact that grows or shrinks without sliding does
    /// not count.
    ///
    /// [`GROSS_SLIP_SPACINGS`]: crate::GROSS_SLIP_SPACINGS
    pub gross_slip: bool,
    /// Mean curl of the contact's markers with a valid field (dimensionless, sensor frame).
    pub curl: Option<f32>,
    /// Mean divergence of the contact's markers with a valid field (dimensionless).
    pub divergence: Option<f32>,
    /// The contact cells.
    pub mask: ContactMask,
}
