//! Rust errors as Python exceptions. The classes live in `tacflow/_errors.py` (a Python class
//! can subclass both `TacflowError` and `ValueError`, which the exception macros cannot do).

use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;
use tacflow::TacflowError;
use tacflow_io::IoError;
use tacflow_run::RunError;

static TACFLOW_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static INVALID_INPUT: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static SOURCE_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// Which Python class an error becomes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `tacflow.TacflowError` (a `RuntimeError`): the GPU, the backend, anything else.
    Runtime,
    /// `tacflow.InvalidInputError` (`TacflowError` and `ValueError`): a wrong array, size,
    /// value or image.
    InvalidInput,
    /// `tacflow.SourceError` (`TacflowError` and `OSError`): a file or folder that cannot be
    /// read.
    Source,
}

/// The message of `e` followed by its source chain, each cause said once (the run layer's
/// wording, as the CLI's).
pub fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    tacflow_run::error_chain(e)
}

/// A Python exception of `kind` with `msg`.
pub fn new_err(kind: Kind, msg: impl Into<String>) -> PyErr {
    let msg = msg.into();
    Python::attach(|py| {
        let (cell, name) = match kind {
            Kind::Runtime => (&TACFLOW_ERROR, "TacflowError"),
            Kind::InvalidInput => (&INVALID_INPUT, "InvalidInputError"),
            Kind::Source => (&SOURCE_ERROR, "SourceError"),
        };
        match cell.import(py, "tacflow._errors", name) {
            Ok(ty) => PyErr::from_type(ty.clone(), (msg,)),
            // The package's Python half is missing (the bare extension module was imported):
            // still raise something with the message.
            Err(_) => match kind {
                Kind::InvalidInput => pyo3::exceptions::PyValueError::new_err(msg),
                Kind::Source => pyo3::exceptions::PyOSError::new_err(msg),
                Kind::Runtime => pyo3::exceptions::PyRuntimeError::new_err(msg),
            },
        }
    })
}

/// A bad argument: `tacflow.InvalidInputError`, a `ValueError`.
pub fn invalid(msg: impl Into<String>) -> PyErr {
    new_err(Kind::InvalidInput, msg)
}

/// The Python class for a core error.
pub fn kind_of(e: &TacflowError) -> Kind {
    match e {
        TacflowError::Write { .. } => Kind::Source,
        TacflowError::FrameSize { .. }
        | TacflowError::BufferLength { .. }
        | TacflowError::FrameTooSmall { .. }
        | TacflowError::NoMarkers(_)
        | TacflowError::Config(_) => Kind::InvalidInput,
        _ => Kind::Runtime,
    }
}

/// Converts a core error, keeping its whole source chain in the message.
pub fn to_py(e: TacflowError) -> PyErr {
    new_err(kind_of(&e), chain(&e))
}

/// `Result<T, TacflowError>` into a `PyResult`.
pub trait IntoPyResult<T> {
    /// The error as a Python exception.
    fn py_err(self) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for tacflow::Result<T> {
    fn py_err(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

/// The Python class of a frame-source error.
pub fn io_kind(e: &IoError) -> Kind {
    match e {
        IoError::Frame(core) => kind_of(core),
        IoError::Read { .. }
        | IoError::Write { .. }
        | IoError::FfmpegMissing { .. }
        | IoError::Ffmpeg { .. }
        | IoError::DeviceMissing { .. }
        | IoError::DeviceBusy { .. }
        | IoError::NoUsableFormat { .. }
        | IoError::Device { .. } => Kind::Source,
        IoError::Image { .. }
        | IoError::TruncatedImage { .. }
        | IoError::ImageSize { .. }
        | IoError::Jpeg(_)
        | IoError::Avi { .. }
        | IoError::Spec(_)
        | IoError::UnknownPreset { .. }
        | IoError::NotMedia { .. }
        | IoError::FrameSize { .. } => Kind::InvalidInput,
        _ => Kind::Runtime,
    }
}

/// A frame-source error as a Python exception, with its whole source chain.
pub fn io_err(e: &IoError) -> PyErr {
    new_err(io_kind(e), chain(e))
}

/// A run-layer error as a Python exception.
pub fn run_err(e: &RunError) -> PyErr {
    match e {
        RunError::Io(io) => io_err(io),
        other => invalid(chain(other)),
    }
}
