//! What a newcomer trips over, through the real binary: a missing path's cause said once, a text
//! file refused by name instead of rendered as video, a folder without images named, and the
//! help's first line naming every subcommand.

use std::process::Output;

use crate::run as tacflow;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn scratch(name: &str) -> tacflow_test_support::TempDir {
    tacflow_test_support::TempDir::new("tacflow-newcomer", name)
}

/// Fails, with one `tacflow: error:` line and no panic; returns that line.
fn one_error_line(o: &Output, what: &str) -> String {
    let e = stderr(o);
    assert!(!o.status.success(), "{what} succeeded: {e}");
    assert!(!e.contains("panicked"), "{what} panicked: {e}");
    let lines: Vec<&str> = e
        .lines()
        .filter(|l| l.starts_with("tacflow: error:"))
        .collect();
    assert_eq!(lines.len(), 1, "{what}: {e}");
    lines[0].to_string()
}

#[test]
fn a_missing_path_names_it_and_says_its_cause_once() {
    let d = scratch("missing");
    let missing = d.join("no-such-clip.avi");
    for sub in ["features", "record"] {
        let mut args = vec![sub.to_string(), missing.display().to_string()];
        if sub == "record" {
            args.extend(["--out".into(), d.join("out.avi").display().to_string()]);
        }
        let line = one_error_line(&tacflow(&args), sub);
        assert!(line.contains(&*missing.to_string_lossy()), "{sub}: {line}");
        let cause = line.to_lowercase().matches("no such file").count();
        assert_eq!(cause, 1, "{sub}: the cause once: {line}");
    }
}

#[test]
fn a_text_file_is_refused_as_a_source_by_name() {
    let d = scratch("text");
    let text = d.join("readme.txt");
    std::fs::write(&text, "# notes\nnot a video\n").unwrap();
    let line = one_error_line(&tacflow(&["features".as_ref(), text.as_os_str()]), "text");
    assert!(
        line.contains(&*text.to_string_lossy()) && line.contains("is not an image or a video"),
        "{line}"
    );
}

#[test]
fn a_folder_without_images_is_named() {
    let d = scratch("empty");
    let line = one_error_line(&tacflow(&["features".as_ref(), d.as_os_str()]), "empty");
    assert!(
        line.contains("no PNG or JPEG file") && line.contains(&*d.to_string_lossy()),
        "{line}"
    );
}

#[test]
fn the_help_names_every_subcommand_in_its_first_line() {
    let o = tacflow(&["--help"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let help = String::from_utf8_lossy(&o.stdout);
    let first = help.lines().next().unwrap_or_default();
    let commands: Vec<&str> = help
        .split("Commands:")
        .nth(1)
        .expect("a Commands: section")
        .lines()
        .skip(1) // the rest of the "Commands:" line
        .map_while(|l| l.strip_prefix("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .collect();
    assert!(commands.len() >= 8, "{commands:?}");
    for c in commands {
        assert!(first.contains(c), "the first line omits {c}: {first}");
    }
}

/// Image files carry no capture time: `record` stamps frame k at k / FPS (25 frames/s without
/// `--fps`), so that a replay at the recorded rate (`--realtime`) takes as long as the
/// sequence; a video keeps its own rate, and `--fps` beside one is refused.
#[test]
fn record_stamps_image_files_at_their_frame_rate() {
    let d = scratch("record-fps");
    let frames = d.join("frames");
    std::fs::create_dir(&frames).unwrap();
    for i in 0..5 {
        std::fs::write(
            frames.join(format!("f{i}.jpg")),
            tacflow_test_support::gsmini_jpeg(i * 40),
        )
        .unwrap();
    }
    for (fps, want_dt) in [(None, 0.04), (Some("10"), 0.1)] {
        let out = d.join(format!("rec-{}", fps.unwrap_or("default")));
        let mut args = vec![
            "record".to_string(),
            frames.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        if let Some(f) = fps {
            args.extend(["--fps".into(), f.into()]);
        }
        let o = tacflow(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let side = std::fs::read_to_string(out.join("cam0.timestamps.csv")).unwrap();
        let stamps: Vec<f64> = side
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
            .collect();
        assert_eq!(stamps.len(), 5, "{side}");
        for (k, t) in stamps.iter().enumerate() {
            assert!((t - k as f64 * want_dt).abs() < 1e-9, "{fps:?}: {side}");
        }
        let avi = tacflow_io::avi::AviReader::open(&out.join("cam0.avi")).unwrap();
        assert!(
            (avi.fps - 1.0 / want_dt).abs() < 1e-6,
            "{fps:?}: {}",
            avi.fps
        );
    }
    // A video has its own rate.
    let o = tacflow(&[
        "record".to_string(),
        d.join("rec-default/cam0.avi").display().to_string(),
        "--out".into(),
        d.join("again").display().to_string(),
        "--fps".into(),
        "30".into(),
    ]);
    let line = one_error_line(&o, "--fps beside a video");
    assert!(line.contains("--fps"), "{line}");
    assert!(
        !d.join("again").exists(),
        "a refused record left its folder"
    );
}

/// The typical-magnitudes table of docs/output-fields.md is what its command prints today
/// (`tacflow features` on the GelSight Mini sample, through `scripts/magnitudes.py`), so it
/// cannot drift from the tracker. Needs `python3` and the samples; fails without them.
#[test]
fn the_magnitudes_table_is_the_output_of_its_command() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let frames = tacflow_test_support::samples_dir().join("gsmini-press-slide");
    let mut paths: Vec<_> = std::fs::read_dir(&frames)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("frame_0") && n.ends_with(".png"))
        })
        .collect();
    paths.sort();
    let features = crate::tacflow()
        .arg("features")
        .args(&paths)
        .output()
        .unwrap();
    assert!(features.status.success(), "{}", stderr(&features));
    let mut script = std::process::Command::new("python3")
        .arg(root.join("scripts/magnitudes.py"))
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("python3 runs scripts/magnitudes.py");
    std::io::Write::write_all(&mut script.stdin.take().unwrap(), &features.stdout).unwrap();
    let table = script.wait_with_output().unwrap();
    assert!(table.status.success(), "{}", stderr(&table));
    let table = String::from_utf8(table.stdout).unwrap();
    let page = std::fs::read_to_string(root.join("docs/output-fields.md")).unwrap();
    assert!(
        page.contains(&table),
        "docs/output-fields.md's magnitudes table is not today's output:\n{table}"
    );
}

/// `annotate` with a reference of another size than its frames: the cause comes first, then
/// what is left, and the `--out` folder it created is not left behind empty.
#[test]
fn annotate_with_a_reference_of_another_size_says_why_first_and_leaves_no_folder() {
    let d = scratch("annotate-size");
    let small = d.join("small-ref.png");
    image::imageops::crop_imm(
        &image::open(tacflow_test_support::gsmini(0))
            .unwrap()
            .to_rgb8(),
        0,
        0,
        300,
        200,
    )
    .to_image()
    .save(&small)
    .unwrap();
    let out = d.join("annotated");
    let o = tacflow(&[
        "annotate".as_ref(),
        "--reference".as_ref(),
        small.as_os_str(),
        tacflow_test_support::gsmini(1).as_os_str(),
        tacflow_test_support::gsmini(2).as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    let e = stderr(&o);
    assert!(!o.status.success(), "{e}");
    let lines: Vec<&str> = e.lines().collect();
    let cause = lines
        .iter()
        .position(|l| l.starts_with("tacflow: error:"))
        .unwrap_or_else(|| panic!("no error line: {e}"));
    assert!(lines[cause].contains("300x200"), "{e}");
    assert_eq!(
        lines
            .iter()
            .filter(|l| l.starts_with("tacflow: error:"))
            .count(),
        1,
        "{e}"
    );
    let summary = lines
        .iter()
        .position(|l| l.contains("stopped"))
        .unwrap_or_else(|| panic!("no summary: {e}"));
    assert!(cause < summary, "the summary comes before the cause: {e}");
    assert!(!out.exists(), "an empty {} was left", out.display());
}
