//! Whether a JPEG's entropy-coded data decodes cleanly to its EOI.
//!
//! Decoders are lenient with damaged data: a flipped bit in a scan still yields valid Huffman
//! codes, so the blocks after it decode shifted or with wrong colours, and the decoder fills
//! whatever is left at the end with grey; a damaged DHT does the same from the first block. The
//! frame then looks like a gel with plausible numbers. This check walks the scan exactly as a
//! decoder does (every block's DC and AC codes, with the Huffman tables and the bit reader of
//! [`crate::jpeg_dc`]) without computing any pixel, and asks what a clean frame always gives:
//!
//! - every code is one the tables have, every DC size at most 11 (8-bit samples), no AC run
//!   past the end of its block;
//! - at each restart interval, the restart marker that comes next in order (`RST0`..`RST7`),
//!   after at most 7 bits of padding, all ones (T.81, F.1.2.3);
//! - after the last block, the padding and then EOI: no bytes left over, no marker in between,
//!   and the data does not run out first.
//!
//! It checks the frames cameras and encoders write: baseline and extended sequential Huffman,
//! 8-bit, one scan with every component interleaved, 1 to 4 components with sampling factors
//! 1 to 4. Anything else (progressive, arithmetic or lossless coding, 12-bit samples, several
//! scans) is [`ScanCheck::Unverified`]: it is decoded as before, and nothing is claimed.

use crate::jpeg_dc::{fill_ac_runs, skip_ac, Bits, Huffman};

/// The largest DC difference size of 8-bit samples (T.81, F.1.2.1: 11 bits).
const MAX_DC_SIZE: u8 = 11;

/// The result of [`check_scan`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ScanCheck {
    /// Every block decoded, restart markers in order, EOI right after the data.
    Clean,
    /// A kind of frame this check does not walk (the reason); nothing is known.
    Unverified(&'static str),
    /// The data is damaged: what was wrong, and where (block and byte offset).
    Damaged(String),
}

/// One component of the frame header and the tables its scan names.
#[derive(Clone, Copy)]
struct Comp {
    id: u8,
    h: usize,
    v: usize,
    dc: usize,
    ac: usize,
}

/// Checks the JPEG `data` (SOI first, Huffman tables present: UVC frames get theirs inserted
/// first, as [`crate::JpegDecoder`] does). Never panics, never reads past `data`, and takes
/// time linear in its length and block count (the block count is bounded by the decode limit
/// checked here first).
pub fn check_scan(data: &[u8]) -> ScanCheck {
    let damaged = |s: String| ScanCheck::Damaged(s);
    if data.get(..2) != Some(&[0xFF, 0xD8]) {
        return damaged("no SOI marker".into());
    }
    let mut dc_tables: [Option<Huffman>; 4] = Default::default();
    let mut ac_tables: [Option<Huffman>; 4] = Default::default();
    let mut frame: Option<(usize, usize, Vec<Comp>)> = None;
    let mut restart_interval = 0usize;
    let mut pos = 2;
    loop {
        let Some(&0xFF) = data.get(pos) else {
            return damaged(format!("expected a marker at byte {pos}"));
        };
        while data.get(pos + 1) == Some(&0xFF) {
            pos += 1;
        }
        let Some(&marker) = data.get(pos + 1) else {
            return damaged("no EOI marker".into());
        };
        if matches!(marker, 0xD8 | 0xD9 | 0x01 | 0xD0..=0xD7) {
            return damaged(format!(
                "marker {marker:02X} at byte {pos} before the first scan"
            ));
        }
        let (Some(&hi), Some(&lo)) = (data.get(pos + 2), data.get(pos + 3)) else {
            return damaged("no EOI marker".into());
        };
        let len = usize::from(u16::from_be_bytes([hi, lo]));
        let Some(seg) = (len >= 2)
            .then(|| data.get(pos + 4..pos + 2 + len))
            .flatten()
        else {
            return damaged(format!(
                "segment {marker:02X} at byte {pos} runs past the data"
            ));
        };
        match marker {
            0xC0 | 0xC1 => {
                if frame.is_some() {
                    return damaged("a second frame header".into());
                }
                if seg.len() < 6 {
                    return damaged("a frame header too short".into());
                }
                if seg[0] != 8 {
                    return ScanCheck::Unverified("samples of other than 8 bits");
                }
                let height = usize::from(u16::from_be_bytes([seg[1], seg[2]]));
                let width = usize::from(u16::from_be_bytes([seg[3], seg[4]]));
                let n = usize::from(seg[5]);
                if width == 0 || height == 0 {
                    // Height 0 means a DNL marker gives it later: rare, not walked.
                    return ScanCheck::Unverified("a frame without its height (DNL)");
                }
                if !(1..=4).contains(&n) || seg.len() < 6 + 3 * n {
                    return damaged(format!("a frame header of {n} components"));
                }
                let comps: Vec<Comp> = seg[6..6 + 3 * n]
                    .chunks_exact(3)
                    .map(|c| Comp {
                        id: c[0],
                        h: usize::from(c[1] >> 4),
                        v: usize::from(c[1] & 15),
                        dc: 0,
                        ac: 0,
                    })
                    .collect();
                if comps
                    .iter()
                    .any(|c| !(1..=4).contains(&c.h) || !(1..=4).contains(&c.v))
                {
                    return damaged("a sampling factor outside 1..4".into());
                }
                if let Err(e) = crate::limits::check_decode_limit(width as u32, height as u32) {
                    return damaged(e.to_string());
                }
                frame = Some((width, height, comps));
            }
            0xC2 | 0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF => {
                return ScanCheck::Unverified("a progressive, lossless or arithmetic-coded frame")
            }
            0xC4 => {
                let mut s = seg;
                while !s.is_empty() {
                    let (class, id) = (s[0] >> 4, usize::from(s[0] & 15));
                    let Some(counts) = s.get(1..17).and_then(|c| <&[u8; 16]>::try_from(c).ok())
                    else {
                        return damaged("a DHT segment cut short".into());
                    };
                    let total: usize = counts.iter().map(|&c| usize::from(c)).sum();
                    let Some(table) = s
                        .get(17..17 + total)
                        .and_then(|symbols| Huffman::new(counts, symbols))
                    else {
                        return damaged("a Huffman table that is no prefix code".into());
                    };
                    match (class, id) {
                        (0, 0..=3) => dc_tables[id] = Some(table),
                        (1, 0..=3) => ac_tables[id] = Some(table),
                        _ => return damaged(format!("a Huffman table of class {class}, id {id}")),
                    }
                    s = &s[17 + total..];
                }
            }
            0xDD => {
                if seg.len() < 2 {
                    return damaged("a DRI segment too short".into());
                }
                restart_interval = usize::from(u16::from_be_bytes([seg[0], seg[1]]));
            }
            0xDA => {
                let Some((width, height, mut comps)) = frame else {
                    return damaged("a scan before the frame header".into());
                };
                let n = usize::from(seg.first().copied().unwrap_or(0));
                if n != comps.len() {
                    return ScanCheck::Unverified("several scans (non-interleaved)");
                }
                if seg.len() < 1 + 2 * n + 3 {
                    return damaged("a scan header too short".into());
                }
                for (c, s) in comps.iter_mut().zip(seg[1..1 + 2 * n].chunks_exact(2)) {
                    if s[0] != c.id {
                        return damaged(format!("the scan names component {}", s[0]));
                    }
                    c.dc = usize::from(s[1] >> 4);
                    c.ac = usize::from(s[1] & 15);
                }
                let (ss, se, a) = (seg[1 + 2 * n], seg[2 + 2 * n], seg[3 + 2 * n]);
                if ss != 0 || se != 63 || a != 0 {
                    return damaged(format!("spectral selection {ss}..{se}, approximation {a}"));
                }
                let mut tables = Vec::with_capacity(n);
                for c in &comps {
                    let dc = dc_tables.get(c.dc).and_then(Option::as_ref);
                    let ac = ac_tables.get(c.ac).and_then(Option::as_ref);
                    let (Some(dc), Some(ac)) = (dc, ac) else {
                        return damaged(format!("component {} has no Huffman table", c.id));
                    };
                    tables.push((c.h * c.v, dc, ac));
                }
                let shape = ScanShape {
                    width,
                    height,
                    comps: &comps,
                    restart_interval,
                };
                return match walk(data, pos + 2 + len, &shape, &tables) {
                    Ok(()) => ScanCheck::Clean,
                    Err(why) => ScanCheck::Damaged(why),
                };
            }
            _ => {}
        }
        pos += 2 + len;
    }
}

/// The frame's size, components and restart interval, as the scan needs them.
struct ScanShape<'a> {
    width: usize,
    height: usize,
    comps: &'a [Comp],
    restart_interval: usize,
}

/// The `count` bits left in `bits` before a marker are padding: fewer than 8, all ones.
fn padding_ok(bits: &mut Bits<'_>) -> bool {
    bits.refill();
    if !bits.at_marker || bits.count >= 8 || bits.overrun {
        return false;
    }
    bits.count == 0 || bits.peek(bits.count) == (1 << bits.count) - 1
}

/// Walks every block of the scan starting at `start`: `tables` holds each component's blocks
/// per MCU and its DC and AC tables.
fn walk(
    data: &[u8],
    start: usize,
    shape: &ScanShape<'_>,
    tables: &[(usize, &Huffman, &Huffman)],
) -> Result<(), String> {
    let h_max = shape.comps.iter().map(|c| c.h).max().unwrap_or(1);
    let v_max = shape.comps.iter().map(|c| c.v).max().unwrap_or(1);
    // One component: its blocks one by one (T.81, A.2.2); several: MCUs of the largest
    // factors (A.2.3).
    let (mcus_x, mcus_y, blocks) = if shape.comps.len() == 1 {
        let c = shape.comps[0];
        let w = (shape.width * c.h).div_ceil(h_max);
        let h = (shape.height * c.v).div_ceil(v_max);
        let (_, dc, ac) = tables[0];
        (w.div_ceil(8), h.div_ceil(8), vec![(1, dc, ac)])
    } else {
        (
            shape.width.div_ceil(8 * h_max),
            shape.height.div_ceil(8 * v_max),
            tables.to_vec(),
        )
    };
    // Each component's table of AC symbol runs, which skip_ac reads.
    let runs: Vec<Vec<u16>> = blocks
        .iter()
        .map(|&(_, _, ac)| {
            let mut t = Vec::new();
            fill_ac_runs(ac, &mut t);
            t
        })
        .collect();
    let mcus = mcus_x * mcus_y;
    let mut bits = Bits::new(data, start);
    let mut expected_rst = 0u8;
    let mut left = shape.restart_interval;
    for mcu in 0..mcus {
        if shape.restart_interval > 0 {
            if left == 0 {
                if !padding_ok(&mut bits) {
                    return Err(format!(
                        "no restart marker where block row {} needs one (byte {})",
                        mcu / mcus_x,
                        bits.pos
                    ));
                }
                let mut p = bits.pos;
                while data.get(p + 1) == Some(&0xFF) {
                    p += 1;
                }
                let want = 0xD0 + expected_rst;
                match data.get(p + 1) {
                    Some(&m) if m == want => {}
                    Some(&m) if (0xD0..=0xD7).contains(&m) => {
                        return Err(format!(
                            "restart marker RST{} out of order (RST{expected_rst} expected) at byte {p}",
                            m - 0xD0
                        ))
                    }
                    _ => {
                        return Err(format!(
                            "no restart marker at MCU {mcu} of {mcus} (byte {p})"
                        ))
                    }
                }
                bits = Bits::new(data, p + 2);
                expected_rst = (expected_rst + 1) % 8;
                left = shape.restart_interval;
            }
            left -= 1;
        }
        for (&(n, dc, ac), runs) in blocks.iter().zip(&runs) {
            for _ in 0..n {
                let Some(size) = bits.symbol(dc) else {
                    return Err(format!(
                        "an invalid DC code at MCU {mcu} of {mcus} (byte {})",
                        bits.pos
                    ));
                };
                if size > MAX_DC_SIZE {
                    return Err(format!("a DC size of {size} bits at MCU {mcu} of {mcus}"));
                }
                bits.difference(size);
                if skip_ac(&mut bits, ac, runs).is_none() {
                    return Err(format!(
                        "an invalid AC code at MCU {mcu} of {mcus} (byte {})",
                        bits.pos
                    ));
                }
                if bits.overrun {
                    return Err(format!(
                        "the data ends at MCU {mcu} of {mcus}: a marker inside the scan (byte {})",
                        bits.pos
                    ));
                }
            }
        }
    }
    if !padding_ok(&mut bits) {
        return Err(format!(
            "bytes left after the last block, before the next marker (byte {})",
            bits.pos
        ));
    }
    let mut p = bits.pos;
    while data.get(p + 1) == Some(&0xFF) {
        p += 1;
    }
    match data.get(p + 1) {
        Some(0xD9) => Ok(()),
        Some(&m) => Err(format!(
            "marker {m:02X} after the last block where EOI belongs (byte {p})"
        )),
        None => Err("no EOI marker after the last block".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::RgbImage;

    fn jpeg_of(img: &RgbImage, quality: u8) -> Vec<u8> {
        let mut buf = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, quality)
            .encode_image(img)
            .unwrap();
        buf
    }

    fn fixtures() -> Vec<(String, Vec<u8>)> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/jpeg-dc");
        let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| {
                let p = e.unwrap().path();
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                (name, std::fs::read(&p).unwrap())
            })
            .collect();
        out.sort();
        out
    }

    /// Every fixture (each sampling, grey, restart intervals of 1 to 3 blocks, odd sizes) and
    /// the real GelSlim JPEGs are clean; the progressive one is not walked.
    #[test]
    fn clean_frames_of_every_kind_are_clean() {
        for (name, bytes) in fixtures() {
            let got = check_scan(&bytes);
            if name.contains("progressive") {
                assert!(matches!(got, ScanCheck::Unverified(_)), "{name}: {got:?}");
            } else {
                assert_eq!(got, ScanCheck::Clean, "{name}");
            }
        }
        for p in tacflow_test_support::gelslim_samples() {
            let bytes = std::fs::read(&p).unwrap();
            assert_eq!(check_scan(&bytes), ScanCheck::Clean, "{}", p.display());
        }
    }

    /// A restart marker swapped for the next one, bytes put before EOI, a scan cut short and
    /// closed with EOI: each is damaged, with its reason.
    #[test]
    fn restart_markers_out_of_order_and_bytes_left_over_are_damaged() {
        let (_, rst) = fixtures()
            .into_iter()
            .find(|(n, _)| n == "333x251-420-rst1.jpg")
            .expect("a fixture with restart markers");
        let first = rst
            .windows(2)
            .position(|w| w[0] == 0xFF && (0xD0..=0xD7).contains(&w[1]))
            .unwrap();
        let mut swapped = rst.clone();
        swapped[first + 1] = 0xD1;
        let got = check_scan(&swapped);
        assert!(
            matches!(&got, ScanCheck::Damaged(w) if w.contains("out of order")),
            "{got:?}"
        );
        let frame = crate::load_rgb(&tacflow_test_support::gsmini(100)).unwrap();
        let j = jpeg_of(&frame, 90);
        let mut extra = j[..j.len() - 2].to_vec();
        extra.extend_from_slice(&[0x12, 0x34, 0x56, 0xFF, 0xD9]);
        let got = check_scan(&extra);
        assert!(
            matches!(&got, ScanCheck::Damaged(w) if w.contains("left after")),
            "{got:?}"
        );
        let mut cut = j[..j.len() * 2 / 3].to_vec();
        cut.extend_from_slice(&[0xFF, 0xD9]);
        assert!(matches!(check_scan(&cut), ScanCheck::Damaged(_)));
        assert!(crate::JpegDecoder::default().decode(&cut).is_err());
    }
}
