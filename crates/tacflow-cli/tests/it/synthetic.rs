//! The bundled synthetic sequence: regenerated bit for bit, and tracked to its ground truth.

use std::path::{Path, PathBuf};

use tacflow::{MarkerState, MarkerTracker, TrackerConfig};

fn samples() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../samples/synthetic")
}

#[test]
fn synth_command_regenerates_the_committed_samples() {
    let out_guard = tacflow_test_support::TempDir::new("tacflow-synth", "run");
    let out = out_guard.join("out");
    let status = crate::tacflow()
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
    let reference = tacflow_io::load_rgb(&dir.join("ref.png")).unwrap();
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
            .process(&tacflow_io::load_rgb(&Path::new(&dir).join(name)).unwrap())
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

#[test]
fn synth_layouts_uneven_and_worn_gels_write_their_ground_truth() {
    for layout in ["hex", "random", "square"] {
        let out_guard =
            tacflow_test_support::TempDir::new(&format!("tacflow-synth-{layout}"), "run");
        let out = out_guard.join("out");
        let status = crate::tacflow()
            .args(["synth", "--frames", "2", "--layout", layout])
            .args(["--dot-size-spread", "0.3", "--large-dot-fraction", "0.1"])
            .args(["--missing-fraction", "0.2", "--out"])
            .arg(&out)
            .status()
            .unwrap();
        assert!(status.success(), "{layout}: synth failed");
        let gt: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("ground_truth.json")).unwrap())
                .unwrap();
        assert_eq!(gt["layout"], layout);
        let drawn: Vec<[f64; 2]> = serde_json::from_value(gt["reference_px"].clone()).unwrap();
        let radii: Vec<f64> = serde_json::from_value(gt["dot_radii_px"].clone()).unwrap();
        let worn: Vec<[f64; 2]> = serde_json::from_value(gt["worn_off_px"].clone()).unwrap();
        assert_eq!(
            drawn.len(),
            radii.len(),
            "{layout}: one radius per drawn dot"
        );
        let all = drawn.len() + worn.len();
        assert_eq!(
            worn.len(),
            (0.2 * all as f64).round() as usize,
            "{layout}: 20 % worn off"
        );
        let r0 = gt["dot_radius_px"].as_f64().unwrap();
        assert!(
            radii.iter().any(|r| r * r >= 2.0 * r0 * r0),
            "{layout}: no dot of twice the median area"
        );
        for fr in gt["frames"].as_array().unwrap() {
            let disp = fr["displacement_px"].as_array().unwrap();
            assert_eq!(
                disp.len(),
                drawn.len(),
                "{layout}: one displacement per drawn dot"
            );
        }
        // The drawn reference is what the tracker finds.
        let reference = tacflow_io::load_rgb(&out.join("ref.png")).unwrap();
        let t = MarkerTracker::from_image(&reference, &TrackerConfig::default()).unwrap();
        assert!(
            t.marker_count() as f64 >= 0.98 * drawn.len() as f64 && t.marker_count() <= drawn.len(),
            "{layout}: {} markers for {} drawn dots",
            t.marker_count(),
            drawn.len()
        );
        std::fs::remove_dir_all(&out).ok();
    }
    // Out-of-range fractions are refused.
    for (bad, flag) in [
        ("--missing-fraction=1.5", "--missing-fraction"),
        ("--dot-size-spread=-0.1", "--dot-size-spread"),
        ("--large-dot-fraction=2", "--large-dot-fraction"),
    ] {
        let out_guard = tacflow_test_support::TempDir::new("tacflow-synth-bad", "run");
        let out = out_guard.join("out");
        let o = crate::tacflow()
            .args(["synth", "--out"])
            .arg(&out)
            .arg(bad)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{bad} accepted");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(flag),
            "{bad}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        std::fs::remove_dir_all(&out).ok();
    }
}

/// `tacflow synth --press ellipse`: the frames, rest frames and ground truth it writes are the
/// library's press, and the tracker recovers the contact from the files within the issue's
/// tolerances (area 10 %, centroid 1 px, orientation 5 degrees, stick ratio 0.05).
#[test]
fn synth_press_writes_a_contact_sequence_and_its_ground_truth() {
    let guard = tacflow_test_support::TempDir::new("tacflow-synth", "press");
    let out = guard.join("ellipse");
    let status = crate::tacflow()
        .args(["synth", "--press", "ellipse", "--frames", "5", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let gt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("ground_truth.json")).unwrap())
            .unwrap();
    assert_eq!(gt["press"], "ellipse");
    let load = |name: &str| tacflow_io::load_rgb(&out.join(name)).unwrap();
    let reference = load("ref.png");
    let rest: Vec<image::RgbImage> = gt["rest_frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| load(n.as_str().unwrap()))
        .collect();
    assert_eq!(rest.len(), 8);
    let rest: Vec<&[u8]> = rest.iter().map(|f| f.as_raw().as_slice()).collect();
    let mut t = MarkerTracker::with_noise_frames(
        reference.width(),
        reference.height(),
        reference.as_raw(),
        &rest,
        &TrackerConfig::default(),
    )
    .unwrap();
    let frames = gt["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 5);
    let mut last = None;
    for fr in frames {
        last = Some(t.process(&load(fr["frame"].as_str().unwrap())).unwrap());
    }
    let (f, fr) = (last.unwrap(), frames.last().unwrap());
    let c = &f.contact;
    assert!(c.in_contact && f.flags.is_clear(), "{:?}", f.flags.names());
    let num = |v: &serde_json::Value| v.as_f64().unwrap();
    let area = num(&fr["contact_area_px2"]);
    assert!(
        (c.area_px2 as f64 - area).abs() <= 0.1 * area,
        "area {}",
        c.area_px2
    );
    let centre = &fr["contact_centroid_px"];
    let cen = c.centroid_px.unwrap();
    let off = (cen[0] as f64 - num(&centre[0])).hypot(cen[1] as f64 - num(&centre[1]));
    assert!(off <= 1.0, "centroid {off:.2} px off");
    let angle = num(&fr["contact_orientation_rad"]);
    let got = c.orientation_rad.unwrap() as f64;
    assert!(
        (got - angle).abs().to_degrees() <= 5.0,
        "orientation {got}, true {angle}"
    );
    let stick = num(&fr["stick_ratio"]);
    let got = c.stick_ratio.unwrap() as f64;
    assert!(
        (got - stick).abs() <= 0.05,
        "stick ratio {got}, true {stick}"
    );
    // The file's truth is the library's.
    let press = tacflow::PressKind::Ellipse.press().ramp(4, 5);
    assert_eq!(num(&fr["shift_px"][0]), press.shift[0]);
    assert_eq!(num(&fr["shift_px"][1]), -press.shift[1]);
}
