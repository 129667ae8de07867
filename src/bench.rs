//! Headless benchmark support shared by `tacflow bench` and the criterion benches: frame
//! sources scaled to a size, and latency statistics.

use std::path::{Path, PathBuf};

use image::RgbImage;
use serde::Serialize;

use crate::synth::{press_twist_slide, SyntheticGel};

/// Frames to benchmark: a reference and a sequence, all of one size.
pub struct BenchFrames {
    pub reference: RgbImage,
    pub frames: Vec<RgbImage>,
    /// Where the frames came from, in words.
    pub source: String,
}

/// The folder of the real samples: `TACFLOW_SAMPLES`, else `../shared/samples` from the
/// current directory or from the crate's folder.
pub fn samples_dir() -> Option<PathBuf> {
    let candidates = [
        std::env::var_os("TACFLOW_SAMPLES").map(PathBuf::from),
        Some(PathBuf::from("../shared/samples")),
        Some(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/samples")),
    ];
    candidates
        .into_iter()
        .flatten()
        .find(|d| d.join("gsmini-press-slide/frame_0000.png").is_file())
}

/// Real GelSight Mini frames (reference frame_0000 and `count` frames spread over the press
/// and slide) scaled to `width` x `height`; the synthetic gel when the samples are absent.
pub fn bench_frames(width: u32, height: u32, count: usize) -> crate::Result<BenchFrames> {
    if let Some(dir) = samples_dir() {
        let seq = dir.join("gsmini-press-slide");
        let load = |i: usize| -> crate::Result<RgbImage> {
            let img = crate::frame::load_rgb(&seq.join(format!("frame_{i:04}.png")))?;
            Ok(scale(&img, width, height))
        };
        let reference = load(0)?;
        // Frames 60-205 hold the presses and slides.
        let frames = (0..count.max(1))
            .map(|k| load(60 + (k * 145) / count.max(1)))
            .collect::<crate::Result<Vec<_>>>()?;
        return Ok(BenchFrames {
            reference,
            frames,
            source: format!(
                "real GelSight Mini frames ({}) scaled from 320x240 to {width}x{height}",
                short(&seq)
            ),
        });
    }
    let gel = SyntheticGel::default();
    let reference = scale(&gel.render(0, |_, _| (0.0, 0.0)), width, height);
    let n = count.max(2) as u32;
    let frames = (0..n)
        .map(|k| {
            let f = press_twist_slide(k, n, gel.width as f64, gel.height as f64);
            scale(&gel.render(k as u64 + 1, f), width, height)
        })
        .collect();
    Ok(BenchFrames {
        reference,
        frames,
        source: format!("synthetic gel (tacflow::synth) scaled from 320x240 to {width}x{height}"),
    })
}

fn short(p: &Path) -> String {
    p.display().to_string()
}

fn scale(img: &RgbImage, width: u32, height: u32) -> RgbImage {
    if img.dimensions() == (width, height) {
        return img.clone();
    }
    image::imageops::resize(img, width, height, image::imageops::FilterType::Triangle)
}

/// Latency statistics of a series, ms.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LatencyStats {
    pub median_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
    pub mean_ms: f64,
}

impl LatencyStats {
    pub fn of(samples: &[f64]) -> Self {
        if samples.is_empty() {
            return Self::default();
        }
        let mut v = samples.to_vec();
        v.sort_by(|a, b| a.total_cmp(b));
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Self {
            median_ms: at(0.5),
            p99_ms: at(0.99),
            max_ms: v[v.len() - 1],
            mean_ms: v.iter().sum::<f64>() / v.len() as f64,
        }
    }
}

/// The CPU's model name, from /proc/cpuinfo where there is one.
pub fn cpu_name() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|s| {
        s.lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split(':').nth(1))
            .map(|m| m.trim().to_string())
    });
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    format!(
        "{} ({cores} cores)",
        model.unwrap_or_else(|| std::env::consts::ARCH.to_string())
    )
}

#[cfg(test)]
mod tests {
    use super::LatencyStats;

    #[test]
    fn stats_of_a_known_series() {
        let v: Vec<f64> = (1..=100).map(|i| i as f64).collect();
        let s = LatencyStats::of(&v);
        assert_eq!(s.median_ms, 51.0);
        assert_eq!(s.p99_ms, 99.0);
        assert_eq!(s.max_ms, 100.0);
        assert_eq!(s.mean_ms, 50.5);
    }
}
