//! Sizes and times the input claims are bounded, through the real binary: an impossible raw
//! stdin frame size is refused before anything is read or allocated, `/dev/zero` is not read
//! as a frame without end, and `record --frames 0` is refused instead of recording a frame.

use std::process::Stdio;
use std::time::{Duration, Instant};

use crate::run as tacflow;

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn an_impossible_stdin_rgb_size_is_refused_at_once_without_a_panic() {
    for size in ["4294967295x4294967295", "65535x65535", "16385x10"] {
        let t = Instant::now();
        let o = crate::tacflow()
            .args(["features", "-", "--stdin-rgb", size])
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let e = stderr(&o);
        assert!(!o.status.success(), "{size}: {e}");
        assert!(!e.contains("panicked"), "{size}: {e}");
        assert!(e.contains("outside the frame limits"), "{size}: {e}");
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "{size}: {:?}",
            t.elapsed()
        );
    }
}

#[test]
fn record_frames_0_is_refused_and_writes_nothing() {
    let d = tacflow_test_support::TempDir::new("tacflow-bounds", "frames0");
    let out = d.join("rec");
    let o = tacflow(&[
        "record".as_ref(),
        tacflow_test_support::gsmini(0).as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--frames".as_ref(),
        "0".as_ref(),
    ]);
    assert!(!o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("--frames"), "{}", stderr(&o));
    assert!(!out.exists(), "a refused record left {}", out.display());
}

/// `/dev/zero` given as a frame (a path without an extension reads as an image) is refused at
/// once as not a regular file, instead of read without end.
#[test]
fn dev_zero_as_a_frame_is_refused_not_read_without_end() {
    assert!(
        std::path::Path::new("/dev/zero").exists(),
        "/dev/zero is missing: this test needs a Linux /dev"
    );
    let t = Instant::now();
    let o = tacflow(&["features", "/dev/zero"]);
    let e = stderr(&o);
    assert!(!o.status.success(), "{e}");
    assert!(
        e.contains("/dev/zero") && e.contains("not a regular file"),
        "{e}"
    );
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
}
