//! Raw MJPEG streams: concatenated JPEG images in a file, a pipe or stdin, split at their
//! markers (no container). A truncated image is reported and the stream goes on at the next SOI.
//!
//! Pieces are numbered by the stream's readers, so what counts as a frame decides every later
//! sequence number: a broken image counts once when it holds a frame header or a scan, and the
//! rest of its bytes up to its EOI belong to it; stray `FF D8` bytes that start nothing of a
//! frame are [`Piece::Stray`] (no frame, no number); and bytes without an SOI that end in an
//! EOI are a frame that lost its SOI, reported as one broken frame.

use std::io::Read;

use crate::jpeg::{extent, Extent};

/// Bytes read from the stream at a time.
const READ_CHUNK: usize = 1 << 16;
/// A JPEG larger than this (bytes) is taken as garbage: 4x a 3280 x 2464 frame at high quality.
const MAX_FRAME_BYTES: usize = 64 << 20;

/// One piece of a split stream.
#[derive(Debug)]
pub enum Piece {
    /// A complete JPEG image.
    Jpeg(Vec<u8>),
    /// A broken image (truncated, garbage), with the reason: one frame of the stream lost.
    Corrupt(String),
    /// Bytes that hold no frame (a stray `FF D8` followed by no frame header or scan), with
    /// the reason: not a frame of the stream.
    Stray(String),
}

/// The bytes hold a frame header (SOF0-SOF3) or a scan: the start of an image, not stray bytes.
fn holds_frame(bytes: &[u8]) -> bool {
    bytes
        .windows(2)
        .any(|w| w[0] == 0xFF && matches!(w[1], 0xC0..=0xC3 | 0xDA))
}

/// The bytes hold an EOI marker.
fn holds_eoi(bytes: &[u8]) -> bool {
    bytes.windows(2).any(|w| w == [0xFF, 0xD9])
}

/// Splits a byte stream into JPEG images.
pub struct MjpegSplitter<R> {
    reader: R,
    buf: Vec<u8>,
    start: usize,
    eof: bool,
    /// A broken image was reported: the bytes up to the next EOI are its own.
    damaged_tail: bool,
}

impl<R: Read> MjpegSplitter<R> {
    /// Splits the stream `reader`.
    pub fn new(reader: R) -> Self {
        Self {
            reader,
            buf: Vec::new(),
            start: 0,
            eof: false,
            damaged_tail: false,
        }
    }

    fn fill(&mut self) -> std::io::Result<bool> {
        if self.eof {
            return Ok(false);
        }
        if self.start > 0 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        let old = self.buf.len();
        self.buf.resize(old + READ_CHUNK, 0);
        let n = loop {
            match self.reader.read(&mut self.buf[old..]) {
                Ok(n) => break n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    self.buf.truncate(old);
                    return Err(e);
                }
            }
        };
        self.buf.truncate(old + n);
        if n == 0 {
            self.eof = true;
        }
        Ok(n > 0)
    }

    /// Passes `n` bytes without an SOI: the rest of a broken image already reported, up to its
    /// EOI, or else, when they end in an EOI, a frame that lost its SOI (returned).
    fn skip_garbage(&mut self, n: usize) -> Option<Piece> {
        let garbage = &self.buf[self.start..self.start + n];
        self.start += n;
        if !holds_eoi(garbage) {
            return None;
        }
        if std::mem::take(&mut self.damaged_tail) {
            return None;
        }
        Some(Piece::Corrupt(format!(
            "{n} bytes without an SOI ending in an EOI: a frame that lost its SOI"
        )))
    }

    /// The next image, `Ok(None)` at the end of the stream.
    pub fn next_piece(&mut self) -> std::io::Result<Option<Piece>> {
        loop {
            // Skip to the next SOI.
            let rest = &self.buf[self.start..];
            match rest.windows(2).position(|w| w == [0xFF, 0xD8]) {
                Some(p) => {
                    let lost = self.skip_garbage(p);
                    if let Some(piece) = lost {
                        return Ok(Some(piece));
                    }
                }
                None => {
                    let keep = usize::from(rest.last() == Some(&0xFF));
                    let garbage = rest.len() - keep;
                    if let Some(piece) = self.skip_garbage(garbage) {
                        return Ok(Some(piece));
                    }
                    if !self.fill()? {
                        return Ok(None);
                    }
                    continue;
                }
            }
            match extent(&self.buf[self.start..]) {
                Extent::Complete { end, .. } => {
                    let img = self.buf[self.start..self.start + end].to_vec();
                    self.start += end;
                    self.damaged_tail = false;
                    return Ok(Some(Piece::Jpeg(img)));
                }
                // Read on until the new bytes hold an EOI marker: only then can the image be
                // complete, so it is walked again only then (walking it after every read made a
                // long image quadratic: 60 MB took minutes).
                Extent::NeedMore => loop {
                    if self.buf.len() - self.start > MAX_FRAME_BYTES {
                        self.start += 2;
                        return Ok(Some(Piece::Corrupt(format!(
                            "no end of image within {MAX_FRAME_BYTES} bytes"
                        ))));
                    }
                    // Relative to the image's start, which `fill` may move.
                    let seen = self.buf.len() - self.start;
                    if !self.fill()? {
                        let n = self.buf.len() - self.start;
                        self.start = self.buf.len();
                        return Ok(Some(Piece::Corrupt(format!(
                            "the stream ends inside an image ({n} bytes, no EOI marker)"
                        ))));
                    }
                    let new = &self.buf[self.start + seen.saturating_sub(1)..];
                    if new.windows(2).any(|w| w == [0xFF, 0xD9]) {
                        break;
                    }
                },
                Extent::Corrupt { reason, resume_at } => {
                    let end = self.start + resume_at.max(1);
                    let piece = &self.buf[self.start..end];
                    self.start = end;
                    if !holds_frame(piece) {
                        return Ok(Some(Piece::Stray(format!(
                            "{} stray bytes from an SOI, no frame: {reason}",
                            piece.len()
                        ))));
                    }
                    self.damaged_tail = true;
                    return Ok(Some(Piece::Corrupt(reason)));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A JPEG whose scan never ends (its EOI cut off, tens of MB of scan bytes after it) is read
    /// in linear time: the image is walked again only when new bytes hold an EOI marker.
    #[test]
    fn a_long_image_without_its_end_is_split_in_linear_time() {
        let img =
            image::RgbImage::from_fn(64, 48, |x, y| image::Rgb([x as u8 * 4, y as u8 * 5, 90]));
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
            .encode_image(&img)
            .unwrap();
        let mut stream = jpeg.clone();
        stream.truncate(stream.len() - 2);
        stream.resize(stream.len() + (48 << 20), 0x55);
        // A whole image after it is still found.
        stream.extend_from_slice(&jpeg);
        let t = std::time::Instant::now();
        let mut split = MjpegSplitter::new(std::io::Cursor::new(stream));
        let first = split.next_piece().unwrap().unwrap();
        let second = split.next_piece().unwrap().unwrap();
        let took = t.elapsed();
        assert!(matches!(first, Piece::Corrupt(_)), "{first:?}");
        assert!(
            matches!(second, Piece::Jpeg(ref j) if *j == jpeg),
            "{second:?}"
        );
        assert!(took < std::time::Duration::from_secs(5), "took {took:?}");
    }
}
