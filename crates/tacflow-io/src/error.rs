//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong while opening or reading a frame source.
///
/// Errors that concern one file or device name it; I/O errors keep their source.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// An image file the core's loader refused (unreadable, truncated, too large, undecodable).
    #[error(transparent)]
    Frame(#[from] tacflow::TacflowError),

    /// A file or folder could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file or folder.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// An image file could not be decoded.
    #[error("cannot decode image {path}: {source}")]
    Image {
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
    /// A JPEG frame is corrupt or truncated (it is never half-decoded).
    #[error("corrupt JPEG: {0}")]
    Jpeg(String),
    /// A file is not a readable MJPEG AVI.
    #[error("{path}: not a readable MJPEG AVI: {reason}")]
    Avi {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A file is not a readable MCAP recording of images.
    #[error("{path}: not a readable MCAP image recording: {reason}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The MCAP reader failed inside a file (a damaged record, a compression tacflow does not
    /// read).
    #[cfg(feature = "mcap")]
    #[error("{path}: reading the MCAP file failed")]
    McapRead {
        /// The file.
        path: PathBuf,
        /// What the reader said.
        #[source]
        source: mcap::McapError,
    },
    /// Writing an MCAP recording failed.
    #[cfg(feature = "mcap")]
    #[error("cannot write {path}")]
    McapWrite {
        /// The file.
        path: PathBuf,
        /// What the writer said.
        #[source]
        source: mcap::McapError,
    },
    /// The `ffmpeg`/`ffprobe` programs are needed and not on PATH.
    #[error(
        "{path}: reading this format needs the `{program}` program, which is not on PATH \
         (Debian/Ubuntu: `apt-get install ffmpeg`; other systems: install FFmpeg)"
    )]
    FfmpegMissing {
        /// The video file.
        path: PathBuf,
        /// `ffmpeg` or `ffprobe`.
        program: &'static str,
    },
    /// A file given as a frame source that is neither an image nor a video (a text file).
    #[error("{path} is not an image or a video: {what}")]
    NotMedia {
        /// The file.
        path: PathBuf,
        /// Why, in words.
        what: &'static str,
    },
    /// ffmpeg or ffprobe ran and failed.
    #[error("{path}: ffmpeg failed: {message}")]
    Ffmpeg {
        /// The video file.
        path: PathBuf,
        /// Its stderr, or what went wrong.
        message: String,
    },
    /// A camera device does not exist.
    #[error("camera {device}: no such device{hint}")]
    DeviceMissing {
        /// Path or name as given.
        device: String,
        /// The devices that exist, as a sentence starting with "; " (or empty).
        hint: String,
    },
    /// A camera is opened by another program.
    #[error("camera {device} is busy (another program is using it); it offers: {offers}")]
    DeviceBusy {
        /// The device.
        device: String,
        /// The formats it lists.
        offers: String,
    },
    /// A camera offers no format this crate can decode at the requested size.
    #[error("camera {device} has no usable format ({wanted}); it offers: {offers}")]
    NoUsableFormat {
        /// The device.
        device: String,
        /// What was asked for.
        wanted: String,
        /// The formats it lists.
        offers: String,
    },
    /// A camera failed (ioctl error, unplugged and not back).
    #[error("camera {device}: {source}")]
    Device {
        /// The device.
        device: String,
        /// What the driver said.
        #[source]
        source: std::io::Error,
    },
    /// A source argument that names nothing this crate can read.
    #[error("{0}")]
    Spec(String),
    /// A camera preset name that no preset has.
    #[error("unknown preset {name:?} (known: {known})")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// The known presets' names, comma-separated.
        known: String,
    },
    /// A frame whose size differs from the stream's.
    #[error("frame {sequence} is {got_width}x{got_height} px, the stream is {want_width}x{want_height} px")]
    FrameSize {
        /// Sequence number of the frame.
        sequence: u64,
        /// Its width, px.
        got_width: u32,
        /// Its height, px.
        got_height: u32,
        /// The stream's width, px.
        want_width: u32,
        /// The stream's height, px.
        want_height: u32,
    },
    /// The worker thread that decodes frames stopped unexpectedly.
    #[error("the frame decoding thread stopped: {0}")]
    Worker(String),
}

/// Shorthand for results whose error is [`IoError`].
pub type Result<T, E = IoError> = std::result::Result<T, E>;
