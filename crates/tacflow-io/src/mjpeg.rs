//! Raw MJPEG streams: concatenated JPEG images in a file, a pipe or stdin, split at their
//! markers (no container). A truncated image is reported and the stream goes on at the next SOI.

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
    /// A broken image (truncated, garbage), with the reason.
    Corrupt(String),
}

/// Splits a byte stream into JPEG images.
pub struct MjpegSplitter<R> {
    reader: R,
    buf: Vec<u8>,
    start: usize,
    eof: bool,
}

impl<R: Read> MjpegSplitter<R> {
    /// Splits the stream `reader`.
    pub fn new(reader: R) -> Self {
        Self {
            reader,
            buf: Vec::new(),
            start: 0,
            eof: false,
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

    /// The next image, `Ok(None)` at the end of the stream.
    pub fn next_piece(&mut self) -> std::io::Result<Option<Piece>> {
        loop {
            // Skip to the next SOI.
            let rest = &self.buf[self.start..];
            match rest.windows(2).position(|w| w == [0xFF, 0xD8]) {
                Some(p) => self.start += p,
                None => {
                    let keep = usize::from(rest.last() == Some(&0xFF));
                    let garbage = rest.len() - keep;
                    self.start += garbage;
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
                    self.start += resume_at.max(1);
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
