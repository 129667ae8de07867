//! `tacflow features`, run as the real binary.

use tacflow_test_support as common;

use crate::tacflow;

fn lines(out: &[u8]) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(out)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect()
}

#[test]
fn prints_one_object_per_frame_in_order() {
    let frames: Vec<_> = [0usize, 100, 101, 218]
        .iter()
        .map(|&i| common::gsmini(i))
        .collect();
    let out = tacflow()
        .arg("features")
        .arg("--reference")
        .arg(common::gsmini(0))
        .args(&frames)
        .arg("--markers")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = lines(&out.stdout);
    assert_eq!(v.len(), frames.len());
    for (i, (o, f)) in v.iter().zip(&frames).enumerate() {
        assert_eq!(o["frame"], f.display().to_string());
        assert_eq!(o["index"], i);
        assert_eq!(o["backend"], "cpu");
        for key in [
            "markers_reference",
            "markers_detected",
            "matched",
            "mean_displacement_px",
            "curl",
            "divergence",
            "elapsed_ms",
        ] {
            assert!(!o[key].is_null(), "{key} missing in {o}");
        }
        assert_eq!(
            o["markers"].as_array().unwrap().len(),
            o["markers_reference"].as_u64().unwrap() as usize
        );
    }
    // Frame 0 against itself is still; frame 100 is pressed and sliding.
    let still = v[0]["mean_displacement_px"][0].as_f64().unwrap();
    let moving = v[1]["mean_displacement_px"][0].as_f64().unwrap();
    assert!(still.abs() < 0.01 && moving.abs() > 2.0, "{still} {moving}");
}

#[test]
fn a_missing_or_wrong_size_frame_stops_with_its_name_and_keeps_earlier_lines() {
    let dir_guard = tacflow_test_support::TempDir::new("tacflow-cli", "run");
    let dir = dir_guard.join("out");
    std::fs::create_dir_all(&dir).unwrap();
    let small = dir.join("small.png");
    image::RgbImage::new(100, 80).save(&small).unwrap();
    for (bad, needle) in [
        (dir.join("absent.png"), "absent.png"),
        (small.clone(), "small.png"),
    ] {
        let out = tacflow()
            .arg("features")
            .arg("-r")
            .arg(common::gsmini(0))
            .arg(common::gsmini(1))
            .arg(&bad)
            .arg(common::gsmini(2))
            .output()
            .unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "stderr does not name {needle}: {err}");
        let v = lines(&out.stdout);
        assert_eq!(
            v.len(),
            1,
            "the frame before the bad one is printed, nothing after"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_folder_argument_expands_to_its_frames_in_natural_order_without_the_reference() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../samples/synthetic");
    let out = tacflow()
        .arg("features")
        .arg("-r")
        .arg(dir.join("ref.png"))
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = lines(&out.stdout);
    assert_eq!(
        v.len(),
        12,
        "12 frames; ref.png is the reference, not a frame"
    );
    assert!(v[0]["frame"].as_str().unwrap().ends_with("frame_0000.png"));
    assert!(v[11]["frame"].as_str().unwrap().ends_with("frame_0011.png"));
    assert!(v
        .iter()
        .all(|o| !o["frame"].as_str().unwrap().ends_with("ref.png")));
}

#[test]
fn without_reference_the_first_frame_is_the_reference_and_frame_zero() {
    let frames: Vec<_> = [0usize, 100, 150]
        .iter()
        .map(|&i| common::gsmini(i))
        .collect();
    let run = |with_reference: bool| {
        let mut c = tacflow();
        c.arg("features");
        if with_reference {
            c.arg("--reference").arg(&frames[0]);
        }
        let out = c.args(&frames).output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        lines(&out.stdout)
            .into_iter()
            .map(|mut v| {
                // Times differ run to run.
                for key in ["elapsed_ms", "stage_ms", "latency_ms", "timestamp_s"] {
                    v.as_object_mut().unwrap().remove(key);
                }
                v
            })
            .collect::<Vec<_>>()
    };
    let implicit = run(false);
    assert_eq!(implicit, run(true));
    assert_eq!(implicit.len(), 3);
    assert_eq!(implicit[0]["index"], 0);
    let d0 = &implicit[0]["mean_displacement_px"];
    assert!(d0[0].as_f64().unwrap().abs() < 1e-3 && d0[1].as_f64().unwrap().abs() < 1e-3);
}

#[test]
fn a_scale_adds_mm_fields_and_bad_scales_are_refused() {
    let frames = [common::gsmini(0), common::gsmini(100)];
    let run = |extra: &[&str]| {
        tacflow()
            .arg("features")
            .args(&frames)
            .arg("--markers")
            .args(extra)
            .output()
            .unwrap()
    };
    for (extra, mm_per_px) in [
        (vec!["--sensor", "gelsight-mini"], 18.6 / 320.0),
        (vec!["--mm-per-px", "0.05"], 0.05),
    ] {
        let out = run(&extra);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v = &lines(&out.stdout)[1];
        assert!((v["mm_per_px"].as_f64().unwrap() - mm_per_px).abs() < 1e-12);
        let mut moved = 0.0f64;
        for i in 0..2 {
            let px = v["mean_displacement_px"][i].as_f64().unwrap();
            let mm = v["mean_displacement_mm"][i].as_f64().unwrap();
            assert!(
                (mm - px * mm_per_px).abs() < 1e-5,
                "{extra:?}: {mm} mm, {px} px"
            );
            moved = moved.max(px.abs());
        }
        assert!(moved > 1.0, "frame 100 moved {moved} px");
        let m = &v["markers"][40];
        let (mpx, mmm) = (
            m["displacement_px"][1].as_f64().unwrap(),
            m["displacement_mm"][1].as_f64().unwrap(),
        );
        assert!(
            (mmm - mpx * mm_per_px).abs() < 1e-5,
            "marker: {mmm} mm, {mpx} px"
        );
    }
    // Without a scale the mm fields are null, not made up.
    let out = run(&[]);
    let v = &lines(&out.stdout)[1];
    assert!(v["mean_displacement_mm"].is_null() && v["mm_per_px"].is_null());
    assert!(v["markers"][0].get("displacement_mm").is_none());
    for bad in [
        &["--mm-per-px", "0"][..],
        &["--mm-per-px", "nan"],
        &["--sensor", "gelslim"],
    ] {
        let out = run(bad);
        assert!(!out.status.success(), "{bad:?} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(bad[0]) || err.contains("invalid value"),
            "{bad:?}: {err}"
        );
        assert!(out.stdout.is_empty(), "{bad:?} printed lines");
    }
}
