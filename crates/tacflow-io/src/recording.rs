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
pub fn read_timestamps(path: &Path) -> Result<Vec<(u64, f64)>> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::Read {
        path: path.to_path_buf(),
        source: e,
    })?;
    let bad = |line: usize, what: &str| IoError::Avi {
        path: path.to_path_buf(),
        reason: format!("line {line}: {what}"),
    };
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 {
            if line.trim() != HEADER {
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
        match (seq, t) {
            (Some(s), Some(t)) if t.is_finite() => out.push((s, t)),
            _ => return Err(bad(i + 1, "expected `sequence,timestamp_s,dropped_before`")),
        }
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
        writeln!(side, "{HEADER}").map_err(|e| IoError::Write {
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
        self.avi.write_jpeg(bytes)?;
        writeln!(
            self.side,
            "{},{},{}",
            frame.info.sequence, frame.info.timestamp_s, frame.info.dropped_before
        )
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
