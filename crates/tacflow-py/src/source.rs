//! Frame sources for `tacflow.open`: `for frame, meta in tacflow.open(path)`.
//!
//! Every source is a `tacflow-io` [`Source`] (the CLI's): image files, folders and `*`
//! patterns in natural order, MJPEG AVI and raw MJPEG files, other videos through the `ffmpeg`
//! program, tacflow recordings with their timestamps, stdin, and V4L2 cameras (by device path,
//! `/dev/v4l/by-id` name or preset). Decoding runs on `tacflow-io`'s worker thread; `__next__`
//! waits for it with the GIL released.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use pyo3::prelude::*;
use pyo3::types::PyTuple;
use tacflow_io::{DctScale, IoError, Item, Source, SourceArg};
use tacflow_run::SourceSpec;

use crate::arrays::image_to_py;
use crate::errors::{invalid, io_err, new_err, run_err, Kind};

/// Seconds on tacflow's monotonic clock (`tacflow_io::monotonic_s`: CLOCK_MONOTONIC, counted
/// from its first use in this process). Frame timestamps of cameras and image files are on this
/// clock.
#[pyfunction]
pub fn monotonic_s() -> f64 {
    tacflow_io::monotonic_s()
}

/// What the iterator holds: the source (dropped by `close`) and what it reported.
struct State {
    source: Option<Source>,
    /// `(sequence, reason)` of every frame skipped so far.
    skipped: Vec<(u64, String)>,
    /// `(gap_s, reason)` of every interruption so far.
    gaps: Vec<(f64, String)>,
    /// Frames left, when known (image files).
    left: Option<usize>,
}

/// An iterator of `(frame, meta)` over a `tacflow-io` source: `frame` an (H, W, 3) uint8 array
/// (RGB, or BGR when opened with `bgr=True`), `meta` a dict with "name" (str: the file, or
/// `SOURCE#SEQUENCE`), "sequence" (int, from 0; a skipped or lost frame leaves a hole),
/// "timestamp_s" (float, s: capture time, see `tacflow.open`), "dropped_before" (int: frames
/// skipped or lost right before this one) and "skipped_before" (list of `(sequence, reason)`
/// of the frames skipped right before this one). Pass `meta` to
/// `MarkerTracker.process(frame, meta)` to keep its fields on the result. Reading and
/// decoding release the GIL.
#[pyclass(module = "tacflow", name = "FrameSource", frozen)]
pub struct PyFrameSource {
    state: Mutex<State>,
    bgr: bool,
    description: String,
    live: bool,
    fps: Option<f64>,
}

impl PyFrameSource {
    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// One step of the source, taken without the GIL.
enum Step {
    Frame(tacflow_io::Frame, Vec<(u64, String)>),
    Failed(IoError),
    End,
}

#[pymethods]
impl PyFrameSource {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyTuple>>> {
        let step = py.detach(|| {
            let mut st = self.lock();
            let mut skipped_now = Vec::new();
            loop {
                let Some(src) = st.source.as_mut() else {
                    return Step::End;
                };
                match src.next() {
                    None => {
                        st.source = None;
                        return Step::End;
                    }
                    Some(Err(e)) => {
                        // tacflow-io stops a source after an error; so does the iterator.
                        st.source = None;
                        return Step::Failed(e);
                    }
                    Some(Ok(Item::Skipped { sequence, reason })) => {
                        st.skipped.push((sequence, reason.clone()));
                        skipped_now.push((sequence, reason));
                    }
                    Some(Ok(Item::Gap { gap_s, reason })) => st.gaps.push((gap_s, reason)),
                    Some(Ok(Item::Frame(f))) => {
                        if let Some(n) = st.left.as_mut() {
                            *n = n.saturating_sub(1);
                        }
                        return Step::Frame(f, skipped_now);
                    }
                }
            }
        });
        let (frame, skipped_before) = match step {
            Step::End => return Ok(None),
            Step::Failed(e) => return Err(io_err(&e)),
            Step::Frame(f, s) => (f, s),
        };
        let meta = crate::tracker::meta_dict(py, &frame.info)?;
        meta.set_item("skipped_before", skipped_before)?;
        let arr = image_to_py(py, frame.image, self.bgr)?;
        Ok(Some(PyTuple::new(py, [arr.into_any(), meta.into_any()])?))
    }

    /// Frames left, when the source knows (image files do); else TypeError as for any
    /// iterator without a length.
    fn __len__(&self) -> PyResult<usize> {
        self.lock().left.ok_or_else(|| {
            pyo3::exceptions::PyTypeError::new_err("this source does not know its length")
        })
    }

    /// Every frame skipped so far (corrupt, truncated or of another size; never half-decoded):
    /// a list of `(sequence, reason)`.
    #[getter]
    fn skipped(&self) -> Vec<(u64, String)> {
        self.lock().skipped.clone()
    }

    /// Every interruption so far (a camera that went away and came back): a list of
    /// `(gap_s, reason)`, gap in s.
    #[getter]
    fn gaps(&self) -> Vec<(f64, String)> {
        self.lock().gaps.clone()
    }

    /// What the source reads, e.g. "MJPEG AVI clip.avi (40 frames, 320x240)".
    #[getter]
    fn description(&self) -> &str {
        &self.description
    }

    /// Whether frames come from a live camera (a slow consumer gets the newest frame; older
    /// ones are dropped and counted in `dropped_before`).
    #[getter]
    fn is_live(&self) -> bool {
        self.live
    }

    /// Nominal frame rate, frames/s, when the source states one; else None.
    #[getter]
    fn fps(&self) -> Option<f64> {
        self.fps
    }

    /// Stops the source now (ends an `ffmpeg` process, releases a camera); iteration ends.
    fn close(&self) {
        let src = self.lock().source.take();
        drop(src);
    }

    fn __enter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    #[pyo3(signature = (*_args))]
    fn __exit__(&self, _args: &Bound<'_, PyTuple>) {
        self.close();
    }

    fn __repr__(&self) -> String {
        format!("<tacflow.FrameSource {}>", self.description)
    }
}

/// The DCT scale of `scale` (1, 2, 4 or 8: the divisor of width and height).
fn dct_scale(scale: u32) -> PyResult<DctScale> {
    match scale {
        1 => Ok(DctScale::Full),
        2 => Ok(DctScale::Half),
        4 => Ok(DctScale::Quarter),
        8 => Ok(DctScale::Eighth),
        _ => Err(invalid(format!(
            "scale must be 1, 2, 4 or 8 (the divisor of width and height), got {scale}"
        ))),
    }
}

fn has_pattern(p: &Path) -> bool {
    p.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.contains(['*', '?']))
}

/// Whether `spec` (a positional source) names a camera rather than a file: the run layer's
/// rule (`tacflow_io::SourceArg::path_or_camera`), so that Python and the CLI agree.
#[pyfunction]
pub fn is_camera_name(spec: &str) -> bool {
    matches!(SourceArg::path_or_camera(spec), SourceArg::Camera(_))
}

/// Opens frames through the run layer's [`SourceSpec`] (the CLI's). `paths`: files, folders,
/// patterns, or `-` (stdin); `camera`: a camera instead (device path, `videoN`,
/// `/dev/v4l/by-id` name or part of one, or a preset `gelsight-mini[=DEVICE]`). The package's
/// `tacflow.open` calls this.
#[pyfunction]
#[pyo3(signature = (paths, camera = None, bgr = false, scale = 1, preset = None,
                    realtime = false, exclude = None, stdin_rgb = None))]
#[allow(clippy::too_many_arguments)]
pub fn open_source(
    py: Python<'_>,
    paths: Vec<PathBuf>,
    camera: Option<String>,
    bgr: bool,
    scale: u32,
    preset: Option<String>,
    realtime: bool,
    exclude: Option<PathBuf>,
    stdin_rgb: Option<(u32, u32)>,
) -> PyResult<PyFrameSource> {
    let preset = preset
        .map(|name| tacflow_io::preset(&name))
        .transpose()
        .map_err(|e| io_err(&e))?;
    let inputs = match camera {
        Some(c) => {
            if !paths.is_empty() {
                return Err(invalid("give either paths or a camera, not both"));
            }
            vec![SourceArg::Camera(c)]
        }
        None => {
            if paths.is_empty() {
                return Err(invalid("no path given"));
            }
            for p in &paths {
                if p.as_os_str() != "-" && !has_pattern(p) && !p.exists() {
                    return Err(new_err(
                        Kind::Source,
                        format!("cannot read {}: no such file or folder", p.display()),
                    ));
                }
            }
            paths.into_iter().map(SourceArg::Path).collect()
        }
    };
    let mut spec = SourceSpec {
        inputs,
        dct_scale: dct_scale(scale)?,
        preset,
        stdin_rgb,
        realtime,
        exclude,
        keep_jpeg: false,
    };
    spec.validate().map_err(|e| run_err(&e))?;
    // Image files are listed here (tacflow-io's lister, natural order) so that the source
    // knows its length; tacflow-io then reads the list as given.
    let left = match spec.image_files().map_err(|e| run_err(&e))? {
        Some(files) if files.is_empty() => {
            return Err(invalid(format!(
                "no PNG or JPEG file in {}",
                spec.inputs
                    .iter()
                    .map(|a| match a {
                        SourceArg::Path(p) => p.display().to_string(),
                        SourceArg::Camera(c) => c.clone(),
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        Some(files) => {
            let n = files.len();
            spec.inputs = files.into_iter().map(SourceArg::Path).collect();
            Some(n)
        }
        None => None,
    };
    // Opening probes files and devices (ffprobe, V4L2 ioctls): no GIL needed.
    let source = py.detach(|| spec.open()).map_err(|e| run_err(&e))?;
    Ok(PyFrameSource {
        description: source.description().to_string(),
        live: source.is_live(),
        fps: source.fps(),
        state: Mutex::new(State {
            source: Some(source),
            skipped: Vec::new(),
            gaps: Vec::new(),
            left,
        }),
        bgr,
    })
}
