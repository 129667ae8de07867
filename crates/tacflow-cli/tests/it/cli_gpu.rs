//! `--backend gpu|auto` through the real binary.

use gpu_common::*;
use tacflow_test_support as gpu_common;

fn features(backend: &str, env: &[(&str, &str)]) -> std::process::Output {
    let dir = samples_dir().join("gsmini-press-slide");
    let mut cmd = crate::tacflow();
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
    // A backend problem, not one of the reference file.
    assert!(stderr.contains("opening the GPU backend"), "{stderr}");
    assert!(!stderr.contains("calibrating from"), "{stderr}");
}

#[test]
fn cli_without_xdg_runtime_dir_mesa_prints_no_warning() {
    // Mesa's Vulkan drivers print "XDG_RUNTIME_DIR is invalid or not set" when it is unset;
    // the CLI names a private folder under the temp folder (here a fresh one) first.
    let tmp_guard = tacflow_test_support::TempDir::new("tacflow-xdg-test", "run");
    let tmp = tmp_guard.join("out");
    std::fs::create_dir_all(&tmp).unwrap();
    let dir = samples_dir().join("gsmini-press-slide");
    let out = crate::tacflow()
        .args(["features", "--backend", "auto"])
        .arg(dir.join("frame_0000.png"))
        .arg(dir.join("frame_0100.png"))
        .env_remove("XDG_RUNTIME_DIR")
        .env("TMPDIR", &tmp)
        .output()
        .expect("running tacflow");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("XDG_RUNTIME_DIR"), "{stderr}");
    assert_eq!(json_lines(&out).len(), 2);
    // The folder it named is private to this user.
    use std::os::unix::fs::PermissionsExt;
    let runtime: Vec<_> = std::fs::read_dir(&tmp)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(runtime.len(), 1, "{runtime:?}");
    let mode = std::fs::metadata(&runtime[0]).unwrap().permissions().mode();
    assert_eq!(mode & 0o777, 0o700, "{:o}", mode);
    let _ = std::fs::remove_dir_all(&tmp);
}
