//! tacflow's recordings: an MJPEG AVI plus `NAME.timestamps.csv` beside it, one row per frame:
//! `sequence,timestamp_s,dropped_before`.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::avi::AviWriter;
use crate::error::{IoError, Result};
use crate::source::Frame;

/// The sidecar of `avi`: `NAME.avi` -> `NAME.timestamps.csv`.
pub fn sidecar_path(avi: &Path) -> PathBuf {
    avi.with_extension("timestamps.csv")
}

const HEADER: &str = "sequence,timestamp_s,dropped_before";

/// Reads a sidecar: `(sequence, timestamp_s)` per frame.
///
/// Sequences must increase and timestamps must be finite, at least 0 and never decrease (a
/// monotonic clock): a sidecar that breaks this is refused, naming the line, rather than
/// replayed with impossible times. A last row cut short (no line end: the recording was
/// stopped while writing it) and an empty file (stopped before its header) are what a
/// stopped recording leaves, and read as the rows before.
pub fn read_timestamps(path: &Path) -> Result<Vec<(u64, f64)>> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::Read {
        path: path.to_path_buf(),
        source: e,
    })?;
    let bad = |line: usize, what: &str| IoError::Avi {
        path: path.to_path_buf(),
        reason: format!("line {line}: {what}"),
    };
    let mut out: Vec<(u64, f64)> = Vec::new();
    let cut_last = !text.is_empty() && !text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        let last_cut = cut_last && i + 1 == lines.len();
        if i == 0 {
            if line.trim() != HEADER && !(last_cut && HEADER.starts_with(line.trim())) {
                return Err(bad(1, &format!("expected the header `{HEADER}`")));
            }
            continue;
        }
        if line.trim().is_empty() {
            continue;
        }
        let mut it = line.split(',');
        let seq = it.next().and_then(|s| s.trim().parse::<u64>().ok());
        let t = it.next().and_then(|s| s.trim().parse::<f64>().ok());
        let dropped = it.next().and_then(|s| s.trim().parse::<u64>().ok());
        let (s, t) = match (seq, t, dropped) {
            (Some(s), Some(t), Some(_)) if t.is_finite() && t >= 0.0 => (s, t),
            _ if last_cut => break,
            _ => {
                return Err(bad(
                    i + 1,
                    "expected `sequence,timestamp_s,dropped_before` (whole numbers and a finite time >= 0 s)",
                ))
            }
        };
        if let Some(&(ps, pt)) = out.last() {
            if s <= ps {
                return Err(bad(
                    i + 1,
                    &format!("sequence {s} after {ps}: sequences must increase"),
                ));
            }
            if t < pt {
                return Err(bad(
                    i + 1,
                    &format!("timestamp {t} s after {pt} s: a recording's clock never goes back"),
                ));
            }
        }
        out.push((s, t));
    }
    Ok(out)
}

/// Writes one camera's recording.
pub struct Recorder {
    avi: AviWriter,
    side: BufWriter<std::fs::File>,
    side_path: PathBuf,
}

impl Recorder {
    /// Creates `avi` and its sidecar; neither may exist.
    pub fn create(avi: &Path, width: u32, height: u32, fps: f64) -> Result<Self> {
        let side_path = sidecar_path(avi);
        let f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&side_path)
            .map_err(|e| IoError::Write {
                path: side_path.clone(),
                source: e,
            })?;
        let avi = AviWriter::create(avi, width, height, fps)?;
        let mut side = BufWriter::new(f);
        writeln!(side, "{HEADER}")
            .and_then(|_| side.flush())
            .map_err(|e| IoError::Write {
                path: side_path.clone(),
                source: e,
            })?;
        Ok(Self {
            avi,
            side,
            side_path,
        })
    }

    /// Appends a frame: its JPEG bytes unchanged when it has them, else `encoded` (which the
    /// caller made from the pixels).
    pub fn write(&mut self, frame: &Frame, encoded: Option<&[u8]>) -> Result<()> {
        let bytes = frame
            .jpeg
            .as_deref()
            .or(encoded)
            .ok_or_else(|| IoError::Spec("a frame without JPEG bytes to record".into()))?;
        // The frame first, then its row, each on disk when this returns: a recording stopped
        // at any moment has a row for every frame but at most the last (which the reader
        // then reports as lost).
        self.avi.write_jpeg(bytes)?;
        writeln!(
            self.side,
            "{},{},{}",
            frame.info.sequence, frame.info.timestamp_s, frame.info.dropped_before
        )
        .and_then(|_| self.side.flush())
        .map_err(|e| IoError::Write {
            path: self.side_path.clone(),
            source: e,
        })
    }

    /// Frames written.
    pub fn frames(&self) -> usize {
        self.avi.frames()
    }

    /// Closes both files.
    pub fn finish(mut self) -> Result<()> {
        self.side.flush().map_err(|e| IoError::Write {
            path: self.side_path.clone(),
            source: e,
        })?;
        self.avi.finish()
    }
}
