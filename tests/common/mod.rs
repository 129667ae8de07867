//! Shared helpers of the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// The folder of the real GelSight samples: `TACFLOW_SAMPLES`, else `../shared/samples` beside
/// the repository. Tests fail (never skip) when it is missing: CI always has it.
pub fn samples_dir() -> PathBuf {
    let dir = std::env::var_os("TACFLOW_SAMPLES")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/samples"));
    assert!(
        dir.join("gsmini-press-slide/frame_0000.png").is_file(),
        "real samples not found at {} (set TACFLOW_SAMPLES to the folder holding gsmini-press-slide/ and gelslim-ball-press/)",
        dir.display()
    );
    dir
}

pub fn gsmini(i: usize) -> PathBuf {
    samples_dir().join(format!("gsmini-press-slide/frame_{i:04}.png"))
}

pub fn gelslim_ref() -> PathBuf {
    samples_dir().join("gelslim-ball-press/ref.jpg")
}

pub fn gelslim_samples() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(samples_dir().join("gelslim-ball-press"))
        .expect("gelslim folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("sample_")
        })
        .collect();
    v.sort();
    v
}

pub fn load(p: &std::path::Path) -> image::RgbImage {
    tacflow::frame::load_rgb(p).unwrap_or_else(|e| panic!("{e}"))
}
