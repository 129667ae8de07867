//! Programs stopped part way, as the real binary: `record` stopped by SIGINT or SIGTERM (the
//! documented way to stop a camera) finishes its recording; killed outright (SIGKILL: a crash,
//! the OOM killer, a power cut) it leaves a recording that reads with every frame it had
//! finished; `annotate` stopped by a signal leaves no temporary file and never the old output
//! replaced by a part of the new one.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use tacflow_io::avi::{AviReader, IndexUse};
use tacflow_io::recording::{read_timestamps, sidecar_path};
use tacflow_test_support as common;

use crate::tacflow;

fn tmp(name: &str) -> common::TempDir {
    common::fresh_dir("tacflow-cli-interrupt", name)
}

/// The longest a step of these tests waits for the program (a loaded CI machine).
const PATIENCE: Duration = Duration::from_secs(60);

fn signal(child: &Child, name: &str) {
    let status = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .expect("running kill");
    assert!(status.success(), "kill -{name} failed");
}

/// Waits until `ready` holds, polling.
fn wait_for(what: &str, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < PATIENCE, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Rows of the sidecar of `avi` so far (0 while it does not exist).
fn rows(avi: &Path) -> usize {
    read_timestamps(&sidecar_path(avi)).map_or(0, |r| r.len())
}

/// `tacflow record - --out DIR` fed JPEG frames on stdin one by one; after `frames` of them are
/// recorded (their sidecar rows on disk), the program gets `sig`. Returns the recording and
/// the program's exit status.
fn record_then(dir: &Path, frames: usize, sig: &str) -> (PathBuf, std::process::ExitStatus) {
    let out = dir.join(format!("rec-{sig}-{frames}"));
    let mut child = tacflow()
        .args(["record", "-", "--out"])
        .arg(&out)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let avi = out.join("cam0.avi");
    let mut stdin = child.stdin.take().unwrap();
    for k in 0..frames {
        stdin.write_all(&common::gsmini_jpeg(k * 7)).unwrap();
        stdin.flush().unwrap();
        // The MJPEG splitter hands a frame on when the next one starts (or the stream ends):
        // frame k is recorded once frame k + 1 begins, so the last one waits for the signal's
        // end of the stream or is lost to a kill; count the rows of those before it.
        if k > 0 {
            wait_for(&format!("frame {} to be recorded", k - 1), || {
                rows(&avi) >= k
            });
        }
    }
    signal(&child, sig);
    // Closing stdin after the signal: a SIGINT'd record ends after the frame in hand.
    drop(stdin);
    let status = child.wait().unwrap();
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (avi, status)
}

#[test]
fn record_stopped_by_a_signal_finishes_its_recording() {
    let d = tmp("signal");
    for (sig, frames) in [("INT", 3usize), ("TERM", 5)] {
        let (avi, status) = record_then(&d, frames, sig);
        assert!(status.success(), "record after SIG{sig}: {status:?}");
        let r = AviReader::open(&avi).unwrap();
        assert_eq!(
            r.index_use,
            IndexUse::Index,
            "SIG{sig}: the AVI was finished"
        );
        // Every frame whose row was on disk before the signal, and at most the one in hand.
        assert!(
            (frames - 1..=frames).contains(&r.frames.len()),
            "SIG{sig}: {} frames",
            r.frames.len()
        );
        assert_eq!(rows(&avi), r.frames.len(), "SIG{sig}: a row per frame");
    }
}

#[test]
fn record_killed_at_any_point_leaves_every_finished_frame_readable() {
    let d = tmp("kill");
    // Kill points spread over a recording's life: at its first frames and later.
    for frames in [1usize, 2, 4, 7] {
        let (avi, status) = record_then(&d, frames, "KILL");
        assert!(!status.success());
        // What replay reads: every frame recorded before the kill (a row on disk), each with
        // its recorded sequence and time; at most one more frame whose row was not written
        // is reported, never read with a made-up time.
        let expect = frames - 1;
        if expect == 0 {
            continue;
        }
        let out = common::output(tacflow().arg("features").arg(&avi));
        common::assert_success(&out);
        let lines = common::json_lines(&out.stdout);
        // The first frame is the reference: it gives a row too.
        assert!(
            lines.len() >= expect,
            "killed after {frames}: {} rows of {expect} frames",
            lines.len()
        );
        let side = read_timestamps(&sidecar_path(&avi)).unwrap();
        let seqs: Vec<u64> = lines
            .iter()
            .map(|l| l["sequence"].as_u64().unwrap())
            .collect();
        let recorded: Vec<u64> = side.iter().map(|r| r.0).collect();
        assert_eq!(seqs, recorded, "killed after {frames}");
    }
}

#[test]
fn annotate_stopped_by_a_signal_leaves_no_temporary_file_and_keeps_the_old_output() {
    let d = tmp("annotate");
    let gif = d.join("out.gif");
    let old = b"the user's old GIF".to_vec();
    std::fs::write(&gif, &old).unwrap();
    let mut child = tacflow()
        .args(["annotate", "--force", "--gif"])
        .arg(&gif)
        .arg(common::samples_dir().join("gsmini-press-slide"))
        .arg("--out")
        .arg(d.join("frames"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let temp = d.join(format!(".out.gif.tmp-{}", child.id()));
    wait_for("the GIF's temporary file", || temp.exists());
    signal(&child, "INT");
    let status = child.wait().unwrap();
    assert!(!status.success(), "annotate was stopped part way");
    assert!(!temp.exists(), "{} was left behind", temp.display());
    assert_eq!(
        std::fs::read(&gif).unwrap(),
        old,
        "the old GIF was replaced"
    );
}
