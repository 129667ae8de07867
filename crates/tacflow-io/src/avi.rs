//! MJPEG AVI files: a RIFF reader (the `idx1` index, or a scan of the `movi` list when the index
//! is missing or damaged) and a writer that stores JPEG bytes unchanged.

use std::fs::File;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::error::{IoError, Result};

/// Where one video frame's bytes lie in the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChunkRef {
    /// Absolute offset of the chunk's data, bytes.
    pub offset: u64,
    /// Length of the data, bytes.
    pub len: u32,
}

/// What the index told, for reporting.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IndexUse {
    /// The `idx1` index was read and every entry checked.
    Index,
    /// There was no index.
    ScannedNoIndex,
    /// The index was damaged (entries outside the file or not naming a video chunk).
    ScannedDamagedIndex,
}

/// An opened MJPEG AVI.
#[derive(Debug)]
pub struct AviReader {
    path: PathBuf,
    file: File,
    /// Frame width, px (from the main header).
    pub width: u32,
    /// Frame height, px.
    pub height: u32,
    /// Nominal frame rate, frames/s (0 when the header gives none).
    pub fps: f64,
    /// The video frames in order.
    pub frames: Vec<ChunkRef>,
    /// How the frames were found.
    pub index_use: IndexUse,
}

fn avi_err(path: &Path, reason: impl Into<String>) -> IoError {
    IoError::Avi {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

fn u32le(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Video chunk ids: `NNdc` (compressed) or `NNdb` (uncompressed) of stream 0.
fn is_video_chunk(id: &[u8]) -> bool {
    id.len() == 4 && &id[..2] == b"00" && (&id[2..] == b"dc" || &id[2..] == b"db")
}

impl AviReader {
    /// Opens `path` and locates its frames.
    pub fn open(path: &Path) -> Result<Self> {
        let read_err = |e| IoError::Read {
            path: path.to_path_buf(),
            source: e,
        };
        let mut file = File::open(path).map_err(read_err)?;
        let file_len = file.metadata().map_err(read_err)?.len();
        let mut head = [0u8; 12];
        file.read_exact(&mut head)
            .map_err(|_| avi_err(path, "shorter than a RIFF header"))?;
        if &head[..4] != b"RIFF" || &head[8..12] != b"AVI " {
            return Err(avi_err(path, "no RIFF 'AVI ' header"));
        }
        let (mut width, mut height, mut fps) = (0u32, 0u32, 0f64);
        let mut handler = [0u8; 4];
        let mut movi: Option<(u64, u64)> = None; // (offset of 'movi' fourcc, end)
        let mut idx1: Option<(u64, u32)> = None;
        // Top-level chunks.
        let mut pos = 12u64;
        while pos + 8 <= file_len {
            let mut ch = [0u8; 12];
            file.seek(SeekFrom::Start(pos)).map_err(read_err)?;
            let got = read_up_to(&mut file, &mut ch).map_err(read_err)?;
            if got < 8 {
                break;
            }
            let size = u64::from(u32le(&ch, 4));
            let body = pos + 8;
            let end = (body + size).min(file_len);
            if &ch[..4] == b"LIST" && got >= 12 {
                match &ch[8..12] {
                    b"hdrl" => {
                        let len = (end - body) as usize;
                        let mut hdrl = vec![0u8; len];
                        file.seek(SeekFrom::Start(body)).map_err(read_err)?;
                        file.read_exact(&mut hdrl).map_err(read_err)?;
                        parse_hdrl(&hdrl, &mut width, &mut height, &mut fps, &mut handler);
                    }
                    b"movi" => movi = Some((body, end)),
                    _ => {}
                }
            } else if &ch[..4] == b"idx1" {
                idx1 = Some((body, (end - body) as u32));
            }
            pos = body + size + (size & 1);
        }
        if width == 0 || height == 0 {
            return Err(avi_err(path, "no video stream header (avih/strh)"));
        }
        if !(handler == *b"MJPG" || handler == *b"mjpg" || handler == [0; 4]) {
            return Err(avi_err(
                path,
                format!(
                    "the video codec is {:?}, not MJPEG",
                    String::from_utf8_lossy(&handler)
                ),
            ));
        }
        let (movi_at, movi_end) = movi.ok_or_else(|| avi_err(path, "no 'movi' list"))?;
        let mut frames = Vec::new();
        let mut index_use = IndexUse::ScannedNoIndex;
        if let Some((at, len)) = idx1 {
            let mut idx = vec![0u8; len as usize];
            file.seek(SeekFrom::Start(at)).map_err(read_err)?;
            file.read_exact(&mut idx).map_err(read_err)?;
            match read_index(&mut file, &idx, movi_at, file_len) {
                Some(f) if !f.is_empty() => {
                    frames = f;
                    index_use = IndexUse::Index;
                }
                _ => index_use = IndexUse::ScannedDamagedIndex,
            }
        }
        if index_use != IndexUse::Index {
            frames = scan_movi(&mut file, movi_at + 4, movi_end).map_err(read_err)?;
        }
        Ok(Self {
            path: path.to_path_buf(),
            file,
            width,
            height,
            fps,
            frames,
            index_use,
        })
    }

    /// Reads frame `i`'s bytes into `buf` (replacing its contents).
    pub fn read_frame(&mut self, i: usize, buf: &mut Vec<u8>) -> Result<()> {
        let c = self.frames[i];
        buf.resize(c.len as usize, 0);
        self.file
            .seek(SeekFrom::Start(c.offset))
            .and_then(|_| self.file.read_exact(buf))
            .map_err(|e| IoError::Read {
                path: self.path.clone(),
                source: e,
            })
    }
}

fn read_up_to(f: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match f.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

fn parse_hdrl(b: &[u8], w: &mut u32, h: &mut u32, fps: &mut f64, handler: &mut [u8; 4]) {
    let mut pos = 4; // after 'hdrl'
    while pos + 8 <= b.len() {
        let id = &b[pos..pos + 4];
        let size = u32le(b, pos + 4) as usize;
        let body = pos + 8;
        let end = (body + size).min(b.len());
        match id {
            b"avih" if end - body >= 40 => {
                let us_per_frame = u32le(b, body);
                if us_per_frame > 0 && *fps == 0.0 {
                    *fps = 1e6 / f64::from(us_per_frame);
                }
                *w = u32le(b, body + 32);
                *h = u32le(b, body + 36);
            }
            b"LIST" if end - body >= 4 && &b[body..body + 4] == b"strl" => {
                // strh: fccType, fccHandler, flags, priority/language, initialFrames, scale, rate
                let mut p = body + 4;
                while p + 8 <= end {
                    let sid = &b[p..p + 4];
                    let ssize = u32le(b, p + 4) as usize;
                    let sb = p + 8;
                    if sid == b"strh" && sb + 28 <= end && &b[sb..sb + 4] == b"vids" {
                        handler.copy_from_slice(&b[sb + 4..sb + 8]);
                        let scale = u32le(b, sb + 20);
                        let rate = u32le(b, sb + 24);
                        if scale > 0 && rate > 0 {
                            *fps = f64::from(rate) / f64::from(scale);
                        }
                    }
                    p = sb + ssize + (ssize & 1);
                }
            }
            _ => {}
        }
        pos = body + size + (size & 1);
    }
}

/// Reads `idx1` entries and checks each against the file; `None` when any video entry is wrong.
fn read_index(file: &mut File, idx: &[u8], movi_at: u64, file_len: u64) -> Option<Vec<ChunkRef>> {
    let entries: Vec<(&[u8], u64, u32)> = idx
        .chunks_exact(16)
        .map(|e| (&e[..4], u64::from(u32le(e, 8)), u32le(e, 12)))
        .filter(|(id, _, _)| is_video_chunk(id))
        .collect();
    let first = entries.first()?;
    // Offsets are relative to the 'movi' fourcc (usual) or absolute (some writers).
    let mut hdr = [0u8; 8];
    let check = |file: &mut File, base: u64, off: u64, hdr: &mut [u8; 8]| -> Option<u32> {
        let at = base + off;
        file.seek(SeekFrom::Start(at)).ok()?;
        file.read_exact(hdr).ok()?;
        is_video_chunk(&hdr[..4]).then(|| u32le(hdr, 4))
    };
    let base = if check(file, movi_at, first.1, &mut hdr).is_some() {
        movi_at
    } else if check(file, 0, first.1, &mut hdr).is_some() {
        0
    } else {
        return None;
    };
    let mut out = Vec::with_capacity(entries.len());
    for (_, off, len) in entries {
        let size = check(file, base, off, &mut hdr)?;
        let data = base + off + 8;
        if size != len || data + u64::from(len) > file_len {
            return None;
        }
        out.push(ChunkRef { offset: data, len });
    }
    Some(out)
}

/// Walks the chunks of the `movi` list (and nested `rec ` lists) from `pos` to `end`.
fn scan_movi(file: &mut File, mut pos: u64, end: u64) -> std::io::Result<Vec<ChunkRef>> {
    let mut out = Vec::new();
    let mut hdr = [0u8; 12];
    while pos + 8 <= end {
        file.seek(SeekFrom::Start(pos))?;
        if read_up_to(file, &mut hdr)? < 8 {
            break;
        }
        let size = u32le(&hdr, 4);
        if &hdr[..4] == b"LIST" {
            pos += 12; // descend into 'rec ' lists
            continue;
        }
        let data = pos + 8;
        if data + u64::from(size) > end {
            break; // truncated last chunk
        }
        if is_video_chunk(&hdr[..4]) {
            out.push(ChunkRef {
                offset: data,
                len: size,
            });
        }
        pos = data + u64::from(size) + u64::from(size & 1);
    }
    Ok(out)
}

/// Writes an MJPEG AVI: JPEG bytes are stored as given, never re-encoded.
pub struct AviWriter {
    path: PathBuf,
    out: BufWriter<File>,
    width: u32,
    height: u32,
    fps: f64,
    index: Vec<(u32, u32)>, // (offset from 'movi' fourcc, size)
    movi_pos: u64,
    pos: u64,
}

/// RIFF sizes are 32-bit; this writer stops before a file would pass them.
const RIFF_LIMIT: u64 = u32::MAX as u64 - (1 << 20);

/// Byte offsets in the header written by [`AviWriter::create`], patched by `finish`.
const RIFF_SIZE_AT: u64 = 4;
const AVIH_FRAMES_AT: u64 = 48;
const STRH_LENGTH_AT: u64 = 140;
const MOVI_SIZE_AT: u64 = 216;

impl AviWriter {
    /// Creates `path` (it must not exist) for frames of `width` x `height` px at `fps`.
    pub fn create(path: &Path, width: u32, height: u32, fps: f64) -> Result<Self> {
        let werr = |e| IoError::Write {
            path: path.to_path_buf(),
            source: e,
        };
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(werr)?;
        let mut w = Self {
            path: path.to_path_buf(),
            out: BufWriter::new(file),
            width,
            height,
            fps: if fps.is_finite() && fps > 0.0 {
                fps
            } else {
                25.0
            },
            index: Vec::new(),
            movi_pos: 0,
            pos: 0,
        };
        let header = w.header(0);
        w.out.write_all(&header).map_err(werr)?;
        w.pos = header.len() as u64;
        w.movi_pos = w.pos - 4;
        Ok(w)
    }

    fn header(&self, frames: u32) -> Vec<u8> {
        let us = (1e6 / self.fps).round() as u32;
        // Rate/scale as a fraction with millisecond-per-frame precision.
        let (rate, scale) = ((self.fps * 1000.0).round() as u32, 1000u32);
        let mut h = Vec::with_capacity(224);
        let p32 = |h: &mut Vec<u8>, v: u32| h.extend_from_slice(&v.to_le_bytes());
        h.extend_from_slice(b"RIFF");
        p32(&mut h, 0);
        h.extend_from_slice(b"AVI LIST");
        p32(&mut h, 192); // hdrl list size: 'hdrl' + avih(64) + strl list(124)
        h.extend_from_slice(b"hdrlavih");
        p32(&mut h, 56);
        for v in [us, 0, 0, 0x10 /* AVIF_HASINDEX */, frames, 0, 1, 0] {
            p32(&mut h, v);
        }
        p32(&mut h, self.width);
        p32(&mut h, self.height);
        for _ in 0..4 {
            p32(&mut h, 0);
        }
        h.extend_from_slice(b"LIST");
        p32(&mut h, 116);
        h.extend_from_slice(b"strlstrh");
        p32(&mut h, 56);
        h.extend_from_slice(b"vidsMJPG");
        for v in [0, 0, 0, scale, rate, 0, frames, 0, u32::MAX, 0] {
            p32(&mut h, v);
        }
        h.extend_from_slice(&[0u8; 8]); // rcFrame
        h.extend_from_slice(b"strf");
        p32(&mut h, 40);
        for v in [40, self.width, self.height] {
            p32(&mut h, v);
        }
        h.extend_from_slice(&1u16.to_le_bytes());
        h.extend_from_slice(&24u16.to_le_bytes());
        h.extend_from_slice(b"MJPG");
        p32(&mut h, self.width * self.height * 3);
        for _ in 0..4 {
            p32(&mut h, 0);
        }
        h.extend_from_slice(b"LIST");
        p32(&mut h, 4);
        h.extend_from_slice(b"movi");
        debug_assert_eq!(h.len(), 224);
        h
    }

    /// Appends one JPEG frame.
    pub fn write_jpeg(&mut self, jpeg: &[u8]) -> Result<()> {
        let len = jpeg.len() as u64;
        if self.pos + len + 16 * (self.index.len() as u64 + 2) + 16 > RIFF_LIMIT {
            return Err(IoError::Write {
                path: self.path.clone(),
                source: std::io::Error::other("the AVI would pass 4 GiB; start a new recording"),
            });
        }
        let werr = |e| IoError::Write {
            path: self.path.clone(),
            source: e,
        };
        self.index
            .push(((self.pos - self.movi_pos) as u32, jpeg.len() as u32));
        self.out.write_all(b"00dc").map_err(werr)?;
        self.out
            .write_all(&(jpeg.len() as u32).to_le_bytes())
            .map_err(werr)?;
        self.out.write_all(jpeg).map_err(werr)?;
        if len & 1 == 1 {
            self.out.write_all(&[0]).map_err(werr)?;
        }
        self.pos += 8 + len + (len & 1);
        Ok(())
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.index.len()
    }

    /// Writes the index and the final sizes, and flushes.
    pub fn finish(mut self) -> Result<()> {
        let path = self.path.clone();
        let werr = |e| IoError::Write {
            path: path.clone(),
            source: e,
        };
        let movi_size = (self.pos - self.movi_pos) as u32;
        let mut idx = Vec::with_capacity(8 + 16 * self.index.len());
        idx.extend_from_slice(b"idx1");
        idx.extend_from_slice(&((16 * self.index.len()) as u32).to_le_bytes());
        for &(off, size) in &self.index {
            idx.extend_from_slice(b"00dc");
            idx.extend_from_slice(&0x10u32.to_le_bytes()); // AVIIF_KEYFRAME
            idx.extend_from_slice(&off.to_le_bytes());
            idx.extend_from_slice(&size.to_le_bytes());
        }
        self.out.write_all(&idx).map_err(werr)?;
        let total = self.pos + idx.len() as u64;
        let n = self.index.len() as u32;
        let mut f = self.out.into_inner().map_err(|e| werr(e.into_error()))?;
        for (at, v) in [
            (RIFF_SIZE_AT, (total - 8) as u32),
            (AVIH_FRAMES_AT, n),
            (STRH_LENGTH_AT, n),
            (MOVI_SIZE_AT, movi_size),
        ] {
            f.seek(SeekFrom::Start(at)).map_err(werr)?;
            f.write_all(&v.to_le_bytes()).map_err(werr)?;
        }
        f.sync_all().map_err(werr)
    }
}
