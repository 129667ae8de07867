//! Frame sources for `tacflow.open`: `for frame, meta in tacflow.open(path)`.
//!
//! Every source is a [`FrameSource`]; the Python class wraps a boxed one. Image files, folders
//! and `*` patterns are read here through the core (`tacflow::frame`). Videos, recordings and
//! cameras come from the `tacflow-io` crate once it is merged: its `Source` becomes one more
//! [`FrameSource`] behind the same Python class and meta dict.

use std::path::PathBuf;
use std::sync::{Mutex, OnceLock};
use std::time::Instant;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use tacflow::RgbImage;

use crate::arrays::image_to_py;
use crate::errors::{chain, new_err, Kind};

/// Seconds on tacflow's monotonic clock (since its first use in this process). Frame
/// timestamps are on this clock.
#[pyfunction]
pub fn monotonic_s() -> f64 {
    static EPOCH: OnceLock<Instant> = OnceLock::new();
    EPOCH.get_or_init(Instant::now).elapsed().as_secs_f64()
}

/// One frame from a source and what is known about it (the fields of `tacflow-io`'s `Frame`).
pub struct SourceFrame {
    /// The pixels, RGB8.
    pub image: RgbImage,
    /// The file, or `SOURCE#SEQUENCE`.
    pub name: String,
    /// Position in the source's stream, from 0.
    pub sequence: u64,
    /// Capture time, s on [`monotonic_s`]'s clock (the read time for image files).
    pub timestamp_s: f64,
    /// Frames lost right before this one.
    pub dropped_before: u64,
}

/// Why a source could not give its next frame: the message (with its source chain) and the
/// Python class it becomes.
pub struct SourceError {
    /// Which exception class.
    pub kind: Kind,
    /// The whole message.
    pub message: String,
}

/// Something that yields frames; `None` at its end.
pub trait FrameSource: Send {
    /// The next frame, an error (the source may go on after it), or `None` at the end.
    fn next_frame(&mut self) -> Option<Result<SourceFrame, SourceError>>;
    /// How many frames the source will give, when it knows.
    fn len_hint(&self) -> Option<usize>;
}

/// Image files in order (a folder's PNG/JPEG files by name, `*` patterns, single files).
struct ImageFiles {
    paths: Vec<PathBuf>,
    next: usize,
}

impl FrameSource for ImageFiles {
    fn next_frame(&mut self) -> Option<Result<SourceFrame, SourceError>> {
        let path = self.paths.get(self.next)?.clone();
        let sequence = self.next as u64;
        self.next += 1;
        Some(
            tacflow::frame::load_rgb(&path)
                .map(|image| SourceFrame {
                    image,
                    name: path.display().to_string(),
                    sequence,
                    timestamp_s: monotonic_s(),
                    dropped_before: 0,
                })
                .map_err(|e| SourceError {
                    kind: match e {
                        tacflow::TacflowError::Io { .. } => Kind::Source,
                        _ => Kind::InvalidInput,
                    },
                    message: chain(&e),
                }),
        )
    }

    fn len_hint(&self) -> Option<usize> {
        Some(self.paths.len() - self.next)
    }
}

/// An iterator of `(frame, meta)`: `frame` an (H, W, 3) uint8 array (RGB, or BGR when opened
/// with `bgr=True`), `meta` a dict with "name" (str), "sequence" (int, from 0), "timestamp_s"
/// (float, s, monotonic clock) and "dropped_before" (int). Pass `meta` to
/// `MarkerTracker.process(frame, meta)` to keep them on the result. Decoding releases the GIL.
#[pyclass(module = "tacflow", name = "FrameSource", frozen)]
pub struct PyFrameSource {
    inner: Mutex<Box<dyn FrameSource>>,
    bgr: bool,
}

#[pymethods]
impl PyFrameSource {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyTuple>>> {
        let next = py.detach(|| {
            let mut src = self.inner.lock().unwrap_or_else(|p| p.into_inner());
            src.next_frame()
        });
        let frame = match next {
            None => return Ok(None),
            Some(Err(e)) => return Err(new_err(e.kind, e.message)),
            Some(Ok(f)) => f,
        };
        let meta = PyDict::new(py);
        meta.set_item("name", &frame.name)?;
        meta.set_item("sequence", frame.sequence)?;
        meta.set_item("timestamp_s", frame.timestamp_s)?;
        meta.set_item("dropped_before", frame.dropped_before)?;
        let arr = image_to_py(py, frame.image, self.bgr)?;
        Ok(Some(PyTuple::new(py, [arr.into_any(), meta.into_any()])?))
    }

    /// Frames left, when the source knows (image files do); else TypeError as for any
    /// iterator without a length.
    fn __len__(&self) -> PyResult<usize> {
        let src = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        src.len_hint().ok_or_else(|| {
            pyo3::exceptions::PyTypeError::new_err("this source does not know its length")
        })
    }
}

/// Opens image files: each argument a file, a folder (its PNG/JPEG files sorted by name) or a
/// pattern with `*` or `?` in its file name. The package's `tacflow.open` calls this.
#[pyfunction]
#[pyo3(signature = (paths, bgr = false))]
pub fn open_images(paths: Vec<PathBuf>, bgr: bool) -> PyResult<PyFrameSource> {
    if paths.is_empty() {
        return Err(crate::errors::invalid("no path given"));
    }
    for p in &paths {
        let has_pattern = p
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.contains(['*', '?']));
        if !has_pattern && !p.exists() {
            return Err(new_err(
                Kind::Source,
                format!("cannot read {}: no such file or folder", p.display()),
            ));
        }
    }
    let files = tacflow::frame::expand_frame_args(&paths).map_err(crate::errors::to_py)?;
    if files.is_empty() {
        return Err(crate::errors::invalid(format!(
            "no PNG or JPEG file in {}",
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    Ok(PyFrameSource {
        inner: Mutex::new(Box::new(ImageFiles {
            paths: files,
            next: 0,
        })),
        bgr,
    })
}
