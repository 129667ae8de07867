//! The bundled synthetic sequence: regenerated bit for bit, and tracked to its ground truth.

use std::path::{Path, PathBuf};
use std::process::Command;

use tacflow::{MarkerState, MarkerTracker, TrackerConfig};

fn samples() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../samples/synthetic")
}

#[test]
fn synth_command_regenerates_the_committed_samples() {
    let out = std::env::temp_dir().join(format!("tacflow-synth-{}", std::process::id()));
    let status = Command::new(env!("CARGO_BIN_EXE_tacflow"))
        .args(["synth", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    for entry in std::fs::read_dir(samples()).unwrap() {
        let name = entry.unwrap().file_name();
        let a = std::fs::read(samples().join(&name)).unwrap();
        let b = std::fs::read(out.join(&name)).unwrap_or_default();
        assert!(
            a == b,
            "{} differs from a fresh `tacflow synth`",
            name.to_string_lossy()
        );
    }
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn synthetic_sequence_matches_its_ground_truth() {
    let dir = samples();
    let gt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("ground_truth.json")).unwrap())
            .unwrap();
    let reference = tacflow::frame::load_rgb(&dir.join("ref.png")).unwrap();
    let mut t = MarkerTracker::from_image(&reference, &TrackerConfig::default()).unwrap();
    let truth_ref: Vec<[f64; 2]> = serde_json::from_value(gt["reference_px"].clone()).unwrap();
    assert_eq!(
        t.marker_count(),
        truth_ref.len(),
        "every synthetic marker is found"
    );
    let mut worst = 0.0f64;
    for fr in gt["frames"].as_array().unwrap() {
        let name = fr["frame"].as_str().unwrap();
        let disp: Vec<[f64; 2]> = serde_json::from_value(fr["displacement_px"].clone()).unwrap();
        let f = t
            .process(&tacflow::frame::load_rgb(&Path::new(&dir).join(name)).unwrap())
            .unwrap();
        assert!(f.flags.is_clear(), "{name}: {:?}", f.flags);
        let (mut err, mut n) = (0.0, 0);
        for m in &f.markers {
            assert_eq!(m.state, MarkerState::Matched, "{name}");
            // The ground-truth marker nearest to this reference position.
            let (k, _) = truth_ref
                .iter()
                .enumerate()
                .map(|(k, p)| {
                    (
                        k,
                        (p[0] - m.reference_px[0] as f64).hypot(p[1] - m.reference_px[1] as f64),
                    )
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            err += (m.displacement_px[0] as f64 - disp[k][0])
                .hypot(m.displacement_px[1] as f64 - disp[k][1]);
            n += 1;
        }
        let mean = err / n as f64;
        worst = worst.max(mean);
        assert!(mean < 0.1, "{name}: mean displacement error {mean} px");
        // The twist is counter-clockwise as displayed: curl is never negative beyond noise.
        assert!(f.curl.unwrap() > -2e-3, "{name}: curl {:?}", f.curl);
    }
    println!("synthetic: worst per-frame mean displacement error {worst:.4} px");
}
