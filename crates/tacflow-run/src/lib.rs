//! # tacflow-run
//!
//! The run layer under every face of tacflow (the `tacflow` program, the Python package, the
//! ROS 2 node): the faces map their arguments to the values here and print what comes back.
//!
//! - [`SourceSpec`]: what a run reads (files, folders, patterns, videos, recordings, stdin, a
//!   camera or a preset) and how its frames are decoded, validated and opened in one place.
//! - [`ReferenceSpec`]: each sequence's reference, a file decoded exactly as the frames are or
//!   the mean of its first frames ([`reference::acquire`]).
//! - [`run`]: the ordered parallel runner: N trackers of one calibration, events in stream
//!   order, losses (skipped frames, gaps) counted and worded once ([`Losses`]).
//! - [`FrameStream`]: a source's frames one at a time with what was lost before each, for
//!   faces that hand frames on (Python's `tacflow.open`).
//! - [`row`]: one frame's [`tacflow::FeatureRecord`] as a JSON line or a CSV row, both from the
//!   typed record.
//!
//! ```
//! use tacflow_run::{run, Event, RunConfig, SourceSpec};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // A synthetic gel and the same gel shifted by 1.5 px: two PNG frames in a folder.
//! let dir = std::env::temp_dir().join(format!("tacflow-run-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//! let gel = tacflow::SyntheticGel::default();
//! gel.render(0, |_, _| (0.0, 0.0)).save(dir.join("f0.png"))?;
//! gel.render(1, |_, _| (1.5, 0.0)).save(dir.join("f1.png"))?;
//!
//! // The first frame is the reference; one JSON line per frame.
//! let mut rows = Vec::new();
//! run(&RunConfig::new(SourceSpec::paths([dir.clone()])), &mut |e| {
//!     if let Event::Row(r) = e {
//!         rows.push(r);
//!     }
//!     Ok(())
//! })?;
//! assert_eq!(rows.len(), 2);
//! let last: serde_json::Value = serde_json::from_str(&rows[1])?;
//! assert!((last["mean_displacement_px"][0].as_f64().unwrap() - 1.5).abs() < 0.1);
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok(())
//! # }
//! ```

mod error;
mod frames;
mod losses;
pub mod reference;
pub mod row;
mod runner;
mod scale;
mod spec;

pub use error::{error_chain, Result, RunError};
pub use frames::{FrameStream, StreamFrame, StreamPoll};
pub use losses::{loss_note, Losses};
pub use reference::{ReferenceSource, ReferenceSpec};
pub use row::{RowFormat, RowOptions, CSV_COLUMNS};
pub use runner::{open_tracker, run, Event, RunConfig, WRITER_BATCH};
pub use scale::ScaleSpec;
pub use spec::SourceSpec;
