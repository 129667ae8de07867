//! Lone-frame fidelity under rotations and dilations about the frame centre, on synthetic gels
//! of three sizes (320 x 240, 640 x 480, 960 x 720) with square, hex and random layouts of even
//! and uneven dots, and on the real GelSight Mini and GelSlim reference frames (read from
//! `../shared/samples`, when present) warped by the same maps.
//!
//! `cargo run --release --example lone_rotations [-- FILTER] [gpu]` prints, per gel and map,
//! the curl error relative to 2 sin(theta) (or the divergence error relative to 2 s for a
//! dilation), the matched markers, how many of them sit on another marker's dot (half a
//! spacing or more off the map) and the frame's flags; FILTER keeps the gels whose name
//! contains it, `gpu` runs the GPU backend. The last line counts the frames more than 1 % off
//! or flagged.

use image::RgbImage;
use tacflow::{
    AffineMap, BackendChoice, Layout, MarkerState, MarkerTracker, SyntheticGel, TrackerConfig,
};

fn gels() -> Vec<(String, SyntheticGel)> {
    let mut v = Vec::new();
    // (width, height, spacing, dot radius, origin, cols, rows): 320 x 240 is the default gel,
    // 640 x 480 its double, 960 x 720 the gel (spacing 74 px, 13 x 10 = 130 dots).
    let sizes = [
        (320u32, 240u32, 34.0, 5.0, [24.0, 18.0], 9u32, 7u32),
        (640, 480, 68.0, 10.0, [48.0, 36.0], 9, 7),
        (960, 720, 74.0, 11.0, [36.0, 27.0], 13, 10),
    ];
    for (w, h, s, r, o, cols, rows) in sizes {
        for (lname, layout) in [
            ("square", Layout::Square),
            ("hex", Layout::Hex),
            ("random", Layout::Random),
        ] {
            for uneven in [false, true] {
                for seed in [7u64, 12] {
                    v.push((
                        format!(
                            "{w}x{h} {lname}{} seed {seed}",
                            if uneven { " uneven" } else { "" }
                        ),
                        SyntheticGel {
                            width: w,
                            height: h,
                            spacing: s,
                            dot_radius: r,
                            origin: o,
                            cols,
                            rows,
                            layout,
                            seed,
                            dot_area_spread: if uneven { 0.4 } else { 0.0 },
                            large_dot_fraction: if uneven { 0.15 } else { 0.0 },
                            ..SyntheticGel::default()
                        },
                    ));
                }
            }
        }
    }
    v
}

fn maps(w: u32, h: u32) -> Vec<(String, AffineMap, f64, bool)> {
    let (cx, cy) = ((w - 1) as f64 / 2.0, (h - 1) as f64 / 2.0);
    let mut v = Vec::new();
    for deg in [
        0.5f64, -0.5, 1.0, -1.0, 2.0, -2.0, 3.0, -3.0, 4.0, -4.0, 5.0, -5.0,
    ] {
        let t = deg.to_radians();
        v.push((
            format!("{deg:+} deg"),
            AffineMap::rotation(t, cx, cy),
            2.0 * t.sin(),
            true,
        ));
    }
    for s in [0.01f64, 0.02, -0.02] {
        v.push((
            format!("dilation {s:+}"),
            AffineMap::dilation(s, cx, cy),
            2.0 * s,
            false,
        ));
    }
    v
}

fn run(
    name: &str,
    tracker: &mut MarkerTracker,
    frame: &dyn Fn(&AffineMap, u64) -> RgbImage,
    w: u32,
    h: u32,
    bad: &mut u32,
) {
    let spacing = tracker.calibration().spacing_px() as f64;
    for (k, (mname, map, want, is_curl)) in maps(w, h).into_iter().enumerate() {
        let f = tracker
            .process(&frame(&map, k as u64 + 1))
            .expect("process");
        // Matched markers whose displacement is half a spacing or more off the map's: on
        // another marker's dot.
        let wrong = f
            .markers
            .iter()
            .filter(|m| m.state == MarkerState::Matched)
            .filter(|m| {
                let (x, y) = (m.reference_px[0] as f64, m.reference_px[1] as f64);
                let (qx, qy) = map.apply(x, y);
                let (ex, ez) = (qx - x, -(qy - y));
                (m.displacement_px[0] as f64 - ex).hypot(m.displacement_px[1] as f64 - ez)
                    >= 0.5 * spacing
            })
            .count();
        let got = if is_curl { f.curl } else { f.divergence }.map_or(f64::NAN, |v| v as f64);
        let err = (got - want) / want.abs();
        let flags = f.flags.names().join(",");
        let ok = err.abs() <= 0.01 && f.flags.is_clear();
        if !ok {
            *bad += 1;
        }
        println!(
            "{name:32} {mname:15} {} err {:+7.3} %  matched {:3}/{:3}  wrong {wrong:2}  flags [{flags}]{}",
            if is_curl { "curl" } else { "div " },
            100.0 * err,
            f.matched,
            f.markers_reference,
            if ok { "" } else { "  <-- BAD" }
        );
    }
}

fn main() {
    let gpu = std::env::args().any(|a| a == "gpu");
    let cfg = TrackerConfig {
        backend: if gpu {
            BackendChoice::Gpu
        } else {
            BackendChoice::Cpu
        },
        track_sequence: false,
        ..TrackerConfig::default()
    };
    let only: Option<String> = std::env::args().nth(1).filter(|a| a != "gpu");
    let mut bad = 0;
    let mut total = 0;
    for (name, gel) in gels() {
        if only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
            continue;
        }
        let reference = gel.render(0, |_, _| (0.0, 0.0));
        let mut t = MarkerTracker::from_image(&reference, &cfg).expect("calibration");
        println!(
            "{name}: {} markers, spacing {:.1} px, downscale {}",
            t.marker_count(),
            t.calibration().spacing_px(),
            t.calibration().downscale()
        );
        let frame = |map: &AffineMap, k: u64| {
            gel.render(k, |x, y| {
                let (qx, qy) = map.apply(x, y);
                (qx - x, qy - y)
            })
        };
        run(&name, &mut t, &frame, gel.width, gel.height, &mut bad);
        total += maps(gel.width, gel.height).len() as u32;
    }
    for (name, path) in [
        (
            "gsmini frame_0000",
            "../shared/samples/gsmini-press-slide/frame_0000.png",
        ),
        (
            "gelslim ref.jpg",
            "../shared/samples/gelslim-ball-press/ref.jpg",
        ),
    ] {
        if only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
            continue;
        }
        let reference = tacflow_test_support::load(std::path::Path::new(path));
        let mut t = MarkerTracker::from_image(&reference, &cfg).expect("calibration");
        let (w, h) = reference.dimensions();
        println!(
            "{name}: {} markers, spacing {:.1} px",
            t.marker_count(),
            t.calibration().spacing_px()
        );
        let frame = |map: &AffineMap, _k: u64| map.warp(&reference);
        run(name, &mut t, &frame, w, h, &mut bad);
        total += maps(w, h).len() as u32;
    }
    println!("{bad} of {total} frames off by more than 1 % or flagged");
}
