//! The ordered parallel runner gives the rows of one job, in the same order, whichever way it
//! uses its jobs; losses are noted in stream order; the rows carry the source's fields.

use std::path::{Path, PathBuf};

use tacflow::SyntheticGel;
use tacflow_run::{run, Event, ReferenceSpec, RowFormat, RowOptions, RunConfig, SourceSpec};

/// A folder of `n` frames of the synthetic gel, shifted by 0.2 px more each frame, and one
/// file that is not an image at the place of frame `bad` (when given).
fn frames(name: &str, n: usize, bad: Option<usize>) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tacflow-run-it-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let gel = SyntheticGel::default();
    for k in 0..n {
        let path = dir.join(format!("f_{k:03}.png"));
        if Some(k) == bad {
            std::fs::write(&path, b"not a PNG").unwrap();
        } else {
            let d = 0.2 * k as f64;
            gel.render(k as u64, |_, _| (d, -d / 2.0))
                .save(&path)
                .unwrap();
        }
    }
    dir
}

/// The events of a run, each row with its timing fields removed (they differ from run to run).
fn events(config: &RunConfig) -> tacflow_run::Result<Vec<Event>> {
    let mut out = Vec::new();
    run(config, &mut |e| {
        out.push(match e {
            Event::Row(r) if r.starts_with('{') => {
                let mut v: serde_json::Value = serde_json::from_str(&r).unwrap();
                for key in ["elapsed_ms", "stage_ms", "latency_ms", "timestamp_s"] {
                    v.as_object_mut().unwrap().remove(key);
                }
                Event::Row(v.to_string())
            }
            other => other,
        });
        Ok(())
    })?;
    Ok(out)
}

fn config(paths: &[&Path], jobs: usize, track: bool) -> RunConfig {
    let mut c = RunConfig::new(SourceSpec::paths(paths.iter().map(|p| p.to_path_buf())));
    c.jobs = jobs;
    c.tracker.track_sequence = track;
    c
}

#[test]
fn every_way_of_using_jobs_gives_the_rows_of_one_job_in_order() {
    let a = frames("order-a", 12, None);
    let b = frames("order-b", 7, None);
    for track in [true, false] {
        // One sequence: untracked frames shared by the jobs, or one tracker with decoders.
        let one = events(&config(&[&a], 1, track)).unwrap();
        assert_eq!(one.len(), 12);
        for jobs in [2, 3, 5] {
            assert_eq!(
                events(&config(&[&a], jobs, track)).unwrap(),
                one,
                "jobs {jobs}"
            );
        }
        // Several sequences, a job each.
        let mut c = config(&[&a, &b], 1, track);
        c.per_source = true;
        let one = events(&c).unwrap();
        assert_eq!(one.len(), 19);
        for jobs in [2, 4] {
            c.jobs = jobs;
            assert_eq!(events(&c).unwrap(), one, "per source, jobs {jobs}");
        }
    }
    for d in [a, b] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn rows_carry_the_source_fields_and_the_reference_frames_are_frames_too() {
    let a = frames("fields", 6, None);
    let mut c = config(&[&a], 2, false);
    c.reference = ReferenceSpec::FirstFrames(3);
    let rows: Vec<serde_json::Value> = events(&c)
        .unwrap()
        .into_iter()
        .filter_map(|e| match e {
            Event::Row(r) => Some(serde_json::from_str(&r).unwrap()),
            _ => None,
        })
        .collect();
    assert_eq!(rows.len(), 6);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r["sequence"], k as u64);
        assert_eq!(r["index"], k as u64);
        assert_eq!(r["dropped_before"], 0);
        assert!(r["frame"]
            .as_str()
            .unwrap()
            .ends_with(&format!("f_{k:03}.png")));
    }
    // The reference is the mean of frames 0-2 (0.2 px apart): frame 1 sits at its centre.
    let dx = |k: usize| rows[k]["mean_displacement_px"][0].as_f64().unwrap();
    assert!(dx(1).abs() < 0.05, "{}", dx(1));
    assert!((dx(5) - 0.8).abs() < 0.1, "{}", dx(5));
    std::fs::remove_dir_all(a).unwrap();
}

#[test]
fn a_file_named_as_a_frame_that_is_no_image_stops_the_run_after_the_rows_before_it() {
    // Image files are named one by one: an unreadable one is an error, never a skipped frame.
    let a = frames("bad", 8, Some(5));
    for jobs in [1, 2] {
        let mut rows = 0;
        let r = run(&config(&[&a], jobs, false), &mut |e| {
            rows += usize::from(matches!(e, Event::Row(_)));
            Ok(())
        });
        assert!(r.is_err(), "jobs {jobs}");
        assert_eq!(
            rows, 5,
            "jobs {jobs}: the rows before the bad file, in order"
        );
    }
    std::fs::remove_dir_all(a).unwrap();
}

#[test]
fn csv_rows_start_with_their_header_and_have_its_width() {
    let a = frames("csv", 3, None);
    let mut c = config(&[&a], 1, true);
    c.rows = RowOptions {
        format: RowFormat::Csv,
        markers: false,
    };
    let rows: Vec<String> = events(&c)
        .unwrap()
        .into_iter()
        .filter_map(|e| match e {
            Event::Row(r) => Some(r),
            _ => None,
        })
        .collect();
    assert_eq!(rows[0], tacflow_run::CSV_COLUMNS.join(","));
    assert_eq!(rows.len(), 4);
    for r in &rows[1..] {
        assert_eq!(r.split(',').count(), tacflow_run::CSV_COLUMNS.len(), "{r}");
    }
    std::fs::remove_dir_all(a).unwrap();
}

#[test]
fn nothing_to_read_is_an_error_before_anything_is_opened() {
    let c = RunConfig::new(SourceSpec::default());
    assert!(matches!(
        run(&c, &mut |_| Ok(())),
        Err(tacflow_run::RunError::Spec(_))
    ));
}
