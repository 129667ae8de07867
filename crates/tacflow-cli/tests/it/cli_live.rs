//! `tacflow live` as the real binary, with recordings made at test time from the shared real
//! frames standing in for cameras (replayed at their recorded rate with --realtime).

use common::{assert_success as ok, gsmini_jpeg as jpeg, json_lines as lines};
use tacflow_test_support as common;

fn tmp(name: &str) -> common::TempDir {
    common::fresh_dir("tacflow-cli-live", name)
}

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde_json::Value;

use crate::tacflow;

/// A tacflow recording (`NAME.avi` plus `NAME.timestamps.csv`) of the shared frames `picks`,
/// captured at `t0_s + k * period_s`.
fn recording(path: &Path, picks: &[usize], t0_s: f64, period_s: f64) {
    let mut w = tacflow_io::avi::AviWriter::create(path, 320, 240, 1.0 / period_s).unwrap();
    let mut side = std::fs::File::create(tacflow_io::recording::sidecar_path(path)).unwrap();
    writeln!(side, "sequence,timestamp_s,dropped_before").unwrap();
    for (k, i) in picks.iter().enumerate() {
        w.write_jpeg(&jpeg(*i)).unwrap();
        writeln!(side, "{k},{},0", t0_s + k as f64 * period_s).unwrap();
    }
    w.finish().unwrap();
}

/// A tracker result holding what `pair_features` reads, from a `features` JSON object.
fn tactile(v: &Value) -> tacflow::TactileFrame {
    let mut f = tacflow::TactileFrame::default();
    let d = &v["mean_displacement_px"];
    if !d.is_null() {
        f.mean_displacement_px =
            Some([d[0].as_f64().unwrap() as f32, d[1].as_f64().unwrap() as f32]);
    }
    f.curl = v["curl"].as_f64().map(|c| c as f32);
    f
}

fn features(avi: &Path) -> Vec<Value> {
    let out = tacflow().arg("features").arg(avi).output().unwrap();
    ok(&out);
    lines(&out.stdout)
}

/// Sensor 1 at 25 frames/s pressing and sliding; sensor 2 at 30 frames/s, 13 ms later, earlier
/// in the press. Sensor 2 ends 0.15 s before sensor 1.
fn two_recordings(d: &Path) -> (PathBuf, PathBuf) {
    let picks1: Vec<usize> = std::iter::once(0).chain(80..105).collect();
    let picks2: Vec<usize> = std::iter::once(0).chain(55..80).collect();
    let (a, b) = (d.join("left.avi"), d.join("right.avi"));
    recording(&a, &picks1, 10.0, 0.04);
    recording(&b, &picks2, 10.013, 1.0 / 30.0);
    (a, b)
}

#[test]
fn two_recordings_as_two_sensors_pair_by_nearest_time_with_skew_and_diff() {
    let d = tmp("pair");
    let (left, right) = two_recordings(&d);
    let f1 = features(&left);
    let f2 = features(&right);
    assert_eq!((f1.len(), f2.len()), (26, 26));

    let t = Instant::now();
    let out = tacflow()
        .args(["live", "--realtime", "--camera"])
        .arg(&left)
        .arg("--camera2")
        .arg(&right)
        .arg("--annotate-out")
        .arg(d.join("pair.avi"))
        .output()
        .unwrap();
    let wall_s = t.elapsed().as_secs_f64();
    ok(&out);
    // --realtime replays at the recorded rate: sensor 1 spans 25 periods of 40 ms.
    assert!(wall_s >= 0.95, "replayed in {wall_s} s");
    let v = lines(&out.stdout);
    assert_eq!(v.len(), f1.len(), "one line per frame of sensor 1");

    let (mut paired, mut exceeded) = (0, 0);
    for (k, row) in v.iter().enumerate() {
        let t1 = f1[k]["timestamp_s"].as_f64().unwrap();
        assert_eq!(row["left"]["timestamp_s"], f1[k]["timestamp_s"]);
        assert_eq!(row["left"]["curl"], f1[k]["curl"], "line {k}");
        // The nearest sensor-2 frame, found here independently (ties to the earlier).
        let mut j = 0;
        for (i, g) in f2.iter().enumerate() {
            let dt = (g["timestamp_s"].as_f64().unwrap() - t1).abs();
            let best = (f2[j]["timestamp_s"].as_f64().unwrap() - t1).abs();
            if dt < best {
                j = i;
            }
        }
        let t2 = f2[j]["timestamp_s"].as_f64().unwrap();
        assert_eq!(row["right"]["sequence"], j, "line {k}: {row}");
        assert_eq!(
            row["right"]["mean_displacement_px"],
            f2[j]["mean_displacement_px"]
        );
        let skew = row["skew_ms"].as_f64().unwrap();
        assert!((skew - (t2 - t1) * 1e3).abs() < 1e-6, "line {k}: {skew}");
        assert_eq!(row["mirror_right"], true);
        if skew.abs() <= 20.0 {
            let want = tacflow::pair_features(&tactile(&f1[k]), &tactile(&f2[j]), true);
            let diff = row["pair"]["diff_px"].as_f64().unwrap();
            assert_eq!(diff as f32, want.diff_px.unwrap(), "line {k}");
            assert_eq!(
                row["pair"]["curl"].as_f64().map(|c| c as f32),
                want.curl,
                "line {k}"
            );
            assert_eq!(row["flags"], serde_json::json!([]));
            paired += 1;
        } else {
            assert!(row["pair"].is_null(), "line {k}: {row}");
            assert_eq!(row["flags"], serde_json::json!(["skew_exceeded"]));
            exceeded += 1;
        }
    }
    // Sensor 2 runs out 0.15 s early: the last sensor-1 frames have no partner close enough.
    assert!(
        paired >= 20 && exceeded >= 3,
        "{paired} paired, {exceeded} too far apart"
    );
    // Contact differs between the sensors: Diff is not zero everywhere.
    assert!(v
        .iter()
        .any(|r| r["pair"]["diff_px"].as_f64().is_some_and(|d| d.abs() > 0.5)));

    // The annotated AVI: one frame per line, both sensors side by side.
    let avi = tacflow_io::avi::AviReader::open(&d.join("pair.avi")).unwrap();
    assert_eq!(avi.frames.len(), v.len());
    assert!(avi.width >= 640, "{}x{}", avi.width, avi.height);

    // Not mirrored on request: Diff is the same, the second curl changes sign.
    let out = tacflow()
        .args(["live", "--no-mirror", "--frames", "5", "--camera"])
        .arg(&left)
        .arg("--camera2")
        .arg(&right)
        .output()
        .unwrap();
    ok(&out);
    let w = lines(&out.stdout);
    assert_eq!(w.len(), 5);
    for (a, b) in v.iter().zip(&w) {
        assert_eq!(b["mirror_right"], false);
        assert_eq!(a["pair"]["diff_px"], b["pair"]["diff_px"]);
        let (c, e) = (&a["pair"]["curl_second"], &b["pair"]["curl_second"]);
        assert_eq!(c.as_f64().map(|x| -x), e.as_f64());
    }

    // The AVI is never overwritten without --force.
    let out = tacflow()
        .args(["live", "--camera"])
        .arg(&left)
        .arg("--annotate-out")
        .arg(d.join("pair.avi"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--force"));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn one_sensor_gives_the_features_of_features_and_annotated_pngs() {
    let d = tmp("one");
    let (left, _) = two_recordings(&d);
    let f1 = features(&left);
    let out = tacflow()
        .args(["live", "--camera"])
        .arg(&left)
        .arg("--annotate-out")
        .arg(d.join("ann"))
        .output()
        .unwrap();
    ok(&out);
    let v = lines(&out.stdout);
    assert_eq!(v.len(), f1.len());
    for (a, b) in v.iter().zip(&f1) {
        for key in [
            "curl",
            "divergence",
            "mean_displacement_px",
            "timestamp_s",
            "sequence",
        ] {
            assert_eq!(a[key], b[key], "{key}");
        }
        assert!(a["latency_ms"].as_f64().unwrap() >= 0.0);
    }
    let pngs = std::fs::read_dir(d.join("ann")).unwrap().count();
    assert_eq!(pngs, v.len());
    assert!(d.join("ann/frame_000025.png").is_file());
    // A non-empty folder needs --force.
    let out = tacflow()
        .args(["live", "--frames", "1", "--camera"])
        .arg(&left)
        .arg("--annotate-out")
        .arg(d.join("ann"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_missing_camera_is_a_clear_error() {
    let out = tacflow()
        .args(["live", "--camera", "/dev/video-tacflow-none"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("video-tacflow-none"), "{err}");
}
