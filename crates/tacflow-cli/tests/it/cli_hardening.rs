//! Issue 14, items 5-7, through the real binary: no panic on a closed stdout, bounded bench
//! arguments, no overwriting without `--force`, no empty folder left by a refused run, output
//! paths checked before the work, full-disk errors that name the file.

use std::path::Path;
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

use crate::{run as tacflow, tacflow as bin};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs with stdout a pipe whose reading end is already closed, so the first write fails with
/// EPIPE whatever the timing.
fn with_closed_stdout(args: &[&str]) -> Output {
    let (reader, writer) = std::io::pipe().expect("a pipe");
    drop(reader);
    bin()
        .args(args)
        .stdout(Stdio::from(writer))
        .stderr(Stdio::piped())
        .output()
        .expect("run tacflow")
}

/// A fresh, empty scratch folder for one test.
fn scratch(name: &str) -> tacflow_test_support::TempDir {
    tacflow_test_support::TempDir::new("tacflow-hardening", name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn assert_quiet_success(o: &Output, what: &str) {
    let e = stderr(o);
    assert!(!e.contains("panicked"), "{what} panicked: {e}");
    assert!(o.status.success(), "{what}: {:?} {e}", o.status);
}

#[test]
fn closed_stdout_is_a_quiet_exit_for_place_list_and_bench() {
    assert_quiet_success(&with_closed_stdout(&["place", "--list"]), "place --list");
    for json in [true, false] {
        let mut args = vec!["bench", "--frames", "3", "--size", "320x240"];
        if json {
            args.push("--json");
        }
        assert_quiet_success(&with_closed_stdout(&args), "bench");
    }
}

#[test]
fn closed_stdout_is_a_quiet_exit_for_place_and_reproduce_still_writes_its_csv() {
    let o = with_closed_stdout(&["place", "--object", "small-rectangular", "--method", "ft"]);
    assert_quiet_success(&o, "place");
    let dir = scratch("reproduce");
    let csv = dir.join("table.csv");
    let o = with_closed_stdout(&[
        "reproduce",
        "--table",
        "1",
        "--trials",
        "1",
        "--csv",
        s(&csv),
    ]);
    assert_quiet_success(&o, "reproduce");
    let text = std::fs::read_to_string(&csv).expect("the CSV was written");
    assert!(text.lines().count() > 2, "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Fails fast (well within `limit`) with a message containing `needle`.
fn assert_fails_fast(args: &[&str], needle: &str, limit: Duration) {
    let t = Instant::now();
    let o = tacflow(args);
    let took = t.elapsed();
    let e = stderr(&o);
    assert!(!o.status.success(), "{args:?} succeeded");
    assert!(!e.contains("panicked"), "{args:?}: {e}");
    assert!(e.contains(needle), "{args:?}: {e}");
    assert!(took < limit, "{args:?} took {took:?}");
}

#[test]
fn bench_arguments_are_bounded() {
    let fast = Duration::from_secs(5);
    assert_fails_fast(
        &["bench", "--frames", "18446744073709551615"],
        "1 to 100000",
        fast,
    );
    assert_fails_fast(&["bench", "--frames", "100000000000"], "1 to 100000", fast);
    assert_fails_fast(&["bench", "--frames", "0"], "1 to 100000", fast);
    assert_fails_fast(&["bench", "--size", "16384x16384"], "8 to 8192", fast);
    assert_fails_fast(&["bench", "--size", "8192x8192"], "3280x2464", fast);
    assert_fails_fast(
        &["bench", "--size", "99999999999x2"],
        "not a whole number",
        fast,
    );
}

#[test]
fn synth_needs_out_and_refuses_to_overwrite_without_force() {
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../samples/synthetic");
    let before = std::fs::metadata(committed.join("ref.png"))
        .and_then(|m| m.modified())
        .ok();
    let o = bin()
        .arg("synth")
        .current_dir(committed.join("../.."))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--out"), "{}", stderr(&o));
    let after = std::fs::metadata(committed.join("ref.png"))
        .and_then(|m| m.modified())
        .ok();
    assert_eq!(before, after, "samples/synthetic was rewritten");

    let dir = scratch("synth");
    let out = dir.join("seq");
    let args = ["synth", "--out", s(&out), "--frames", "2"];
    assert!(tacflow(&args).status.success());
    let frame = out.join("frame_0001.png");
    std::fs::write(&frame, b"mine").unwrap();
    let o = tacflow(&args);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(&frame).unwrap(),
        b"mine",
        "overwritten without --force"
    );
    let mut forced = args.to_vec();
    forced.push("--force");
    assert!(tacflow(&forced).status.success());
    assert_ne!(std::fs::read(&frame).unwrap(), b"mine");
    // A refused run creates no folder.
    let never = dir.join("never");
    assert!(!tacflow(&["synth", "--out", s(&never), "--frames", "1"])
        .status
        .success());
    assert!(
        !never.exists(),
        "a refused synth left {} behind",
        never.display()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn synthetic() -> (String, String) {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../samples/synthetic");
    (
        d.join("ref.png").display().to_string(),
        d.join("frame_0003.png").display().to_string(),
    )
}

#[test]
fn annotate_refuses_an_existing_gif_and_leaves_no_folder_when_refused() {
    let (reference, frame) = synthetic();
    let dir = scratch("annotate");
    let gif = dir.join("seq.gif");
    std::fs::write(&gif, b"mine").unwrap();
    let out = dir.join("out");
    let args = [
        "annotate",
        "--reference",
        &reference,
        &frame,
        "--out",
        s(&out),
        "--gif",
        s(&gif),
    ];
    let o = tacflow(&args);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(std::fs::read(&gif).unwrap(), b"mine");
    assert!(
        !out.exists(),
        "a refused annotate left {} behind",
        out.display()
    );
    // --arrow-scale 1e30 draws nothing: refused, and no folder either.
    let o = tacflow(&[
        "annotate",
        "--reference",
        &reference,
        &frame,
        "--out",
        s(&out),
        "--arrow-scale",
        "1e30",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--arrow-scale"), "{}", stderr(&o));
    assert!(!out.exists());
    // With --force the GIF is replaced; a GIF inside the new output folder is fine.
    let mut forced = args.to_vec();
    forced.push("--force");
    let o = tacflow(&forced);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_ne!(std::fs::read(&gif).unwrap(), b"mine");
    let inside = dir.join("new/seq.gif");
    let o = tacflow(&[
        "annotate",
        "--reference",
        &reference,
        &frame,
        "--out",
        s(&dir.join("new")),
        "--gif",
        s(&inside),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(inside.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn output_paths_are_checked_before_the_simulation() {
    let dir = scratch("paths");
    let fast = Duration::from_secs(5);
    let place = |extra: &[&str]| {
        let mut v = vec!["place", "--object", "small-rectangular", "--method", "ft"];
        v.extend_from_slice(extra);
        v.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run = |args: Vec<String>, needle: &str| {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_fails_fast(&a, needle, fast);
    };
    run(place(&["--plot", s(&dir)]), "is a folder");
    run(place(&["--plot", s(&dir.join("p.jpg"))]), ".png");
    run(
        place(&["--trace", s(&dir.join("missing/t.csv"))]),
        "does not exist",
    );
    let existing = dir.join("t.csv");
    std::fs::write(&existing, b"mine").unwrap();
    run(place(&["--trace", s(&existing)]), "--force");
    assert_eq!(std::fs::read(&existing).unwrap(), b"mine");
    assert_fails_fast(
        &[
            "reproduce",
            "--table",
            "1",
            "--csv",
            s(&dir.join("missing/r.csv")),
        ],
        "does not exist",
        fast,
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_full_disk_error_names_the_file() {
    if !Path::new("/dev/full").exists() {
        panic!("/dev/full is missing: this test needs a Linux /dev");
    }
    let o = tacflow(&[
        "place",
        "--object",
        "small-rectangular",
        "--method",
        "ft",
        "--trace",
        "/dev/full",
        "--force",
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("/dev/full"), "{e}");
    assert!(e.to_lowercase().contains("no space"), "{e}");
}
