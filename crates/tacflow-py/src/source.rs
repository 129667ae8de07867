//! Frame sources for `tacflow.open`: `for frame, meta in tacflow.open(path)`.
//!
//! Every source is the run layer's [`FrameStream`] over a `tacflow-io` source (the CLI's): image files, folders and `*`
//! patterns in natural order, MJPEG AVI and raw MJPEG files, other videos through the `ffmpeg`
//! program, tacflow recordings with their timestamps, stdin, and V4L2 cameras (by device path,
//! `/dev/v4l/by-id` name or preset). Decoding runs on `tacflow-io`'s worker thread; `__next__`
//! waits for it with the GIL released.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Duration;

use pyo3::prelude::*;
use pyo3::types::PyTuple;
use tacflow_io::{DctScale, SourceArg};
use tacflow_run::{FrameStream, SourceSpec, StreamFrame, StreamPoll};

use crate::arrays::image_to_py;
use crate::errors::{invalid, io_err, run_err};

/// How long `next` waits for a frame before it looks for a Ctrl-C or a `close`, s: short
/// enough that either is answered at once for a person, long enough that the wake-ups cost
/// nothing beside a frame.
const NEXT_WAIT_SLICE: Duration = Duration::from_millis(50);

/// Seconds on tacflow's monotonic clock (`tacflow_io::monotonic_s`: CLOCK_MONOTONIC, counted
/// from its first use in this process). Frame timestamps of cameras and image files are on this
/// clock.
#[pyfunction]
pub fn monotonic_s() -> f64 {
    tacflow_io::monotonic_s()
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
    stream: Mutex<FrameStream>,
    /// `close` was called: a `next` waiting in another thread ends at its next slice.
    close_asked: AtomicBool,
    bgr: bool,
    /// Copied out of the stream, so that reading them never waits for a blocked `next`.
    description: String,
    notes: Vec<String>,
    live: bool,
    fps: Option<f64>,
}

impl PyFrameSource {
    fn lock(&self) -> std::sync::MutexGuard<'_, FrameStream> {
        self.stream.lock().unwrap_or_else(|p| p.into_inner())
    }
}

#[pymethods]
impl PyFrameSource {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyTuple>>> {
        // Waits in slices, the stream unlocked and the GIL taken between them: a Ctrl-C (the
        // interpreter's signal handlers run only when asked, here) raises KeyboardInterrupt
        // within a slice, and `close`, `len` or `skipped` from another thread get in.
        let next = loop {
            let polled = py.detach(|| {
                if self.close_asked.load(Ordering::Acquire) {
                    return StreamPoll::End;
                }
                self.lock().next_frame_within(NEXT_WAIT_SLICE)
            });
            match polled {
                StreamPoll::Frame(next) => break next,
                StreamPoll::End => return Ok(None),
                StreamPoll::Pending => py.check_signals()?,
            }
        };
        let StreamFrame {
            frame,
            skipped_before,
        } = next.map_err(|e| run_err(&e))?;
        let meta = crate::tracker::meta_dict(py, &frame.info)?;
        meta.set_item("skipped_before", skipped_before)?;
        let arr = image_to_py(py, frame.image, self.bgr)?;
        Ok(Some(PyTuple::new(py, [arr.into_any(), meta.into_any()])?))
    }

    /// Frames left, when the source knows (image files do); else TypeError as for any
    /// iterator without a length, also once `close` was called.
    fn __len__(&self, py: Python<'_>) -> PyResult<usize> {
        // Waiting for a `next` blocked in another thread, without the GIL (it would freeze
        // the interpreter).
        let (closed, left) = py.detach(|| {
            let stream = self.lock();
            (stream.is_closed(), stream.left())
        });
        if closed {
            // TypeError, as for any iterator without a length, so that `list(src)` (which asks
            // for a length hint) still gives the empty rest.
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "the source is closed: it has no length",
            ));
        }
        left.ok_or_else(|| {
            pyo3::exceptions::PyTypeError::new_err("this source does not know its length")
        })
    }

    /// Every frame skipped so far (corrupt, truncated or of another size; never half-decoded):
    /// a list of `(sequence, reason)`.
    #[getter]
    fn skipped(&self, py: Python<'_>) -> Vec<(u64, String)> {
        py.detach(|| self.lock().skipped().to_vec())
    }

    /// Every interruption so far (a camera that went away and came back): a list of
    /// `(gap_s, reason)`, gap in s.
    #[getter]
    fn gaps(&self, py: Python<'_>) -> Vec<(f64, String)> {
        py.detach(|| self.lock().gaps().to_vec())
    }

    /// What the source reads, e.g. "MJPEG AVI clip.avi (40 frames, 320x240)".
    #[getter]
    fn description(&self) -> &str {
        &self.description
    }

    /// Remarks on how the source was read, known when it was opened: a recording without its
    /// index (stopped before it was finished) read by scanning, and how many whole frames that
    /// found; a damaged index; a header that disagrees with the index. Empty for a whole file.
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.notes.clone()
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
    fn close(&self, py: Python<'_>) {
        // Asked first, so that a `next` waiting in another thread stops at its next slice and
        // lets go of the stream.
        self.close_asked.store(true, Ordering::Release);
        py.detach(|| self.lock().close());
    }

    fn __enter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    #[pyo3(signature = (*_args))]
    fn __exit__(&self, py: Python<'_>, _args: &Bound<'_, PyTuple>) {
        self.close(py);
    }

    fn __repr__(&self) -> String {
        format!("<tacflow.FrameSource {}>", self.description)
    }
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
                    realtime = false, exclude = None, stdin_rgb = None, topic = None))]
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
    topic: Option<String>,
) -> PyResult<PyFrameSource> {
    let mut spec = SourceSpec::paths_or_camera(paths, camera).map_err(|e| run_err(&e))?;
    spec.dct_scale = DctScale::from_divisor(scale).ok_or_else(|| {
        invalid(format!(
            "scale must be 1, 2, 4 or 8 (the divisor of width and height), got {scale}"
        ))
    })?;
    spec.preset = preset
        .map(|name| tacflow_io::preset(&name))
        .transpose()
        .map_err(|e| io_err(&e))?;
    spec.stdin_rgb = stdin_rgb;
    spec.realtime = realtime;
    spec.exclude = exclude;
    spec.topic = topic;
    // Opening lists image files (so that the source knows its length) and probes files and
    // devices (ffprobe, V4L2 ioctls): no GIL needed.
    let stream = py
        .detach(|| FrameStream::open(spec))
        .map_err(|e| run_err(&e))?;
    Ok(PyFrameSource {
        description: stream.description().to_string(),
        notes: stream.notes().to_vec(),
        live: stream.is_live(),
        fps: stream.fps(),
        stream: Mutex::new(stream),
        close_asked: AtomicBool::new(false),
        bgr,
    })
}
