//! [`RunError`]: what stops a run, each with its source kept.

use tacflow::TacflowError;
use tacflow_io::IoError;

/// What stops a run. Losses that do not stop it (a skipped frame, a gap) are
/// [`crate::Event::Note`]s.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A source could not be opened or read (boxed: a run's result stays small).
    #[error(transparent)]
    Io(Box<IoError>),
    /// The run's description is inconsistent (no source, a scale beside a preset, ...).
    #[error("{0}")]
    Spec(String),
    /// The GPU backend could not be opened (as opposed to a reference that does not
    /// calibrate).
    #[error("opening the GPU backend (--backend {backend}; --backend cpu needs no GPU)")]
    OpenBackend {
        /// The backend asked for: `gpu` or `auto`.
        backend: &'static str,
        /// Why.
        #[source]
        source: Box<TacflowError>,
    },
    /// The reference frame does not calibrate (no markers, wrong size, ...).
    #[error("calibrating from {reference}")]
    Calibrate {
        /// The reference: a file, or a phrase like "the first frame of DIR".
        reference: String,
        /// Why.
        #[source]
        source: Box<TacflowError>,
    },
    /// A second tracker of one calibration could not be made (a GPU context, say).
    #[error("opening a tracker of the reference's calibration")]
    SameCalibration(#[source] Box<TacflowError>),
    /// A frame could not be processed.
    #[error("processing {frame}")]
    Process {
        /// The frame's name.
        frame: String,
        /// Why.
        #[source]
        source: Box<TacflowError>,
    },
    /// The source ended before the frames that make the reference.
    #[error(
        "{description} gave {got} frame(s), fewer than the {needed} reference frame(s) needed"
    )]
    TooFewReferenceFrames {
        /// The source.
        description: String,
        /// Frames it gave.
        got: usize,
        /// Frames the reference needs.
        needed: usize,
    },
    /// The reference file could not be decoded as the frames are.
    #[error("{0}")]
    Reference(String),
    /// The mm scale could not be made (an unknown sensor, a scale out of range).
    #[error(transparent)]
    Scale(Box<TacflowError>),
    /// Writing the output failed (a full disk; a closed pipe, which faces may treat as the
    /// reader's choice).
    #[error("writing the output")]
    Output(#[source] std::io::Error),
}

/// A run's result.
pub type Result<T, E = RunError> = std::result::Result<T, E>;

/// The message of `error` followed by its sources, `": "`-separated (as `anyhow`'s `{:#}`), each
/// said once: a source whose text the message already ends with (an error that quotes its
/// cause, as `tacflow_io::IoError::Read` does the OS's words) is not said again. Every face
/// words errors with it.
pub fn error_chain(error: &(dyn std::error::Error + 'static)) -> String {
    let mut msg = error.to_string();
    for cause in std::iter::successors(error.source(), |e| e.source()) {
        let text = cause.to_string();
        if !msg.ends_with(&text) {
            msg.push_str(": ");
            msg.push_str(&text);
        }
    }
    msg
}

impl From<IoError> for RunError {
    fn from(e: IoError) -> Self {
        RunError::Io(Box::new(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_error_that_quotes_its_cause_says_it_once() {
        let e = RunError::from(IoError::Read {
            path: "missing.avi".into(),
            source: std::io::Error::from(std::io::ErrorKind::NotFound),
        });
        let msg = error_chain(&e);
        let os = std::io::Error::from(std::io::ErrorKind::NotFound).to_string();
        assert_eq!(msg, format!("cannot read missing.avi: {os}"));
        // A cause that is not quoted is appended.
        let e = RunError::Output(std::io::Error::from(std::io::ErrorKind::StorageFull));
        assert_eq!(
            error_chain(&e),
            format!(
                "writing the output: {}",
                std::io::Error::from(std::io::ErrorKind::StorageFull)
            )
        );
    }
}
