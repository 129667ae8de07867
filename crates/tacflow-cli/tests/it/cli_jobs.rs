//! `tacflow features --jobs N`, as the real binary: several sequences tracked in parallel and
//! the frames of an untracked sequence matched in parallel give the output of `--jobs 1`, in
//! the same order. Inputs are made at test time from the shared real frames.

use std::path::{Path, PathBuf};
use std::process::Output;

use tacflow_test_support::{assert_success, fresh_dir, gsmini_jpeg};

use crate::tacflow;

/// An MJPEG AVI of shared frames `picks`; `truncate` cuts the frame at that position in half.
fn avi(path: &Path, picks: impl IntoIterator<Item = usize>, truncate: Option<usize>) -> PathBuf {
    let mut w = tacflow_io::avi::AviWriter::create(path, 320, 240, 25.0).unwrap();
    for (k, i) in picks.into_iter().enumerate() {
        let j = gsmini_jpeg(i);
        let j = if truncate == Some(k) {
            &j[..j.len() / 2]
        } else {
            &j[..]
        };
        w.write_jpeg(j).unwrap();
    }
    w.finish().unwrap();
    path.to_path_buf()
}

/// Fields that time the run and differ from run to run, whatever --jobs is (and
/// `timestamp_s` of an image file, its read time).
const TIMING: [&str; 3] = ["elapsed_ms", "stage_ms", "latency_ms"];

/// The JSON lines of a run without their timing fields, as text.
fn without_timing(out: &Output) -> Vec<String> {
    assert_success(out);
    String::from_utf8(out.stdout.clone())
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            for k in TIMING {
                v.as_object_mut()
                    .unwrap()
                    .remove(k)
                    .expect("a timing field");
            }
            // A video frame's timestamp is its time in the video: it must agree.
            if !v["frame"].as_str().unwrap().contains(".avi#") {
                v.as_object_mut().unwrap().remove("timestamp_s");
            }
            v.to_string()
        })
        .collect()
}

/// The rows of two runs are equal, line by line.
fn same(a: &[String], b: &[String]) {
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!(x, y, "row {k}");
    }
    assert_eq!(a.len(), b.len());
}

fn features(args: &[&std::ffi::OsStr], jobs: u32) -> Output {
    tacflow()
        .arg("features")
        .args(args)
        .args(["--jobs", &jobs.to_string()])
        .output()
        .unwrap()
}

#[test]
fn sequences_in_parallel_give_the_output_of_one_job_in_argument_order() {
    let d = fresh_dir("tacflow-cli-jobs", "seq");
    let a = avi(&d.join("a.avi"), (0..40).map(|k| k * 5), None);
    let b = avi(&d.join("b.avi"), (0..25).map(|k| 100 + k * 3), Some(7));
    let folder = d.join("still");
    std::fs::create_dir_all(&folder).unwrap();
    for k in 0..12 {
        std::fs::write(folder.join(format!("f_{k}.jpg")), gsmini_jpeg(150 + k * 4)).unwrap();
    }
    let args = [
        a.as_os_str(),
        b.as_os_str(),
        folder.as_os_str(),
        "--per-source".as_ref(),
    ];
    let one = features(&args, 1);
    let two = features(&args, 2);
    let (x, y) = (without_timing(&one), without_timing(&two));
    // Every frame once: 40 + (25 less the truncated one) + 12, sequence by sequence.
    assert_eq!(x.len(), 40 + 24 + 12);
    same(&x, &y);
    assert_eq!(one.stderr, two.stderr, "notes in the same order");
    assert!(String::from_utf8_lossy(&one.stderr).contains("frame 7 skipped"));
    let names: Vec<String> = x
        .iter()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["frame"].to_string())
        .collect();
    assert!(names[0].contains("a.avi#0") && names[39].contains("a.avi#39"));
    assert!(names[40].contains("b.avi#0") && names[63].contains("b.avi#24"));
    assert!(names[64].contains("f_0.jpg") && names[75].contains("f_11.jpg"));
    // Each sequence is tracked from its own first frame: its first row is still.
    for first in [0, 40, 64] {
        let v: serde_json::Value = serde_json::from_str(&x[first]).unwrap();
        assert_eq!(v["index"], 0, "{v}");
        assert!(
            v["mean_displacement_px"][0].as_f64().unwrap().abs() < 0.05,
            "{v}"
        );
    }
    // Two videos without --per-source are two sequences as well (and were refused before).
    let two_videos = features(&[a.as_os_str(), b.as_os_str()], 2);
    same(&without_timing(&two_videos), &x[..64]);
}

#[test]
fn untracked_frames_in_parallel_give_the_output_of_one_job_in_stream_order() {
    let d = fresh_dir("tacflow-cli-jobs", "untracked");
    let a = avi(&d.join("a.avi"), (0..60).map(|k| k * 3), Some(21));
    for format in ["json", "csv"] {
        let args = [
            a.as_os_str(),
            "--no-tracking".as_ref(),
            "--reference-frames".as_ref(),
            "3".as_ref(),
            "--format".as_ref(),
            format.as_ref(),
        ];
        let runs: Vec<Output> = [1, 2, 3].iter().map(|&j| features(&args, j)).collect();
        if format == "json" {
            let one = without_timing(&runs[0]);
            assert_eq!(one.len(), 59);
            for (k, line) in one.iter().enumerate() {
                let v: serde_json::Value = serde_json::from_str(line).unwrap();
                assert_eq!(v["index"], k, "{v}");
            }
            for r in &runs[1..] {
                same(&without_timing(r), &one);
            }
        } else {
            // CSV: the same rows with the timing columns left out.
            let text = |o: &Output| -> Vec<String> {
                assert_success(o);
                let t = String::from_utf8(o.stdout.clone()).unwrap();
                let mut rows = t
                    .lines()
                    .map(|l| l.split(',').map(str::to_string).collect());
                let header: Vec<String> = rows.next().unwrap();
                let timing: Vec<usize> = header
                    .iter()
                    .enumerate()
                    .filter(|(_, h)| h.ends_with("_ms"))
                    .map(|(i, _)| i)
                    .collect();
                assert_eq!(timing.len(), 8, "{header:?}");
                std::iter::once(header.join(","))
                    .chain(rows.map(|r: Vec<String>| {
                        r.iter()
                            .enumerate()
                            .filter(|(i, _)| !timing.contains(i))
                            .map(|(_, c)| c.as_str())
                            .collect::<Vec<_>>()
                            .join(",")
                    }))
                    .collect()
            };
            let one = text(&runs[0]);
            assert_eq!(one.len(), 60);
            for r in &runs[1..] {
                assert_eq!(text(r), one);
            }
        }
        for r in &runs[1..] {
            assert_eq!(r.stderr, runs[0].stderr);
        }
        assert!(String::from_utf8_lossy(&runs[0].stderr).contains("frame 21 skipped"));
    }
}
