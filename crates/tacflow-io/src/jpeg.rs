//! JPEG structure checks, the standard Huffman tables of UVC MJPEG, and DCT-scaled decoding.
//!
//! Every frame is checked structurally before it is decoded: it must start with SOI, carry a
//! frame header, and its last scan must end in an EOI marker. Decoders fill a truncated scan
//! with zeros (libjpeg's "premature end of data segment" is only a warning), which would give a
//! half-grey frame with plausible-looking numbers; here a frame without EOI is an error, and
//! so is one whose scan does not decode cleanly to that EOI ([`crate::jpeg_check`]).

use image::RgbImage;

use crate::error::{IoError, Result};
use crate::jpeg_check::{check_scan, ScanCheck};

/// Reduction of the 8x8 inverse DCT: a frame decodes at 1/1, 1/2, 1/4 or 1/8 of its size
/// without computing the full-size pixels first.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DctScale {
    /// Full size.
    #[default]
    Full,
    /// Half width and height.
    Half,
    /// Quarter width and height.
    Quarter,
    /// Eighth width and height (a 3280 x 2464 frame arrives at 410 x 308).
    Eighth,
}

impl DctScale {
    /// The divisor of width and height.
    pub fn divisor(self) -> u32 {
        match self {
            DctScale::Full => 1,
            DctScale::Half => 2,
            DctScale::Quarter => 4,
            DctScale::Eighth => 8,
        }
    }

    /// The scale of a divisor of width and height: 1, 2, 4 or 8.
    pub fn from_divisor(divisor: u32) -> Option<Self> {
        [Self::Full, Self::Half, Self::Quarter, Self::Eighth]
            .into_iter()
            .find(|s| s.divisor() == divisor)
    }

    /// Parses `1`, `1/2`, `1/4` or `1/8`.
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim() {
            "1" | "1/1" => Some(DctScale::Full),
            "1/2" => Some(DctScale::Half),
            "1/4" => Some(DctScale::Quarter),
            "1/8" => Some(DctScale::Eighth),
            _ => None,
        }
    }

    /// Size of a `width` x `height` frame at this scale (rounded up, as the IDCT does), px.
    pub fn apply(self, width: u32, height: u32) -> (u32, u32) {
        let d = self.divisor();
        (width.div_ceil(d), height.div_ceil(d))
    }
}

/// Where a complete JPEG ends in a buffer, or why it is not complete.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Extent {
    /// A complete image occupies `data[..end]`.
    Complete {
        /// One past its EOI marker.
        end: usize,
        /// It carries its own Huffman tables (UVC MJPEG frames do not).
        has_huffman_tables: bool,
        /// Offset of its first SOS marker (where missing tables are inserted).
        first_scan: usize,
    },
    /// The buffer ends before the image does; more data may complete it.
    NeedMore,
    /// The image is broken; a scanner looking for the next frame can resume at `resume_at`
    /// (a new SOI marker found inside it, or the end of the buffer).
    Corrupt {
        /// What is wrong, in words.
        reason: String,
        /// Offset to look for the next image from.
        resume_at: usize,
    },
}

const SOI: u8 = 0xD8;
const EOI: u8 = 0xD9;
const SOS: u8 = 0xDA;
const DHT: u8 = 0xC4;

/// Walks the markers of the JPEG at the start of `data` and finds where it ends.
pub fn extent(data: &[u8]) -> Extent {
    let n = data.len();
    if n < 2 {
        return Extent::NeedMore;
    }
    if data[0] != 0xFF || data[1] != SOI {
        return Extent::Corrupt {
            reason: "does not start with an SOI marker".into(),
            resume_at: 1,
        };
    }
    let mut pos = 2;
    let mut has_frame = false;
    let mut has_dht = false;
    let mut first_scan = None;
    loop {
        // Marker: 0xFF, optional fill 0xFF bytes, then the code.
        if pos >= n {
            return Extent::NeedMore;
        }
        if data[pos] != 0xFF {
            return Extent::Corrupt {
                reason: format!("expected a marker at byte {pos}"),
                resume_at: pos,
            };
        }
        while pos < n && data[pos] == 0xFF {
            pos += 1;
        }
        if pos >= n {
            return Extent::NeedMore;
        }
        let code = data[pos];
        let marker_at = pos - 1;
        pos += 1;
        match code {
            EOI => {
                if first_scan.is_none() {
                    return Extent::Corrupt {
                        reason: "EOI before any image data".into(),
                        resume_at: pos,
                    };
                }
                return Extent::Complete {
                    end: pos,
                    has_huffman_tables: has_dht,
                    first_scan: first_scan.unwrap_or(0),
                };
            }
            SOI => {
                return Extent::Corrupt {
                    reason: "a new image starts before this one ended (truncated frame)".into(),
                    resume_at: marker_at,
                }
            }
            0x01 | 0xD0..=0xD7 => continue,
            _ => {}
        }
        if pos + 2 > n {
            return Extent::NeedMore;
        }
        let len = u16::from_be_bytes([data[pos], data[pos + 1]]) as usize;
        if len < 2 {
            return Extent::Corrupt {
                reason: format!("segment length {len} at byte {pos}"),
                resume_at: pos,
            };
        }
        let seg_end = pos + len;
        if seg_end > n {
            return Extent::NeedMore;
        }
        match code {
            0xC0..=0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF => has_frame = true,
            DHT => has_dht = true,
            _ => {}
        }
        pos = seg_end;
        if code != SOS {
            continue;
        }
        if !has_frame {
            return Extent::Corrupt {
                reason: "scan before any frame header".into(),
                resume_at: pos,
            };
        }
        first_scan.get_or_insert(marker_at);
        // Entropy-coded data: 0xFF is followed by 0x00 (stuffing), RSTn, fill, or a marker.
        loop {
            match data[pos..].iter().position(|&b| b == 0xFF) {
                None => return Extent::NeedMore,
                Some(off) => pos += off,
            }
            if pos + 1 >= n {
                return Extent::NeedMore;
            }
            match data[pos + 1] {
                0x00 | 0xD0..=0xD7 => pos += 2,
                0xFF => pos += 1,
                _ => break,
            }
        }
    }
}

/// Checks that `data` starts with one complete JPEG (bytes after its EOI, such as the padding
/// UVC drivers leave, are ignored) and returns its extent.
pub fn check_complete(data: &[u8]) -> Result<Extent> {
    match extent(data) {
        // Bytes after EOI (UVC padding) are ignored: the image itself is whole.
        e @ Extent::Complete { .. } => Ok(e),
        Extent::NeedMore => Err(IoError::Jpeg(
            "premature end of data: no EOI marker (truncated frame)".into(),
        )),
        Extent::Corrupt { reason, .. } => Err(IoError::Jpeg(reason)),
    }
}

/// Bits (codes per length 1..=16) and values of the four tables of JPEG Annex K.3, which UVC
/// MJPEG frames use without storing them (USB Video Class payload spec, after AVI1 MJPEG).
const STD_TABLES: [(u8, &[u8; 16], &[u8]); 4] = [
    (
        0x00,
        &[0, 1, 5, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0],
        &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11],
    ),
    (
        0x01,
        &[0, 3, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0],
        &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11],
    ),
    (
        0x10,
        &[0, 2, 1, 3, 3, 2, 4, 3, 5, 5, 4, 4, 0, 0, 1, 0x7D],
        &[
            0x01, 0x02, 0x03, 0x00, 0x04, 0x11, 0x05, 0x12, 0x21, 0x31, 0x41, 0x06, 0x13, 0x51,
            0x61, 0x07, 0x22, 0x71, 0x14, 0x32, 0x81, 0x91, 0xA1, 0x08, 0x23, 0x42, 0xB1, 0xC1,
            0x15, 0x52, 0xD1, 0xF0, 0x24, 0x33, 0x62, 0x72, 0x82, 0x09, 0x0A, 0x16, 0x17, 0x18,
            0x19, 0x1A, 0x25, 0x26, 0x27, 0x28, 0x29, 0x2A, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39,
            0x3A, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48, 0x49, 0x4A, 0x53, 0x54, 0x55, 0x56, 0x57,
            0x58, 0x59, 0x5A, 0x63, 0x64, 0x65, 0x66, 0x67, 0x68, 0x69, 0x6A, 0x73, 0x74, 0x75,
            0x76, 0x77, 0x78, 0x79, 0x7A, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89, 0x8A, 0x92,
            0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9A, 0xA2, 0xA3, 0xA4, 0xA5, 0xA6, 0xA7,
            0xA8, 0xA9, 0xAA, 0xB2, 0xB3, 0xB4, 0xB5, 0xB6, 0xB7, 0xB8, 0xB9, 0xBA, 0xC2, 0xC3,
            0xC4, 0xC5, 0xC6, 0xC7, 0xC8, 0xC9, 0xCA, 0xD2, 0xD3, 0xD4, 0xD5, 0xD6, 0xD7, 0xD8,
            0xD9, 0xDA, 0xE1, 0xE2, 0xE3, 0xE4, 0xE5, 0xE6, 0xE7, 0xE8, 0xE9, 0xEA, 0xF1, 0xF2,
            0xF3, 0xF4, 0xF5, 0xF6, 0xF7, 0xF8, 0xF9, 0xFA,
        ],
    ),
    (
        0x11,
        &[0, 2, 1, 2, 4, 4, 3, 4, 7, 5, 4, 4, 0, 1, 2, 0x77],
        &[
            0x00, 0x01, 0x02, 0x03, 0x11, 0x04, 0x05, 0x21, 0x31, 0x06, 0x12, 0x41, 0x51, 0x07,
            0x61, 0x71, 0x13, 0x22, 0x32, 0x81, 0x08, 0x14, 0x42, 0x91, 0xA1, 0xB1, 0xC1, 0x09,
            0x23, 0x33, 0x52, 0xF0, 0x15, 0x62, 0x72, 0xD1, 0x0A, 0x16, 0x24, 0x34, 0xE1, 0x25,
            0xF1, 0x17, 0x18, 0x19, 0x1A, 0x26, 0x27, 0x28, 0x29, 0x2A, 0x35, 0x36, 0x37, 0x38,
            0x39, 0x3A, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48, 0x49, 0x4A, 0x53, 0x54, 0x55, 0x56,
            0x57, 0x58, 0x59, 0x5A, 0x63, 0x64, 0x65, 0x66, 0x67, 0x68, 0x69, 0x6A, 0x73, 0x74,
            0x75, 0x76, 0x77, 0x78, 0x79, 0x7A, 0x82, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89,
            0x8A, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9A, 0xA2, 0xA3, 0xA4, 0xA5,
            0xA6, 0xA7, 0xA8, 0xA9, 0xAA, 0xB2, 0xB3, 0xB4, 0xB5, 0xB6, 0xB7, 0xB8, 0xB9, 0xBA,
            0xC2, 0xC3, 0xC4, 0xC5, 0xC6, 0xC7, 0xC8, 0xC9, 0xCA, 0xD2, 0xD3, 0xD4, 0xD5, 0xD6,
            0xD7, 0xD8, 0xD9, 0xDA, 0xE2, 0xE3, 0xE4, 0xE5, 0xE6, 0xE7, 0xE8, 0xE9, 0xEA, 0xF2,
            0xF3, 0xF4, 0xF5, 0xF6, 0xF7, 0xF8, 0xF9, 0xFA,
        ],
    ),
];

/// The DHT segment (marker included) holding the four standard tables.
pub fn standard_dht_segment() -> Vec<u8> {
    let body: usize = STD_TABLES.iter().map(|(_, _, v)| 1 + 16 + v.len()).sum();
    let mut seg = Vec::with_capacity(4 + body);
    seg.extend_from_slice(&[0xFF, DHT]);
    seg.extend_from_slice(&((body + 2) as u16).to_be_bytes());
    for (class_id, bits, vals) in STD_TABLES {
        seg.push(class_id);
        seg.extend_from_slice(bits);
        seg.extend_from_slice(vals);
    }
    seg
}

/// Removes every DHT segment before the first scan (what a UVC camera sends). For tests and
/// for writing UVC-style streams.
pub fn strip_huffman_tables(data: &[u8]) -> Result<Vec<u8>> {
    let Extent::Complete { first_scan, .. } = check_complete(data)? else {
        unreachable!("check_complete returns Complete or an error")
    };
    let mut out = Vec::with_capacity(data.len());
    out.extend_from_slice(&data[..2]);
    let mut pos = 2;
    while pos < first_scan {
        let len = u16::from_be_bytes([data[pos + 2], data[pos + 3]]) as usize;
        if data[pos + 1] != DHT {
            out.extend_from_slice(&data[pos..pos + 2 + len]);
        }
        pos += 2 + len;
    }
    out.extend_from_slice(&data[first_scan..]);
    Ok(out)
}

/// Options of the image crate's zune-jpeg decoder as `crate::load_rgb` sets them
/// (image 0.25's `new_zune_decoder`: lenient mode, the loader's side limit), with RGB output.
fn zune_options() -> zune_jpeg::zune_core::options::DecoderOptions {
    zune_jpeg::zune_core::options::DecoderOptions::default()
        .set_strict_mode(false)
        .set_max_width(crate::limits::MAX_FRAME_SIDE as usize)
        .set_max_height(crate::limits::MAX_FRAME_SIDE as usize)
        .jpeg_set_out_colorspace(zune_jpeg::zune_core::colorspace::ColorSpace::RGB)
}

/// A full-size decode giving the pixels of `crate::load_rgb` (the image crate's
/// zune-jpeg decoder), so a JPEG gives the same features from a recording as from its file.
///
/// The image crate parses the headers three times, zeroes and copies the pixels once more
/// each, and converts to RGB8 by copying; here colour images (YCbCr, RGB, CMYK: what image
/// also decodes to RGB8) take one header parse and one decode into the frame's buffer. Grey
/// and alpha images, which image decodes to another colour type first, go through image itself.
fn decode_full(bytes: &[u8]) -> Result<RgbImage> {
    use zune_jpeg::zune_core::bytestream::ZCursor;
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    let jpeg_error = |e: zune_jpeg::errors::DecodeErrors| IoError::Jpeg(e.to_string());
    let mut dec = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(bytes), zune_options());
    dec.decode_headers().map_err(jpeg_error)?;
    let (w, h) = dec
        .dimensions()
        .ok_or_else(|| IoError::Jpeg("no frame header".into()))?;
    let (w, h) = (w as u32, h as u32);
    crate::limits::check_decode_limit(w, h)?;
    let input = dec
        .input_colorspace()
        .ok_or_else(|| IoError::Jpeg("no frame header".into()))?;
    if matches!(
        input,
        ColorSpace::Luma | ColorSpace::LumaA | ColorSpace::RGBA
    ) {
        // image keeps these colour types and converts to RGB8 afterwards.
        let d = image::codecs::jpeg::JpegDecoder::new(std::io::Cursor::new(bytes))
            .map_err(|e| IoError::Jpeg(e.to_string()))?;
        return image::DynamicImage::from_decoder(d)
            .map(|img| img.into_rgb8())
            .map_err(|e| IoError::Jpeg(e.to_string()));
    }
    let mut px = vec![0u8; w as usize * h as usize * 3];
    dec.decode_into(&mut px).map_err(jpeg_error)?;
    RgbImage::from_raw(w, h, px).ok_or_else(|| IoError::Jpeg("bad buffer size".into()))
}

/// A JPEG decoder that checks frames first and decodes them at a DCT scale.
#[derive(Clone, Debug, Default)]
pub struct JpegDecoder {
    /// The IDCT reduction applied to every frame.
    pub scale: DctScale,
    scratch: Vec<u8>,
    /// The 1/8 DC decoder's buffers, kept from frame to frame.
    dc: crate::jpeg_dc::Scratch,
}

impl JpegDecoder {
    /// A decoder at `scale`.
    pub fn new(scale: DctScale) -> Self {
        Self {
            scale,
            scratch: Vec::new(),
            dc: crate::jpeg_dc::Scratch::default(),
        }
    }

    /// Decodes one complete JPEG to RGB8 at [`Self::scale`]. Missing Huffman tables (UVC MJPEG)
    /// are supplied; a truncated or corrupt frame is an error, never a partial image, and so is
    /// a frame whose entropy-coded data does not decode cleanly to its EOI (damaged data, a
    /// restart marker out of order, bytes left after the last block: [`crate::jpeg_check`]).
    pub fn decode(&mut self, data: &[u8]) -> Result<RgbImage> {
        let Extent::Complete {
            end,
            has_huffman_tables,
            first_scan,
        } = check_complete(data)?
        else {
            unreachable!("check_complete returns Complete or an error")
        };
        let bytes: &[u8] = if has_huffman_tables {
            &data[..end]
        } else {
            self.scratch.clear();
            self.scratch.extend_from_slice(&data[..first_scan]);
            self.scratch.extend_from_slice(&standard_dht_segment());
            self.scratch.extend_from_slice(&data[first_scan..end]);
            &self.scratch
        };
        if self.scale == DctScale::Eighth {
            // The DC coefficients alone, the same pixels as the general decoder below, which
            // takes the frames this one leaves to it. It decodes only scans that are clean to
            // their EOI, so its frames need no further check.
            if let Some(img) = crate::jpeg_dc::decode_eighth(bytes, &mut self.dc) {
                return Ok(img);
            }
        }
        // The decoders below fill damaged data in with shifted or grey blocks: such a frame is
        // refused, never decoded into plausible-looking pixels.
        if let ScanCheck::Damaged(why) = check_scan(bytes) {
            return Err(IoError::Jpeg(format!("damaged JPEG data: {why}")));
        }
        if self.scale == DctScale::Full {
            return decode_full(bytes);
        }
        decode_scaled(bytes, self.scale)
    }
}

/// `jpeg-decoder`'s DCT-scaled decode (1/2, 1/4, 1/8), RGB8; grey frames repeated into the
/// three channels.
pub(crate) fn decode_scaled(bytes: &[u8], scale: DctScale) -> Result<RgbImage> {
    let mut dec = jpeg_decoder::Decoder::new(bytes);
    dec.read_info().map_err(|e| IoError::Jpeg(e.to_string()))?;
    let info = dec
        .info()
        .ok_or_else(|| IoError::Jpeg("no frame header".into()))?;
    let (w, h) = scale.apply(u32::from(info.width), u32::from(info.height));
    crate::limits::check_decode_limit(w, h)?;
    let (ow, oh) = dec
        .scale(w as u16, h as u16)
        .map_err(|e| IoError::Jpeg(e.to_string()))?;
    let px = dec.decode().map_err(|e| IoError::Jpeg(e.to_string()))?;
    let (ow, oh) = (u32::from(ow), u32::from(oh));
    let n = ow as usize * oh as usize;
    let rgb = match info.pixel_format {
        jpeg_decoder::PixelFormat::RGB24 => px,
        jpeg_decoder::PixelFormat::L8 => px.iter().flat_map(|&g| [g, g, g]).collect(),
        other => {
            return Err(IoError::Jpeg(format!(
                "pixel format {other:?} is not supported (RGB or grey only)"
            )))
        }
    };
    if rgb.len() != n * 3 {
        return Err(IoError::Jpeg(format!(
            "decoder returned {} bytes for {ow}x{oh}",
            rgb.len()
        )));
    }
    RgbImage::from_raw(ow, oh, rgb).ok_or_else(|| IoError::Jpeg("bad buffer size".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_jpeg() -> Vec<u8> {
        let img = RgbImage::from_fn(64, 48, |x, y| {
            image::Rgb([(x * 4) as u8, (y * 5) as u8, 90])
        });
        let mut buf = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, 90)
            .encode_image(&img)
            .unwrap();
        buf
    }

    #[test]
    fn a_whole_jpeg_is_complete_and_every_prefix_is_not() {
        let j = sample_jpeg();
        assert!(
            matches!(extent(&j), Extent::Complete { end, has_huffman_tables: true, .. } if end == j.len())
        );
        for cut in [1, 10, j.len() / 2, j.len() - 1] {
            assert_eq!(extent(&j[..cut]), Extent::NeedMore, "cut at {cut}");
            assert!(JpegDecoder::default().decode(&j[..cut]).is_err());
        }
    }

    #[test]
    fn frames_without_huffman_tables_decode_like_the_original() {
        let j = sample_jpeg();
        let stripped = strip_huffman_tables(&j).unwrap();
        assert!(stripped.len() < j.len());
        assert!(matches!(
            extent(&stripped),
            Extent::Complete {
                has_huffman_tables: false,
                ..
            }
        ));
        let mut d = JpegDecoder::default();
        assert_eq!(d.decode(&j).unwrap(), d.decode(&stripped).unwrap());
    }

    #[test]
    fn dct_scale_shrinks_the_frame() {
        let j = sample_jpeg();
        let img = JpegDecoder::new(DctScale::Eighth).decode(&j).unwrap();
        assert_eq!(img.dimensions(), (8, 6));
        let img = JpegDecoder::new(DctScale::Half).decode(&j).unwrap();
        assert_eq!(img.dimensions(), (32, 24));
    }
}

#[cfg(test)]
mod dc_tests {
    //! The 1/8 DC decoder (`crate::jpeg_dc`) against the general decoder it must equal.
    use super::*;
    use crate::jpeg_dc::Scratch;

    /// The DC decoder on `bytes` with buffers of its own.
    fn decode_eighth(bytes: &[u8]) -> Option<RgbImage> {
        crate::jpeg_dc::decode_eighth(bytes, &mut Scratch::default())
    }

    fn fixtures() -> Vec<(String, Vec<u8>)> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/jpeg-dc");
        let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| {
                let p = e.unwrap().path();
                (
                    p.file_name().unwrap().to_string_lossy().into_owned(),
                    std::fs::read(&p).unwrap(),
                )
            })
            .collect();
        out.sort();
        out
    }

    fn jpeg_of(img: &RgbImage, quality: u8) -> Vec<u8> {
        let mut buf = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, quality)
            .encode_image(img)
            .unwrap();
        buf
    }

    /// The general decoder's 1/8 image, which the DC decoder must equal.
    fn general(bytes: &[u8]) -> RgbImage {
        decode_scaled(bytes, DctScale::Eighth).unwrap()
    }

    /// Every sampling a camera writes (4:4:4, 4:2:2, 4:2:0, 4:4:0), grey, restart intervals of 1,
    /// 2 and 3 blocks, and sizes that are no multiple of a block (down to one output pixel):
    /// decoded here, equal to the general decoder bit for bit; a progressive frame is left to it.
    #[test]
    fn fixtures_of_every_sampling_and_restart_interval_equal_the_general_decoder() {
        let all = fixtures();
        assert!(all.len() >= 70, "{} fixtures", all.len());
        // One decoder's buffers for every fixture, of every size and sampling in turn, as a
        // stream's frames reuse them.
        let mut scratch = Scratch::default();
        for (name, bytes) in &all {
            let fast = crate::jpeg_dc::decode_eighth(bytes, &mut scratch);
            if name.contains("progressive") {
                assert!(
                    fast.is_none(),
                    "{name}: a progressive frame was decoded here"
                );
                continue;
            }
            let fast = fast.unwrap_or_else(|| panic!("{name}: left to the general decoder"));
            let want = general(bytes);
            assert_eq!(fast.dimensions(), want.dimensions(), "{name}");
            assert!(
                fast == want,
                "{name}: pixels differ from the general decoder"
            );
        }
    }

    /// Real GelSight Mini frames, at 320x240 and as the preset's 3280x2464 stream (upscaled):
    /// the same pixels as the general decoder.
    #[test]
    fn real_gelsight_frames_equal_the_general_decoder() {
        for i in [0, 100, 150] {
            let frame = crate::load_rgb(&tacflow_test_support::gsmini(i)).unwrap();
            for q in [75, 95] {
                let j = jpeg_of(&frame, q);
                assert_eq!(
                    decode_eighth(&j).expect("decoded here"),
                    general(&j),
                    "{i} q{q}"
                );
            }
        }
        let frame = crate::load_rgb(&tacflow_test_support::gsmini(100)).unwrap();
        let big =
            image::imageops::resize(&frame, 3280, 2464, image::imageops::FilterType::Triangle);
        let j = jpeg_of(&big, 90);
        let fast = decode_eighth(&j).expect("decoded here");
        assert_eq!(fast.dimensions(), (410, 308));
        assert!(fast == general(&j), "3280x2464 differs");
    }

    /// A Huffman table whose counts claim more codes than their lengths allow (one count byte of
    /// a DHT changed) is refused, never indexed past: the frame goes to the general decoder.
    #[test]
    fn an_over_full_huffman_table_is_refused_without_a_panic() {
        let frame = crate::load_rgb(&tacflow_test_support::gsmini(100)).unwrap();
        let j = jpeg_of(&frame, 90);
        let dht = j.windows(2).position(|w| w == [0xFF, 0xC4]).unwrap();
        // The 16 counts follow the marker, the length and the class/id byte.
        for (i, count) in [(0usize, 2u8), (1, 4), (8, 255), (15, 255)] {
            let mut bad = j.clone();
            bad[dht + 5 + i] = count;
            let fast = decode_eighth(&bad);
            if let Some(img) = &fast {
                let want =
                    decode_scaled(&bad, DctScale::Eighth).expect("decoded here, refused there");
                assert!(*img == want, "count {i} = {count}: pixels differ");
            }
        }
    }

    /// A damaged frame (a byte of its scan changed, or its scan cut short and closed with EOI)
    /// is never decoded here into anything the general decoder would not give: either it is
    /// left to the general decoder (which decodes it or reports its error), or the pixels are
    /// the general decoder's.
    #[test]
    fn damaged_frames_are_left_to_the_general_decoder_or_decoded_the_same() {
        let frame = crate::load_rgb(&tacflow_test_support::gsmini(100)).unwrap();
        let j = jpeg_of(&frame, 90);
        let scan = j.windows(2).rposition(|w| w == [0xFF, 0xDA]).unwrap() + 20;
        let (mut decoded, mut left) = (0, 0);
        for k in 0..400 {
            let mut bad = j.clone();
            let at = scan + (k * 7919) % (j.len() - 2 - scan);
            if k % 2 == 0 {
                bad[at] ^= 1 << (k % 8);
            } else {
                bad.truncate(at);
                bad.extend_from_slice(&[0xFF, 0xD9]);
            }
            match decode_eighth(&bad) {
                Some(img) => {
                    decoded += 1;
                    let want = decode_scaled(&bad, DctScale::Eighth).unwrap_or_else(|e| {
                        panic!("mutation {k}: decoded here, refused there: {e}")
                    });
                    assert!(img == want, "mutation {k}: pixels differ");
                }
                None => left += 1,
            }
        }
        // Flipped bits mostly keep a valid code stream; cut scans never end at EOI properly.
        assert!(decoded > 0 && left > 0, "decoded {decoded}, left {left}");
    }
}
