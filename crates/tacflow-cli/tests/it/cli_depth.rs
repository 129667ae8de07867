//! `tacflow calibrate-depth` and `tacflow depth` through the real binary: rendered ball presses
//! (tacflow's `ShadedGel`) written as PNG, calibrated, then a held-out press measured; outputs
//! never overwritten without `--force`; bad input refused with a clear message.

use std::path::{Path, PathBuf};

use tacflow::{Indenter, ShadedGel};
use tacflow_test_support::{assert_success, TempDir};

use crate::run;

fn ball(c: [f64; 2]) -> Indenter {
    Indenter::Sphere {
        center_px: c,
        radius_mm: 2.0,
        depth_mm: 0.5,
    }
}

/// ref.png, press_0..3.png (calibration), held.png (a held-out press), none.png (no ball).
fn write_frames(dir: &Path) -> (PathBuf, Vec<PathBuf>) {
    let g = ShadedGel::default();
    let save = |name: &str, img: image::RgbImage| {
        let p = dir.join(name);
        img.save(&p).unwrap();
        p
    };
    let reference = save("ref.png", g.render(&Indenter::None, 0));
    let mut presses: Vec<PathBuf> = [[80.0, 70.0], [240.0, 70.0], [80.0, 170.0], [240.0, 170.0]]
        .iter()
        .enumerate()
        .map(|(k, &c)| save(&format!("press_{k}.png"), g.render(&ball(c), 1 + k as u64)))
        .collect();
    presses.push(save("none.png", g.render(&Indenter::None, 9)));
    save("held.png", g.render(&ball([160.0, 120.0]), 10));
    (reference, presses)
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn read_npy_f32(p: &Path) -> (Vec<usize>, Vec<f32>) {
    let b = std::fs::read(p).unwrap();
    assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
    let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
    let header = std::str::from_utf8(&b[10..10 + hlen]).unwrap();
    assert!(header.contains("'descr': '<f4'"), "{header}");
    let shape: Vec<usize> = header
        .split("'shape': (")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap()
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let v = b[10 + hlen..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    (shape, v)
}

#[test]
fn calibrate_then_measure_a_held_out_press() {
    let dir = TempDir::new("tacflow-depth", "calibrate");
    let (reference, presses) = write_frames(dir.path());
    let cal = dir.path().join("gel.tfdepth");
    let mut args: Vec<String> = vec![
        "calibrate-depth".into(),
        "--ball-diameter-mm".into(),
        "4".into(),
        "--mm-per-px".into(),
        (18.6f64 / 320.0).to_string(),
        "--out".into(),
        cal.display().to_string(),
        reference.display().to_string(),
    ];
    args.extend(presses.iter().map(|p| p.display().to_string()));
    let o = run(&args);
    assert_success(&o);
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 5);
    assert!(lines[..4].iter().all(|l| l["fitted"] == true), "{lines:?}");
    assert_eq!(lines[4]["fitted"], false);
    assert!(
        lines[4]["refused"].as_str().unwrap().contains("no ball"),
        "{lines:?}"
    );
    assert!(
        stderr(&o).contains("4 of 5 presses fitted"),
        "{}",
        stderr(&o)
    );

    // Never overwritten without --force.
    let again = run(&args);
    assert!(!again.status.success());
    assert!(stderr(&again).contains("--force"), "{}", stderr(&again));

    let out = dir.path().join("depth");
    let held = dir.path().join("held.png");
    let depth_args = |extra: &[&str]| {
        let mut v: Vec<String> = vec![
            "depth".into(),
            "--calibration".into(),
            cal.display().to_string(),
            "--out".into(),
            out.display().to_string(),
            "--normals".into(),
        ];
        v.extend(extra.iter().map(|s| s.to_string()));
        v.push(held.display().to_string());
        v
    };
    let o = run(&depth_args(&[]));
    assert_success(&o);
    let row: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&o.stdout).trim()).unwrap();
    let max = row["max_height_mm"].as_f64().unwrap();
    assert!(
        (max - 0.5).abs() < 0.05,
        "max height {max} mm of a 0.5 mm press"
    );
    let (shape, h) = read_npy_f32(&out.join("held_height.npy"));
    assert_eq!(shape, vec![240, 320]);
    let peak = h.iter().cloned().fold(f32::MIN, f32::max);
    assert!((peak as f64 - max).abs() < 1e-6);
    let png = image::open(out.join("held_height.png"))
        .unwrap()
        .into_luma16();
    assert_eq!(png.dimensions(), (320, 240));
    let png_peak = png.pixels().map(|p| p.0[0]).max().unwrap();
    assert!(
        (png_peak as f64 / 1000.0 - max).abs() < 0.001,
        "png peak {png_peak} um"
    );
    let (nshape, _) = read_npy_f32(&out.join("held_normals.npy"));
    assert_eq!(nshape, vec![240, 320, 3]);
    let contact = image::open(out.join("held_contact.png"))
        .unwrap()
        .into_luma8();
    assert!(contact.pixels().any(|p| p.0[0] == 255));

    let again = run(&depth_args(&[]));
    assert!(!again.status.success());
    assert!(
        stderr(&again).contains("held_height.png exists"),
        "{}",
        stderr(&again)
    );
    assert_success(&run(&depth_args(&["--force"])));
}

#[test]
fn bad_input_is_refused_with_a_clear_message() {
    let dir = TempDir::new("tacflow-depth", "bad");
    let (reference, presses) = write_frames(dir.path());
    let cal = dir.path().join("gel.tfdepth");
    let o = run(&[
        "calibrate-depth",
        "--ball-diameter-mm",
        "4",
        "--mm-per-px",
        "0.058",
        "--out",
        cal.to_str().unwrap(),
        reference.to_str().unwrap(),
        presses[0].to_str().unwrap(),
    ]);
    assert_success(&o);
    // A frame of another size.
    let small = dir.path().join("small.png");
    ShadedGel {
        width: 160,
        height: 120,
        ..ShadedGel::default()
    }
    .render(&Indenter::None, 3)
    .save(&small)
    .unwrap();
    let out = dir.path().join("out");
    let o = run(&[
        "depth",
        "-c",
        cal.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        small.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("160x120") && stderr(&o).contains("320x240"),
        "{}",
        stderr(&o)
    );
    // A calibration file of another version.
    let mut bytes = std::fs::read(&cal).unwrap();
    bytes[8] = 9;
    let v9 = dir.path().join("v9.tfdepth");
    std::fs::write(&v9, &bytes).unwrap();
    let o = run(&[
        "depth",
        "-c",
        v9.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        presses[1].to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("version 9"), "{}", stderr(&o));
    // No press fits.
    let none = dir.path().join("none.png");
    let o = run(&[
        "calibrate-depth",
        "--ball-diameter-mm",
        "4",
        "--mm-per-px",
        "0.058",
        "--out",
        dir.path().join("x.tfdepth").to_str().unwrap(),
        reference.to_str().unwrap(),
        none.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("no ball press could be fitted"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.path().join("x.tfdepth").exists());
}

/// Calibrates on the rendered presses of [`write_frames`] (the four fitting ones), into
/// `dir/gel.tfdepth`.
fn calibrate(dir: &Path) -> PathBuf {
    let (reference, presses) = write_frames(dir);
    let cal = dir.join("gel.tfdepth");
    let mut args: Vec<String> = vec![
        "calibrate-depth".into(),
        "--ball-diameter-mm".into(),
        "4".into(),
        "--mm-per-px".into(),
        (18.6f64 / 320.0).to_string(),
        "--out".into(),
        cal.display().to_string(),
        reference.display().to_string(),
    ];
    args.extend(presses[..4].iter().map(|p| p.display().to_string()));
    assert_success(&run(&args));
    cal
}

#[test]
fn annotate_draws_a_height_panel_beside_the_frame() {
    let dir = TempDir::new("tacflow-depth", "annotate");
    let cal = calibrate(dir.path());
    let (reference, held) = (dir.path().join("ref.png"), dir.path().join("held.png"));
    let annotate = |out: &Path, extra: &[&str], frame: &Path, reference: &Path| {
        let mut v: Vec<String> = vec![
            "annotate".into(),
            "--quiet".into(),
            "--reference".into(),
            reference.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        v.extend(extra.iter().map(|s| s.to_string()));
        v.push(frame.display().to_string());
        run(&v)
    };
    let plain_dir = dir.path().join("plain");
    assert_success(&annotate(&plain_dir, &[], &held, &reference));
    let plain = image::open(plain_dir.join("held.png")).unwrap().into_rgb8();

    let out = dir.path().join("panel");
    let cal_arg = cal.display().to_string();
    let o = annotate(&out, &["--depth-calibration", &cal_arg], &held, &reference);
    assert_success(&o);
    let img = image::open(out.join("held.png")).unwrap().into_rgb8();
    // The frame as without the panel (its band shows the run's tracking time, so it is not
    // compared), the panel beside it, as high as frame and band.
    assert_eq!(img.dimensions(), (2 * 320, plain.height()));
    for (x, y, p) in plain.enumerate_pixels().filter(|&(_, y, _)| y < 240) {
        assert_eq!(img.get_pixel(x, y), p, "({x}, {y})");
    }
    // The held press (0.5 mm deep at (160, 120)) at the full scale, the deepest calibration
    // press (0.5 mm): the viridis yellow end; the untouched corner at the purple end.
    let top = img.get_pixel(320 + 160, 120).0;
    let want_top = tacflow_annotate::height_colour(0.9).0;
    assert!(
        top[1] >= want_top[1] && top[0] >= want_top[0] - 20,
        "press centre {top:?}, want at least {want_top:?}"
    );
    let corner = img.get_pixel(320 + 10, 10).0;
    let want_corner = tacflow_annotate::height_colour(0.05).0;
    assert!(
        corner[1] <= want_corner[1] && corner[0] <= want_corner[0] + 2,
        "untouched corner {corner:?}, want at most {want_corner:?}"
    );
    // The ramp from the centre outward rises to the centre (a cap, not a flat disc).
    let g = |x: u32| img.get_pixel(320 + x, 120).0[1];
    assert!(
        g(130) < g(145) && g(145) < g(160),
        "{} {} {}",
        g(130),
        g(145),
        g(160)
    );

    // A given full scale: twice the depth draws the press at mid-scale.
    let half = dir.path().join("half");
    let o = annotate(
        &half,
        &["--depth-calibration", &cal_arg, "--height-scale-mm", "1.0"],
        &held,
        &reference,
    );
    assert_success(&o);
    let img = image::open(half.join("held.png")).unwrap().into_rgb8();
    let mid = img.get_pixel(320 + 160, 120).0;
    let (lo, hi) = (
        tacflow_annotate::height_colour(0.4).0,
        tacflow_annotate::height_colour(0.6).0,
    );
    assert!(
        mid[1] > lo[1] && mid[1] < hi[1],
        "{mid:?} not between {lo:?} and {hi:?}"
    );

    // Frames of another size than the calibration: refused before anything is written.
    let small = |p: &Path, name: &str| {
        let img = image::open(p).unwrap().into_rgb8();
        let q = dir.path().join(name);
        image::imageops::crop_imm(&img, 0, 0, 200, 150)
            .to_image()
            .save(&q)
            .unwrap();
        q
    };
    let (sr, sh) = (
        small(&reference, "ref_small.png"),
        small(&held, "held_small.png"),
    );
    let refused = dir.path().join("refused");
    let o = annotate(&refused, &["--depth-calibration", &cal_arg], &sh, &sr);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("320x240") && stderr(&o).contains("200x150"),
        "{}",
        stderr(&o)
    );
    assert!(!refused.join("held_small.png").exists());
    // Not a calibration file: named.
    let o = annotate(
        &refused,
        &["--depth-calibration", &sr.display().to_string()],
        &sh,
        &sr,
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--depth-calibration"), "{}", stderr(&o));
}
