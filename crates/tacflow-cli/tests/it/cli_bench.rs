//! `tacflow bench`, run as the real binary.

#[test]
fn bench_json_reports_latency_stages_and_the_machine() {
    let out = crate::tacflow()
        .args(["bench", "--frames", "20", "--json", "--size", "400x300"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["size"], serde_json::json!([400, 300]));
    assert!(v["source"].as_str().unwrap().contains("400x300"));
    let r = &v["results"][0];
    assert_eq!(r["backend"], "cpu");
    assert_eq!(r["frames"], 20);
    let l = &r["latency"];
    let (med, p99, max) = (
        l["median_ms"].as_f64().unwrap(),
        l["p99_ms"].as_f64().unwrap(),
        l["max_ms"].as_f64().unwrap(),
    );
    assert!(med > 0.0 && med <= p99 && p99 <= max, "{l}");
    assert!(r["frames_per_s"].as_f64().unwrap() > 0.0);
    for st in ["preprocess", "detect", "match", "field", "contact"] {
        assert!(
            r["stages"][st]["median_ms"].as_f64().unwrap() >= 0.0,
            "{st}"
        );
    }
    // The frame less its contact stage: positive, and at most the whole frame.
    let bare = r["latency_without_contact"]["median_ms"].as_f64().unwrap();
    assert!(bare > 0.0 && bare <= med, "{bare} against {med}");
    assert!(
        r["markers"].as_u64().unwrap() > 50,
        "real or synthetic gel markers found at 400x300"
    );
}

#[test]
fn bench_rejects_a_bad_size() {
    let out = crate::tacflow()
        .args(["bench", "--size", "320by240"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("WxH"));
}

/// `--batch`: one row per batch size (frames/s, batch time) and the fit fixed + per frame * N,
/// with the adapter named. Needs a GPU adapter (lavapipe in CI): fails without one, unless
/// TACFLOW_ALLOW_NO_GPU=1 (loud skip).
#[test]
fn bench_batch_reports_rows_per_batch_size_and_the_fixed_cost() {
    if !tacflow_test_support::gpu_available("bench_batch") {
        return;
    }
    let out = crate::tacflow()
        .args(["bench", "--backend", "gpu", "--frames", "4", "--json"])
        .args(["--size", "160x120", "--batch", "1,2,4"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let r = &v["results"][0];
    assert_eq!(r["backend"], "gpu");
    assert!(r["adapter"]["name"].as_str().is_some_and(|n| !n.is_empty()));
    assert!(r["adapter"]["device_type"].is_string());
    let rows = r["batched"].as_array().unwrap();
    let sizes: Vec<u64> = rows.iter().map(|b| b["batch"].as_u64().unwrap()).collect();
    assert_eq!(sizes, [1, 2, 4]);
    for b in rows {
        assert!(b["frames_per_s"].as_f64().unwrap() > 0.0, "{b}");
        assert!(b["batch_ms"].as_f64().unwrap() > 0.0, "{b}");
    }
    let fit = &r["batch_fit"];
    assert!(
        fit["fixed_ms"].is_f64() && fit["per_frame_ms"].is_f64(),
        "{fit}"
    );
    // The old fields stay.
    assert!(r["pipelined"]["frames_per_s"].as_f64().unwrap() > 0.0);
    assert!(r["latency"]["median_ms"].as_f64().unwrap() > 0.0);
    // --batch without the GPU backend is refused.
    let out = crate::tacflow()
        .args(["bench", "--batch", "2"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--backend gpu"));
}

/// `--simd` limits the CPU backend's vector instructions, and every report names the level it
/// ran at: the default is the widest this CPU has; a level above it is refused.
#[test]
fn bench_reports_the_simd_level_it_ran_at() {
    let run = |extra: &[&str]| {
        let out = crate::tacflow()
            .args(["bench", "--frames", "5", "--json"])
            .args(extra)
            .output()
            .unwrap();
        (out.status.success(), out)
    };
    let (ok, out) = run(&[]);
    assert!(ok, "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let widest = v["simd"].as_str().unwrap().to_string();
    let levels = ["portable", "avx2", "avx512"];
    let top = levels
        .iter()
        .position(|l| *l == widest)
        .unwrap_or_else(|| panic!("unknown level {widest}"));
    for level in &levels[..=top] {
        let (ok, out) = run(&["--simd", level]);
        assert!(ok, "{level}: {}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["simd"], *level);
        let device = v["results"][0]["device"].as_str().unwrap();
        assert!(device.ends_with(&format!(", {level}")), "{device}");
    }
    for level in &levels[top + 1..] {
        let (ok, out) = run(&["--simd", level]);
        assert!(!ok, "--simd {level} above the CPU's {widest} ran");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains("this CPU has at most"), "{e}");
    }
}
