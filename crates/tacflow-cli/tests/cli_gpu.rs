//! `--backend gpu|auto` through the real binary.

use std::process::Command;

use gpu_common::*;
use tacflow_test_support as gpu_common;

fn features(backend: &str, env: &[(&str, &str)]) -> std::process::Output {
    let dir = samples_dir().join("gsmini-press-slide");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tacflow"));
    cmd.args(["features", "--backend", backend, "--reference"])
        .arg(dir.join("frame_0000.png"))
        .arg(dir.join("frame_0100.png"))
        .arg(dir.join("frame_0120.png"));
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("running tacflow")
}

fn json_lines(out: &std::process::Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON line"))
        .collect()
}

#[test]
fn cli_backend_gpu_reports_the_adapter_and_equals_cpu() {
    let test = "cli_backend_gpu";
    if !gpu_available(test) {
        return;
    }
    let gpu = features("gpu", &[]);
    assert!(
        gpu.status.success(),
        "{}",
        String::from_utf8_lossy(&gpu.stderr)
    );
    let cpu = features("cpu", &[]);
    assert!(
        cpu.status.success(),
        "{}",
        String::from_utf8_lossy(&cpu.stderr)
    );
    let (g, c) = (json_lines(&gpu), json_lines(&cpu));
    assert_eq!(g.len(), 2);
    assert_eq!(c.len(), 2);
    for (g, c) in g.iter().zip(&c) {
        assert_eq!(g["backend"], "gpu");
        assert!(g["adapter"].as_str().is_some_and(|s| !s.is_empty()), "{g}");
        assert_eq!(c["backend"], "cpu");
        assert!(c["adapter"].is_null());
        assert_eq!(g["matched"], c["matched"]);
        let (gc, cc) = (g["curl"].as_f64().unwrap(), c["curl"].as_f64().unwrap());
        assert!((gc - cc).abs() <= 1e-5, "curl gpu {gc} cpu {cc}");
    }
}

#[test]
fn cli_auto_falls_back_to_cpu_with_a_notice_and_gpu_fails_cleanly() {
    // Needs no adapter: the variable names one that does not exist.
    let env = [("WGPU_ADAPTER_NAME", "no-such-adapter-tacflow-test")];
    let auto = features("auto", &env);
    let stderr = String::from_utf8_lossy(&auto.stderr);
    assert!(auto.status.success(), "{stderr}");
    assert!(
        stderr.contains("notice") && stderr.contains("CPU"),
        "no fallback notice: {stderr}"
    );
    let lines = json_lines(&auto);
    assert_eq!(lines.len(), 2);
    assert!(lines
        .iter()
        .all(|l| l["backend"] == "cpu" && l["adapter"].is_null()));

    let gpu = features("gpu", &env);
    let stderr = String::from_utf8_lossy(&gpu.stderr);
    assert_eq!(gpu.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("no GPU adapter"), "{stderr}");
    assert!(stderr.contains("no-such-adapter-tacflow-test"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}
