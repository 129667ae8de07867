//! Where the command line finds the real GelSight samples: `--samples DIR`, else the
//! `TACFLOW_SAMPLES` environment variable, else `../shared/samples` from the current directory
//! (the layout of a checkout beside its `shared/` folder). The libraries never look: they take
//! the folder as an argument.

use std::path::{Path, PathBuf};

use anyhow::Result;

/// The folder checked for when no folder is named.
const DEFAULT_SAMPLES: &str = "../shared/samples";

/// The samples folder: the one named (which must exist), else the environment's or the default
/// one when it holds the GelSight Mini sequence, else none.
pub fn samples_dir(named: Option<&Path>) -> Result<Option<PathBuf>> {
    if let Some(dir) = named {
        anyhow::ensure!(dir.is_dir(), "--samples {}: no such folder", dir.display());
        return Ok(Some(dir.to_path_buf()));
    }
    let found = std::env::var_os("TACFLOW_SAMPLES")
        .map(PathBuf::from)
        .into_iter()
        .chain([PathBuf::from(DEFAULT_SAMPLES)])
        .find(|d| gsmini_frame(d, 0).is_file());
    Ok(found)
}

/// The simulator's reference frame: the real GelSight Mini frame from the samples folder, else
/// the synthetic gel. Says on stderr which one it uses (stdout stays machine-readable).
#[cfg(feature = "sim")]
pub fn sim_reference(named: Option<&Path>) -> Result<std::sync::Arc<tacflow_sim::ReferenceFrame>> {
    use anyhow::Context;
    use tacflow_sim::ReferenceFrame;
    let reference = match samples_dir(named)? {
        Some(dir) => ReferenceFrame::from_samples(&dir)
            .with_context(|| format!("reading the reference frame from {}", dir.display()))?,
        None => ReferenceFrame::synthetic(),
    };
    eprintln!("tacflow: reference frame: {}", reference.source);
    Ok(std::sync::Arc::new(reference))
}

/// The GelSight Mini sample sequence's folder in the samples folder (its frame 0 is the
/// simulator's `ReferenceFrame::GSMINI_REFERENCE`).
pub const GSMINI_SEQUENCE: &str = "gsmini-press-slide";

/// Frame `i` (0-218) of the GelSight Mini sample sequence in the samples folder `dir`.
pub fn gsmini_frame(dir: &Path, i: usize) -> PathBuf {
    dir.join(GSMINI_SEQUENCE).join(format!("frame_{i:04}.png"))
}
