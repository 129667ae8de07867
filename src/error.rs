//! The library's error type.

use std::path::PathBuf;

/// Everything that can go wrong in tacflow's library code.
///
/// Errors that concern one input file name it, so that a command processing a
/// long sequence can say exactly which frame was bad.
///
/// Variants that wrap another library's error keep it as their [`std::error::Error::source`]
/// (print the chain, e.g. with `anyhow`'s `{:#}`, to see it). New variants may be added.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TacflowError {
    /// A file or folder could not be opened or read.
    #[error("cannot read {path}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },

    /// A file could not be decoded as an image (unknown format, corrupt or truncated data).
    #[error("cannot read image {path}")]
    ImageDecode {
        /// The file.
        path: PathBuf,
        /// The decoder's error.
        #[source]
        source: image::ImageError,
    },

    /// An image file ends early: a JPEG without its end-of-image marker, a PNG without its
    /// `IEND` chunk, a segment or chunk cut off (a partly written or truncated file).
    #[error("image {path} is truncated: {reason}")]
    TruncatedImage {
        /// The file.
        path: PathBuf,
        /// Where the data ends, in words.
        reason: String,
    },

    /// An image file's header gives another size than the reference frame's.
    #[error(
        "image {path} is {got_width}x{got_height} px but the reference is {want_width}x{want_height} px"
    )]
    ImageSize {
        /// The file.
        path: PathBuf,
        /// The file's width, px.
        got_width: u32,
        /// The file's height, px.
        got_height: u32,
        /// The reference's width, px.
        want_width: u32,
        /// The reference's height, px.
        want_height: u32,
    },

    /// A file could not be written.
    #[error("cannot write {path}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The writer's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },

    /// A frame's size differs from the reference frame's.
    #[error(
        "frame is {got_width}x{got_height} px but the reference is {want_width}x{want_height} px"
    )]
    FrameSize {
        /// The frame's width, px.
        got_width: u32,
        /// The frame's height, px.
        got_height: u32,
        /// The reference's width, px.
        want_width: u32,
        /// The reference's height, px.
        want_height: u32,
    },

    /// A frame buffer whose length does not match its stated size.
    #[error("frame buffer holds {got} bytes, {width}x{height} RGB8 needs {want}")]
    BufferLength {
        /// Bytes given.
        got: usize,
        /// Bytes needed.
        want: usize,
        /// The stated width, px.
        width: u32,
        /// The stated height, px.
        height: u32,
    },

    /// The frame is too small for the pipeline (it needs at least one dot and its surroundings).
    #[error(
        "frame of {width}x{height} px is too small (at least {min}x{min} px after downscaling)"
    )]
    FrameTooSmall {
        /// The frame's width, px.
        width: u32,
        /// The frame's height, px.
        height: u32,
        /// The smallest side the pipeline accepts, working px.
        min: u32,
    },

    /// Calibration found no usable marker lattice in the reference frame.
    #[error("no markers found in the reference frame: {0}")]
    NoMarkers(String),

    /// A configuration value is out of its range.
    #[error("invalid configuration: {0}")]
    Config(String),

    /// No GPU adapter could be found or opened (the reason, in words).
    #[error("no GPU adapter available: {0}")]
    NoAdapter(String),

    /// wgpu found no adapter.
    #[cfg(feature = "gpu")]
    #[error("no GPU adapter available (install a Vulkan driver, e.g. Mesa's lavapipe, or use the CPU backend)")]
    RequestAdapter(#[source] wgpu::RequestAdapterError),

    /// An adapter was found but no device could be opened on it.
    #[cfg(feature = "gpu")]
    #[error("no GPU adapter available: cannot open a device on {adapter}")]
    RequestDevice {
        /// The adapter's name.
        adapter: String,
        /// wgpu's error.
        #[source]
        source: wgpu::RequestDeviceError,
    },

    /// The GPU device failed (lost, out of memory, validation error). wgpu's own error is not
    /// `Sync`, so its description is kept as text.
    #[error("GPU error: {0}")]
    Gpu(String),

    /// Reading results back from the GPU failed.
    #[error("GPU readback failed: {0}")]
    Readback(String),
}

impl TacflowError {
    /// True for the errors of opening or running the GPU backend, as opposed to those of the
    /// reference frame or a frame (a face reports them as a backend problem).
    pub fn is_backend(&self) -> bool {
        match self {
            Self::NoAdapter(_) | Self::Gpu(_) | Self::Readback(_) => true,
            #[cfg(feature = "gpu")]
            Self::RequestAdapter(_) | Self::RequestDevice { .. } => true,
            _ => false,
        }
    }
}

/// Shorthand for results whose error is [`TacflowError`].
pub type Result<T, E = TacflowError> = std::result::Result<T, E>;
