//! The depth module's errors and the reasons a ball press is refused.

use std::path::PathBuf;

/// Everything that can go wrong in calibrating or estimating depth.
///
/// Variants that wrap another error keep it as their [`std::error::Error::source`]. New
/// variants may be added.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DepthError {
    /// A configuration value is out of its range.
    #[error("invalid depth configuration: {0}")]
    Config(String),

    /// A calibration press's size differs from the reference's.
    #[error("press {index} is {got_width}x{got_height} px but the reference is {want_width}x{want_height} px")]
    PressSize {
        /// The press's position in the list (0-based).
        index: usize,
        /// The press's width, px.
        got_width: u32,
        /// The press's height, px.
        got_height: u32,
        /// The reference's width, px.
        want_width: u32,
        /// The reference's height, px.
        want_height: u32,
    },

    /// A frame's size differs from the calibration's.
    #[error(
        "frame is {got_width}x{got_height} px but the depth calibration is for {want_width}x{want_height} px frames"
    )]
    FrameSize {
        /// The frame's width, px.
        got_width: u32,
        /// The frame's height, px.
        got_height: u32,
        /// The calibration's width, px.
        want_width: u32,
        /// The calibration's height, px.
        want_height: u32,
    },

    /// A frame that does not look like the calibrated sensor: most of it differs strongly in
    /// colour from the calibration's reference (another sensor, another lighting or exposure).
    #[error(
        "frame does not match the depth calibration's sensor: {changed_percent:.0} % of its pixels \
         change colour by more than {limit:.0} % against the calibration's reference (a press \
         changes far fewer); another sensor, lighting or camera exposure? Calibrate again"
    )]
    ForeignFrame {
        /// Percentage of the frame's pixels whose colour changed more than `limit`.
        changed_percent: f32,
        /// The change (relative, summed over R, G, B) counted, percent.
        limit: f32,
    },

    /// The reference frame shows a contact: the same place changes in every press.
    #[error(
        "the reference frame shows a contact near ({x:.0}, {y:.0}) px: all {presses} presses \
         change there, and at least one shows it beside its ball; take the reference with \
         nothing touching the gel"
    )]
    ReferenceContact {
        /// Centre of the common region, image x, px.
        x: f32,
        /// Centre of the common region, image y, px.
        y: f32,
        /// Presses given.
        presses: usize,
    },

    /// No press could be fitted (each one's reason is listed).
    #[error("no ball press could be fitted: {0}")]
    NoUsablePress(String),

    /// Not a tacflow depth calibration file.
    #[error("not a tacflow depth calibration (the file does not start with {expected:?})")]
    NotCalibration {
        /// The magic bytes a calibration file starts with.
        expected: &'static str,
    },

    /// A calibration file of another format version.
    #[error(
        "depth calibration format version {found}; this tacflow reads version {supported} \
         (calibrate again with this version)"
    )]
    Version {
        /// The file's version.
        found: u32,
        /// The version this build reads and writes.
        supported: u32,
    },

    /// A calibration file that is truncated or inconsistent.
    #[error("damaged depth calibration: {0}")]
    Corrupt(String),

    /// A calibration file could not be read (its error is the source).
    #[error("depth calibration {path}")]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        #[source]
        source: Box<DepthError>,
    },

    /// Reading or writing a file failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),

    /// The GPU backend failed (opening it, or a frame on it).
    #[error(transparent)]
    Backend(#[from] crate::TacflowError),
}

/// Why a ball press was not used for the calibration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PressRefusal {
    /// No contact stands out of the noise.
    #[error("no ball: the strongest colour change ({peak_change:.3}) does not stand out of the noise ({noise_change:.3})")]
    NoBall {
        /// The 99.9th percentile of the frame's colour change (relative, summed over R, G, B).
        peak_change: f32,
        /// The frame's noise level of the same measure.
        noise_change: f32,
    },
    /// The contact touches the frame's edge, so its circle cannot be measured.
    #[error("cut by the edge: the contact circle (centre ({x:.0}, {y:.0}) px, radius {radius_px:.1} px) leaves the frame")]
    CutByEdge {
        /// Centre, image x, px.
        x: f32,
        /// Centre, image y, px.
        y: f32,
        /// Contact radius, px.
        radius_px: f32,
    },
    /// More than one contact.
    #[error("two contacts: a second one of {second_px} px beside the largest of {first_px} px")]
    TwoContacts {
        /// Area of the largest contact, px.
        first_px: usize,
        /// Area of the second, px.
        second_px: usize,
    },
    /// The contact is not a circle.
    #[error("not round: the contact overlaps its fitted circle by only {percent_overlap:.0} % (intersection over union)")]
    NotRound {
        /// Intersection over union of the contact and its fitted disc, percent.
        percent_overlap: f32,
    },
    /// The contact circle is (nearly) as wide as the ball: pressed past what the ball's
    /// geometry can tell.
    #[error("contact radius {contact_radius_px:.1} px reaches the ball's radius {ball_radius_px:.1} px (pressed too deep, or a ball of another size or a wrong --mm-per-px)")]
    WiderThanBall {
        /// Contact radius, px.
        contact_radius_px: f32,
        /// Ball radius, px.
        ball_radius_px: f32,
    },
}
