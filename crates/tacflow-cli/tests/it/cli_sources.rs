//! `tacflow features` and `tacflow record` on videos, streams and stdin, as the real binary.
//! The recordings are made at test time from the shared real frames.

use common::{assert_success as ok, gsmini_jpeg as jpeg, json_lines as lines};
use tacflow_test_support as common;

fn tmp(name: &str) -> common::TempDir {
    common::fresh_dir("tacflow-cli-src", name)
}

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

use crate::tacflow;

/// Runs `c` with `bytes` on its stdin; its stdout and stderr are captured.
fn with_stdin(c: &mut Command, bytes: &[u8]) -> std::process::Output {
    let mut child = c
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(bytes).unwrap();
    child.wait_with_output().unwrap()
}

const PICKS: [usize; 6] = [0, 60, 100, 101, 150, 200];

fn make_avi(dir: &std::path::Path) -> PathBuf {
    let p = dir.join("in.avi");
    let mut w = tacflow_io::avi::AviWriter::create(&p, 320, 240, 25.0).unwrap();
    for i in PICKS {
        w.write_jpeg(&jpeg(i)).unwrap();
    }
    w.finish().unwrap();
    p
}

#[test]
fn features_of_an_avi_with_the_first_frame_as_reference_and_timestamps() {
    let d = tmp("avi");
    let avi = make_avi(&d);
    let out = tacflow().arg("features").arg(&avi).output().unwrap();
    ok(&out);
    let v = lines(&out.stdout);
    assert_eq!(v.len(), PICKS.len());
    for (i, o) in v.iter().enumerate() {
        assert_eq!(o["sequence"], i);
        assert!((o["timestamp_s"].as_f64().unwrap() - i as f64 * 0.04).abs() < 1e-9);
        assert!(o["latency_ms"].as_f64().unwrap() >= 0.0);
        assert_eq!(o["dropped_before"], 0);
    }
    // Frame 0 is the reference: still. Frame 100 is pressed and sliding.
    assert!(v[0]["mean_displacement_px"][0].as_f64().unwrap().abs() < 0.05);
    assert!(
        v[2]["mean_displacement_px"][0].as_f64().unwrap().abs() > 1.0,
        "{}",
        v[2]
    );
    // The same frames as JPEG files give the same numbers (the AVI holds the same bytes).
    for (k, i) in PICKS.iter().enumerate() {
        std::fs::write(d.join(format!("f_{k}.jpg")), jpeg(*i)).unwrap();
    }
    let out = tacflow()
        .arg("features")
        .arg(d.join("f_*.jpg"))
        .output()
        .unwrap();
    ok(&out);
    let w = lines(&out.stdout);
    for (a, b) in v.iter().zip(&w) {
        assert_eq!(a["mean_displacement_px"], b["mean_displacement_px"]);
        assert_eq!(a["curl"], b["curl"]);
    }
    // CSV: a header and one row per frame, with the new columns.
    let out = tacflow()
        .args(["features", "--format", "csv", "--reference-frames", "2"])
        .arg(&avi)
        .output()
        .unwrap();
    ok(&out);
    let text = String::from_utf8(out.stdout).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows.len(), 1 + PICKS.len());
    assert!(
        rows[0].contains("sequence,timestamp_s,dropped_before,latency_ms"),
        "{}",
        rows[0]
    );
    let sequence = rows[0].split(',').position(|c| c == "sequence").unwrap();
    assert!(rows[3].split(',').nth(sequence) == Some("2"), "{}", rows[3]);
}

#[test]
fn record_copies_jpeg_bytes_and_replay_gives_the_same_features() {
    let d = tmp("rec");
    let avi = make_avi(&d);
    let out = tacflow()
        .arg("record")
        .arg(&avi)
        .arg("--out")
        .arg(d.join("rec"))
        .output()
        .unwrap();
    ok(&out);
    let rec = d.join("rec/cam0.avi");
    assert!(d.join("rec/cam0.timestamps.csv").is_file());
    let mut a = tacflow_io::avi::AviReader::open(&avi).unwrap();
    let mut b = tacflow_io::avi::AviReader::open(&rec).unwrap();
    assert_eq!(a.frames.len(), b.frames.len());
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for i in 0..a.frames.len() {
        a.read_frame(i, &mut x).unwrap();
        b.read_frame(i, &mut y).unwrap();
        assert_eq!(x, y, "frame {i} re-encoded");
    }
    let f1 = lines(&tacflow().arg("features").arg(&avi).output().unwrap().stdout);
    let f2 = lines(&tacflow().arg("features").arg(&rec).output().unwrap().stdout);
    assert_eq!(f1.len(), f2.len());
    for (p, q) in f1.iter().zip(&f2) {
        assert_eq!(p["curl"], q["curl"]);
        assert_eq!(p["divergence"], q["divergence"]);
        assert_eq!(p["timestamp_s"], q["timestamp_s"]);
    }
    // Never overwrites.
    let again = tacflow()
        .arg("record")
        .arg(&avi)
        .arg("--out")
        .arg(d.join("rec"))
        .output()
        .unwrap();
    assert!(!again.status.success());
}

#[test]
fn stdin_jpegs_with_a_truncated_one_reported_by_sequence() {
    let mut bytes = Vec::new();
    for (k, i) in PICKS.iter().enumerate() {
        let j = jpeg(*i);
        bytes.extend_from_slice(if k == 3 { &j[..j.len() / 3] } else { &j });
    }
    let out = with_stdin(tacflow().args(["features", "-"]), &bytes);
    ok(&out);
    let v = lines(&out.stdout);
    let seqs: Vec<u64> = v.iter().map(|o| o["sequence"].as_u64().unwrap()).collect();
    assert_eq!(seqs, [0, 1, 2, 4, 5]);
    assert_eq!(v[3]["dropped_before"], 1);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("frame 3 skipped"), "{err}");
}

#[test]
fn stdin_raw_rgb_of_a_stated_size() {
    let mut bytes = Vec::new();
    for i in [0, 100] {
        bytes.extend_from_slice(common::load(&common::gsmini(i)).as_raw());
    }
    let out = with_stdin(
        tacflow()
            .args(["features", "--stdin-rgb", "320x240", "--reference"])
            .arg(common::gsmini(0))
            .arg("-"),
        &bytes,
    );
    ok(&out);
    let v = lines(&out.stdout);
    // Same pixels as the PNG files: the same numbers as `features` on the files.
    let files = tacflow()
        .arg("features")
        .arg("--reference")
        .arg(common::gsmini(0))
        .arg(common::gsmini(0))
        .arg(common::gsmini(100))
        .output()
        .unwrap();
    let w = lines(&files.stdout);
    assert_eq!(v.len(), 2);
    assert_eq!(v[1]["curl"], w[1]["curl"]);
    assert_eq!(v[1]["mean_displacement_px"], w[1]["mean_displacement_px"]);
}

#[test]
fn a_missing_camera_is_a_clear_error() {
    let out = tacflow()
        .args(["features", "--camera", "/dev/video-tacflow-none"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("/dev/video-tacflow-none: no such device"),
        "{err}"
    );
    let out = tacflow()
        .args(["features", "--camera", "gelsight-mini"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("GelSight: no such device"));
}

#[test]
fn annotate_reads_videos_as_features_does_one_and_two_sensors() {
    let d = tmp("annotate");
    let avi = make_avi(&d);
    let f = lines(&tacflow().arg("features").arg(&avi).output().unwrap().stdout);
    let out = tacflow()
        .arg("annotate")
        .arg(&avi)
        .arg("--out")
        .arg(d.join("one"))
        .arg("--features")
        .arg(d.join("one.jsonl"))
        .output()
        .unwrap();
    ok(&out);
    // The first frame is the reference and frame 0; PNGs are named STEM_SEQUENCE.
    for k in 0..PICKS.len() {
        let png = d.join(format!("one/in_{k:06}.png"));
        let img = image::open(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
        // The frame's width, and the text band below its 240 rows.
        let (w, h) = image::GenericImageView::dimensions(&img);
        assert!(w == 320 && h > 240, "{w}x{h}");
    }
    let text = std::fs::read_to_string(d.join("one.jsonl")).unwrap();
    let a = lines(text.as_bytes());
    assert_eq!(a.len(), f.len());
    for (x, y) in a.iter().zip(&f) {
        assert_eq!(x["frame"], y["frame"]);
        assert_eq!(x["curl"], y["curl"]);
        assert_eq!(x["mean_displacement_px"], y["mean_displacement_px"]);
    }
    // Two sensors from two videos: step k pairs frame k of each; Diff as pair_features gives.
    let rev = d.join("rev.avi");
    let mut w = tacflow_io::avi::AviWriter::create(&rev, 320, 240, 25.0).unwrap();
    for i in [0, 200, 150, 101, 100, 60] {
        w.write_jpeg(&jpeg(i)).unwrap();
    }
    w.finish().unwrap();
    let g = lines(&tacflow().arg("features").arg(&rev).output().unwrap().stdout);
    let out = tacflow()
        .args(["annotate", "--mirror-right", "--left"])
        .arg(&avi)
        .arg("--right")
        .arg(&rev)
        .arg("--out")
        .arg(d.join("two"))
        .arg("--features")
        .arg(d.join("two.jsonl"))
        .output()
        .unwrap();
    ok(&out);
    let text = std::fs::read_to_string(d.join("two.jsonl")).unwrap();
    let rows = lines(text.as_bytes());
    assert_eq!(rows.len(), PICKS.len());
    for (k, r) in rows.iter().enumerate() {
        let dz = |v: &serde_json::Value| v["mean_displacement_px"][1].as_f64().unwrap() as f32;
        assert_eq!(r["left"]["curl"], f[k]["curl"]);
        assert_eq!(r["right"]["curl"], g[k]["curl"]);
        let diff = r["pair"]["diff_px"].as_f64().unwrap() as f32;
        assert_eq!(diff, dz(&f[k]) - dz(&g[k]), "step {k}");
    }
    assert!(d.join("two/in_000005.png").is_file());
    // A video and a different number of frames on the other side is a clear error.
    let out = tacflow()
        .args(["annotate", "--left"])
        .arg(&avi)
        .arg("--right")
        .arg(common::gsmini(0))
        .arg("--out")
        .arg(d.join("three"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("one frame each per step"), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn record_several_cameras_at_once_one_avi_each() {
    let d = tmp("rec2");
    let avi = make_avi(&d);
    let other = d.join("other.avi");
    let mut w = tacflow_io::avi::AviWriter::create(&other, 320, 240, 25.0).unwrap();
    for i in [0, 10, 20, 30, 40, 50, 60] {
        w.write_jpeg(&jpeg(i)).unwrap();
    }
    w.finish().unwrap();
    // Files stand in for the cameras.
    let out = tacflow()
        .args(["record", "--frames", "5", "--camera"])
        .arg(&avi)
        .arg("--camera")
        .arg(&other)
        .arg("--out")
        .arg(d.join("rec"))
        .output()
        .unwrap();
    ok(&out);
    for (src, rec) in [(&avi, "cam0"), (&other, "cam1")] {
        let mut a = tacflow_io::avi::AviReader::open(src).unwrap();
        let mut b = tacflow_io::avi::AviReader::open(&d.join(format!("rec/{rec}.avi"))).unwrap();
        assert_eq!(b.frames.len(), 5, "{rec}: --frames per camera");
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for i in 0..5 {
            a.read_frame(i, &mut x).unwrap();
            b.read_frame(i, &mut y).unwrap();
            assert_eq!(x, y, "{rec} frame {i} re-encoded");
        }
        let side =
            tacflow_io::recording::read_timestamps(&d.join(format!("rec/{rec}.timestamps.csv")))
                .unwrap();
        assert_eq!(side.len(), 5);
    }
    // The two replay as two sensors.
    let out = tacflow()
        .args(["live", "--camera"])
        .arg(d.join("rec/cam0.avi"))
        .arg("--camera2")
        .arg(d.join("rec/cam1.avi"))
        .output()
        .unwrap();
    ok(&out);
    let v = lines(&out.stdout);
    assert_eq!(v.len(), 5);
    assert!(v.iter().all(|r| r["skew_ms"] == 0.0), "{v:?}");
    // An existing recording is refused before anything is recorded.
    let again = tacflow()
        .args(["record", "--camera"])
        .arg(&other)
        .arg("--out")
        .arg(d.join("rec"))
        .output()
        .unwrap();
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("never overwritten"));
    std::fs::remove_dir_all(&d).unwrap();
}
