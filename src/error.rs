//! The library's error type.

use std::path::PathBuf;

/// Everything that can go wrong in tacflow's library code.
///
/// Errors that concern one input file name it, so that a command processing a
/// long sequence can say exactly which frame was bad.
#[derive(Debug, thiserror::Error)]
pub enum TacflowError {
    /// A file could not be read or decoded as an image.
    #[error("cannot read image {path}: {reason}")]
    ImageRead { path: PathBuf, reason: String },

    /// A file could not be written.
    #[error("cannot write {path}: {reason}")]
    Write { path: PathBuf, reason: String },

    /// A frame's size differs from the reference frame's.
    #[error(
        "frame is {got_width}x{got_height} px but the reference is {want_width}x{want_height} px"
    )]
    FrameSize {
        got_width: u32,
        got_height: u32,
        want_width: u32,
        want_height: u32,
    },

    /// A frame buffer whose length does not match its stated size.
    #[error("frame buffer holds {got} bytes, {width}x{height} RGB8 needs {want}")]
    BufferLength {
        got: usize,
        want: usize,
        width: u32,
        height: u32,
    },

    /// The frame is too small for the pipeline (it needs at least one dot and its surroundings).
    #[error(
        "frame of {width}x{height} px is too small (at least {min}x{min} px after downscaling)"
    )]
    FrameTooSmall { width: u32, height: u32, min: u32 },

    /// Calibration found no usable marker lattice in the reference frame.
    #[error("no markers found in the reference frame: {0}")]
    NoMarkers(String),

    /// A configuration value is out of its range.
    #[error("invalid configuration: {0}")]
    Config(String),

    /// No GPU adapter could be found or opened.
    #[error("no GPU adapter available: {0}")]
    NoAdapter(String),

    /// The GPU device failed (lost, out of memory, validation error).
    #[error("GPU error: {0}")]
    Gpu(String),

    /// Reading results back from the GPU failed.
    #[error("GPU readback failed: {0}")]
    Readback(String),
}

/// Shorthand for results whose error is [`TacflowError`].
pub type Result<T, E = TacflowError> = std::result::Result<T, E>;
