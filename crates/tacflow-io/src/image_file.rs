//! Image files (PNG, JPEG) read as frames, with errors that name the file.
//!
//! Every loader here checks the file before it trusts the decoder: a JPEG must reach its
//! end-of-image marker ([`crate::jpeg::extent`], the one marker walker of this crate) and a PNG
//! its `IEND` chunk (some decoders fill a cut-off image with grey and report success), and the
//! image's size is read from its header and bounded before any pixel is decoded, so a
//! decompression bomb or a frame of the wrong size costs no memory.

use std::io::Cursor;
use std::path::Path;

use image::ImageDecoder;

use crate::error::{IoError, Result};
use crate::jpeg::{extent, Extent};
use crate::limits::{MAX_DECODE_BYTES, MAX_FRAME_SIDE};

/// Loads an image file (PNG or JPEG) as RGB8.
///
/// Errors name the file: unreadable ([`IoError::Read`]), cut off or missing its end
/// ([`IoError::TruncatedImage`]), undecodable or larger than [`MAX_FRAME_SIDE`] /
/// [`MAX_DECODE_BYTES`] ([`IoError::Image`]).
pub fn load_rgb(path: &Path) -> Result<image::RgbImage> {
    load(path, None)
}

/// Loads an image file as RGB8 after checking, from its header alone, that it is
/// `width` x `height` px; a frame of another size is [`IoError::ImageSize`] and is never
/// decoded. Use it for every frame once the reference's size is known.
pub fn load_rgb_expecting(path: &Path, width: u32, height: u32) -> Result<image::RgbImage> {
    load(path, Some((width, height)))
}

/// The width and height of an image file in px, read from its header (no pixel is decoded).
pub fn image_dimensions(path: &Path) -> Result<(u32, u32)> {
    let reader = image::ImageReader::open(path)
        .map_err(|source| read_error(path, source))?
        .with_guessed_format()
        .map_err(|source| read_error(path, source))?;
    reader.into_dimensions().map_err(|source| IoError::Image {
        path: path.to_path_buf(),
        source,
    })
}

/// The bytes of an image file, read only when it is a regular file and at most
/// [`MAX_DECODE_BYTES`] long (a compressed frame is never larger than the decoder may allocate
/// for its pixels): `/dev/zero`, a FIFO or a file that grows while it is read is refused
/// instead of read without end.
pub fn read_image_bytes(path: &Path) -> Result<Vec<u8>> {
    use std::io::Read;
    let file = std::fs::File::open(path).map_err(|source| read_error(path, source))?;
    let meta = file.metadata().map_err(|source| read_error(path, source))?;
    if !meta.is_file() {
        return Err(IoError::NotMedia {
            path: path.to_path_buf(),
            what: "it is not a regular file (a device, a FIFO or a socket)",
        });
    }
    let too_large = || IoError::Image {
        path: path.to_path_buf(),
        source: limit_error(),
    };
    if meta.len() > MAX_DECODE_BYTES {
        return Err(too_large());
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(MAX_DECODE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|source| read_error(path, source))?;
    if bytes.len() as u64 > MAX_DECODE_BYTES {
        return Err(too_large());
    }
    Ok(bytes)
}

fn read_error(path: &Path, source: std::io::Error) -> IoError {
    IoError::Read {
        path: path.to_path_buf(),
        source,
    }
}

fn load(path: &Path, expect: Option<(u32, u32)>) -> Result<image::RgbImage> {
    let decode = |source| IoError::Image {
        path: path.to_path_buf(),
        source,
    };
    let bytes = read_image_bytes(path)?;
    let format = image::guess_format(&bytes).map_err(decode)?;
    let truncated = |reason: String| IoError::TruncatedImage {
        path: path.to_path_buf(),
        reason,
    };
    match format {
        image::ImageFormat::Jpeg => jpeg_complete(&bytes).map_err(truncated)?,
        image::ImageFormat::Png => png_complete(&bytes).map_err(truncated)?,
        _ => {}
    }
    let mut reader = image::ImageReader::with_format(Cursor::new(&bytes[..]), format);
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_FRAME_SIDE);
    limits.max_image_height = Some(MAX_FRAME_SIDE);
    limits.max_alloc = Some(MAX_DECODE_BYTES);
    reader.limits(limits);
    let decoder = reader.into_decoder().map_err(decode)?;
    let (w, h) = decoder.dimensions();
    if let Some((want_width, want_height)) = expect {
        if (w, h) != (want_width, want_height) {
            return Err(IoError::ImageSize {
                path: path.to_path_buf(),
                got_width: w,
                got_height: h,
                want_width,
                want_height,
            });
        }
    }
    // The decoders treat `max_alloc` as a hint (the PNG decoder ignores it): bound the pixels
    // the header asks for here, before any is decoded.
    if decoder.total_bytes() > MAX_DECODE_BYTES {
        return Err(decode(limit_error()));
    }
    let img = image::DynamicImage::from_decoder(decoder).map_err(decode)?;
    Ok(img.to_rgb8())
}

fn limit_error() -> image::ImageError {
    image::ImageError::Limits(image::error::LimitError::from_kind(
        image::error::LimitErrorKind::InsufficientMemory,
    ))
}

/// Checks that JPEG data runs from its start-of-image to its end-of-image marker: every
/// segment whole, and the entropy-coded data after each start-of-scan followed by a marker
/// (the walk of [`extent`]).
pub fn jpeg_complete(b: &[u8]) -> std::result::Result<(), String> {
    match extent(b) {
        Extent::Complete { .. } => Ok(()),
        Extent::NeedMore => Err(format!(
            "the data ends at byte {} before the end-of-image marker",
            b.len()
        )),
        Extent::Corrupt { reason, .. } => Err(reason),
    }
}

/// Checks that PNG data holds whole chunks up to its `IEND` chunk.
pub fn png_complete(b: &[u8]) -> std::result::Result<(), String> {
    const SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    if b.len() < 8 || b[..8] != SIGNATURE {
        return Err("no PNG signature".into());
    }
    let mut i = 8usize;
    loop {
        if i + 8 > b.len() {
            return Err(format!(
                "the data ends at byte {} before the IEND chunk",
                b.len()
            ));
        }
        let len = u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]) as usize;
        let kind = &b[i + 4..i + 8];
        let end = i.saturating_add(12).saturating_add(len);
        if end > b.len() {
            return Err(format!(
                "the chunk {} at byte {i} is cut off ({len} bytes of data, {} left)",
                String::from_utf8_lossy(kind),
                b.len() - i - 8
            ));
        }
        if kind == b"IEND" {
            return Ok(());
        }
        i = end;
    }
}
