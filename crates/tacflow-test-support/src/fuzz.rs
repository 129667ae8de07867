//! Frame fuzzing shared by the seeded property test (`tests/it/fuzz_frames.rs`), the glitch test
//! (`tests/it/tracking_slip.rs`) and the long run (`cargo run --release --example fuzz_frames`):
//! glitch frames made from real ones, cheap random mutations, random frames, and the
//! invariants every result must keep.

use std::collections::BTreeMap;
use std::fmt;

use image::{imageops, Rgb, RgbImage};
use tacflow::TactileFrame;
use tacflow::{AffineMap, SplitMix64};

/// A bad frame made from a clean one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Glitch {
    /// One to four blocks of one random grey level.
    Blocks,
    /// Mirrored left to right.
    MirrorX,
    /// Mirrored top to bottom.
    MirrorY,
    /// Scaled up 10-30 % about the centre.
    Grow,
    /// Scaled down 10-30 % about the centre.
    Shrink,
    /// Shifted by half a lattice spacing in a random direction.
    HalfStepShift,
    /// Shifted by 0.7-1.3 lattice spacings in a random direction.
    StepShift,
    /// Another sensor's frame resized to this one's size.
    OtherSensor,
    /// All black.
    Black,
    /// Uniform RGB noise.
    Noise,
}

/// Every glitch.
pub const GLITCHES: [Glitch; 10] = [
    Glitch::Blocks,
    Glitch::MirrorX,
    Glitch::MirrorY,
    Glitch::Grow,
    Glitch::Shrink,
    Glitch::HalfStepShift,
    Glitch::StepShift,
    Glitch::OtherSensor,
    Glitch::Black,
    Glitch::Noise,
];

/// Makes a `kind` glitch of `clean`; `spacing` is the lattice spacing (px), `other` another
/// sensor's frames (any size).
pub fn glitch(
    kind: Glitch,
    clean: &RgbImage,
    spacing: f64,
    rng: &mut SplitMix64,
    other: &[RgbImage],
) -> RgbImage {
    let (w, h) = clean.dimensions();
    let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
    let direction = |rng: &mut SplitMix64| {
        let a = rng.uniform() * std::f64::consts::TAU;
        (a.cos(), a.sin())
    };
    match kind {
        Glitch::Blocks => {
            let mut img = clean.clone();
            for _ in 0..1 + rng.next_u64() % 4 {
                let v = rng.next_u64() as u8;
                fill_block(&mut img, rng, Rgb([v, v, v]));
            }
            img
        }
        Glitch::MirrorX => imageops::flip_horizontal(clean),
        Glitch::MirrorY => imageops::flip_vertical(clean),
        Glitch::Grow => AffineMap::dilation(0.1 + 0.2 * rng.uniform(), cx, cy).warp(clean),
        Glitch::Shrink => AffineMap::dilation(-0.1 - 0.2 * rng.uniform(), cx, cy).warp(clean),
        Glitch::HalfStepShift => {
            let (c, s) = direction(rng);
            AffineMap::translation(0.5 * spacing * c, 0.5 * spacing * s).warp(clean)
        }
        Glitch::StepShift => {
            let (c, s) = direction(rng);
            let r = (0.7 + 0.6 * rng.uniform()) * spacing;
            AffineMap::translation(r * c, r * s).warp(clean)
        }
        Glitch::OtherSensor => {
            let src = &other[(rng.next_u64() % other.len() as u64) as usize];
            imageops::resize(src, w, h, imageops::FilterType::Triangle)
        }
        Glitch::Black => RgbImage::from_pixel(w, h, Rgb([0, 0, 0])),
        Glitch::Noise => {
            let mut img = clean.clone();
            fill_noise(&mut img, rng);
            img
        }
    }
}

/// Fills a random block (8 px up to half the frame on each side) with `v`.
fn fill_block(img: &mut RgbImage, rng: &mut SplitMix64, v: Rgb<u8>) {
    let (w, h) = img.dimensions();
    let bw = (8 + (rng.next_u64() % (w as u64 / 2).max(1)) as u32).min(w);
    let bh = (8 + (rng.next_u64() % (h as u64 / 2).max(1)) as u32).min(h);
    let x0 = (rng.next_u64() % (w - bw + 1) as u64) as u32;
    let y0 = (rng.next_u64() % (h - bh + 1) as u64) as u32;
    for y in y0..y0 + bh {
        for x in x0..x0 + bw {
            img.put_pixel(x, y, v);
        }
    }
}

fn fill_noise(img: &mut RgbImage, rng: &mut SplitMix64) {
    for px in img.as_mut().chunks_mut(8) {
        let v = rng.next_u64().to_le_bytes();
        px.copy_from_slice(&v[..px.len()]);
    }
}

/// What kind of frame the fuzzer made.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum FrameClass {
    /// A real frame, unchanged.
    Clean,
    /// A glitch of a real frame.
    Glitch(Glitch),
    /// A real or glitch frame with cheap random damage (blocks, noisy rows, a dead channel,
    /// gain, byte flips).
    Mutated,
    /// A random frame: uniform noise, one colour, or stripes.
    Random,
}

impl fmt::Display for FrameClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrameClass::Clean => write!(f, "clean"),
            FrameClass::Glitch(g) => write!(f, "glitch:{g:?}"),
            FrameClass::Mutated => write!(f, "mutated"),
            FrameClass::Random => write!(f, "random"),
        }
    }
}

/// Makes frames: a stream of real frames with glitch, mutated and random frames mixed in.
/// Glitch frames come from a pool made once, so a frame costs a copy and a few cheap
/// mutations.
pub struct FrameFuzzer {
    frames: Vec<RgbImage>,
    pool: Vec<(Glitch, RgbImage)>,
    rng: SplitMix64,
    next_clean: usize,
}

impl FrameFuzzer {
    /// `frames`: the real sequence (all one size); `other`: another sensor's frames; `spacing`:
    /// the lattice spacing, px; `pool_per_glitch` glitch frames of each kind are made now.
    pub fn new(
        frames: Vec<RgbImage>,
        other: &[RgbImage],
        spacing: f64,
        pool_per_glitch: usize,
        seed: u64,
    ) -> Self {
        let mut rng = SplitMix64(seed);
        let mut pool = Vec::new();
        for &g in &GLITCHES {
            for _ in 0..pool_per_glitch {
                let src = &frames[(rng.next_u64() % frames.len() as u64) as usize];
                pool.push((g, glitch(g, src, spacing, &mut rng, other)));
            }
        }
        Self {
            frames,
            pool,
            rng,
            next_clean: 0,
        }
    }

    /// Writes the next frame into `out` (resized to the sequence's size) and says what it is.
    /// Real frames come in order, so a sequence tracker sees a real sequence with bad frames in
    /// it.
    pub fn next_into(&mut self, out: &mut RgbImage) -> FrameClass {
        let r = self.rng.next_u64() % 100;
        let class = match r {
            0..=39 => {
                let f = &self.frames[self.next_clean];
                self.next_clean = (self.next_clean + 1) % self.frames.len();
                out.clone_from(f);
                FrameClass::Clean
            }
            40..=64 => {
                let (g, f) = &self.pool[(self.rng.next_u64() % self.pool.len() as u64) as usize];
                out.clone_from(f);
                FrameClass::Glitch(*g)
            }
            65..=89 => {
                let src = if self.rng.next_u64().is_multiple_of(2) {
                    &self.frames[self.next_clean]
                } else {
                    &self.pool[(self.rng.next_u64() % self.pool.len() as u64) as usize].1
                };
                out.clone_from(src);
                for _ in 0..1 + self.rng.next_u64() % 3 {
                    self.mutate(out);
                }
                FrameClass::Mutated
            }
            _ => {
                out.clone_from(&self.frames[0]);
                match self.rng.next_u64() % 3 {
                    0 => fill_noise(out, &mut self.rng),
                    1 => {
                        let v = self.rng.next_u64().to_le_bytes();
                        for p in out.pixels_mut() {
                            *p = Rgb([v[0], v[1], v[2]]);
                        }
                    }
                    _ => {
                        let period = 2 + (self.rng.next_u64() % 40) as u32;
                        let (a, b) = (self.rng.next_u64() as u8, self.rng.next_u64() as u8);
                        let vertical = self.rng.next_u64().is_multiple_of(2);
                        for (x, y, p) in out.enumerate_pixels_mut() {
                            let k = if vertical { x } else { y };
                            let v = if (k / period).is_multiple_of(2) { a } else { b };
                            *p = Rgb([v, v, v]);
                        }
                    }
                }
                FrameClass::Random
            }
        };
        class
    }

    fn mutate(&mut self, img: &mut RgbImage) {
        let rng = &mut self.rng;
        match rng.next_u64() % 5 {
            0 => {
                let v = rng.next_u64().to_le_bytes();
                fill_block(img, rng, Rgb([v[0], v[1], v[2]]));
            }
            1 => {
                // Noisy rows (a torn transfer).
                let h = img.height();
                let w = img.width() as usize * 3;
                let y0 = (rng.next_u64() % h as u64) as usize;
                let rows = 1 + (rng.next_u64() % 16) as usize;
                let data: &mut [u8] = img.as_mut();
                let end = ((y0 + rows) * w).min(data.len());
                for b in &mut data[y0 * w..end] {
                    *b = rng.next_u64() as u8;
                }
            }
            2 => {
                // A dead colour channel.
                let c = (rng.next_u64() % 3) as usize;
                for p in img.pixels_mut() {
                    p.0[c] = 0;
                }
            }
            3 => {
                // Gain, saturating.
                let g = 0.2 + 2.8 * rng.uniform();
                for b in img.as_mut().iter_mut() {
                    *b = (*b as f64 * g).min(255.0) as u8;
                }
            }
            _ => {
                // Scattered byte flips.
                let n = img.as_raw().len() as u64;
                for _ in 0..1 + rng.next_u64() % 2000 {
                    let i = (rng.next_u64() % n) as usize;
                    let v = rng.next_u64() as u8;
                    img.as_mut()[i] ^= v;
                }
            }
        }
    }
}

/// The invariants of one result: every number finite, the counts adding up, and the flags
/// consistent with the numbers (a clear frame has a Curl, a divergence, a mean displacement
/// and at least half of the markers matched). The first broken one, in words.
pub fn check_result(f: &TactileFrame) -> Result<(), String> {
    for (k, m) in f.markers.iter().enumerate() {
        let nums = m
            .reference_px
            .iter()
            .chain(&m.position_px)
            .chain(&m.displacement_px)
            .chain(m.curl.iter())
            .chain(m.divergence.iter());
        if nums.clone().any(|v| !v.is_finite()) {
            return Err(format!("marker {k} has a non-finite number: {m:?}"));
        }
    }
    let means = f
        .mean_displacement_px
        .iter()
        .flatten()
        .chain(f.curl.iter())
        .chain(f.divergence.iter());
    if means.clone().any(|v| !v.is_finite()) {
        return Err(format!(
            "non-finite frame mean: displacement {:?}, curl {:?}, divergence {:?}",
            f.mean_displacement_px, f.curl, f.divergence
        ));
    }
    let n = f.markers_reference;
    if f.markers.len() != n || f.matched + f.inferred + f.missing != n {
        return Err(format!(
            "counts do not add up: {} markers, {} + {} + {} of {n}",
            f.markers.len(),
            f.matched,
            f.inferred,
            f.missing
        ));
    }
    if f.field_markers > f.matched {
        return Err(format!(
            "{} field markers but {} matched",
            f.field_markers, f.matched
        ));
    }
    if f.flags.no_markers != (f.matched == 0) || f.flags.no_field != f.curl.is_none() {
        return Err(format!(
            "flags {:?} disagree with {} matched, curl {:?}",
            f.flags, f.matched, f.curl
        ));
    }
    if f.flags.is_clear()
        && (f.curl.is_none()
            || f.divergence.is_none()
            || f.mean_displacement_px.is_none()
            || 2 * f.matched < n)
    {
        return Err(format!(
            "clear frame with curl {:?}, divergence {:?}, mean {:?}, {} of {n} matched",
            f.curl, f.divergence, f.mean_displacement_px, f.matched
        ));
    }
    Ok(())
}

/// Counts per frame class: frames, clear frames, each flag, broken invariants, panics.
#[derive(Clone, Debug, Default)]
pub struct Tally {
    classes: BTreeMap<FrameClass, ClassCounts>,
}

/// The counts of one class.
#[derive(Clone, Debug, Default)]
pub struct ClassCounts {
    /// Frames run.
    pub frames: u64,
    /// Frames with no flag set.
    pub clear: u64,
    /// Frames per set flag.
    pub flags: BTreeMap<&'static str, u64>,
    /// Results that broke an invariant of [`check_result`].
    pub broken: u64,
    /// Frames whose processing returned an error.
    pub errors: u64,
    /// Frames whose processing panicked.
    pub panics: u64,
}

impl Tally {
    /// Counts one result of a frame of `class`.
    pub fn add(&mut self, class: FrameClass, result: &TactileFrame, check: &Result<(), String>) {
        let c = self.classes.entry(class).or_default();
        c.frames += 1;
        c.clear += result.flags.is_clear() as u64;
        for name in result.flags.names() {
            *c.flags.entry(name).or_default() += 1;
        }
        c.broken += check.is_err() as u64;
    }

    /// Counts a frame that returned an error.
    pub fn add_error(&mut self, class: FrameClass) {
        let c = self.classes.entry(class).or_default();
        c.frames += 1;
        c.errors += 1;
    }

    /// Counts a frame that panicked.
    pub fn add_panic(&mut self, class: FrameClass) {
        let c = self.classes.entry(class).or_default();
        c.frames += 1;
        c.panics += 1;
    }

    /// Adds another tally's counts.
    pub fn merge(&mut self, other: &Tally) {
        for (k, o) in &other.classes {
            let c = self.classes.entry(*k).or_default();
            c.frames += o.frames;
            c.clear += o.clear;
            c.broken += o.broken;
            c.errors += o.errors;
            c.panics += o.panics;
            for (f, n) in &o.flags {
                *c.flags.entry(f).or_default() += n;
            }
        }
    }

    /// The counts of one class, if any frame of it ran.
    pub fn class(&self, class: FrameClass) -> Option<&ClassCounts> {
        self.classes.get(&class)
    }

    /// Totals over every class.
    pub fn total(&self) -> ClassCounts {
        let mut t = ClassCounts::default();
        for o in self.classes.values() {
            t.frames += o.frames;
            t.clear += o.clear;
            t.broken += o.broken;
            t.errors += o.errors;
            t.panics += o.panics;
            for (f, n) in &o.flags {
                *t.flags.entry(f).or_default() += n;
            }
        }
        t
    }
}

impl fmt::Display for Tally {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let row = |f: &mut fmt::Formatter<'_>, name: &str, c: &ClassCounts| {
            let flags: Vec<String> = c.flags.iter().map(|(k, v)| format!("{k}={v}")).collect();
            writeln!(
                f,
                "{name:<22} {:>9} frames {:>9} clear {:>4} broken {:>4} errors {:>4} panics  {}",
                c.frames,
                c.clear,
                c.broken,
                c.errors,
                c.panics,
                flags.join(" ")
            )
        };
        for (k, c) in &self.classes {
            row(f, &k.to_string(), c)?;
        }
        row(f, "total", &self.total())
    }
}

/// Damage to the bytes of a container or a stream: the AVI and MJPEG fuzz of the io crate's
/// tests (`crates/tacflow-io/tests/it/fuzz_containers.rs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum ByteDamage {
    /// 1 to 4 bytes anywhere XORed with a random non-zero value.
    Flip,
    /// One bit of a frame's data flipped.
    FrameBit,
    /// The bytes cut at a random length.
    Cut,
    /// A frame chunk's size field changed: by -3 to +3, to 0, or to a random 32-bit value.
    ChunkSize,
    /// A frame chunk's id overwritten with random bytes.
    ChunkId,
    /// Two bytes inside a frame overwritten with a stray SOI (`FF D8`).
    StraySoiInside,
    /// A stray SOI put between two frames.
    StraySoiBetween,
    /// A frame's SOI overwritten.
    LostSoi,
    /// 1 to 64 random bytes put between two frames.
    Garbage,
}

/// Every damage of an AVI (a container of chunks).
pub const AVI_DAMAGE: [ByteDamage; 7] = [
    ByteDamage::Flip,
    ByteDamage::FrameBit,
    ByteDamage::Cut,
    ByteDamage::ChunkSize,
    ByteDamage::ChunkId,
    ByteDamage::StraySoiInside,
    ByteDamage::LostSoi,
];

/// Every damage of an MJPEG stream (concatenated JPEGs).
pub const MJPEG_DAMAGE: [ByteDamage; 7] = [
    ByteDamage::Flip,
    ByteDamage::FrameBit,
    ByteDamage::Cut,
    ByteDamage::StraySoiInside,
    ByteDamage::StraySoiBetween,
    ByteDamage::LostSoi,
    ByteDamage::Garbage,
];

/// Where one frame lies in a container or stream: `header` is its chunk header's offset (the
/// frame's own offset in a stream without chunks), `data` its first byte, `len` its length.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameSpan {
    /// Offset of the chunk header (AVI), or of the frame itself.
    pub header: usize,
    /// Offset of the frame's first byte (its SOI).
    pub data: usize,
    /// The frame's length, bytes.
    pub len: usize,
}

/// `bytes` with one `kind` of damage, at a place `rng` picks among `frames`.
pub fn damage_bytes(
    bytes: &[u8],
    frames: &[FrameSpan],
    kind: ByteDamage,
    rng: &mut SplitMix64,
) -> Vec<u8> {
    let mut out = bytes.to_vec();
    let pick = |rng: &mut SplitMix64, n: usize| (rng.next_u64() % n.max(1) as u64) as usize;
    let f = frames[pick(rng, frames.len())];
    match kind {
        ByteDamage::Flip => {
            for _ in 0..1 + pick(rng, 4) {
                let at = pick(rng, out.len());
                out[at] ^= 1 + pick(rng, 255) as u8;
            }
        }
        ByteDamage::FrameBit => {
            // Past the SOI, before the EOI.
            let at = f.data + 2 + pick(rng, f.len - 4);
            out[at] ^= 1 << pick(rng, 8);
        }
        ByteDamage::Cut => out.truncate(pick(rng, out.len())),
        ByteDamage::ChunkSize => {
            let at = f.header + 4;
            let old = u32::from_le_bytes(out[at..at + 4].try_into().unwrap());
            let new = match pick(rng, 3) {
                0 => old.wrapping_add(pick(rng, 7) as u32).wrapping_sub(3),
                1 => 0,
                _ => rng.next_u64() as u32,
            };
            out[at..at + 4].copy_from_slice(&new.to_le_bytes());
        }
        ByteDamage::ChunkId => {
            let v = rng.next_u64().to_le_bytes();
            out[f.header..f.header + 4].copy_from_slice(&v[..4]);
        }
        ByteDamage::StraySoiInside => {
            let at = f.data + 2 + pick(rng, f.len - 5);
            out[at..at + 2].copy_from_slice(&[0xFF, 0xD8]);
        }
        ByteDamage::StraySoiBetween => {
            out.splice(f.header..f.header, [0xFF, 0xD8]);
        }
        ByteDamage::LostSoi => {
            out[f.data + 1] = rng.next_u64() as u8 & 0x7F;
        }
        ByteDamage::Garbage => {
            let n = 1 + pick(rng, 64);
            let g: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
            out.splice(f.header..f.header, g);
        }
    }
    out
}

/// Damage to a recording's timestamps sidecar (`sequence,timestamp_s,dropped_before` rows).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum StampDamage {
    /// A timestamp below 0.
    Negative,
    /// A timestamp below the one before.
    Decreasing,
    /// A timestamp equal to the one before.
    Duplicated,
    /// The last timestamp 1e300 s (finite, a jump past any replay's patience).
    Huge,
    /// The last timestamp 1.8e19 s (past a u64 of nanoseconds).
    PastNanoseconds,
    /// A timestamp `NaN`.
    NotANumber,
    /// A timestamp `inf`.
    Infinite,
    /// A sequence equal to the one before.
    SequenceRepeated,
    /// A sequence below the one before.
    SequenceDecreasing,
    /// The last sequence 2^64 - 1.
    SequenceMax,
}

/// Every timestamp damage.
pub const STAMP_DAMAGE: [StampDamage; 10] = [
    StampDamage::Negative,
    StampDamage::Decreasing,
    StampDamage::Duplicated,
    StampDamage::Huge,
    StampDamage::PastNanoseconds,
    StampDamage::NotANumber,
    StampDamage::Infinite,
    StampDamage::SequenceRepeated,
    StampDamage::SequenceDecreasing,
    StampDamage::SequenceMax,
];

/// What a reader must make of a damaged sidecar.
#[derive(Clone, Debug, PartialEq)]
pub enum StampVerdict {
    /// Refused with a clear error: a time or sequence no recording can have.
    Refused,
    /// Read, with a note saying what is odd, frames carrying these `(sequence, timestamp_s)`.
    Noted(Vec<(u64, f64)>),
    /// Read as it is: frames carry these `(sequence, timestamp_s)`.
    Read(Vec<(u64, f64)>),
}

/// The sidecar text of `rows` (at least 2) with one `kind` of damage at a row `rng` picks, and
/// what a reader must make of it.
pub fn damage_stamps(
    rows: &[(u64, f64)],
    kind: StampDamage,
    rng: &mut SplitMix64,
) -> (String, StampVerdict) {
    let mut rows: Vec<(u64, String)> = rows.iter().map(|&(s, t)| (s, format!("{t}"))).collect();
    let n = rows.len();
    // A row with one before it.
    let i = 1 + (rng.next_u64() % (n as u64 - 1)) as usize;
    let verdict_of = |rows: &[(u64, String)]| -> Vec<(u64, f64)> {
        rows.iter()
            .map(|(s, t)| (*s, t.parse::<f64>().unwrap()))
            .collect()
    };
    let verdict = match kind {
        StampDamage::Negative => {
            rows[0].1 = "-0.5".into();
            StampVerdict::Refused
        }
        StampDamage::Decreasing => {
            let before: f64 = rows[i - 1].1.parse().unwrap();
            rows[i].1 = format!("{}", before - 0.001);
            StampVerdict::Refused
        }
        StampDamage::Duplicated => {
            rows[i].1 = rows[i - 1].1.clone();
            StampVerdict::Noted(verdict_of(&rows))
        }
        StampDamage::Huge => {
            rows[n - 1].1 = "1e300".into();
            StampVerdict::Read(verdict_of(&rows))
        }
        StampDamage::PastNanoseconds => {
            rows[n - 1].1 = "1.8e19".into();
            StampVerdict::Read(verdict_of(&rows))
        }
        StampDamage::NotANumber => {
            rows[i].1 = "NaN".into();
            StampVerdict::Refused
        }
        StampDamage::Infinite => {
            rows[i].1 = "inf".into();
            StampVerdict::Refused
        }
        StampDamage::SequenceRepeated => {
            rows[i].0 = rows[i - 1].0;
            StampVerdict::Refused
        }
        StampDamage::SequenceDecreasing => {
            rows[i].0 = rows[i - 1].0.saturating_sub(1);
            StampVerdict::Refused
        }
        StampDamage::SequenceMax => {
            rows[n - 1].0 = u64::MAX;
            StampVerdict::Read(verdict_of(&rows))
        }
    };
    let mut text = String::from("sequence,timestamp_s,dropped_before\n");
    for (s, t) in &rows {
        text.push_str(&format!("{s},{t},0\n"));
    }
    (text, verdict)
}

/// How one damaged input ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Outcome {
    /// A clear error (opening or reading refused it, saying why).
    Error,
    /// Every frame read, each as it was.
    Intact,
    /// Every frame read is as it was, and what was lost or odd is said (a skipped frame, a
    /// note).
    Reported,
    /// Frames read with their sequences and times, but one's pixels differ: its JPEG decodes
    /// cleanly to its EOI (a flipped bit of a coefficient's value), so nothing in the bytes
    /// shows the damage.
    Altered,
    /// A frame read with a wrong sequence or time, a frame lost without a word, or (for
    /// damage outside the JPEG data) wrong pixels.
    SilentlyWrong,
    /// Reading took longer than the bound.
    Slow,
    /// Reading panicked.
    Panic,
}

/// Outcomes per kind of damage.
#[derive(Clone, Debug, Default)]
pub struct OutcomeTally {
    counts: BTreeMap<String, BTreeMap<Outcome, u64>>,
}

impl OutcomeTally {
    /// Counts one input damaged by `kind` that ended in `outcome`.
    pub fn add(&mut self, kind: impl fmt::Debug, outcome: Outcome) {
        *self
            .counts
            .entry(format!("{kind:?}"))
            .or_default()
            .entry(outcome)
            .or_default() += 1;
    }

    /// Inputs that ended in `outcome`, over every kind.
    pub fn count(&self, outcome: Outcome) -> u64 {
        self.counts.values().filter_map(|c| c.get(&outcome)).sum()
    }

    /// Inputs counted.
    pub fn total(&self) -> u64 {
        self.counts.values().flat_map(|c| c.values()).sum()
    }
}

impl fmt::Display for OutcomeTally {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (kind, c) in &self.counts {
            let parts: Vec<String> = c.iter().map(|(o, n)| format!("{o:?}={n}")).collect();
            writeln!(f, "{kind:<22} {}", parts.join(" "))?;
        }
        write!(f, "total {}", self.total())
    }
}
