//! The placing simulator end to end: physics, sensor models, the real controller and (for the
//! tactile method) the real image pipeline.

use std::sync::{Arc, OnceLock};

use tacflow_sim::objects::{large_rectangular, object_by_slug, small_rectangular};
use tacflow_sim::{
    run_trial, FtNoise, Method, ObjectSpec, ReferenceFrame, TrialConfig, TrialResult,
};

/// The real GelSight Mini reference frame: `TACFLOW_SAMPLES`, else `../shared/samples` beside
/// the workspace. The simulator's tests fail (never fall back to the synthetic gel) without it.
fn reference() -> Arc<ReferenceFrame> {
    static REFERENCE: OnceLock<Arc<ReferenceFrame>> = OnceLock::new();
    REFERENCE
        .get_or_init(|| {
            let dir = tacflow_test_support::samples_dir();
            Arc::new(ReferenceFrame::from_samples(&dir).unwrap_or_else(|e| {
                panic!("the simulator's tests need the real samples (set TACFLOW_SAMPLES): {e}")
            }))
        })
        .clone()
}

/// A trial configuration on the real reference frame.
fn config(object: ObjectSpec, method: Method, roll: f64, pitch: f64, seed: u64) -> TrialConfig {
    TrialConfig::new(object, method, roll, pitch, seed, reference())
}

fn trial(cfg: &TrialConfig) -> TrialResult {
    run_trial(cfg).expect("trial runs")
}

#[test]
fn tactile_lands_a_tilted_small_block_flat_from_all_four_directions() {
    for (roll, pitch) in [(10.0, 10.0), (-10.0, 10.0), (10.0, -10.0), (-10.0, -10.0)] {
        let cfg = config(small_rectangular(0.01), Method::Tactile, roll, pitch, 1);
        let r = trial(&cfg);
        assert!(r.tactile_frames > 20, "tactile pipeline ran: {r:?}");
        assert!(r.contact_time_s.is_some(), "contact detected: {r:?}");
        assert!(!r.toppled, "{roll}/{pitch}: {r:?}");
        assert!(
            r.final_roll_error_deg < 1.0 && r.final_pitch_error_deg < 1.0,
            "{roll}/{pitch}: roll {} pitch {}",
            r.final_roll_error_deg,
            r.final_pitch_error_deg
        );
    }
}

#[test]
fn ft_with_an_ideal_sensor_lands_the_small_block_flat() {
    for (roll, pitch) in [(10.0, 10.0), (-10.0, -10.0)] {
        let mut cfg = config(small_rectangular(0.025), Method::Ft, roll, pitch, 2);
        cfg.ft_noise = FtNoise::NONE;
        let r = trial(&cfg);
        assert!(!r.toppled);
        assert!(
            r.final_roll_error_deg < 1.0 && r.final_pitch_error_deg < 1.0,
            "{roll}/{pitch}: {r:?}"
        );
    }
}

fn ft_condition(obj: tacflow_sim::ObjectSpec, scale: f64, trials: u64) -> (usize, f64) {
    let mut ok = 0;
    let mut err = 0.0;
    for seed in 0..trials {
        let mut cfg = config(obj.clone(), Method::Ft, 10.0, 10.0, seed);
        cfg.ft_noise = FtNoise::STATED.scaled(scale);
        let r = trial(&cfg);
        ok += r.success_2deg as usize;
        err += 0.5 * (r.final_roll_error_deg + r.final_pitch_error_deg);
    }
    (ok, err / trials as f64)
}

/// Table I's trend for the baseline: success falls (and the error grows) as the support polygon
/// shrinks and the grasp rises. At the stated noise and bias no condition fails in this
/// simulator (see the README), so the trend is checked there as "never better" and, strictly, at
/// three times the stated levels, where the physics makes the small, high grasp fail first.
#[test]
fn ft_baseline_degrades_as_the_support_shrinks_and_the_grasp_rises() {
    let trials = 3;
    for scale in [1.0, 3.0] {
        let (ok_l1, e_l1) = ft_condition(large_rectangular(0.01), scale, trials);
        let (ok_s1, e_s1) = ft_condition(small_rectangular(0.01), scale, trials);
        let (ok_s25, e_s25) = ft_condition(small_rectangular(0.025), scale, trials);
        eprintln!(
            "x{scale}: large 1.0 cm {ok_l1}/{trials} {e_l1:.2} deg, small 1.0 cm {ok_s1}/{trials} {e_s1:.2} deg, small 2.5 cm {ok_s25}/{trials} {e_s25:.2} deg"
        );
        assert!(
            ok_l1 >= ok_s1 && ok_s1 >= ok_s25,
            "success not monotone at x{scale}"
        );
        assert!(
            e_l1 < e_s1 && e_s1 < e_s25,
            "error not monotone at x{scale}"
        );
        if scale == 3.0 {
            assert!(
                ok_s25 < ok_l1,
                "the small high grasp should fail more at x3"
            );
        }
    }
}

/// The same trend at the stated noise and bias, across Table II's objects: ordered by the
/// support edge's distance from the grasp's vertical along the tilt over the grasp height (large
/// block 35/20 mm, small block 21/20 mm, wooden cylinder 15/30 mm, flask 15/37 mm), the
/// baseline's success never rises and its error grows; the narrowest, highest grasp fails more
/// than the large block. Table II's tilts, seeds 0..3.
#[test]
fn ft_baseline_fails_more_as_the_support_narrows_at_the_stated_noise() {
    use tacflow_sim::objects::TABLE2_BLOCK_GRASP_M;
    let objects = [
        large_rectangular(TABLE2_BLOCK_GRASP_M),
        small_rectangular(TABLE2_BLOCK_GRASP_M),
        object_by_slug("wooden-cylinder", None).unwrap(),
        object_by_slug("round-bottom-flask", None).unwrap(),
    ];
    let trials = 3;
    let mut stats = Vec::new();
    for o in &objects {
        let (mut ok, mut err) = (0usize, 0.0);
        for seed in 0..trials {
            let (roll, pitch) = tacflow_sim::table::table2_tilt(o, seed);
            let r = trial(&config(o.clone(), Method::Ft, roll, pitch, seed));
            ok += r.success_2deg as usize;
            err += 0.5 * (r.final_roll_error_deg + r.final_pitch_error_deg) / trials as f64;
        }
        eprintln!(
            "{:<20} ft {ok}/{trials} within 2 deg, mean error {err:.2} deg",
            o.slug
        );
        stats.push((ok, err));
    }
    for w in stats.windows(2) {
        assert!(
            w[0].0 >= w[1].0,
            "success rose as the support narrowed: {stats:?}"
        );
    }
    assert!(
        stats[0].1 < stats[2].1 && stats[1].1 < stats[3].1,
        "{stats:?}"
    );
    assert!(stats[3].0 < stats[0].0, "{stats:?}");
}

#[test]
fn same_seed_same_result() {
    let cfg = config(small_rectangular(0.025), Method::Tactile, -10.0, 10.0, 7);
    let a = trial(&cfg);
    let b = trial(&cfg);
    assert_eq!(
        a.final_roll_error_deg.to_bits(),
        b.final_roll_error_deg.to_bits()
    );
    assert_eq!(
        a.final_pitch_error_deg.to_bits(),
        b.final_pitch_error_deg.to_bits()
    );
    assert_eq!(a.simulated_s.to_bits(), b.simulated_s.to_bits());
    assert_eq!(a.tactile_frames, b.tactile_frames);
    let mut other = cfg.clone();
    other.method = Method::Ft;
    other.seed = 8;
    let c = trial(&other);
    let d = trial(&other);
    assert_eq!(
        c.final_roll_error_deg.to_bits(),
        d.final_roll_error_deg.to_bits()
    );
}

#[test]
fn a_toppled_object_is_reported_as_a_failure() {
    // The hand-cream tube (20 mm cap) with a badly biased F/T sensor and a 20 degree tilt: the
    // controller pushes it over.
    let obj = object_by_slug("hand-cream-tube", None).unwrap();
    let mut cfg = config(obj, Method::Ft, 20.0, 20.0, 0);
    cfg.ft_noise = FtNoise::STATED.scaled(15.0);
    let r = trial(&cfg);
    assert!(r.toppled, "{r:?}");
    assert!(!r.success_1deg && !r.success_2deg);
    assert!(r.released_lean_deg > 20.0);
}

#[test]
fn every_table2_stand_in_runs_and_makes_contact() {
    // One short smoke run per stand-in: the physics stays finite and the pipeline runs.
    for o in tacflow_sim::table2_objects() {
        let mut cfg = config(o.clone(), Method::Ft, 10.0, -10.0, 3);
        cfg.controller.place_timeout_s = 2.0;
        let r = trial(&cfg);
        assert!(
            r.final_roll_error_deg.is_finite() && r.released_lean_deg.is_finite(),
            "{}: {r:?}",
            o.slug
        );
        assert!(r.contact_time_s.is_some(), "{}: no contact: {r:?}", o.slug);
    }
}

/// The paper's headline (Table II): the tactile method places every object flat. One trial per
/// stand-in at its Table II tilt (seed 0), all through the image pipeline: within 1 degree,
/// upright.
#[test]
fn tactile_places_every_table2_stand_in() {
    let mut failures = Vec::new();
    for o in tacflow_sim::table2_objects() {
        let (roll, pitch) = tacflow_sim::table::table2_tilt(&o, 0);
        let cfg = config(o.clone(), Method::Tactile, roll, pitch, 0);
        let r = trial(&cfg);
        eprintln!(
            "{:<22} tilt {roll:+.1}/{pitch:+.1}: error {:.2}/{:.2} deg, {} ({:.1} s wall)",
            o.slug, r.final_roll_error_deg, r.final_pitch_error_deg, r.end, r.wall_s
        );
        assert!(r.tactile_frames > 20, "{}: {r:?}", o.slug);
        if !r.success_1deg {
            failures.push(format!(
                "{}: {:.2}/{:.2} deg, toppled {}",
                o.slug, r.final_roll_error_deg, r.final_pitch_error_deg, r.toppled
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "not placed within 1 degree: {failures:?}"
    );
}
