//! Dots a person sees at once, whatever their size and shape: small and large dots, 3:1 smears,
//! and touching pairs, which are split or rejected but never given one centroid between them.

use image::{Rgb, RgbImage};
use tacflow::SplitMix64;
use tacflow::{BackendChoice, MarkerTracker, TrackerConfig};

/// An elliptic dot: centre (px), semi-axes (px) and the angle of the first axis (rad).
#[derive(Clone, Copy, Debug)]
struct Blob {
    centre: [f64; 2],
    axes: [f64; 2],
    angle: f64,
}

impl Blob {
    fn round(x: f64, y: f64, r: f64) -> Self {
        Self {
            centre: [x, y],
            axes: [r, r],
            angle: 0.0,
        }
    }

    /// Soft coverage in [0, 1] at (x, y): the edge blurred over about 1.5 px, as in
    /// `tacflow::SyntheticGel`.
    fn cover(&self, x: f64, y: f64) -> f64 {
        let (s, c) = self.angle.sin_cos();
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
        let rho = ((u / self.axes[0]).powi(2) + (v / self.axes[1]).powi(2)).sqrt();
        // Distance outside the boundary along the ray, px (exact for circles).
        let edge = (u * u + v * v).sqrt() * (1.0 - 1.0 / rho.max(1e-9));
        let t = ((0.75 - edge) / 1.5).clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    }
}

/// A 320 x 240 gel: bright, slightly uneven background, sensor noise of 2 levels, dark blobs.
fn render(blobs: &[Blob], seed: u64) -> RgbImage {
    let mut rng = SplitMix64(seed);
    RgbImage::from_fn(320, 240, |x, y| {
        let (xf, yf) = (x as f64, y as f64);
        let bg = 170.0 + 20.0 * (xf / 320.0) - 15.0 * (yf / 240.0 - 0.5).powi(2);
        let cover = blobs
            .iter()
            .filter(|b| (b.centre[0] - xf).abs() < 25.0 && (b.centre[1] - yf).abs() < 25.0)
            .map(|b| b.cover(xf, yf))
            .fold(0.0f64, f64::max);
        let v = bg * (1.0 - cover) + 30.0 * cover + 2.0 * rng.normal();
        let v = v.round().clamp(0.0, 255.0) as u8;
        Rgb([v, v, v])
    })
}

const SPACING: f64 = 34.0;
const RADIUS: f64 = 5.0;

/// A 9 x 7 lattice of median dots, with the dots at the given lattice cells replaced.
fn lattice_with(replaced: &[((u32, u32), Vec<Blob>)]) -> (Vec<Blob>, Vec<Blob>) {
    let mut blobs = Vec::new();
    let mut special = Vec::new();
    for r in 0..7u32 {
        for c in 0..9u32 {
            let (x, y) = (24.0 + c as f64 * SPACING, 18.0 + r as f64 * SPACING);
            match replaced.iter().find(|(cell, _)| *cell == (c, r)) {
                Some((_, bs)) => {
                    for b in bs {
                        let mut b = *b;
                        b.centre = [x + b.centre[0], y + b.centre[1]];
                        blobs.push(b);
                        special.push(b);
                    }
                }
                None => blobs.push(Blob::round(x, y, RADIUS)),
            }
        }
    }
    (blobs, special)
}

/// The reference markers calibration finds (input px). Calibration runs on the CPU for either
/// backend; `tests/gpu_equality.rs` checks that the GPU measures the same dots per frame.
fn markers(img: &RgbImage) -> Vec<[f32; 2]> {
    let t = MarkerTracker::from_image(
        img,
        &TrackerConfig {
            backend: BackendChoice::Cpu,
            track_sequence: false,
            ..TrackerConfig::default()
        },
    )
    .expect("calibration");
    let cal = t.calibration();
    cal.reference()
        .iter()
        .map(|p| [cal.to_input(p[0]), cal.to_input(p[1])])
        .collect()
}

fn distance(a: [f32; 2], b: [f64; 2]) -> f64 {
    (a[0] as f64 - b[0]).hypot(a[1] as f64 - b[1])
}

#[test]
fn small_large_and_smeared_dots_are_all_found_at_their_centres() {
    let area = RADIUS * RADIUS;
    let smear = |ratio: f64, angle: f64, area_factor: f64| Blob {
        centre: [0.0, 0.0],
        // Semi-axes a = ratio b with a b = area_factor r^2.
        axes: [
            (area_factor * area * ratio).sqrt(),
            (area_factor * area / ratio).sqrt(),
        ],
        angle,
    };
    let cases: Vec<((u32, u32), Vec<Blob>, &str)> = vec![
        (
            (2, 1),
            vec![Blob::round(0.0, 0.0, RADIUS * 4f64.sqrt())],
            "4x area",
        ),
        (
            (5, 1),
            vec![Blob::round(0.3, -0.4, RADIUS * 3f64.sqrt())],
            "3x area",
        ),
        (
            (7, 2),
            vec![Blob::round(-0.2, 0.1, RADIUS * (1.0f64 / 3.0).sqrt())],
            "1/3 area",
        ),
        ((1, 3), vec![smear(3.0, 0.5, 1.0)], "3:1 smear"),
        ((4, 3), vec![smear(3.0, -1.2, 1.5)], "3:1 smear, 1.5x area"),
        ((6, 4), vec![smear(2.0, 2.0, 2.0)], "2:1 smear, 2x area"),
        (
            (3, 5),
            vec![Blob::round(0.4, 0.2, RADIUS * 2.5f64.sqrt())],
            "2.5x area",
        ),
    ];
    let replaced: Vec<((u32, u32), Vec<Blob>)> =
        cases.iter().map(|(c, b, _)| (*c, b.clone())).collect();
    let (blobs, _) = lattice_with(&replaced);
    let img = render(&blobs, 3);
    let found = markers(&img);
    println!("{} markers of {} dots", found.len(), blobs.len());
    for (cell, bs, what) in &cases {
        let b = bs[0];
        let x = 24.0 + cell.0 as f64 * SPACING + b.centre[0];
        let y = 18.0 + cell.1 as f64 * SPACING + b.centre[1];
        let (best, d) = found
            .iter()
            .map(|m| (*m, distance(*m, [x, y])))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        println!("{what}: marker {best:?}, {d:.3} px from the centre");
        // The same sub-pixel accuracy as a median dot.
        assert!(d < 0.1, "{what}: nearest marker {d} px from its centre");
    }
    assert_eq!(found.len(), blobs.len(), "every dot is one marker");
    for m in &found {
        let d = blobs
            .iter()
            .map(|b| distance(*m, b.centre))
            .fold(f64::MAX, f64::min);
        assert!(d < 0.1, "marker {m:?} is {d} px from every dot centre");
    }
}

#[test]
fn touching_pairs_are_never_one_marker_between_two_dots() {
    // Tangent pairs of dots in place of lattice dots: equal, unequal and at angles.
    let pair = |r1: f64, r2: f64, angle: f64| {
        let (s, c) = angle.sin_cos();
        let gap = r1 + r2;
        vec![
            Blob::round(-0.5 * gap * c, -0.5 * gap * s, r1),
            Blob::round(0.5 * gap * c, 0.5 * gap * s, r2),
        ]
    };
    let replaced = vec![
        ((2, 2), pair(RADIUS, RADIUS, 0.0)),
        ((6, 2), pair(RADIUS, RADIUS, 1.0)),
        ((2, 4), pair(RADIUS * 1.4, RADIUS * 0.8, 0.4)),
        ((6, 4), pair(RADIUS * 0.7, RADIUS, 2.2)),
    ];
    let (blobs, pairs) = lattice_with(&replaced);
    let img = render(&blobs, 5);
    let found = markers(&img);
    println!("{} markers of {} dots", found.len(), blobs.len());
    // Every marker sits on one dot's centre: a centroid between two dots would be several
    // px from both.
    for m in &found {
        let d = blobs
            .iter()
            .map(|b| distance(*m, b.centre))
            .fold(f64::MAX, f64::min);
        assert!(d < 0.3, "marker {m:?} is {d} px from every dot centre");
    }
    // Everything else is still found.
    let plain = blobs.len() - pairs.len();
    let on_plain = found
        .iter()
        .filter(|m| pairs.iter().all(|b| distance(**m, b.centre) > 2.0))
        .count();
    assert_eq!(on_plain, plain, "markers on the untouched dots");
}

// ---- Lone frames rotated by a few degrees on a large hand-made gel ----

use tacflow::{AffineMap, Layout, MarkerState, SyntheticGel};

/// A 960 x 720 gel with 130 dots of uneven sizes (area spread 0.4, 15 % of two to four times
/// the median area), spacing 74 px: at random (a hand-made gel, no two dots closer than 52 px)
/// or on a square lattice. A lone frame rotated by 5 degrees about the centre moves the corner
/// markers 52 px, about one nearest-neighbour distance of the random layout.
pub(crate) fn large_uneven_gel(layout: Layout, seed: u64) -> SyntheticGel {
    SyntheticGel {
        width: 960,
        height: 720,
        spacing: 74.0,
        dot_radius: 11.0,
        origin: [36.0, 27.0],
        cols: 13,
        rows: 10,
        seed,
        layout,
        dot_area_spread: 0.4,
        large_dot_fraction: 0.15,
        ..SyntheticGel::default()
    }
}

/// Curl is within this fraction of 2 sin(theta), divergence within this fraction of 2 s
/// (docs/accuracy.md: "within 1 %").
const LONE_FRAME_TOLERANCE: f64 = 0.01;

#[test]
fn lone_frames_rotated_up_to_5_degrees_on_a_960x720_gel_match_every_marker() {
    let lone = TrackerConfig {
        backend: BackendChoice::Cpu,
        track_sequence: false,
        ..TrackerConfig::default()
    };
    // Before the neighbour check in the matcher, the random layout's +-4 and +-5 degree frames
    // put outer markers on other markers' dots: tracking_lost, curl 6 to 15 % off.
    let cases: [(Layout, u64, &[f64]); 2] = [
        (Layout::Random, 7, &[4.0, -4.0, 5.0, -5.0]),
        (Layout::Square, 7, &[5.0]),
    ];
    for (layout, seed, angles) in cases {
        let gel = large_uneven_gel(layout, seed);
        let reference = gel.render(0, |_, _| (0.0, 0.0));
        let mut t = MarkerTracker::from_image(&reference, &lone).expect("calibration");
        let spacing = t.calibration().spacing_px() as f64;
        let (cx, cy) = ((gel.width - 1) as f64 / 2.0, (gel.height - 1) as f64 / 2.0);
        let dilation = (AffineMap::dilation(0.02, cx, cy), 0.04, false);
        let maps = angles
            .iter()
            .map(|deg| {
                let theta = deg.to_radians();
                (AffineMap::rotation(theta, cx, cy), 2.0 * theta.sin(), true)
            })
            .chain((layout == Layout::Random).then_some(dilation));
        for (k, (map, want, is_rotation)) in maps.enumerate() {
            let f = t
                .process(&gel.render(k as u64 + 1, |x, y| {
                    let (qx, qy) = map.apply(x, y);
                    (qx - x, qy - y)
                }))
                .expect("process");
            let got = if is_rotation { f.curl } else { f.divergence }.expect("field") as f64;
            // A marker on another marker's dot is off the map by a dot distance.
            let off = f
                .markers
                .iter()
                .filter(|m| m.state == MarkerState::Matched)
                .filter(|m| {
                    let (x, y) = (m.reference_px[0] as f64, m.reference_px[1] as f64);
                    let (qx, qy) = map.apply(x, y);
                    (m.displacement_px[0] as f64 - (qx - x))
                        .hypot(m.displacement_px[1] as f64 + (qy - y))
                        >= 0.25 * spacing
                })
                .count();
            let label = format!(
                "{layout:?} seed {seed}, {}",
                if is_rotation {
                    format!("{:+} deg", angles[k])
                } else {
                    "dilation 2 %".into()
                }
            );
            println!(
                "{label}: {} {got:.5} (want {want:.5}), matched {}/{}, {off} off, flags {:?}",
                if is_rotation { "curl" } else { "divergence" },
                f.matched,
                f.markers_reference,
                f.flags.names()
            );
            assert!(f.flags.is_clear(), "{label}: flags {:?}", f.flags.names());
            assert_eq!(off, 0, "{label}: markers on other markers' dots");
            assert!(
                f.matched * 100 >= f.markers_reference * 98,
                "{label}: matched {} of {}",
                f.matched,
                f.markers_reference
            );
            assert!(
                (got - want).abs() <= LONE_FRAME_TOLERANCE * want.abs(),
                "{label}: {got} vs {want}"
            );
        }
    }
}
