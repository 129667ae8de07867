//! The tests of the `tacflow-ros2` program: its refusals, run as the real binary built by Cargo: each bad
//! flag, parameter file or source ends the program with a clear message and a failing exit
//! status before a node appears on the network, never with a panic. (The nodes' traffic is
//! tested against a ROS 2 peer by `tests/test_nodes.py`, in a private network namespace.)

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs `tacflow-ros2` with `args` to its end, its output captured.
fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tacflow-ros2"))
        .args(args)
        .output()
        .expect("running tacflow-ros2")
}

/// A fresh folder of one test's own, removed when the test ends.
struct Scratch(PathBuf);

impl Scratch {
    fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn scratch(name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("tacflow-ros2-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

/// Asserts that `out` failed with `status` and that its standard error holds `needle`, and no
/// panic.
fn assert_refused(out: &Output, status: i32, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(status), "stderr: {stderr}");
    assert!(stderr.contains(needle), "{needle:?} not in: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn the_three_nodes_are_listed() {
    let out = run(&["--help"]);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for node in ["sensor", "pair", "place"] {
        assert!(help.contains(node), "{node} missing from: {help}");
    }
}

#[test]
fn a_missing_parameter_file_is_named() {
    let dir = scratch("missing");
    let file = dir.join("absent.yaml");
    let out = run(&["sensor", "--params", file.to_str().unwrap()]);
    assert_refused(&out, 1, "absent.yaml");
}

#[test]
fn a_parameter_file_that_is_not_a_node_mapping_is_refused() {
    let dir = scratch("list");
    let file = dir.join("p.yaml");
    std::fs::write(&file, "- namespace\n- /t\n").unwrap();
    let out = run(&["sensor", "--params", file.to_str().unwrap()]);
    assert_refused(&out, 1, "ros__parameters");

    std::fs::write(
        &file,
        "tacflow_sensor:\n  ros__parameters:\n    namespace: {a: 1}\n",
    )
    .unwrap();
    let out = run(&["sensor", "--params", file.to_str().unwrap()]);
    assert_refused(&out, 1, "namespace is not a number, text or flag");
}

#[test]
fn an_unknown_parameter_is_refused_like_an_unknown_flag() {
    let dir = scratch("unknown");
    let file = dir.join("p.yaml");
    std::fs::write(
        &file,
        "tacflow_sensor:\n  ros__parameters:\n    no_such_thing: 3\n",
    )
    .unwrap();
    let out = run(&["sensor", "--params", file.to_str().unwrap()]);
    // clap's usage error: exit status 2.
    assert_refused(&out, 2, "--no-such-thing");
}

#[test]
fn stamps_beside_subscribe_is_refused() {
    let out = run(&[
        "sensor",
        "--subscribe",
        "/camera/image/compressed",
        "--stamps",
        "source",
    ]);
    assert_refused(&out, 2, "--stamps");
}

#[test]
fn an_unreadable_source_ends_the_node_before_it_starts() {
    let dir = scratch("source");
    let absent = dir.join("no-such-recording.avi");
    let out = run(&["sensor", absent.to_str().unwrap()]);
    assert_refused(&out, 1, "no-such-recording.avi");

    let torn = dir.join("torn.png");
    std::fs::write(&torn, b"\x89PNG\r\n\x1a\n\0\0").unwrap();
    let out = run(&["sensor", torn.to_str().unwrap()]);
    assert_refused(&out, 1, "torn.png");
}
