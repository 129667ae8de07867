//! MJPEG AVI files: a RIFF reader (the `idx1` index, or a scan of the `movi` list when the index
//! is missing or damaged) and a writer that stores JPEG bytes unchanged.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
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
    /// There was no index (a recording that was not finished, or a writer that writes none).
    ScannedNoIndex,
    /// The index was damaged (entries outside the file, out of file order, or not naming a
    /// video chunk).
    ScannedDamagedIndex,
}

/// A frame of the file that cannot be read: the stream reports it as a skipped frame, in its
/// place, and it counts in the sequence numbers (they count what the file held).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LostFrame {
    /// How many readable frames come before it.
    pub before: usize,
    /// What happened to it.
    pub reason: String,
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
    /// The readable video frames in order.
    pub frames: Vec<ChunkRef>,
    /// Frames the file held that cannot be read (a damaged chunk header, a chunk cut by the
    /// file's end), in file order.
    pub lost: Vec<LostFrame>,
    /// How the frames were found.
    pub index_use: IndexUse,
    /// Remarks for the user on how the file was read (a fallback to scanning and why, a
    /// header that disagrees with the index); empty for a whole, indexed file.
    pub notes: Vec<String>,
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

/// The largest `hdrl` list read: stream headers are a few hundred bytes, an OpenDML
/// super-index a few KiB; a larger claimed size is damage, and reading it would allocate
/// whatever the file claims.
const MAX_HDRL_BYTES: u64 = 1 << 20;

/// The chunk ids of one video stream: `NNdc` (compressed) and `NNdb` (uncompressed), `NN` the
/// stream's number in the header (two decimal digits).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct VideoIds {
    digits: [u8; 2],
}

impl VideoIds {
    fn new(stream: usize) -> Self {
        let n = stream.min(99) as u8;
        Self {
            digits: [b'0' + n / 10, b'0' + n % 10],
        }
    }

    fn matches(&self, id: &[u8]) -> bool {
        id.len() == 4 && id[..2] == self.digits && (&id[2..] == b"dc" || &id[2..] == b"db")
    }
}

/// What a chunk id of a well-formed RIFF file looks like: four letters, digits or spaces.
/// Anything else where a chunk should start is damage, and the scan resynchronises.
fn is_plausible_id(id: &[u8]) -> bool {
    id.len() == 4 && id.iter().all(|&b| b.is_ascii_alphanumeric() || b == b' ')
}

/// What the header lists tell.
#[derive(Debug, Default)]
struct Header {
    width: u32,
    height: u32,
    fps: f64,
    /// The video stream's number (its `strl` list's place), once one is found.
    video: Option<usize>,
    /// The video stream header's handler fourcc.
    handler: [u8; 4],
    /// The video stream format's compression fourcc (`biCompression`), when it has one.
    compression: Option<[u8; 4]>,
    /// Frames the main header states (`avih` total frames).
    frames: u32,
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
        let mut header = Header::default();
        let mut movi: Option<(u64, u64)> = None; // (offset of 'movi' fourcc, end)
                                                 // The `movi` lists of OpenDML's 'AVIX' extensions, in file order.
        let mut extension_movis: Vec<(u64, u64)> = Vec::new();
        let mut idx1: Option<(u64, u64, bool)> = None; // (offset, length, cut short)
                                                       // Top-level chunks.
        let mut pos = 12u64;
        while pos + 8 <= file_len {
            let mut ch = [0u8; 12];
            file.seek(SeekFrom::Start(pos)).map_err(read_err)?;
            let got = read_up_to(&mut file, &mut ch).map_err(read_err)?;
            if got < 8 {
                break;
            }
            if !is_plausible_id(&ch[..4]) {
                // Damage or a zero-filled tail: no top-level chunk starts here, and walking it
                // 8 bytes at a time would take a syscall per step. The `movi` scan below finds
                // what frames follow.
                break;
            }
            let size = u64::from(u32le(&ch, 4));
            let body = pos + 8;
            let end = (body + size).min(file_len);
            if &ch[..4] == b"RIFF" && got >= 12 && &ch[8..12] == b"AVIX" {
                // OpenDML: each further gigabyte is a RIFF 'AVIX' of its own `movi` list.
                pos = body + 4;
                continue;
            }
            if &ch[..4] == b"LIST" && got >= 12 {
                match &ch[8..12] {
                    b"hdrl" if header.width == 0 => {
                        let len = (end - body).min(MAX_HDRL_BYTES) as usize;
                        let mut hdrl = vec![0u8; len];
                        file.seek(SeekFrom::Start(body)).map_err(read_err)?;
                        file.read_exact(&mut hdrl).map_err(read_err)?;
                        parse_hdrl(&hdrl, &mut header);
                    }
                    b"movi" if movi.is_none() => movi = Some((body, end)),
                    b"movi" => extension_movis.push((body, end)),
                    _ => {}
                }
            } else if &ch[..4] == b"idx1" {
                idx1 = Some((body, end - body, body + size > file_len));
            }
            let is_first_movi = &ch[..4] == b"LIST"
                && got >= 12
                && &ch[8..12] == b"movi"
                && extension_movis.is_empty()
                && movi.is_some_and(|(at, _)| at == body);
            if is_first_movi && size <= 4 {
                // A `movi` list that claims no chunks (a recording stopped before its sizes
                // were written): its chunks follow, and the scan below walks them.
                break;
            }
            pos = body + size + (size & 1);
        }
        if header.width == 0 || header.height == 0 {
            return Err(avi_err(path, "no video stream header (avih/strh)"));
        }
        let Some(stream) = header.video else {
            return Err(avi_err(path, "no video stream (no strh of type 'vids')"));
        };
        // The codec is the stream format's compression field; the stream header's handler
        // only when the format has none (writers put `DIB `, `0000` or the codec there).
        let codec = header.compression.unwrap_or(header.handler);
        if !(codec == *b"MJPG" || codec == *b"mjpg" || codec == [0; 4]) {
            return Err(avi_err(
                path,
                format!(
                    "the video codec is {:?}, not MJPEG",
                    String::from_utf8_lossy(&codec)
                ),
            ));
        }
        let ids = VideoIds::new(stream);
        let (movi_at, movi_end) = movi.ok_or_else(|| avi_err(path, "no 'movi' list"))?;
        let mut notes = Vec::new();
        let mut index_use = IndexUse::ScannedNoIndex;
        let mut found = None;
        if let Some((at, len, cut)) = idx1 {
            // The index is bounded by the file (its size was cut at the file's end above).
            let mut idx = vec![0u8; len as usize];
            file.seek(SeekFrom::Start(at)).map_err(read_err)?;
            file.read_exact(&mut idx).map_err(read_err)?;
            let checked = if cut {
                Err("it is cut short by the file's end".to_string())
            } else {
                read_index(&mut file, &idx, movi_at, file_len, ids)
            };
            match checked {
                Ok(f) => {
                    found = Some(f);
                    index_use = IndexUse::Index;
                }
                Err(why) => {
                    index_use = IndexUse::ScannedDamagedIndex;
                    notes.push(format!(
                        "the index is damaged ({why}); the frames were found by scanning the file"
                    ));
                }
            }
        }
        // An index that disagrees with the header's frame count may have lost entries: the
        // file is scanned too, and the scan wins when it finds more.
        let mut scanned: Option<Scan> = None;
        if let Some(f) = found.take_if(|f| header.frames != 0 && f.len() != header.frames as usize)
        {
            let scan = scan_movi(&mut file, movi_at + 4, movi_end, ids).map_err(read_err)?;
            let (listed, found_by_scan) = (f.len(), scan.frames.len());
            if found_by_scan > listed {
                index_use = IndexUse::ScannedDamagedIndex;
                notes.push(format!(
                    "the index lists {listed} frame(s), the header states {}: the {found_by_scan} frame(s) found by scanning the file are read",
                    header.frames
                ));
                scanned = Some(scan);
            } else {
                notes.push(format!(
                    "the index lists {listed} frame(s), the header states {}",
                    header.frames
                ));
                found = Some(f);
            }
        }
        let (frames, lost) = match found {
            Some(f) => (f, Vec::new()),
            None => {
                // Without a usable index the `movi` list's stated end is not trusted either (a
                // recording that was stopped states less than it holds): the scan walks to the
                // file's end, and stops at the index or another top-level list.
                let end = if index_use == IndexUse::ScannedNoIndex {
                    file_len
                } else {
                    movi_end
                };
                let scan = match scanned {
                    Some(scan) => scan, // the scan above, done once
                    None => scan_movi(&mut file, movi_at + 4, end, ids).map_err(read_err)?,
                };
                if index_use == IndexUse::ScannedNoIndex {
                    notes.push(format!(
                        "no index (a recording that was not finished, or one cut short): {} whole frame(s) found by scanning",
                        scan.frames.len()
                    ));
                }
                notes.extend(scan.notes);
                (scan.frames, scan.lost)
            }
        };
        let (mut frames, mut lost) = (frames, lost);
        if !extension_movis.is_empty() {
            // `idx1` covers the first part only (OpenDML's `indx`/`ix##` indexes are not read):
            // the extensions are scanned.
            for &(at, end) in &extension_movis {
                let scan = scan_movi(&mut file, at + 4, end, ids).map_err(read_err)?;
                let before = frames.len();
                lost.extend(scan.lost.into_iter().map(|l| LostFrame {
                    before: l.before + before,
                    ..l
                }));
                frames.extend(scan.frames);
                notes.extend(scan.notes);
            }
            notes.push(format!(
                "an OpenDML file of {} parts: {} frame(s) in all",
                extension_movis.len() + 1,
                frames.len()
            ));
        }
        Ok(Self {
            path: path.to_path_buf(),
            file,
            width: header.width,
            height: header.height,
            fps: header.fps,
            frames,
            lost,
            index_use,
            notes,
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

fn parse_hdrl(b: &[u8], h: &mut Header) {
    let mut pos = 4; // after 'hdrl'
    let mut streams = 0usize;
    while pos + 8 <= b.len() {
        let id = &b[pos..pos + 4];
        let size = u32le(b, pos + 4) as usize;
        let body = pos + 8;
        let end = body.saturating_add(size).min(b.len());
        match id {
            b"avih" if end - body >= 40 => {
                let us_per_frame = u32le(b, body);
                if us_per_frame > 0 && h.fps == 0.0 {
                    h.fps = 1e6 / f64::from(us_per_frame);
                }
                h.frames = u32le(b, body + 16);
                h.width = u32le(b, body + 32);
                h.height = u32le(b, body + 36);
            }
            b"LIST" if end - body >= 4 && &b[body..body + 4] == b"strl" => {
                parse_strl(&b[body + 4..end], streams, h);
                streams += 1;
            }
            _ => {}
        }
        pos = body.saturating_add(size).saturating_add(size & 1);
    }
}

/// One stream's `strl` list (after its 'strl' fourcc): the first video stream's handler,
/// rate and format.
fn parse_strl(b: &[u8], stream: usize, h: &mut Header) {
    let mut p = 0;
    let mut video = false;
    while p + 8 <= b.len() {
        let sid = &b[p..p + 4];
        let ssize = u32le(b, p + 4) as usize;
        let sb = p + 8;
        let se = sb.saturating_add(ssize).min(b.len());
        // strh: fccType, fccHandler, flags, priority/language, initialFrames, scale, rate
        if sid == b"strh" && sb + 28 <= se && &b[sb..sb + 4] == b"vids" && h.video.is_none() {
            video = true;
            h.video = Some(stream);
            h.handler.copy_from_slice(&b[sb + 4..sb + 8]);
            let scale = u32le(b, sb + 20);
            let rate = u32le(b, sb + 24);
            if scale > 0 && rate > 0 {
                h.fps = f64::from(rate) / f64::from(scale);
            }
        }
        // strf of a video stream: BITMAPINFOHEADER, biCompression at byte 16.
        if sid == b"strf" && video && sb + 20 <= se {
            let mut c = [0u8; 4];
            c.copy_from_slice(&b[sb + 16..sb + 20]);
            h.compression = Some(c);
        }
        p = sb.saturating_add(ssize).saturating_add(ssize & 1);
    }
}

/// Reads `idx1` entries and checks each against the file: every video entry must name a
/// video chunk of its size inside the file, in file order.
fn read_index(
    file: &mut File,
    idx: &[u8],
    movi_at: u64,
    file_len: u64,
    ids: VideoIds,
) -> std::result::Result<Vec<ChunkRef>, String> {
    let entries: Vec<(&[u8], u64, u32)> = idx
        .chunks_exact(16)
        .map(|e| (&e[..4], u64::from(u32le(e, 8)), u32le(e, 12)))
        .filter(|(id, _, _)| ids.matches(id))
        .collect();
    let first = entries.first().ok_or("it lists no video frame")?;
    // Offsets are relative to the 'movi' fourcc (usual) or absolute (some writers).
    let mut hdr = [0u8; 8];
    let check = |file: &mut File, base: u64, off: u64, hdr: &mut [u8; 8]| -> Option<u32> {
        let at = base + off;
        file.seek(SeekFrom::Start(at)).ok()?;
        file.read_exact(hdr).ok()?;
        ids.matches(&hdr[..4]).then(|| u32le(hdr, 4))
    };
    let base = if check(file, movi_at, first.1, &mut hdr).is_some() {
        movi_at
    } else if check(file, 0, first.1, &mut hdr).is_some() {
        0
    } else {
        return Err("its first entry names no video chunk".into());
    };
    let mut out: Vec<ChunkRef> = Vec::with_capacity(entries.len());
    for (i, (_, off, len)) in entries.into_iter().enumerate() {
        let data = base + off + 8;
        if out.last().is_some_and(|prev| data <= prev.offset) {
            return Err(format!("entry {i} is not in file order"));
        }
        let size = check(file, base, off, &mut hdr)
            .ok_or_else(|| format!("entry {i} names no video chunk"))?;
        if size != len || data + u64::from(len) > file_len {
            return Err(format!("entry {i}'s size disagrees with its chunk"));
        }
        out.push(ChunkRef { offset: data, len });
    }
    Ok(out)
}

/// A RIFF chunk header: its id and its size, bytes.
const CHUNK_HEADER: u64 = 8;

/// Bytes read at a time while searching for the next chunk after damage.
const RESYNC_BLOCK: usize = 1 << 16;

/// What a scan of the `movi` list found.
#[derive(Debug, Default)]
struct Scan {
    frames: Vec<ChunkRef>,
    lost: Vec<LostFrame>,
    notes: Vec<String>,
}

/// Walks the chunks of the `movi` list (and nested `rec ` lists) from `pos` to `end`: the
/// video frames in order and the frames lost on the way.
///
/// Where a chunk header is damaged (an id that is no chunk id, or a size past the end while
/// more chunks follow), it searches forward for the next video chunk, from just after the
/// last good chunk's header, so that a size that was off is mended (the last frame ends where
/// the next chunk starts) and a damaged stretch between is reported as one lost frame. A
/// chunk cut by the end is reported as lost. The search reads the file in blocks, so a
/// damaged or zero-filled tail costs time linear in its length.
fn scan_movi(file: &mut File, mut pos: u64, end: u64, ids: VideoIds) -> std::io::Result<Scan> {
    let mut scan = Scan::default();
    let mut hdr = [0u8; 12];
    while pos + 8 <= end {
        file.seek(SeekFrom::Start(pos))?;
        if read_up_to(file, &mut hdr)? < 8 {
            break;
        }
        let id = &hdr[..4];
        let size = u32le(&hdr, 4);
        if id == b"LIST" && &hdr[8..12] == b"rec " {
            pos += 12; // descend into 'rec ' lists
            continue;
        }
        if id == b"idx1" || id == b"LIST" || id == b"RIFF" {
            break; // the end of this `movi` list (an index, or an AVIX list that follows)
        }
        let data = pos + 8;
        let fits = data + u64::from(size) <= end;
        if is_plausible_id(id) && fits {
            if ids.matches(id) {
                scan.frames.push(ChunkRef {
                    offset: data,
                    len: size,
                });
            }
            pos = data + u64::from(size) + u64::from(size & 1);
            continue;
        }
        // Damage, or the file's end inside a chunk: is there a video chunk further on? Search
        // from just after the last frame's header: its size may be what was damaged.
        let from = scan.frames.last().map_or(pos + 1, |c| c.offset);
        match find_video_chunk(file, from, end, ids)? {
            Some(next) => {
                // Fewer bytes than a chunk header between the last frame's stated end and the
                // next chunk: no chunk was lost there, the last frame's size was off.
                // So is a last frame whose stated bytes do not end its JPEG while the bytes up
                // to the next chunk do (a size of 0, or one that was far off).
                let mut last = scan.frames.last_mut();
                if let Some(c) = last.take() {
                    let stated_end = c.offset + u64::from(c.len);
                    let close = next < stated_end + CHUNK_HEADER;
                    let far_off = next >= stated_end
                        && !holds_eoi_before(file, c.offset, stated_end)?
                        && holds_eoi_before(file, c.offset, next)?;
                    last = (close || far_off).then_some(c);
                }
                match last {
                    Some(c) => {
                        let real = (next - c.offset) as u32;
                        scan.notes.push(format!(
                            "frame chunk at byte {} states {} bytes but the next chunk starts after {real}: read as {real} bytes",
                            c.offset - 8,
                            c.len
                        ));
                        c.len = real;
                    }
                    None => scan.lost.push(LostFrame {
                        before: scan.frames.len(),
                        reason: format!(
                            "bytes {pos}..{next} are not a whole chunk (a damaged chunk header): resynchronised at the next video chunk"
                        ),
                    }),
                }
                pos = next;
            }
            None => {
                if is_plausible_id(id) && !fits {
                    scan.lost.push(LostFrame {
                        before: scan.frames.len(),
                        reason: format!(
                            "the file ends {} byte(s) into a chunk of {size} bytes (a recording cut short)",
                            end.saturating_sub(data)
                        ),
                    });
                } else if end - pos >= 8 {
                    scan.notes.push(format!(
                        "the last {} bytes hold no chunk (damaged or zero-filled)",
                        end - pos
                    ));
                }
                break;
            }
        }
    }
    Ok(scan)
}

/// Bytes at the end of a frame chunk that may follow its JPEG's EOI (a camera's padding, the
/// chunk's own pad byte).
const EOI_TAIL: u64 = 16;

/// Whether the bytes `start..end` of `file` end in a JPEG EOI (`FF D9`, within [`EOI_TAIL`]
/// bytes of the end): a frame chunk of that size holds a whole JPEG.
fn holds_eoi_before(file: &mut File, start: u64, end: u64) -> std::io::Result<bool> {
    let from = end.saturating_sub(EOI_TAIL).max(start);
    let mut tail = [0u8; EOI_TAIL as usize];
    let n = (end - from) as usize;
    file.seek(SeekFrom::Start(from))?;
    let got = read_up_to(file, &mut tail[..n])?;
    Ok(tail[..got].windows(2).any(|w| w == [0xFF, 0xD9]))
}

/// The offset of the next video chunk header after `from` whose data fits before `end` and,
/// when it is long enough to tell, starts as a JPEG does (FF D8): the id alone can occur in
/// compressed data.
fn find_video_chunk(
    file: &mut File,
    from: u64,
    end: u64,
    ids: VideoIds,
) -> std::io::Result<Option<u64>> {
    /// Bytes a candidate needs in the block: its header and the JPEG's SOI.
    const CANDIDATE: usize = 10;
    let mut block = vec![0u8; RESYNC_BLOCK + CANDIDATE];
    let mut at = from;
    while at + 8 <= end {
        file.seek(SeekFrom::Start(at))?;
        let want = ((end - at) as usize).min(block.len());
        let got = read_up_to(file, &mut block[..want])?;
        if got < 8 {
            return Ok(None);
        }
        for i in 0..=got - 8 {
            if block[i + 2] != b'd' || !ids.matches(&block[i..i + 4]) {
                continue;
            }
            let size = u64::from(u32le(&block, i + 4));
            let start = at + i as u64;
            let soi = i + CANDIDATE > got || size < 2 || block[i + 8..i + 10] == [0xFF, 0xD8];
            if start + 8 + size <= end && soi {
                return Ok(Some(start));
            }
        }
        if got < want || at + got as u64 >= end {
            return Ok(None);
        }
        // Overlap so that a candidate across two blocks is seen whole.
        at += (got - CANDIDATE) as u64;
    }
    Ok(None)
}

/// Writes an MJPEG AVI: JPEG bytes are stored as given, never re-encoded.
///
/// The file is readable at every moment, so that a recording stopped by a signal, a kill, a
/// full disk or a power cut keeps every frame it had finished: each frame goes to the file as
/// one chunk when it is written (no buffering in the process), and then the header's sizes
/// (RIFF, `movi`) and frame counts are rewritten to cover it. Until [`AviWriter::finish`]
/// writes the `idx1` index (and sets the header's has-index flag), the file is a valid AVI
/// without an index, which readers (tacflow's, ffmpeg's) walk chunk by chunk. A write that
/// fails part way (a full disk) is cut back to the last whole frame.
pub struct AviWriter {
    path: PathBuf,
    file: File,
    width: u32,
    height: u32,
    fps: f64,
    index: Vec<(u32, u32)>, // (offset from 'movi' fourcc, size)
    movi_pos: u64,
    pos: u64,
}

/// RIFF sizes are 32-bit; this writer stops before a file would pass them.
const RIFF_LIMIT: u64 = u32::MAX as u64 - (1 << 20);

/// The length of the header written by [`AviWriter::create`]; the `movi` list's first chunk
/// starts here.
const HEADER_LEN: usize = 224;

/// `avih` flag: the file has an `idx1` index (set by `finish` once the index is written).
const AVIF_HASINDEX: u32 = 0x10;

/// What the header states, rewritten after every frame.
#[derive(Clone, Copy)]
struct HeaderState {
    /// Frames in the file.
    frames: u32,
    /// The RIFF chunk's size: the file's length less 8, bytes.
    riff_size: u32,
    /// The `movi` list's size ('movi' fourcc and its chunks), bytes.
    movi_size: u32,
    /// Whether the `idx1` index follows the `movi` list.
    has_index: bool,
}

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
            file,
            width,
            height,
            fps: if fps.is_finite() && fps > 0.0 {
                fps
            } else {
                25.0
            },
            index: Vec::new(),
            movi_pos: HEADER_LEN as u64 - 4,
            pos: HEADER_LEN as u64,
        };
        let header = w.header(w.state(false));
        w.file.write_all(&header).map_err(werr)?;
        Ok(w)
    }

    /// The header's sizes for what has been written so far.
    fn state(&self, has_index: bool) -> HeaderState {
        HeaderState {
            frames: self.index.len() as u32,
            riff_size: (self.pos - 8) as u32,
            movi_size: (self.pos - self.movi_pos) as u32,
            has_index,
        }
    }

    fn header(&self, st: HeaderState) -> Vec<u8> {
        let us = (1e6 / self.fps).round() as u32;
        // Rate/scale as a fraction with millisecond-per-frame precision.
        let (rate, scale) = ((self.fps * 1000.0).round() as u32, 1000u32);
        let flags = if st.has_index { AVIF_HASINDEX } else { 0 };
        let mut h = Vec::with_capacity(HEADER_LEN);
        let p32 = |h: &mut Vec<u8>, v: u32| h.extend_from_slice(&v.to_le_bytes());
        h.extend_from_slice(b"RIFF");
        p32(&mut h, st.riff_size);
        h.extend_from_slice(b"AVI LIST");
        p32(&mut h, 192); // hdrl list size: 'hdrl' + avih(64) + strl list(124)
        h.extend_from_slice(b"hdrlavih");
        p32(&mut h, 56);
        for v in [us, 0, 0, flags, st.frames, 0, 1, 0] {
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
        for v in [0, 0, 0, scale, rate, 0, st.frames, 0, u32::MAX, 0] {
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
        p32(&mut h, st.movi_size);
        h.extend_from_slice(b"movi");
        debug_assert_eq!(h.len(), HEADER_LEN);
        h
    }

    fn write_err(&self, e: std::io::Error) -> IoError {
        IoError::Write {
            path: self.path.clone(),
            source: e,
        }
    }

    /// Rewrites the header in one write at the file's start, then returns to its end.
    fn rewrite_header(&mut self, st: HeaderState) -> std::io::Result<()> {
        let header = self.header(st);
        self.file.seek(SeekFrom::Start(0))?;
        self.file.write_all(&header)?;
        self.file.seek(SeekFrom::Start(self.pos)).map(drop)
    }

    /// Cuts a part-written chunk off (best effort: the disk may be gone), so that the file
    /// ends at its last whole frame.
    fn cut_back(&mut self) {
        let _ = self.file.set_len(self.pos);
        let _ = self.file.seek(SeekFrom::Start(self.pos));
    }

    /// Appends one JPEG frame: when this returns Ok, the frame is in the file and the header
    /// covers it.
    pub fn write_jpeg(&mut self, jpeg: &[u8]) -> Result<()> {
        let len = jpeg.len() as u64;
        if self.pos + len + 16 * (self.index.len() as u64 + 2) + 16 > RIFF_LIMIT {
            return Err(IoError::Write {
                path: self.path.clone(),
                source: std::io::Error::other("the AVI would pass 4 GiB; start a new recording"),
            });
        }
        let mut chunk = [0u8; CHUNK_HEADER as usize];
        chunk[..4].copy_from_slice(b"00dc");
        chunk[4..].copy_from_slice(&(jpeg.len() as u32).to_le_bytes());
        let pad: &[u8] = if len & 1 == 1 { &[0] } else { &[] };
        let written = self
            .file
            .write_all(&chunk)
            .and_then(|_| self.file.write_all(jpeg))
            .and_then(|_| self.file.write_all(pad));
        if let Err(e) = written {
            self.cut_back();
            return Err(self.write_err(e));
        }
        self.index
            .push(((self.pos - self.movi_pos) as u32, jpeg.len() as u32));
        self.pos += 8 + len + (len & 1);
        let st = self.state(false);
        self.rewrite_header(st).map_err(|e| self.write_err(e))
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.index.len()
    }

    /// Writes the index and the final sizes, and syncs the file to the disk. When the index
    /// cannot be written (a full disk), the file is left as it was before, every frame
    /// readable without an index, and the error says so.
    pub fn finish(mut self) -> Result<()> {
        let mut idx = Vec::with_capacity(8 + 16 * self.index.len());
        idx.extend_from_slice(b"idx1");
        idx.extend_from_slice(&((16 * self.index.len()) as u32).to_le_bytes());
        for &(off, size) in &self.index {
            idx.extend_from_slice(b"00dc");
            idx.extend_from_slice(&0x10u32.to_le_bytes()); // AVIIF_KEYFRAME
            idx.extend_from_slice(&off.to_le_bytes());
            idx.extend_from_slice(&size.to_le_bytes());
        }
        let movi = self.state(false);
        if let Err(e) = self.file.write_all(&idx) {
            self.cut_back();
            let n = self.index.len();
            return Err(self.write_err(std::io::Error::new(
                e.kind(),
                format!("{e}; its {n} frame(s) stay readable without an index"),
            )));
        }
        let st = HeaderState {
            riff_size: (self.pos + idx.len() as u64 - 8) as u32,
            has_index: true,
            ..movi
        };
        self.pos += idx.len() as u64;
        self.rewrite_header(st)
            .and_then(|_| self.file.sync_all())
            .map_err(|e| self.write_err(e))
    }
}
