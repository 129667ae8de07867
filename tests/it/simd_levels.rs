//! The CPU stages' compiled copies (portable, AVX2, AVX-512) give the same features bit for bit.
//!
//! Only the widest copy that the CPU has runs by default, so the tests of the other crates see
//! one copy per machine. Here each tracker runs its frames under [`tacflow::with_simd_level`],
//! on the real GelSight Mini sequence (tracked from frame to frame, and lone), the GelSlim
//! frames and a warped synthetic gel, and every level is compared with the portable loops.

use tacflow_test_support as common;

use tacflow::{
    with_simd_level, MarkerTracker, RgbImage, SimdLevel, SyntheticGel, TactileFrame, TrackerConfig,
};

const LEVELS: [SimdLevel; 3] = [SimdLevel::Portable, SimdLevel::Avx2, SimdLevel::Avx512];

/// The features of `frames` on one tracker of `reference` whose stages run at `level`, wall
/// times cleared (they differ between any two runs).
fn features(
    level: SimdLevel,
    reference: &RgbImage,
    frames: &[RgbImage],
    config: &TrackerConfig,
) -> Vec<TactileFrame> {
    with_simd_level(level, || {
        let mut tracker = MarkerTracker::from_image(reference, config).unwrap();
        frames
            .iter()
            .map(|f| {
                let mut out = tracker.process(f).unwrap();
                out.timings = Default::default();
                out
            })
            .collect()
    })
}

/// Bit patterns of every float of a frame's features: `==` would let -0 equal +0 and fail NaN.
fn bits(frames: &[TactileFrame]) -> Vec<Vec<u32>> {
    frames
        .iter()
        .map(|f| {
            let mut v: Vec<u32> = f
                .markers
                .iter()
                .flat_map(|m| {
                    [
                        m.position_px[0],
                        m.position_px[1],
                        m.displacement_px[0],
                        m.displacement_px[1],
                    ]
                    .into_iter()
                    .chain(m.curl)
                    .chain(m.divergence)
                })
                .chain(f.mean_displacement_px.into_iter().flatten())
                .chain(f.curl)
                .chain(f.divergence)
                .map(f32::to_bits)
                .collect();
            v.push(f.matched as u32);
            v
        })
        .collect()
}

fn assert_levels_agree(
    name: &str,
    reference: &RgbImage,
    frames: &[RgbImage],
    config: &TrackerConfig,
) {
    let portable = features(SimdLevel::Portable, reference, frames, config);
    assert!(
        portable.iter().any(|f| f.matched > 0),
        "{name}: no marker matched, nothing compared"
    );
    for level in &LEVELS[1..] {
        let wider = features(*level, reference, frames, config);
        assert_eq!(
            wider, portable,
            "{name}: {level:?} against the portable loops"
        );
        assert_eq!(
            bits(&wider),
            bits(&portable),
            "{name}: {level:?}, float bits"
        );
    }
}

#[test]
fn every_simd_level_gives_the_same_features_on_real_and_synthetic_frames() {
    // Which copies this CPU really has: a level it lacks runs the next one down.
    #[cfg(target_arch = "x86_64")]
    println!(
        "this CPU: AVX2 {}, AVX-512F+VL {}",
        std::is_x86_feature_detected!("avx2"),
        std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512vl")
    );
    let tracked = TrackerConfig::default();
    let lone = TrackerConfig {
        track_sequence: false,
        ..TrackerConfig::default()
    };
    let gsmini: Vec<RgbImage> = (0..219)
        .step_by(3)
        .map(|i| common::load(&common::gsmini(i)))
        .collect();
    assert_levels_agree("gsmini, tracked", &gsmini[0], &gsmini, &tracked);
    assert_levels_agree("gsmini, lone", &gsmini[0], &gsmini, &lone);
    let slim: Vec<RgbImage> = common::gelslim_samples()
        .iter()
        .map(|p| common::load(p))
        .collect();
    assert_levels_agree(
        "gelslim",
        &common::load(&common::gelslim_ref()),
        &slim,
        &lone,
    );
    // A synthetic gel under a growing rotation and dilation about its centre.
    let gel = SyntheticGel::default();
    let (cx, cy) = (gel.width as f64 / 2.0, gel.height as f64 / 2.0);
    let warped: Vec<RgbImage> = (0..12)
        .map(|k| {
            let (theta, s) = (0.004 * k as f64, 0.003 * k as f64);
            gel.render(k, |x, y| {
                let (dx, dy) = (x - cx, y - cy);
                (s * dx - theta * dy, s * dy + theta * dx)
            })
        })
        .collect();
    assert_levels_agree("synthetic", &warped[0], &warped, &tracked);
}

#[test]
fn a_simd_level_is_the_threads_own_and_is_restored_after_a_panic() {
    let top = tacflow::simd_level();
    assert_eq!(
        with_simd_level(SimdLevel::Portable, tacflow::simd_level),
        SimdLevel::Portable
    );
    // A level the CPU lacks runs the next one down.
    assert_eq!(
        with_simd_level(SimdLevel::Avx2, tacflow::simd_level),
        top.min(SimdLevel::Avx2)
    );
    // Nested: the inner call's own level, then the outer one's again.
    with_simd_level(SimdLevel::Portable, || {
        assert_eq!(with_simd_level(SimdLevel::Avx512, tacflow::simd_level), top);
        assert_eq!(tacflow::simd_level(), SimdLevel::Portable);
    });
    // A panic inside unwinds through it and leaves the thread's level as it was.
    let caught = std::panic::catch_unwind(|| {
        with_simd_level(SimdLevel::Portable, || panic!("inside the limit"))
    });
    assert!(caught.is_err());
    assert_eq!(tacflow::simd_level(), top);
    // Another thread's limit does not reach this one.
    let held = std::sync::Barrier::new(2);
    let released = std::sync::Barrier::new(2);
    std::thread::scope(|s| {
        s.spawn(|| {
            with_simd_level(SimdLevel::Portable, || {
                held.wait();
                released.wait();
                assert_eq!(tacflow::simd_level(), SimdLevel::Portable);
            })
        });
        held.wait();
        assert_eq!(tacflow::simd_level(), top);
        released.wait();
    });
}
