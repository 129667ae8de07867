//! `tacflow annotate` end to end: the real binary on real GelSight Mini frames.
//!
//! Frames of gsmini-press-slide: frame_0000 is the reference, 0001-0003 are still (no contact),
//! 0100-0104 are pressed and sliding (mean motion 3-5 px).

use std::path::{Path, PathBuf};
use std::process::Output;

use serde_json::Value;
use tacflow_annotate::{AnnotateStyle, Annotator};
use tacflow_test_support::TempDir;

const STILL: &[&str] = &["frame_0001", "frame_0002", "frame_0003"];
const MOVING: &[&str] = &[
    "frame_0100",
    "frame_0101",
    "frame_0102",
    "frame_0103",
    "frame_0104",
];

fn samples() -> PathBuf {
    tacflow_test_support::samples_dir().join("gsmini-press-slide")
}

fn frame(name: &str) -> PathBuf {
    samples().join(format!("{name}.png"))
}

macro_rules! args {
    ($($a:expr),* $(,)?) => {{
        let mut v: Vec<std::ffi::OsString> = Vec::new();
        $( extend_args(&mut v, $a); )*
        v
    }};
}

trait IntoArgs {
    fn push_to(self, v: &mut Vec<std::ffi::OsString>);
}
impl IntoArgs for &str {
    fn push_to(self, v: &mut Vec<std::ffi::OsString>) {
        v.push(self.into());
    }
}
impl IntoArgs for &Path {
    fn push_to(self, v: &mut Vec<std::ffi::OsString>) {
        v.push(self.into());
    }
}
impl IntoArgs for &PathBuf {
    fn push_to(self, v: &mut Vec<std::ffi::OsString>) {
        v.push(self.into());
    }
}
impl IntoArgs for &Vec<PathBuf> {
    fn push_to(self, v: &mut Vec<std::ffi::OsString>) {
        v.extend(self.iter().map(|p| p.into()));
    }
}
fn extend_args(v: &mut Vec<std::ffi::OsString>, a: impl IntoArgs) {
    a.push_to(v);
}

fn run(args: &[std::ffi::OsString]) -> Output {
    crate::run(args)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_ok(o: &Output) {
    assert!(o.status.success(), "tacflow failed: {}", stderr(o));
}

fn load(p: &Path) -> image::RgbImage {
    tacflow_io::load_rgb(p).unwrap_or_else(|e| panic!("{e}"))
}

fn json_lines(text: &str) -> Vec<Value> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad JSON line {l}: {e}")))
        .collect()
}

/// Drops the timing fields, which differ from run to run (for image files the capture time
/// is the read time).
fn without_timing(mut v: Value) -> Value {
    if let Some(o) = v.as_object_mut() {
        o.remove("elapsed_ms");
        o.remove("stage_ms");
        // Capture time and latency are wall-clock readings of one run.
        o.remove("timestamp_s");
        o.remove("latency_ms");
    }
    v
}

/// Height of the text band `annotate` adds under a frame of this size.
fn band_height(w: u32, h: u32) -> u32 {
    Annotator::new(AnnotateStyle::default())
        .unwrap()
        .frame_band_height((w, h))
}

/// The arrow scale the summary line reports (`arrows x1.51`).
fn reported_arrow_scale(err: &str) -> f32 {
    let at = err
        .find("arrows x")
        .unwrap_or_else(|| panic!("no arrow scale in {err}"));
    let rest = &err[at + "arrows x".len()..];
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap();
    rest[..end].parse().unwrap()
}

fn pixel_differs(a: &image::RgbImage, b: &image::RgbImage, x: u32, y: u32) -> bool {
    let (p, q) = (a.get_pixel(x, y).0, b.get_pixel(x, y).0);
    p.iter()
        .zip(q)
        .map(|(&u, v)| u.abs_diff(v) as u32)
        .sum::<u32>()
        > 40
}

#[test]
fn arrows_appear_where_markers_moved_and_dots_on_still_frames() {
    let out = TempDir::new("tacflow-annotate", "arrows");
    let frames: Vec<PathBuf> = STILL.iter().chain(MOVING).map(|n| frame(n)).collect();
    let o = run(&args![
        "annotate",
        "-r",
        &frame("frame_0000"),
        &frames,
        "--out",
        out.path()
    ]);
    assert_ok(&o);
    // stderr is a pipe here: no progress bar, only the summary line, naming the folder.
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("annotated 8 frames ("), "{err}");
    assert!(err.contains(" markers, "), "{err}");
    assert!(
        err.trim_end()
            .ends_with(&format!("PNGs in {}", out.path().display())),
        "{err}"
    );
    // Where each marker is, according to `tacflow features --markers` on the same input.
    let f = run(&args![
        "features",
        "-r",
        &frame("frame_0000"),
        &frames,
        "--markers"
    ]);
    assert_ok(&f);
    let features = json_lines(&String::from_utf8_lossy(&f.stdout));
    assert_eq!(features.len(), frames.len());

    // The default scale draws the longest matched displacement of the run one lattice spacing
    // (30.6 px on this gel) long.
    let scale = reported_arrow_scale(&err);
    let longest = features
        .iter()
        .flat_map(|f| f["markers"].as_array().unwrap())
        .filter(|m| m["state"] == "matched")
        .map(|m| {
            let d = &m["displacement_px"];
            d[0].as_f64().unwrap().hypot(d[1].as_f64().unwrap()) as f32
        })
        .fold(0.0f32, f32::max);
    assert!(
        (scale * longest - 30.6).abs() < 1.0,
        "scale {scale} x longest {longest} px is not one spacing"
    );
    for (path, feat) in frames.iter().zip(&features) {
        let name = path.file_name().unwrap();
        let input = load(path);
        let annotated = load(&out.path().join(name));
        let (w, h) = input.dimensions();
        assert_eq!(
            annotated.dimensions(),
            (w, h + band_height(w, h)),
            "{name:?}"
        );
        let stem = path.file_stem().unwrap().to_str().unwrap();
        if STILL.contains(&stem) {
            // No contact: no arrow, only a dot on each matched marker (the text is in the
            // band); every other pixel of the frame is the input's.
            let dots: Vec<[f32; 2]> = feat["markers"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|m| m["state"] == "matched")
                .map(|m| {
                    let p = &m["position_px"];
                    [p[0].as_f64().unwrap() as f32, p[1].as_f64().unwrap() as f32]
                })
                .collect();
            assert!(!dots.is_empty(), "{name:?}: no matched marker");
            // A dot's radius plus its outline and antialiasing, px.
            const DOT_REACH_PX: f32 = 5.0;
            let near_a_dot = |x: u32, y: u32| {
                dots.iter()
                    .any(|d| (x as f32 - d[0]).hypot(y as f32 - d[1]) <= DOT_REACH_PX)
            };
            let stray = annotated
                .enumerate_pixels()
                .filter(|(x, y, p)| *y < h && *p != input.get_pixel(*x, *y) && !near_a_dot(*x, *y))
                .count();
            assert_eq!(stray, 0, "{name:?}: {stray} px changed away from the dots");
            let undotted = dots
                .iter()
                .filter(|d| {
                    let (x, y) = (d[0].round() as u32, d[1].round() as u32);
                    x >= w || y >= h || annotated.get_pixel(x, y) == input.get_pixel(x, y)
                })
                .count();
            assert_eq!(
                undotted, 0,
                "{name:?}: {undotted} matched marker(s) without a dot"
            );
            continue;
        }
        // Moving: along every long arrow of a matched marker the picture differs from the input.
        let mut checked = 0;
        for m in feat["markers"].as_array().unwrap() {
            if m["state"] != "matched" {
                continue;
            }
            let r = [
                m["reference_px"][0].as_f64().unwrap() as f32,
                m["reference_px"][1].as_f64().unwrap() as f32,
            ];
            let d = [
                m["displacement_px"][0].as_f64().unwrap() as f32,
                m["displacement_px"][1].as_f64().unwrap() as f32,
            ];
            let tip = [r[0] + scale * d[0], r[1] - scale * d[1]];
            if (tip[0] - r[0]).hypot(tip[1] - r[1]) < 8.0 {
                continue;
            }
            for t in [0.25f32, 0.4, 0.55, 0.7] {
                let (x, y) = (r[0] + t * (tip[0] - r[0]), r[1] + t * (tip[1] - r[1]));
                let (x, y) = (x.round(), y.round());
                if x < 0.0 || y < 0.0 || x >= input.width() as f32 || y >= input.height() as f32 {
                    continue;
                }
                let (x, y) = (x as u32, y as u32);
                assert!(
                    pixel_differs(&annotated, &input, x, y),
                    "{name:?}: no arrow at ({x}, {y}) on the way from {r:?} to {tip:?}"
                );
                checked += 1;
            }
        }
        assert!(
            checked >= 40,
            "{name:?}: only {checked} arrow points checked"
        );
        // Arrows are drawn only near the markers: a good part of the picture is untouched.
        let same = annotated
            .enumerate_pixels()
            .filter(|(x, y, p)| *y < h && *p == input.get_pixel(*x, *y))
            .count();
        assert!(
            same > (input.width() * input.height() / 3) as usize,
            "{name:?}: {same} px untouched"
        );
    }
}

#[test]
fn features_file_equals_tacflow_features_in_json_lines_and_csv() {
    let out = TempDir::new("tacflow-annotate", "features");
    let files = TempDir::new("tacflow-annotate", "features-files");
    let frames: Vec<PathBuf> = [STILL[0], MOVING[0], MOVING[2], MOVING[4]]
        .iter()
        .map(|n| frame(n))
        .collect();
    let jsonl = files.path().join("f.jsonl");
    let csv = files.path().join("f.csv");
    let f = run(&args!["features", "-r", &frame("frame_0000"), &frames]);
    assert_ok(&f);
    let want: Vec<Value> = json_lines(&String::from_utf8_lossy(&f.stdout))
        .into_iter()
        .map(without_timing)
        .collect();
    assert_eq!(want.len(), frames.len());

    let o = run(&args![
        "annotate",
        "-r",
        &frame("frame_0000"),
        &frames,
        "--out",
        out.path(),
        "--features",
        &jsonl,
        "--quiet"
    ]);
    assert_ok(&o);
    assert_eq!(stderr(&o), "", "--quiet prints nothing on success");
    let got: Vec<Value> = json_lines(&std::fs::read_to_string(&jsonl).unwrap())
        .into_iter()
        .map(without_timing)
        .collect();
    assert_eq!(got, want);

    let out2 = TempDir::new("tacflow-annotate", "features-csv");
    let o = run(&args![
        "annotate",
        "-r",
        &frame("frame_0000"),
        &frames,
        "--out",
        out2.path(),
        "--features",
        &csv,
        "-q"
    ]);
    assert_ok(&o);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), want.len());
    let ptr = |col: &str| -> String {
        match col {
            "mean_displacement_dx_px" => "/mean_displacement_px/0".into(),
            "mean_displacement_dz_px" => "/mean_displacement_px/1".into(),
            "mean_displacement_dx_mm" => "/mean_displacement_mm/0".into(),
            "mean_displacement_dz_mm" => "/mean_displacement_mm/1".into(),
            "contact_centroid_x_px" => "/contact_centroid_px/0".into(),
            "contact_centroid_y_px" => "/contact_centroid_px/1".into(),
            "contact_major_px" => "/contact_axes_px/0".into(),
            "contact_minor_px" => "/contact_axes_px/1".into(),
            c => format!("/{c}"),
        }
    };
    let mut compared = 0;
    for (row, w) in rows.iter().zip(&want) {
        assert_eq!(row.len(), header.len());
        for (col, cell) in header.iter().zip(row) {
            // Without a scale the mm pair is null as a whole: its columns are empty (so are
            // the contact's centroid and axes without a contact mask).
            let p = match ptr(col) {
                p if p.starts_with("/mean_displacement_mm/")
                    && w["mean_displacement_mm"].is_null() =>
                {
                    "/mean_displacement_mm".to_string()
                }
                p if p.starts_with("/contact_centroid_px/")
                    && w["contact_centroid_px"].is_null() =>
                {
                    "/contact_centroid_px".to_string()
                }
                p if p.starts_with("/contact_axes_px/") && w["contact_axes_px"].is_null() => {
                    "/contact_axes_px".to_string()
                }
                p => p,
            };
            let Some(v) = w.pointer(&p) else {
                assert!(
                    col.ends_with("_ms") || *col == "timestamp_s",
                    "CSV column {col} is not a features field"
                );
                continue;
            };
            match v {
                Value::Null => assert_eq!(*cell, "", "{col}"),
                Value::String(s) => assert_eq!(cell, s, "{col}"),
                Value::Number(n) => {
                    // Both files print the same f64; serde_json's default parser may round the
                    // JSON side one ulp off, so allow a few ulps.
                    let (c, j) = (cell.parse::<f64>().unwrap(), n.as_f64().unwrap());
                    let ulps = 4.0 * f64::EPSILON * c.abs().max(j.abs());
                    assert!((c - j).abs() <= ulps, "{col}: CSV {c} vs JSON {j}");
                }
                Value::Array(a) => {
                    let names: Vec<&str> = a.iter().map(|x| x.as_str().unwrap()).collect();
                    assert_eq!(*cell, names.join(" "), "{col}");
                }
                Value::Bool(b) => assert_eq!(*cell, b.to_string(), "{col}"),
                other => panic!("{col}: unexpected {other}"),
            }
            compared += 1;
        }
    }
    assert!(compared >= 4 * 12, "only {compared} cells compared");
}

#[test]
fn without_reference_the_first_frame_is_the_reference_and_frame_zero() {
    let out = TempDir::new("tacflow-annotate", "noref");
    let files = TempDir::new("tacflow-annotate", "noref-files");
    let jsonl = files.path().join("f.jsonl");
    let frames: Vec<PathBuf> = ["frame_0000", MOVING[1], MOVING[3]]
        .iter()
        .map(|n| frame(n))
        .collect();
    let o = run(&args![
        "annotate",
        &frames,
        "--out",
        out.path(),
        "--features",
        &jsonl,
        "-q"
    ]);
    assert_ok(&o);
    let f = run(&args!["features", "-r", &frames[0], &frames]);
    assert_ok(&f);
    let want: Vec<Value> = json_lines(&String::from_utf8_lossy(&f.stdout))
        .into_iter()
        .map(without_timing)
        .collect();
    let got: Vec<Value> = json_lines(&std::fs::read_to_string(&jsonl).unwrap())
        .into_iter()
        .map(without_timing)
        .collect();
    assert_eq!(got, want);
    // The reference matched against itself: no motion, annotated as frame 0.
    let d0 = &got[0]["mean_displacement_px"];
    assert!(d0[0].as_f64().unwrap().abs() < 1e-3 && d0[1].as_f64().unwrap().abs() < 1e-3);
    assert_eq!(got[0]["index"], 0);
    assert!(out.path().join("frame_0000.png").is_file());
}

#[test]
fn gif_decodes_with_one_frame_per_input_and_loops() {
    use image::AnimationDecoder;
    let out = TempDir::new("tacflow-annotate", "gif");
    let files = TempDir::new("tacflow-annotate", "gif-files");
    let gif = files.path().join("seq.gif");
    let frames: Vec<PathBuf> = STILL.iter().chain(MOVING).map(|n| frame(n)).collect();
    let o = run(&args![
        "annotate",
        "-r",
        &frame("frame_0000"),
        &frames,
        "--out",
        out.path(),
        "--gif",
        &gif,
        "-q"
    ]);
    assert_ok(&o);
    let bytes = std::fs::read(&gif).unwrap();
    // NETSCAPE2.0 application extension with a loop count of 0: repeat forever.
    let pos = bytes
        .windows(11)
        .position(|w| w == b"NETSCAPE2.0")
        .expect("no loop extension");
    assert_eq!(&bytes[pos + 11..pos + 15], &[3, 1, 0, 0]);
    let decoder = image::codecs::gif::GifDecoder::new(std::io::Cursor::new(bytes)).unwrap();
    let decoded = decoder.into_frames().collect_frames().unwrap();
    assert_eq!(decoded.len(), frames.len());
    let size = (320, 240 + band_height(320, 240));
    for (f, path) in decoded.iter().zip(&frames) {
        assert_eq!(f.buffer().dimensions(), size);
        assert_eq!(f.delay().numer_denom_ms(), (40, 1), "25 fps");
        // Every frame, composed from the shared palette and the changed pixels, is the
        // annotated PNG up to the palette's and the still-pixel tolerance's error.
        let png = load(&out.path().join(path.file_name().unwrap()));
        let (mut sum, mut worst) = (0u64, 0u32);
        for (p, q) in f.buffer().pixels().zip(png.pixels()) {
            let d: u32 = (0..3).map(|c| p.0[c].abs_diff(q.0[c]) as u32).sum();
            sum += d as u64;
            worst = worst.max(d);
        }
        let mean = sum as f64 / (3 * size.0 * size.1) as f64;
        assert!(mean < 6.0, "{path:?}: mean error {mean:.2} levels");
        assert!(worst < 3 * 64, "{path:?}: worst pixel error {worst}");
    }
    // Nothing but the GIF in its folder: the temporary file was renamed.
    assert_eq!(std::fs::read_dir(files.path()).unwrap().count(), 1);
}

#[test]
fn a_non_empty_output_folder_needs_force() {
    let out = TempDir::new("tacflow-annotate", "nonempty");
    let keep = out.path().join("notes.txt");
    std::fs::write(&keep, "mine").unwrap();
    let frames = vec![frame(MOVING[0])];
    let o = run(&args![
        "annotate",
        "-r",
        &frame("frame_0000"),
        &frames,
        "--out",
        out.path()
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("not empty"), "{}", stderr(&o));
    assert!(!out.path().join("frame_0100.png").exists());
    let o = run(&args![
        "annotate",
        "-r",
        &frame("frame_0000"),
        &frames,
        "--out",
        out.path(),
        "--force"
    ]);
    assert_ok(&o);
    assert!(out.path().join("frame_0100.png").is_file());
    assert_eq!(std::fs::read_to_string(&keep).unwrap(), "mine");
    // The summary names the output folder.
    assert!(stderr(&o).contains("annotated 1 frame "), "{}", stderr(&o));
}

#[test]
fn inputs_are_never_overwritten() {
    let dir = TempDir::new("tacflow-annotate", "inputs");
    for n in ["frame_0000", "frame_0100", "frame_0101"] {
        std::fs::copy(frame(n), dir.path().join(format!("{n}.png"))).unwrap();
    }
    let before: Vec<Vec<u8>> = ["frame_0000", "frame_0100", "frame_0101"]
        .iter()
        .map(|n| std::fs::read(dir.path().join(format!("{n}.png"))).unwrap())
        .collect();
    let reference = dir.path().join("frame_0000.png");
    let frames = vec![
        dir.path().join("frame_0100.png"),
        dir.path().join("frame_0101.png"),
    ];
    // Output folder = the input folder, even with --force.
    let o = run(&args![
        "annotate",
        "-r",
        &reference,
        &frames,
        "--out",
        dir.path(),
        "--force"
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("refusing to overwrite"),
        "{}",
        stderr(&o)
    );
    // The GIF or the features file named as an input.
    let out = TempDir::new("tacflow-annotate", "inputs-out");
    let o = run(&args![
        "annotate",
        "-r",
        &reference,
        &frames,
        "--out",
        out.path(),
        "--gif",
        &frames[0]
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("refusing to overwrite"),
        "{}",
        stderr(&o)
    );
    let o = run(&args![
        "annotate",
        "-r",
        &reference,
        &frames,
        "--out",
        out.path(),
        "--features",
        &dir.path().join("frame_0000.png")
    ]);
    assert!(!o.status.success(), "a .png features file was accepted");
    let after: Vec<Vec<u8>> = ["frame_0000", "frame_0100", "frame_0101"]
        .iter()
        .map(|n| std::fs::read(dir.path().join(format!("{n}.png"))).unwrap())
        .collect();
    assert!(before == after, "an input file changed");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        3,
        "files were added to the input folder"
    );
}

/// Frames 0100, 0101, a corrupt 0102 and 0103 in a folder.
fn folder_with_corrupt_frame() -> (TempDir, PathBuf) {
    let dir = TempDir::new("tacflow-annotate", "corrupt-in");
    for n in ["frame_0100", "frame_0101", "frame_0103"] {
        std::fs::copy(frame(n), dir.path().join(format!("{n}.png"))).unwrap();
    }
    let bad = dir.path().join("frame_0102.png");
    let mut bytes = std::fs::read(frame("frame_0102")).unwrap();
    bytes.truncate(200);
    std::fs::write(&bad, bytes).unwrap();
    (dir, bad)
}

#[test]
fn a_corrupt_frame_stops_the_run_by_name_and_what_was_written_stays_valid() {
    let (input, bad) = folder_with_corrupt_frame();
    let out = TempDir::new("tacflow-annotate", "corrupt-out");
    let files = TempDir::new("tacflow-annotate", "corrupt-files");
    let gif = files.path().join("a.gif");
    let jsonl = files.path().join("a.jsonl");
    let o = run(&args![
        "annotate",
        "-r",
        &frame("frame_0000"),
        input.path(),
        "--out",
        out.path(),
        "--gif",
        &gif,
        "--features",
        &jsonl
    ]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains(&bad.display().to_string()),
        "the bad frame is not named: {err}"
    );
    let mut written: Vec<String> = std::fs::read_dir(out.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    written.sort();
    assert_eq!(
        written,
        ["frame_0100.png", "frame_0101.png"],
        "no temporary files either"
    );
    for w in &written {
        assert_eq!(
            load(&out.path().join(w)).dimensions(),
            (320, 240 + band_height(320, 240))
        );
    }
    use image::AnimationDecoder;
    let g = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(
        std::fs::File::open(&gif).unwrap(),
    ))
    .unwrap();
    assert_eq!(g.into_frames().collect_frames().unwrap().len(), 2);
    assert_eq!(
        json_lines(&std::fs::read_to_string(&jsonl).unwrap()).len(),
        2
    );
}

#[test]
fn keep_going_skips_a_corrupt_frame_and_lists_it() {
    let (input, bad) = folder_with_corrupt_frame();
    let out = TempDir::new("tacflow-annotate", "keep-out");
    let pattern = input.path().join("frame_*.png");
    let o = run(&args![
        "annotate",
        "-r",
        &frame("frame_0000"),
        &pattern,
        "--out",
        out.path(),
        "--keep-going"
    ]);
    assert_ok(&o);
    let err = stderr(&o);
    let listed = err
        .split("skipped 1 unreadable frame")
        .nth(1)
        .unwrap_or_else(|| panic!("no list: {err}"));
    assert!(listed.contains(&bad.display().to_string()), "{err}");
    let mut written: Vec<String> = std::fs::read_dir(out.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    written.sort();
    assert_eq!(
        written,
        ["frame_0100.png", "frame_0101.png", "frame_0103.png"]
    );
    assert!(err.contains("annotated 3 frames"), "{err}");
}

#[test]
fn two_sensors_side_by_side_with_diff() {
    let out = TempDir::new("tacflow-annotate", "pair");
    let files = TempDir::new("tacflow-annotate", "pair-files");
    let jsonl = files.path().join("p.jsonl");
    let csv = files.path().join("p.csv");
    let left: Vec<PathBuf> = ["frame_0000", MOVING[0], MOVING[2]]
        .iter()
        .map(|n| frame(n))
        .collect();
    // The right sensor sees a different moment of the same press: a Diff that is not zero.
    let right: Vec<PathBuf> = ["frame_0000", STILL[0], MOVING[4]]
        .iter()
        .map(|n| frame(n))
        .collect();
    let run_pair = |features: &PathBuf, out: &Path| {
        run(&args![
            "annotate",
            "--left",
            &left,
            "--right",
            &right,
            "--mirror-right",
            "--out",
            out,
            "--features",
            features,
            "-q"
        ])
    };
    let o = run_pair(&jsonl, out.path());
    assert_ok(&o);
    let lines = json_lines(&std::fs::read_to_string(&jsonl).unwrap());
    assert_eq!(lines.len(), 3);
    let fl = run(&args!["features", "-r", &left[0], &left]);
    let fr = run(&args!["features", "-r", &right[0], &right]);
    let (wl, wr) = (
        json_lines(&String::from_utf8_lossy(&fl.stdout)),
        json_lines(&String::from_utf8_lossy(&fr.stdout)),
    );
    for (k, line) in lines.iter().enumerate() {
        assert_eq!(
            without_timing(line["left"].clone()),
            without_timing(wl[k].clone())
        );
        assert_eq!(
            without_timing(line["right"].clone()),
            without_timing(wr[k].clone())
        );
        let dz = |v: &Value| v["mean_displacement_px"][1].as_f64().unwrap();
        let diff = line["pair"]["diff_px"].as_f64().unwrap();
        assert!((diff - (dz(&wl[k]) - dz(&wr[k]))).abs() < 1e-5, "{diff}");
        // Mirrored: the right sensor's curl changes sign in the left sensor's frame.
        let (cr, c2) = (wr[k]["curl"].as_f64(), line["pair"]["curl_second"].as_f64());
        if let (Some(cr), Some(c2)) = (cr, c2) {
            assert!((c2 + cr).abs() < 1e-6);
        }
        assert_eq!(line["mirror_right"], true);
    }
    assert!(lines[2]["pair"]["diff_px"].as_f64().unwrap().abs() > 0.1);
    let png = load(&out.path().join("frame_0102.png"));
    assert_eq!(png.width(), 640);
    assert!(
        png.height() > 240 + band_height(320, 240),
        "{}",
        png.height()
    );
    // The right half is the right sensor's frame (0104), not the left's.
    let r = load(&frame(MOVING[4]));
    let same_right = (0..240)
        .flat_map(|y| (0..320).map(move |x| (x, y)))
        .filter(|&(x, y)| png.get_pixel(320 + x, y) == r.get_pixel(x, y))
        .count();
    assert!(same_right > 320 * 240 / 3, "{same_right}");

    let out2 = TempDir::new("tacflow-annotate", "pair-csv");
    assert_ok(&run_pair(&csv, out2.path()));
    let text = std::fs::read_to_string(&csv).unwrap();
    let header = text.lines().next().unwrap();
    for col in [
        "left_curl",
        "right_curl",
        "pair_diff_px",
        "pair_curl",
        "mirror_right",
    ] {
        assert!(
            header.split(',').any(|c| c == col),
            "{col} missing from {header}"
        );
    }
    assert_eq!(text.lines().count(), 4);
}

#[test]
fn bad_arguments_are_clear_errors() {
    let out = TempDir::new("tacflow-annotate", "badargs");
    let frames = vec![frame(MOVING[0])];
    for (extra, needle) in [
        (vec!["--arrow-scale", "0"], "arrow-scale"),
        (vec!["--gif", "x.gif", "--fps", "0"], "fps"),
        (vec!["--features", "x.txt"], "extension"),
    ] {
        let mut a = args![
            "annotate",
            "-r",
            &frame("frame_0000"),
            &frames,
            "--out",
            out.path()
        ];
        a.extend(extra.iter().map(std::ffi::OsString::from));
        let o = run(&a);
        assert!(!o.status.success(), "{extra:?} accepted");
        assert!(stderr(&o).contains(needle), "{extra:?}: {}", stderr(&o));
    }
    // Left and right with different frame counts.
    let o = run(&args![
        "annotate",
        "--left",
        &vec![frame(MOVING[0]), frame(MOVING[1])],
        "--right",
        &frames,
        "--out",
        out.path()
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--right has 1"), "{}", stderr(&o));
}

#[test]
fn jpeg_inputs_give_pngs_named_after_the_input_with_the_file_name_in_the_band() {
    let dir = tacflow_test_support::samples_dir().join("gelslim-ball-press");
    let out = TempDir::new("tacflow-annotate", "jpeg");
    let frames = vec![dir.join("sample_10.jpg"), dir.join("sample_20.jpg")];
    let o = run(&args![
        "annotate",
        "-r",
        &dir.join("ref.jpg"),
        &frames,
        "--out",
        out.path(),
        "-q"
    ]);
    assert_ok(&o);
    let mut names: Vec<String> = std::fs::read_dir(out.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["sample_10.png", "sample_20.png"]);
    let input = load(&frames[0]);
    let png = load(&out.path().join("sample_10.png"));
    let (w, h) = input.dimensions();
    assert_eq!(png.dimensions(), (w, h + band_height(w, h)));
}

#[test]
fn a_scale_adds_mm_fields_and_an_explicit_arrow_scale_is_reported() {
    let files = TempDir::new("tacflow-annotate", "mm-files");
    let out = TempDir::new("tacflow-annotate", "mm");
    let jsonl = files.path().join("f.jsonl");
    let left: Vec<PathBuf> = ["frame_0000", MOVING[2]].iter().map(|n| frame(n)).collect();
    let right: Vec<PathBuf> = ["frame_0000", STILL[0]].iter().map(|n| frame(n)).collect();
    let o = run(&args![
        "annotate",
        "--left",
        &left,
        "--right",
        &right,
        "--sensor",
        "gelsight-mini",
        "--arrow-scale",
        "3",
        "--out",
        out.path(),
        "--features",
        &jsonl
    ]);
    assert_ok(&o);
    assert!(
        stderr(&o).contains("arrows x3.00 (--arrow-scale)"),
        "{}",
        stderr(&o)
    );
    let lines = json_lines(&std::fs::read_to_string(&jsonl).unwrap());
    let mm_per_px = 18.6 / 320.0;
    let line = &lines[1];
    for side in ["left", "right"] {
        let v = &line[side];
        assert!((v["mm_per_px"].as_f64().unwrap() - mm_per_px).abs() < 1e-9);
        for i in 0..2 {
            let px = v["mean_displacement_px"][i].as_f64().unwrap();
            let mm = v["mean_displacement_mm"][i].as_f64().unwrap();
            assert!(
                (mm - px * mm_per_px).abs() < 1e-5,
                "{side}: {mm} mm vs {px} px"
            );
        }
    }
    let diff_px = line["pair"]["diff_px"].as_f64().unwrap();
    let diff_mm = line["pair"]["diff_mm"].as_f64().unwrap();
    assert!(diff_px.abs() > 0.5, "{diff_px}");
    assert!((diff_mm - diff_px * mm_per_px).abs() < 1e-5, "{diff_mm}");
    // Bad scales are refused before anything is written.
    let out2 = TempDir::new("tacflow-annotate", "mm-bad");
    for bad in [
        vec!["--mm-per-px", "0"],
        vec!["--mm-per-px=-1"],
        vec!["--mm-per-px", "0.05", "--sensor", "gelsight-mini"],
    ] {
        let mut a = args!["annotate", &left, "--out", out2.path()];
        a.extend(bad.iter().map(std::ffi::OsString::from));
        let o = run(&a);
        assert!(!o.status.success(), "{bad:?} accepted");
        assert!(stderr(&o).contains("mm-per-px"), "{bad:?}: {}", stderr(&o));
    }
}
