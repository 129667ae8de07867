//! JPEG decoding at 1/8 size from the DC coefficients alone.
//!
//! At 1/8 each 8x8 block becomes one pixel, and the 1x1 inverse DCT of a block is its DC
//! coefficient: `clamp((DC * Q0 + 1024) / 8)`. The AC coefficients change nothing, so this
//! decoder walks them without computing them: a Huffman lookup gives each one's code length and
//! size, and it skips both in one step (no value, no dequantisation, no IDCT). The chroma
//! upsampling and the colour conversion then follow the general decoder's (`jpeg-decoder`, which
//! the 1/8 scale used before) step for step, so that the pixels, and every feature computed
//! from them, are the same bit for bit (`tests`: real and synthetic frames of every sampling):
//!
//! - upsampling: H1V1 copies; H2V1, H1V2 and H2V2 are its triangle filters, rows paired as it
//!   pairs them;
//! - YCbCr to RGB: on x86 with SSSE3 its 16-bit vector formula for the first
//!   `8 * (width / 8 - 1)` pixels of a row and its 20-bit scalar formula for the rest (it runs
//!   those two on such CPUs), else the scalar formula throughout (as it does on ARM); on wasm
//!   with SIMD, whose vector formula differs again, the general decoder decodes.
//!
//! It takes baseline and extended 8-bit Huffman frames with one component (grey, 1x1 sampling) or
//! three (YCbCr, sampling factors 1 or 2), in one interleaved scan, with or without restart
//! intervals: what MJPEG cameras and ffmpeg write. Anything else (progressive or arithmetic
//! coding, 12-bit samples, other samplings, Adobe or RGB colour, several scans) and anything
//! unexpected in the data (an invalid code, a marker inside the scan, data after it) returns
//! `None`, and the general decoder decodes the frame or reports its error, as before.

use image::RgbImage;

/// Bits looked up at once in a Huffman table: most codes of camera JPEGs are shorter.
const LOOKAHEAD_BITS: u32 = 9;

/// Bits looked up at once for a whole block without AC coefficients (its DC code, difference
/// and the end-of-block code): most blocks of a gel's smooth image are such blocks, and up to
/// 12 bits take the DC codes of small differences with the end of block (4 bits in the
/// standard luminance table, 2 in the chrominance one); the table (4096 entries) stays in L1.
const BLOCK_BITS: u32 = 12;

/// [`Huffman::skip`] where the code is longer than [`LOOKAHEAD_BITS`].
const SKIP_LONG_CODE: u16 = u16::MAX;
/// [`Huffman::skip`]'s step for an end-of-band run (progressive coding only).
const SKIP_INVALID: u16 = 31;

/// How a block's AC symbol `sym` of a `len`-bit code is skipped ([`Huffman::skip`]).
fn skip_entry(len: u16, sym: u8) -> u16 {
    let (run, size) = (u16::from(sym >> 4), u16::from(sym & 15));
    let step = match (run, size) {
        (0, 0) => 0,
        (15, 0) => 16,
        (_, 0) => SKIP_INVALID,
        _ => run + 1,
    };
    (len + size) | step << 5
}

/// A Huffman table: a lookahead table for the short codes, canonical code ranges for the rest.
pub(crate) struct Huffman {
    /// `code_len << 8 | symbol` by the next [`LOOKAHEAD_BITS`] bits; 0 where the code is longer.
    lookup: Vec<u16>,
    /// For AC use, by the same bits: how to skip the coefficient that starts there, `bits |
    /// step << 5` (bits: the code's and its value's; step: the coefficients it covers, 0 for
    /// the end of block, [`SKIP_INVALID`] for a symbol baseline does not have);
    /// [`SKIP_LONG_CODE`] where the code is longer than the lookahead.
    skip: Vec<u16>,
    /// Largest code of each length, -1 when there is none (index: length 1-16).
    max_code: [i32; 17],
    /// Index in `symbols` of the first code of each length, minus that code.
    offset: [i32; 17],
    symbols: Vec<u8>,
    /// The codes of at most [`BLOCK_BITS`] bits: `(code, length, symbol)`.
    short_codes: Vec<(u16, u32, u8)>,
}

impl Huffman {
    /// A table from a DHT segment's 16 code counts and its symbols; None when they do not form
    /// a prefix code.
    pub(crate) fn new(counts: &[u8; 16], symbols: &[u8]) -> Option<Self> {
        let mut lookup = vec![0u16; 1 << LOOKAHEAD_BITS];
        let mut max_code = [-1i32; 17];
        let mut offset = [0i32; 17];
        let (mut code, mut k) = (0i32, 0usize);
        let mut short_codes = Vec::new();
        for len in 1..=16u32 {
            let n = usize::from(counts[len as usize - 1]);
            offset[len as usize] = k as i32 - code;
            for _ in 0..n {
                let sym = *symbols.get(k)?;
                // A prefix code of this length has at most 2^len codes: more (a damaged
                // DHT) would index past the lookahead table.
                if code >= 1 << len {
                    return None;
                }
                if len <= BLOCK_BITS {
                    short_codes.push((code as u16, len, sym));
                }
                if len <= LOOKAHEAD_BITS {
                    let shift = LOOKAHEAD_BITS - len;
                    let first = (code as usize) << shift;
                    for e in &mut lookup[first..first + (1 << shift)] {
                        *e = (len as u16) << 8 | u16::from(sym);
                    }
                }
                code += 1;
                k += 1;
            }
            if n > 0 {
                max_code[len as usize] = code - 1;
            }
            code <<= 1;
        }
        let skip = lookup
            .iter()
            .map(|&e| match e {
                0 => SKIP_LONG_CODE,
                _ => skip_entry(e >> 8, e as u8),
            })
            .collect();
        Some(Self {
            lookup,
            skip,
            max_code,
            offset,
            symbols: symbols[..k].to_vec(),
            short_codes,
        })
    }
}

/// Fills `table` (by the next [`BLOCK_BITS`] bits) with the blocks that are a DC code of `dc`,
/// its difference and `ac`'s end of block, all within those bits: `bits << 16 | difference as
/// u16` (bits: all three's); 0 elsewhere (a longer block, or one with AC coefficients, is
/// decoded symbol by symbol).
fn fill_empty_blocks(dc: &Huffman, ac: &Huffman, table: &mut Vec<u32>) {
    table.clear();
    table.resize(1 << BLOCK_BITS, 0);
    let Some(&(eob, eob_len, _)) = ac.short_codes.iter().find(|c| c.2 == 0) else {
        return;
    };
    for &(code, len, size) in &dc.short_codes {
        let size_bits = u32::from(size);
        // Sizes over 11 are refused by the symbol path.
        if size > 11 || len + size_bits + eob_len > BLOCK_BITS {
            continue;
        }
        let total = len + size_bits + eob_len;
        let shift = BLOCK_BITS - total;
        for v in 0..1u32 << size_bits {
            let bits = ((u32::from(code) << size_bits | v) << eob_len) | u32::from(eob);
            let diff = extend(v as u16, size);
            let entry = total << 16 | u32::from(diff as u16);
            let first = (bits << shift) as usize;
            table[first..first + (1 << shift)].fill(entry);
        }
    }
}

/// Bits looked up at once to skip a run of whole AC coefficients (codes and value bits): at
/// the GelSight Mini's quality most AC codes and their values take 3-6 bits, so 12 bits skip
/// two or three of them in one lookup; the table (4096 entries of 2 bytes) stays in L1.
const AC_RUN_BITS: u32 = 12;
/// [`fill_ac_runs`]'s entries: the low bits hold the bits skipped (at most [`AC_RUN_BITS`]).
const AC_RUN_LEN_MASK: u16 = 15;
/// [`fill_ac_runs`]'s flag of an entry that ends with the end of block.
const AC_RUN_EOB: u16 = 16;
/// [`fill_ac_runs`]'s entries: the coefficients covered sit above this shift.
const AC_RUN_STEP_SHIFT: u32 = 5;
/// Coefficients a block has after its DC: a run covering more never applies, so none is
/// built longer.
const AC_COEFFICIENTS: u16 = 63;

/// Fills `table` (by the next [`AC_RUN_BITS`] bits) with the longest run of whole AC symbols of
/// `ac` (code and value bits) that those bits hold, up to and including an end of block:
/// `bits | AC_RUN_EOB (when it ends with the end of block) | coefficients << AC_RUN_STEP_SHIFT`
/// (the end of block covers none); 0 where not even the first fits, or it is a symbol that
/// baseline does not have, or its code is longer than [`LOOKAHEAD_BITS`]. Skipping a run is
/// skipping its symbols one by one: [`skip_ac`] takes a run only where each of its symbols
/// would pass the one-by-one checks, and the bits are the same.
pub(crate) fn fill_ac_runs(ac: &Huffman, table: &mut Vec<u16>) {
    table.clear();
    table.resize(1 << AC_RUN_BITS, 0);
    for (pattern, entry) in table.iter_mut().enumerate() {
        let (mut used, mut steps) = (0u32, 0u16);
        let mut eob = false;
        while used < AC_RUN_BITS && steps <= AC_COEFFICIENTS {
            // The next LOOKAHEAD_BITS bits after the `used` ones, zeros past the pattern (a
            // code reaching into them does not fit, below).
            let next = ((pattern as u32) << used) & ((1 << AC_RUN_BITS) - 1);
            let e = ac.skip[(next >> (AC_RUN_BITS - LOOKAHEAD_BITS)) as usize];
            if e == SKIP_LONG_CODE {
                break;
            }
            let (bits, step) = (u32::from(e & 31), e >> 5);
            if step == SKIP_INVALID || used + bits > AC_RUN_BITS {
                break;
            }
            used += bits;
            if step == 0 {
                eob = true;
                break;
            }
            steps += step;
        }
        if used > 0 {
            *entry = used as u16 | if eob { AC_RUN_EOB } else { 0 } | steps << AC_RUN_STEP_SHIFT;
        }
    }
}

/// JPEG's EXTEND of a `size`-bit value `v` (a DC difference), in the general decoder's i16
/// arithmetic.
#[inline(always)]
fn extend(v: u16, size: u8) -> i16 {
    if size == 0 {
        0
    } else if v < 1 << (size - 1) {
        v as i16 + (-1i16 << size) + 1
    } else {
        v as i16
    }
}

/// The entropy-coded data, read with byte stuffing (`FF 00`) undone. The buffer holds `count`
/// real bits at its top; at a marker or the data's end it stops filling, and what is read past
/// them is zeros and flagged.
pub(crate) struct Bits<'a> {
    data: &'a [u8],
    pub(crate) pos: usize,
    buf: u64,
    pub(crate) count: u32,
    /// The next bytes are a marker (or the end): nothing more is loaded.
    pub(crate) at_marker: bool,
    /// More bits were consumed than the data held.
    pub(crate) overrun: bool,
}

impl<'a> Bits<'a> {
    pub(crate) fn new(data: &'a [u8], pos: usize) -> Self {
        Self {
            data,
            pos,
            buf: 0,
            count: 0,
            at_marker: false,
            overrun: false,
        }
    }

    #[inline(always)]
    pub(crate) fn refill(&mut self) {
        // Eight bytes at once while they hold no 0xFF (stuffing or a marker): the bytes that
        // fit below the buffer's bits.
        if let Some(word) = self.data.get(self.pos..self.pos + 8) {
            let word = u64::from_be_bytes(word.try_into().unwrap_or_default());
            // A byte is 0xFF where !word has a zero byte.
            let inv = !word;
            let has_ff = inv.wrapping_sub(0x0101_0101_0101_0101) & !inv & 0x8080_8080_8080_8080;
            if has_ff == 0 && self.count <= 56 {
                let take = (64 - self.count) / 8;
                self.buf |= (word >> (64 - 8 * take)) << (64 - self.count - 8 * take);
                self.count += 8 * take;
                self.pos += take as usize;
                return;
            }
        }
        self.refill_bytes();
    }

    /// [`Self::refill`] a byte at a time, undoing stuffing and stopping at a marker.
    #[inline(never)]
    fn refill_bytes(&mut self) {
        while self.count <= 56 && !self.at_marker {
            let Some(&b) = self.data.get(self.pos) else {
                self.at_marker = true;
                break;
            };
            if b == 0xFF {
                if self.data.get(self.pos + 1) != Some(&0) {
                    self.at_marker = true;
                    break;
                }
                self.pos += 2;
            } else {
                self.pos += 1;
            }
            self.buf |= u64::from(b) << (56 - self.count);
            self.count += 8;
        }
    }

    /// The next `n` bits (1-32), not consumed.
    #[inline(always)]
    pub(crate) fn peek(&self, n: u32) -> u32 {
        (self.buf >> (64 - n)) as u32
    }

    #[inline(always)]
    fn consume(&mut self, n: u32) {
        if n > self.count {
            self.overrun = true;
        }
        self.buf <<= n;
        self.count = self.count.saturating_sub(n);
    }

    /// The next Huffman symbol and the value bits after it (`size`, the symbol's low 4 bits)
    /// in the buffer: at least 27 bits are loaded first (16 of code, 11 of value), unless the
    /// data ends. None for a code the table does not have.
    #[inline(always)]
    pub(crate) fn symbol(&mut self, h: &Huffman) -> Option<u8> {
        if self.count < 27 {
            self.refill();
        }
        let e = h.lookup[self.peek(LOOKAHEAD_BITS) as usize];
        if e != 0 {
            self.consume(u32::from(e >> 8));
            return Some(e as u8);
        }
        self.long_symbol(h)
    }

    /// [`Self::symbol`] for a code longer than [`LOOKAHEAD_BITS`].
    #[inline(never)]
    fn long_symbol(&mut self, h: &Huffman) -> Option<u8> {
        let bits = self.peek(16) as i32;
        for len in LOOKAHEAD_BITS + 1..=16 {
            let code = bits >> (16 - len);
            if code <= h.max_code[len as usize] {
                self.consume(len);
                return h
                    .symbols
                    .get((h.offset[len as usize] + code) as usize)
                    .copied();
            }
        }
        None
    }

    /// A DC difference of `size` bits (JPEG's EXTEND), in the general decoder's i16 arithmetic;
    /// the bits are in the buffer ([`Self::symbol`]).
    #[inline(always)]
    pub(crate) fn difference(&mut self, size: u8) -> i16 {
        if size == 0 {
            return 0;
        }
        let v = self.peek(u32::from(size)) as u16;
        self.consume(u32::from(size));
        extend(v, size)
    }
}

/// One component of the frame.
#[derive(Clone, Copy)]
struct Component {
    id: u8,
    h: u8,
    v: u8,
    quant: usize,
    dc_table: usize,
    ac_table: usize,
}

/// The decoder's buffers, kept from frame to frame (a decoder's own, as
/// [`crate::JpegDecoder`] keeps it): each component's plane of DC samples and its upsampled row.
#[derive(Clone, Debug, Default)]
pub(crate) struct Scratch {
    planes: [Vec<u8>; 3],
    /// Each component's DC coefficients (the predictors after each block), in the planes'
    /// order: the inverse DCT is one pass over them after the scan.
    dc_planes: [Vec<i16>; 3],
    lines: [Vec<u8>; 3],
    /// Each component's empty-block table ([`fill_empty_blocks`]).
    empty_blocks: [Vec<u32>; 3],
    /// Each component's AC run table ([`fill_ac_runs`]).
    ac_runs: [Vec<u16>; 3],
}

/// Decodes a complete JPEG (SOI to EOI, Huffman tables present) at 1/8 of its width and height
/// (rounded up), equal bit for bit to `jpeg-decoder`'s 1/8 decode; None when the frame is one
/// this decoder leaves to the general one (module docs). `scratch` holds the buffers, which
/// only grow.
pub(crate) fn decode_eighth(data: &[u8], scratch: &mut Scratch) -> Option<RgbImage> {
    // wasm's vector colour conversion is one more formula: left to the general decoder.
    if cfg!(all(target_arch = "wasm32", target_feature = "simd128"))
        || data.get(..2) != Some(&[0xFF, 0xD8])
    {
        return None;
    }
    let mut quant = [None::<u16>; 4];
    let mut dc_tables: [Option<Huffman>; 4] = Default::default();
    let mut ac_tables: [Option<Huffman>; 4] = Default::default();
    let mut frame: Option<(u16, u16, Vec<Component>)> = None;
    let mut restart_interval = 0u16;
    let mut pos = 2;
    loop {
        // The next marker, after any fill bytes.
        if *data.get(pos)? != 0xFF {
            return None;
        }
        while *data.get(pos + 1)? == 0xFF {
            pos += 1;
        }
        let marker = *data.get(pos + 1)?;
        let len = usize::from(u16::from_be_bytes([
            *data.get(pos + 2)?,
            *data.get(pos + 3)?,
        ]));
        let seg = data.get(pos + 4..pos + 2 + len)?;
        match marker {
            // Baseline and extended sequential Huffman.
            0xC0 | 0xC1 => {
                if seg.len() < 6 || seg[0] != 8 || frame.is_some() {
                    return None;
                }
                let height = u16::from_be_bytes([seg[1], seg[2]]);
                let width = u16::from_be_bytes([seg[3], seg[4]]);
                let n = usize::from(seg[5]);
                if width == 0 || height == 0 || !(n == 1 || n == 3) || seg.len() < 6 + 3 * n {
                    return None;
                }
                let comps: Vec<Component> = seg[6..6 + 3 * n]
                    .chunks_exact(3)
                    .map(|c| Component {
                        id: c[0],
                        h: c[1] >> 4,
                        v: c[1] & 15,
                        quant: usize::from(c[2]),
                        dc_table: 0,
                        ac_table: 0,
                    })
                    .collect();
                frame = Some((width, height, comps));
            }
            // Other frame types: progressive, lossless, arithmetic, hierarchical.
            0xC2 | 0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF => return None,
            0xC4 => {
                let mut s = seg;
                while !s.is_empty() {
                    let (class, id) = (s[0] >> 4, usize::from(s[0] & 15));
                    let counts: &[u8; 16] = s.get(1..17)?.try_into().ok()?;
                    let total: usize = counts.iter().map(|&c| usize::from(c)).sum();
                    let table = Huffman::new(counts, s.get(17..17 + total)?)?;
                    match (class, id) {
                        (0, 0..=3) => dc_tables[id] = Some(table),
                        (1, 0..=3) => ac_tables[id] = Some(table),
                        _ => return None,
                    }
                    s = &s[17 + total..];
                }
            }
            0xDB => {
                let mut s = seg;
                while !s.is_empty() {
                    let (precision, id) = (s[0] >> 4, usize::from(s[0] & 15));
                    let size = match precision {
                        0 => 64,
                        1 => 128,
                        _ => return None,
                    };
                    let table = s.get(1..1 + size)?;
                    let q0 = match precision {
                        0 => u16::from(table[0]),
                        _ => u16::from_be_bytes([table[0], table[1]]),
                    };
                    *quant.get_mut(id)? = Some(q0);
                    s = &s[1 + size..];
                }
            }
            0xDD => restart_interval = u16::from_be_bytes([*seg.first()?, *seg.get(1)?]),
            // Adobe's APP14 changes how the general decoder reads the colours: leave it to it.
            0xEE if seg.starts_with(b"Adobe") => return None,
            0xDA => {
                let (width, height, mut comps) = frame?;
                let n = usize::from(*seg.first()?);
                if n != comps.len() || seg.len() < 1 + 2 * n + 3 {
                    return None;
                }
                for (c, s) in comps.iter_mut().zip(seg[1..1 + 2 * n].chunks_exact(2)) {
                    if s[0] != c.id {
                        return None;
                    }
                    c.dc_table = usize::from(s[1] >> 4);
                    c.ac_table = usize::from(s[1] & 15);
                }
                let (ss, se, a) = (seg[1 + 2 * n], seg[2 + 2 * n], seg[3 + 2 * n]);
                if ss != 0 || se != 63 || a != 0 {
                    return None;
                }
                let scan = Scan {
                    width,
                    height,
                    comps: &comps,
                    quant: &quant,
                    dc_tables: &dc_tables,
                    ac_tables: &ac_tables,
                    restart_interval,
                };
                return scan.decode(data, pos + 2 + len, scratch);
            }
            // EOI before any scan, or a marker without a length where one is expected.
            0xD8 | 0xD9 | 0x01 | 0xD0..=0xD7 => return None,
            // APPn, COM, DNL and the rest: skipped.
            _ => {}
        }
        pos += 2 + len;
    }
}

/// A frame's one scan and what decoding it needs.
struct Scan<'a> {
    width: u16,
    height: u16,
    comps: &'a [Component],
    quant: &'a [Option<u16>; 4],
    dc_tables: &'a [Option<Huffman>; 4],
    ac_tables: &'a [Option<Huffman>; 4],
    restart_interval: u16,
}

impl Scan<'_> {
    /// Decodes the entropy-coded data from `start`: one DC sample a block into each component's
    /// plane, then upsampling and colour conversion.
    fn decode(&self, data: &[u8], start: usize, scratch: &mut Scratch) -> Option<RgbImage> {
        let comps = self.comps;
        let h_max = comps.iter().map(|c| c.h).max()?;
        let v_max = comps.iter().map(|c| c.v).max()?;
        let sampling_ok = |c: &Component| {
            (1..=2).contains(&c.h) && (1..=2).contains(&c.v) && h_max % c.h == 0 && v_max % c.v == 0
        };
        if !comps.iter().all(sampling_ok) || (comps.len() == 1 && (h_max, v_max) != (1, 1)) {
            return None;
        }
        // The general decoder's colour rules for three components: these IDs name RGB or
        // big-gamut YCC, which it reads otherwise.
        if comps.len() == 3
            && matches!(
                (comps[0].id, comps[1].id, comps[2].id),
                (1, 34, 35) | (82, 71, 66) | (114, 103, 98)
            )
        {
            return None;
        }
        let (w, hgt) = (u32::from(self.width), u32::from(self.height));
        // The general decoder refuses what its limits refuse, and says why.
        crate::limits::check_decode_limit(w.div_ceil(8), hgt.div_ceil(8)).ok()?;
        let mcus_x = w.div_ceil(8 * u32::from(h_max)) as usize;
        let mcus_y = hgt.div_ceil(8 * u32::from(v_max)) as usize;
        let mut tables = Vec::with_capacity(comps.len());
        for c in comps {
            let q0 = (*self.quant.get(c.quant)?)?;
            let dc = self.dc_tables.get(c.dc_table)?.as_ref()?;
            let ac = self.ac_tables.get(c.ac_table)?.as_ref()?;
            tables.push((q0, dc, ac));
        }
        // Each component's plane: one sample a block, rows of `mcus_x * h` blocks (every sample
        // is written below).
        for ((plane, dc_plane), c) in scratch
            .planes
            .iter_mut()
            .zip(&mut scratch.dc_planes)
            .zip(comps)
        {
            let n = mcus_x * usize::from(c.h) * mcus_y * usize::from(c.v);
            plane.clear();
            plane.resize(n, 0);
            dc_plane.clear();
            dc_plane.resize(n, 0);
        }
        for (i, &(_, dc, ac)) in tables.iter().enumerate() {
            // Components with the same tables (Cb and Cr, mostly) share the first one's.
            let same = (0..i).find(|&k| {
                (comps[k].dc_table, comps[k].ac_table) == (comps[i].dc_table, comps[i].ac_table)
            });
            match same {
                Some(k) => {
                    let (done, rest) = scratch.empty_blocks.split_at_mut(i);
                    rest[0].clone_from(&done[k]);
                    let (done, rest) = scratch.ac_runs.split_at_mut(i);
                    rest[0].clone_from(&done[k]);
                }
                None => {
                    fill_empty_blocks(dc, ac, &mut scratch.empty_blocks[i]);
                    fill_ac_runs(ac, &mut scratch.ac_runs[i]);
                }
            }
        }
        let (dc_planes, empty_blocks, ac_runs) = (
            &mut scratch.dc_planes,
            &scratch.empty_blocks,
            &scratch.ac_runs,
        );
        let mut bits = Bits::new(data, start);
        let mut predictors = [0i16; 3];
        let mut mcus_left = self.restart_interval;
        let mut expected_rst = 0u8;
        for mcu_y in 0..mcus_y {
            // Data that ran out (a frame claiming more blocks than its bytes hold) ends it
            // within a row of blocks.
            if bits.overrun {
                return None;
            }
            for mcu_x in 0..mcus_x {
                if self.restart_interval > 0 {
                    if mcus_left == 0 {
                        bits.refill();
                        // Only the padding of the last byte may be left before the marker.
                        if !bits.at_marker || bits.count >= 8 || bits.overrun {
                            return None;
                        }
                        if data.get(bits.pos..bits.pos + 2) != Some(&[0xFF, 0xD0 + expected_rst]) {
                            return None;
                        }
                        bits = Bits::new(data, bits.pos + 2);
                        predictors = [0; 3];
                        expected_rst = (expected_rst + 1) % 8;
                        mcus_left = self.restart_interval;
                    }
                    mcus_left -= 1;
                }
                for (i, (c, &(_, dc, ac))) in comps.iter().zip(&tables).enumerate() {
                    let stride = mcus_x * usize::from(c.h);
                    let (empty_block, ac_run) = (&empty_blocks[i], &ac_runs[i][..]);
                    for v in 0..usize::from(c.v) {
                        for h in 0..usize::from(c.h) {
                            if bits.count < 27 {
                                bits.refill();
                            }
                            // A block without AC coefficients in one lookup, else symbol by
                            // symbol: the same bits consumed and the same difference.
                            let e = empty_block[bits.peek(BLOCK_BITS) as usize];
                            if e != 0 {
                                bits.consume(e >> 16);
                                predictors[i] = predictors[i].wrapping_add(e as u16 as i16);
                            } else {
                                let size = bits.symbol(dc)?;
                                if size > 11 {
                                    return None;
                                }
                                predictors[i] = predictors[i].wrapping_add(bits.difference(size));
                                skip_ac(&mut bits, ac, ac_run)?;
                            }
                            let y = mcu_y * usize::from(c.v) + v;
                            let x = mcu_x * usize::from(c.h) + h;
                            dc_planes[i][y * stride + x] = predictors[i];
                        }
                    }
                }
            }
        }
        // The scan must end here: its last byte's padding, then EOI.
        bits.refill();
        if !bits.at_marker || bits.count >= 8 || bits.overrun {
            return None;
        }
        let mut p = bits.pos;
        while data.get(p + 1) == Some(&0xFF) {
            p += 1;
        }
        if data.get(p..p + 2) != Some(&[0xFF, 0xD9]) {
            return None;
        }
        for ((plane, dc_plane), &(q0, _, _)) in scratch
            .planes
            .iter_mut()
            .zip(&scratch.dc_planes)
            .zip(&tables)
        {
            let q0 = i32::from(q0);
            for (sample, &dc) in plane.iter_mut().zip(dc_plane) {
                // The 1x1 inverse DCT, in the general decoder's arithmetic.
                *sample = ((i32::from(dc) * q0 + 1024) / 8).clamp(0, 255) as u8;
            }
        }
        Some(self.to_rgb(scratch, mcus_x, h_max, v_max))
    }

    /// Upsamples the planes and converts them to RGB, as the general decoder does at 1/8.
    /// `h_max`, `v_max`: the frame's largest sampling factors.
    fn to_rgb(&self, scratch: &mut Scratch, mcus_x: usize, h_max: u8, v_max: u8) -> RgbImage {
        let comps = self.comps;
        let out_w = usize::from(self.width).div_ceil(8);
        let out_h = usize::from(self.height).div_ceil(8);
        let mut img = RgbImage::new(out_w as u32, out_h as u32);
        let Scratch { planes, lines, .. } = scratch;
        // An upsampled row: twice a half-width plane's samples, which may pass `out_w` by one.
        for line in lines.iter_mut() {
            line.resize(line.len().max(2 * out_w + 2), 0);
        }
        // The scaled size of each component (the general decoder's `size`), samples.
        let size = |c: &Component| {
            (
                (usize::from(self.width) * usize::from(c.h)).div_ceil(usize::from(h_max) * 8),
                (usize::from(self.height) * usize::from(c.v)).div_ceil(usize::from(v_max) * 8),
            )
        };
        let vector_px = vector_pixels(out_w);
        for (row, out) in img.chunks_exact_mut(out_w * 3).enumerate() {
            for ((c, plane), line) in comps.iter().zip(planes.iter()).zip(lines.iter_mut()) {
                let stride = mcus_x * usize::from(c.h);
                let (in_w, in_h) = size(c);
                let h2 = c.h != h_max && out_w != 1;
                let v2 = c.v != v_max && out_h != 1;
                upsample_row(plane, stride, in_w, in_h, row, out_w, h2, v2, line);
            }
            if comps.len() == 1 {
                for (px, &g) in out.chunks_exact_mut(3).zip(&lines[0][..out_w]) {
                    px.copy_from_slice(&[g, g, g]);
                }
                continue;
            }
            let (y, cb, cr) = (&lines[0][..out_w], &lines[1][..out_w], &lines[2][..out_w]);
            let (vector, scalar) = out.split_at_mut(vector_px * 3);
            for (k, px) in vector.chunks_exact_mut(3).enumerate() {
                px.copy_from_slice(&ycbcr_to_rgb_ssse3(y[k], cb[k], cr[k]));
            }
            for (k, px) in scalar.chunks_exact_mut(3).enumerate() {
                let k = vector_px + k;
                px.copy_from_slice(&ycbcr_to_rgb(y[k], cb[k], cr[k]));
            }
        }
        img
    }
}

/// Skips one block's AC coefficients: a run of whole symbols in one step where `runs` (the
/// table of [`fill_ac_runs`]) has one that stays inside the block, else each code and its
/// value bits in one step. None for an invalid code, an end-of-band run (progressive only) or a
/// run past the block's end, which the general decoder treats in ways of its own.
#[inline(always)]
pub(crate) fn skip_ac(bits: &mut Bits<'_>, ac: &Huffman, runs: &[u16]) -> Option<()> {
    let mut k = 1u16;
    while k < 64 {
        if bits.count < 27 {
            bits.refill();
        }
        // A run: every symbol of it starts before coefficient 64 and ends by it (the one-by-one
        // checks below pass), and one that ends with the end of block reads it before 64.
        let run = runs[bits.peek(AC_RUN_BITS) as usize];
        let (run_bits, run_steps) = (u32::from(run & AC_RUN_LEN_MASK), run >> AC_RUN_STEP_SHIFT);
        if run & AC_RUN_EOB != 0 {
            if k + run_steps < 64 {
                bits.consume(run_bits);
                return Some(());
            }
        } else if run != 0 && k + run_steps <= 64 {
            bits.consume(run_bits);
            k += run_steps;
            continue;
        }
        let mut e = ac.skip[bits.peek(LOOKAHEAD_BITS) as usize];
        if e == SKIP_LONG_CODE {
            // long_symbol consumes the code: what is left to skip is the value's bits.
            e = skip_entry(0, bits.long_symbol(ac)?);
        }
        let (skip_bits, step) = (u32::from(e & 31), e >> 5);
        match step {
            0 => {
                bits.consume(skip_bits);
                return Some(());
            }
            SKIP_INVALID => return None,
            // A run past the block's end (the zero run of 16 may end it exactly).
            _ if step != 16 && k + step > 64 => return None,
            _ => {
                bits.consume(skip_bits);
                k += step;
            }
        }
    }
    Some(())
}

/// One output row of a component, upsampled to full resolution into `out` (`h2`: horizontally
/// by 2, `v2`: vertically by 2), with the general decoder's filters and row pairing.
#[allow(clippy::too_many_arguments)]
fn upsample_row(
    plane: &[u8],
    stride: usize,
    in_w: usize,
    in_h: usize,
    row: usize,
    out_w: usize,
    h2: bool,
    v2: bool,
    out: &mut [u8],
) {
    if !v2 {
        let input = &plane[row * stride..];
        if !h2 {
            out[..out_w].copy_from_slice(&input[..out_w]);
            return;
        }
        if in_w == 1 {
            out[..2].copy_from_slice(&[input[0], input[0]]);
            return;
        }
        let tri = |near: u8, far: u8| ((u32::from(near) * 3 + u32::from(far) + 2) >> 2) as u8;
        out[0] = input[0];
        out[1] = tri(input[0], input[1]);
        for i in 1..in_w - 1 {
            out[2 * i] = tri(input[i], input[i - 1]);
            out[2 * i + 1] = tri(input[i], input[i + 1]);
        }
        out[2 * (in_w - 1)] = tri(input[in_w - 1], input[in_w - 2]);
        out[2 * (in_w - 1) + 1] = input[in_w - 1];
        return;
    }
    // Output row 2k pairs input row k with row k - 1 (k itself at the top), row 2k + 1 with
    // row k + 1 (k at the bottom).
    let near_row = row / 2;
    let far_row = if row.is_multiple_of(2) {
        near_row.saturating_sub(1)
    } else {
        (near_row + 1).min(in_h - 1)
    };
    let near = &plane[near_row * stride..];
    let far = &plane[far_row * stride..];
    let col = |i: usize| 3 * u32::from(near[i]) + u32::from(far[i]);
    if !h2 {
        for (i, o) in out[..out_w].iter_mut().enumerate() {
            *o = ((col(i) + 2) >> 2) as u8;
        }
        return;
    }
    if in_w == 1 {
        let v = ((col(0) + 2) >> 2) as u8;
        out[..2].copy_from_slice(&[v, v]);
        return;
    }
    let mut t1 = col(0);
    out[0] = ((t1 + 2) >> 2) as u8;
    for i in 1..in_w {
        let t0 = t1;
        t1 = col(i);
        out[2 * i - 1] = ((3 * t0 + t1 + 8) >> 4) as u8;
        out[2 * i] = ((3 * t1 + t0 + 8) >> 4) as u8;
    }
    out[2 * in_w - 1] = ((t1 + 2) >> 2) as u8;
}

/// Pixels of a row of `width` that the general decoder converts with its SSSE3 formula: whole
/// vectors of 8, less one (it keeps a vector of border for its 16-byte loads); none without
/// SSSE3.
fn vector_pixels(width: usize) -> usize {
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    {
        if std::is_x86_feature_detected!("ssse3") {
            return (width / 8).saturating_sub(1) * 8;
        }
    }
    let _ = width;
    0
}

/// Bits of the scalar YCbCr formula's fixed point.
const FIXED_POINT_BITS: i32 = 20;

/// `x` in the scalar formula's fixed point, rounded as the general decoder rounds it (in f32).
const fn fixed(x: f32) -> i32 {
    (x * (1 << FIXED_POINT_BITS) as f32 + 0.5) as i32
}

/// JFIF YCbCr to RGB in the general decoder's scalar fixed point.
#[inline(always)]
fn ycbcr_to_rgb(y: u8, cb: u8, cr: u8) -> [u8; 3] {
    const R_CR: i32 = fixed(1.40200);
    const G_CB: i32 = fixed(0.34414);
    const G_CR: i32 = fixed(0.71414);
    const B_CB: i32 = fixed(1.77200);
    let clamp = |v: i32| (v >> FIXED_POINT_BITS).clamp(0, 255) as u8;
    let y = i32::from(y) * (1 << FIXED_POINT_BITS) + (1 << FIXED_POINT_BITS) / 2;
    let (cb, cr) = (i32::from(cb) - 128, i32::from(cr) - 128);
    [
        clamp(y + R_CR * cr),
        clamp(y - G_CB * cb - G_CR * cr),
        clamp(y + B_CB * cb),
    ]
}

/// JFIF YCbCr to RGB in the general decoder's SSSE3 arithmetic, one lane: 16-bit values with 6
/// fraction bits, saturating adds, and `mulhrs` (a product's rounded top half) by the
/// constants' 15-bit fractions.
#[inline(always)]
fn ycbcr_to_rgb_ssse3(y: u8, cb: u8, cr: u8) -> [u8; 3] {
    const SHIFT: u32 = 6;
    let mulhrs = |a: i16, b: i16| ((i32::from(a) * i32::from(b) + (1 << 14)) >> 15) as i16;
    let y = (i16::from(y) << SHIFT).saturating_add((1 << SHIFT) >> 1);
    let cb = (i16::from(cb) << SHIFT).saturating_sub(128 << SHIFT);
    let cr = (i16::from(cr) << SHIFT).saturating_sub(128 << SHIFT);
    let cr_1402 = mulhrs(cr, 13173).saturating_add(cr);
    let cb_0344 = mulhrs(cb, 11276);
    let cr_0714 = mulhrs(cr, 23401);
    let cb_1772 = mulhrs(cb, 25297).saturating_add(cb);
    let pack = |v: i16| (v >> SHIFT).clamp(0, 255) as u8;
    [
        pack(y.saturating_add(cr_1402)),
        pack(y.saturating_sub(cb_0344.saturating_add(cr_0714))),
        pack(y.saturating_add(cb_1772)),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The four tables of the standard DHT segment (JPEG Annex K.3): luminance DC, chrominance
    /// DC, luminance AC, chrominance AC.
    fn standard_tables() -> Vec<Huffman> {
        let seg = crate::jpeg::standard_dht_segment();
        let mut s = &seg[4..];
        let mut out = Vec::new();
        while !s.is_empty() {
            let counts: &[u8; 16] = s[1..17].try_into().unwrap();
            let total: usize = counts.iter().map(|&c| usize::from(c)).sum();
            out.push(Huffman::new(counts, &s[17..17 + total]).unwrap());
            s = &s[17 + total..];
        }
        out
    }

    /// With the standard luminance tables, a block of DC difference 0 (code `00`) and at once
    /// the end of block (`1010`) is 6 bits in one lookup, difference -1 (`010`, value `0`) 8
    /// bits; a block whose first AC symbol is not the end of block (`00` then `00`: a 1 of
    /// size 1) is left to the symbol path.
    #[test]
    fn an_empty_block_is_one_lookup() {
        let t = standard_tables();
        let mut table = Vec::new();
        fill_empty_blocks(&t[0], &t[2], &mut table);
        let at = |bits: u32, len: u32| table[(bits << (BLOCK_BITS - len)) as usize];
        // 00 (size 0), 1010 (end of block).
        assert_eq!(at(0b001010, 6), 6 << 16);
        // 010 (size 1), 0 (-1) or 1 (+1), 1010.
        assert_eq!(at(0b01001010, 8), 8 << 16 | u32::from(-1i16 as u16));
        assert_eq!(at(0b01011010, 8), 8 << 16 | 1);
        // 00 (size 0), 00 (run 0, size 1: an AC coefficient).
        assert_eq!(at(0b0000, 4), 0);
        let filled = table.iter().filter(|&&e| e != 0).count();
        assert!(filled > 0 && filled < table.len(), "{filled}");
    }

    /// With the standard luminance AC table, `00 0` (run 0, size 1) twice and the end of block
    /// `1010` are 10 bits, one run of 2 coefficients that ends the block; `01 01` (run 0, size
    /// 2) three times fills the 12 bits; a code the 12 bits cut off ends a run before it.
    #[test]
    fn a_run_of_ac_symbols_is_one_lookup() {
        let t = standard_tables();
        let mut table = Vec::new();
        fill_ac_runs(&t[2], &mut table);
        let at = |bits: u32, len: u32| table[(bits << (AC_RUN_BITS - len)) as usize];
        // 000 000 1010.
        assert_eq!(
            at(0b0000001010, 10),
            10 | AC_RUN_EOB | 2 << AC_RUN_STEP_SHIFT
        );
        // 0101 0101 0101: 12 bits, 3 coefficients, no end of block.
        assert_eq!(at(0b010101010101, 12), 12 | 3 << AC_RUN_STEP_SHIFT);
        // 000 0101 0101, then the first bit of a code: 11 bits, 3 coefficients.
        assert_eq!(at(0b000010101010, 12), 11 | 3 << AC_RUN_STEP_SHIFT);
    }

    /// Skipping blocks with the run table consumes exactly the bits, and gives exactly the
    /// answers, of skipping them symbol by symbol (an all-zero table), on streams of random
    /// bits with the standard luminance and chrominance AC tables.
    #[test]
    fn runs_skip_the_same_bits_as_symbols_one_by_one() {
        let t = standard_tables();
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        for ac in [&t[2], &t[3]] {
            let mut runs = Vec::new();
            fill_ac_runs(ac, &mut runs);
            let none = vec![0u16; runs.len()];
            for _ in 0..200 {
                // Random bytes (no 0xFF: stuffing is the bit reader's business), mostly zero
                // bits so that blocks end early, as in a real frame.
                let data: Vec<u8> = (0..64)
                    .map(|_| {
                        state ^= state << 13;
                        state ^= state >> 7;
                        state ^= state << 17;
                        (state as u8 & (state >> 8) as u8).min(0xFE)
                    })
                    .collect();
                let (mut fast, mut slow) = (Bits::new(&data, 0), Bits::new(&data, 0));
                for _ in 0..8 {
                    let a = skip_ac(&mut fast, ac, &runs);
                    let b = skip_ac(&mut slow, ac, &none);
                    assert_eq!(a, b);
                    // The bits consumed (when each refills differs, not what it reads).
                    let consumed = |b: &Bits<'_>| (8 * b.pos as u32 - b.count, b.overrun);
                    assert_eq!(consumed(&fast), consumed(&slow));
                    if a.is_none() {
                        break;
                    }
                }
            }
        }
    }

    /// Code counts that overfill a length's code space are refused, never indexed past the
    /// lookahead table; a full but valid code is taken. (The frames themselves are compared
    /// with the general decoder in `crate::jpeg`'s tests.)
    #[test]
    fn an_over_full_code_length_is_refused() {
        let mut counts = [0u8; 16];
        // Two codes of length 1 fill the code space: a third is one too many.
        counts[0] = 3;
        assert!(Huffman::new(&counts, &[1, 2, 3]).is_none());
        counts[0] = 2;
        assert!(Huffman::new(&counts, &[1, 2]).is_some());
        // 255 codes of length 9 (512 fit) after 255 of length 8 (256 fit): too many.
        let mut counts = [0u8; 16];
        counts[7] = 255;
        counts[8] = 255;
        assert!(Huffman::new(&counts, &[0u8; 510]).is_none());
    }
}
