//! The sequence tracker never reports a wrong field as good: glitch frames (blocks, mirrors,
//! scaling, shifts, another sensor, black, noise) spliced into the real GelSight Mini press and
//! slide; every clean frame after a glitch is within 1 px of the result the tracker gives
//! without the glitch, or flagged, and the tracker is back (clear, within 1 px) by the second
//! clean frame.

use image::RgbImage;
use tacflow::SplitMix64;
use tacflow::{BackendChoice, MarkerState, MarkerTracker, TactileFrame};
use tacflow_test_support as common;
use tacflow_test_support::fuzz::{glitch, Glitch, GLITCHES};

/// How far a result may be from the glitch-free one and still count as the same, px (the
/// issue's bound).
const SAME_PX: f32 = 1.0;

/// Largest difference between two results of one frame, px: the mean displacements and every
/// marker matched in both.
fn difference(a: &TactileFrame, b: &TactileFrame) -> f32 {
    let mut d = match (a.mean_displacement_px, b.mean_displacement_px) {
        (Some(p), Some(q)) => ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt(),
        (None, None) => 0.0,
        _ => f32::INFINITY,
    };
    for (m, n) in a.markers.iter().zip(&b.markers) {
        if m.state == MarkerState::Matched && n.state == MarkerState::Matched {
            let e = ((m.position_px[0] - n.position_px[0]).powi(2)
                + (m.position_px[1] - n.position_px[1]).powi(2))
            .sqrt();
            d = d.max(e);
        }
    }
    d
}

fn assert_finite(f: &TactileFrame, what: &str) {
    for m in &f.markers {
        assert!(
            m.position_px
                .iter()
                .chain(&m.displacement_px)
                .all(|v| v.is_finite()),
            "{what}: non-finite marker {m:?}"
        );
    }
    for v in [f.curl, f.divergence].into_iter().flatten() {
        assert!(v.is_finite(), "{what}: non-finite curl or divergence");
    }
}

struct Outcome {
    glitches: usize,
    clean_after: usize,
    flagged_after: usize,
    glitch_flagged: usize,
    failures: Vec<String>,
}

/// The real sequence, its results without glitches, and another sensor's frames.
struct Scene {
    frames: Vec<RgbImage>,
    baseline: Vec<TactileFrame>,
    other: Vec<RgbImage>,
}

/// Runs the sequence with bursts of `burst` glitch frames of `kind` every `period` frames.
fn run(
    backend: BackendChoice,
    kind: Glitch,
    burst: usize,
    period: usize,
    scene: &Scene,
    seed: u64,
) -> Outcome {
    let Scene {
        frames,
        baseline,
        other,
    } = scene;
    let mut t = MarkerTracker::from_image(&frames[0], &common::config(backend, true)).unwrap();
    let spacing = t.calibration().spacing_px() as f64;
    let mut rng = SplitMix64(seed);
    let mut o = Outcome {
        glitches: 0,
        clean_after: 0,
        flagged_after: 0,
        glitch_flagged: 0,
        failures: Vec::new(),
    };
    let mut since: Option<usize> = None;
    for (i, clean) in frames.iter().enumerate() {
        if i > 0 && i % period == 0 && i + 2 < frames.len() {
            for _ in 0..burst {
                let g = glitch(kind, clean, spacing, &mut rng, other);
                let f = t.process(&g).unwrap();
                assert_finite(&f, &format!("{kind:?} glitch before frame {i}"));
                o.glitches += 1;
                o.glitch_flagged += !f.flags.is_clear() as usize;
            }
            since = Some(0);
        }
        let f = t.process(clean).unwrap();
        assert_finite(&f, &format!("frame {i}"));
        let d = difference(&f, &baseline[i]);
        if let Some(c) = since.as_mut() {
            *c += 1;
            o.clean_after += 1;
            if !f.flags.is_clear() {
                o.flagged_after += 1;
            }
            if f.flags.is_clear() && d > SAME_PX {
                o.failures.push(format!(
                    "{kind:?} x{burst}: clean frame {i} ({c} after the glitch) is {d:.1} px off with clear flags"
                ));
            }
            if *c >= 2 && baseline[i].flags.is_clear() && (!f.flags.is_clear() || d > SAME_PX) {
                o.failures.push(format!(
                    "{kind:?} x{burst}: clean frame {i} ({c} after the glitch) not back: {d:.1} px off, flags {:?}",
                    f.flags.names()
                ));
            }
        }
    }
    o
}

fn glitch_suite(backend: BackendChoice, stride: usize) {
    let frames: Vec<RgbImage> = (0..219)
        .step_by(stride)
        .map(|i| common::load(&common::gsmini(i)))
        .collect();
    let other: Vec<RgbImage> = common::gelslim_samples()
        .iter()
        .take(8)
        .map(|p| common::load(p))
        .collect();
    let mut base = MarkerTracker::from_image(&frames[0], &common::config(backend, true)).unwrap();
    let baseline: Vec<TactileFrame> = frames.iter().map(|f| base.process(f).unwrap()).collect();
    assert!(baseline.iter().all(|f| f.flags.is_clear()));
    let scene = Scene {
        frames,
        baseline,
        other,
    };
    let mut failures = Vec::new();
    let (mut glitches, mut after, mut flagged) = (0, 0, 0);
    for (k, &kind) in GLITCHES.iter().enumerate() {
        for (burst, period) in [(1usize, 7usize), (3, 11)] {
            let o = run(
                backend,
                kind,
                burst,
                period,
                &scene,
                1 + k as u64 * 31 + burst as u64,
            );
            println!(
                "{kind:?} x{burst}: {} glitch frames ({} flagged), {} clean frames after them ({} flagged), {} failures",
                o.glitches,
                o.glitch_flagged,
                o.clean_after,
                o.flagged_after,
                o.failures.len()
            );
            glitches += o.glitches;
            after += o.clean_after;
            flagged += o.flagged_after;
            failures.extend(o.failures);
        }
    }
    println!(
        "{backend:?}: {glitches} glitch frames, {after} clean frames after them ({flagged} flagged), {} failures",
        failures.len()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn glitches_in_the_real_sequence_are_flagged_or_harmless_cpu() {
    glitch_suite(BackendChoice::Cpu, 1);
}

#[test]
fn glitches_in_the_real_sequence_are_flagged_or_harmless_gpu() {
    if !common::gpu_available("glitches_gpu") {
        return;
    }
    // Every third frame: the GPU backend on lavapipe is slow; the tracker code is shared.
    glitch_suite(BackendChoice::Gpu, 3);
}
