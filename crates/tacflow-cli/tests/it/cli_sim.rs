//! `tacflow place` through the real binary.

use crate::run as tacflow;

#[test]
fn cli_place_json_list_and_errors() {
    let out = tacflow(&[
        "place",
        "--object",
        "large-rectangular",
        "--method",
        "ft",
        "--roll",
        "-10",
        "--pitch",
        "10",
        "--grasp-height",
        "2.5",
        "--seed",
        "3",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    for k in [
        "final_roll_error_deg",
        "final_pitch_error_deg",
        "toppled",
        "simulated_s",
    ] {
        assert!(v.get(k).is_some(), "missing {k}: {v}");
    }
    assert!(v["final_roll_error_deg"].as_f64().unwrap() < 2.0);

    let list = tacflow(&["place", "--list"]);
    assert!(list.status.success());
    let text = String::from_utf8_lossy(&list.stdout);
    for slug in [
        "small-rectangular",
        "wooden-cylinder",
        "beaker",
        "v-block",
        "joint",
        "round-bottom-flask",
        "bottle-with-liquid",
    ] {
        assert!(text.contains(slug), "{slug} not listed");
    }
    assert_eq!(text.lines().count(), 1 + 18);

    let bad = tacflow(&["place", "--object", "teapot"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown object"));
    let bad = tacflow(&["place", "--object", "beaker", "--roll", "nan"]);
    assert!(!bad.status.success());
}

#[test]
fn cli_place_plot_writes_a_png() {
    let dir_guard = tacflow_test_support::TempDir::new("tacflow-sim-plot", "run");
    let dir = dir_guard.join("out");
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("trial.png");
    let csv = dir.join("trace.csv");
    let out = tacflow(&[
        "place",
        "--object",
        "small-rectangular",
        "--method",
        "tactile",
        "--plot",
        png.to_str().unwrap(),
        "--trace",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let img = image::open(&png).expect("a PNG");
    assert_eq!((img.width(), img.height()), (900, 1000));
    // The trace: a header with units, one row per 200 Hz control step, the states in order.
    let text = std::fs::read_to_string(&csv).expect("a trace CSV");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    // Columns by name: the trace gains columns (the newest at the end or beside their kin).
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column {name}: {header:?}"))
    };
    assert_eq!(header[0], "t_s");
    for name in [
        "slipping",
        "state",
        "force_z_n",
        "tactile_refused",
        "tactile_flags",
    ] {
        col(name);
    }
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert!(rows.len() > 400, "{} rows", rows.len());
    assert!(rows.iter().all(|r| r.len() == header.len()));
    let t: Vec<f64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    assert!(t.windows(2).all(|w| (w[1] - w[0] - 0.005).abs() < 1e-3));
    let states: Vec<&str> = rows.iter().map(|r| r[col("state")]).collect();
    let first = |s: &str| states.iter().position(|x| *x == s).unwrap_or(usize::MAX);
    assert!(first("hold") < first("descend") && first("descend") < first("place"));
    // Where the block is pressed, F_z is near the 5 N target.
    let fz_last: f64 = rows.last().unwrap()[col("force_z_n")].parse().unwrap();
    assert!((fz_last - 5.0).abs() < 1.5, "F_z {fz_last}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `reproduce --methods`: one block per method in the table, a `method` and an `end` column in
/// the CSV, the reference frame named; unknown methods are refused.
#[test]
fn cli_reproduce_runs_the_ablations_and_names_them() {
    let dir_guard = tacflow_test_support::TempDir::new("tacflow-sim-repro", "run");
    let dir = dir_guard.join("out");
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("t1.csv");
    let out = tacflow(&[
        "reproduce",
        "--table",
        "1",
        "--trials",
        "1",
        "--methods",
        "none,ft",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("reference frame"), "{stderr}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("method: none") && text.contains("method: ft"),
        "{text}"
    );
    assert!(!text.contains("method: tactile"), "{text}");
    let table = std::fs::read_to_string(&csv).unwrap();
    let mut lines = table.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (m, e) = (col("method"), col("end"));
    let rows: Vec<Vec<String>> = lines
        .map(|l| {
            // The first column is a quoted label without commas.
            l.split(',').map(str::to_string).collect()
        })
        .collect();
    assert_eq!(rows.len(), 4 * 2);
    for r in &rows {
        assert!(["none", "ft"].contains(&r[m].as_str()), "{r:?}");
        assert!(
            ["\"time\"", "\"toppled\""].contains(&r[e].as_str()) || r[e].starts_with("\"fault"),
            "{r:?}"
        );
    }
    let bad = tacflow(&["reproduce", "--table", "1", "--methods", "tactile,magic"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown method"));
    let _ = std::fs::remove_dir_all(&dir);
}
