//! The placing simulator end to end: physics, sensor models, the real controller and (for the
//! tactile method) the real image pipeline.

use std::sync::{Arc, OnceLock};

use tacflow_sim::objects::{large_rectangular, object_by_slug, small_rectangular};
use tacflow_sim::{
    run_trial, FtNoise, Method, ObjectSpec, ReferenceFrame, StopRule, TrialConfig, TrialResult,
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
        let mut cfg = config(small_rectangular(0.01), Method::Tactile, roll, pitch, 1);
        // The early stop (tolerances above the noise floor) keeps the test short; the tables
        // use the paper's fixed time.
        cfg.stop = StopRule::Settled;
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
/// simulator (docs/simulator.md), so the trend is checked there as "never better" and, strictly, at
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
/// block 35/20 mm, small block 21/20 mm, wooden cylinder 15/30 mm; last the flask, on a
/// point of its round bottom, whose tilt shows only through its 34 mm between the grasp and
/// the bottom's centre of curvature), the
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
    assert_eq!(r.end, "toppled");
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
/// upright. One exception the physics gives (docs/simulator.md, "What the simulator shows"): the
/// round-bottom flask touches the desk at one point, the desk's force passes through its
/// bottom's centre of curvature, and the lever that tells its tilt is small; it is held to
/// less: upright, and each axis closer to its stable pose than it started.
#[test]
fn tactile_places_every_table2_stand_in() {
    let mut failures = Vec::new();
    for o in tacflow_sim::table2_objects() {
        let (roll, pitch) = tacflow_sim::table::table2_tilt(&o, 0);
        let mut cfg = config(o.clone(), Method::Tactile, roll, pitch, 0);
        cfg.stop = StopRule::Settled;
        let r = trial(&cfg);
        eprintln!(
            "{:<22} tilt {roll:+.1}/{pitch:+.1}: error {:.2}/{:.2} deg, {} ({:.1} s wall)",
            o.slug, r.final_roll_error_deg, r.final_pitch_error_deg, r.end, r.wall_s
        );
        assert!(r.tactile_frames > 20, "{}: {r:?}", o.slug);
        if o.slug == "round-bottom-flask" {
            assert!(
                !r.toppled
                    && r.final_roll_error_deg < roll.abs()
                    && r.final_pitch_error_deg < pitch.abs(),
                "flask: {r:?}"
            );
            continue;
        }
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

/// The ablations (issue 15): with `none` (force control only), nothing but the physics of the
/// press and the grasp can level the object. The grasp holds the object's orientation: it turns
/// only by the gel's deformation (the markers see it) or by slipping past the gel's friction
/// limit, which the trial must then report. So a 10 degree roll or pitch tilt of each block
/// (grasped at 1.0 cm) either stays above 5 degrees, or the trial reports the slip that
/// levelled it. The small block, the paper's hard case, must stay tilted in both axes with no
/// slip; a roll tilt of either block must too (two pads' shear across the grasp width hold it).
///
/// What the physics gives (docs/simulator.md): the large block's pitch tilt levers 5 N at 25 mm
/// (0.125 N m) against the two pads' torsional friction `2 mu N r_mean` (about 0.1 N m at a
/// 10 N grip on PLA): it slips in the grasp and ends level.
#[test]
fn none_leaves_each_block_tilted_unless_the_grasp_slips() {
    let mut kept = Vec::new();
    for block in [small_rectangular(0.01), large_rectangular(0.01)] {
        for (roll, pitch) in [(10.0, 0.0), (0.0, 10.0)] {
            let r = trial(&config(block.clone(), Method::None, roll, pitch, 4));
            let err = if roll != 0.0 {
                r.final_roll_error_deg
            } else {
                r.final_pitch_error_deg
            };
            eprintln!(
                "none {} tilt {roll}/{pitch}: error {:.2}/{:.2} deg, {}, slip {:?}, friction use {:.2}",
                block.slug, r.final_roll_error_deg, r.final_pitch_error_deg, r.end, r.slip_time_s,
                r.max_friction_use
            );
            assert!(r.contact_time_s.is_some(), "{r:?}");
            kept.push((
                block.slug,
                roll,
                pitch,
                err,
                r.slip_time_s,
                r.max_friction_use,
            ));
        }
    }
    for &(slug, roll, pitch, err, slip, use_) in &kept {
        match slip {
            None => {
                assert!(
                    err > 5.0,
                    "{slug} {roll}/{pitch}: levelled to {err:.2} deg in the grasp without a slip: {kept:?}"
                );
                assert!(
                    use_ < 1.0,
                    "{slug}: at the friction limit, unreported: {kept:?}"
                );
            }
            Some(_) => assert!(use_ >= 1.0, "{slug}: slip reported below the limit"),
        }
        if slug == "small-rectangular" || roll != 0.0 {
            assert!(
                slip.is_none() && err > 5.0,
                "{slug} {roll}/{pitch}: {err:.2} deg, slip {slip:?}"
            );
        }
    }
}

/// Each tactile feature does its own half: without Curl a pitch tilt stays, without Diff a
/// roll tilt stays, and the full method corrects both (small block at 1.0 cm).
#[test]
fn curl_corrects_pitch_and_diff_corrects_roll() {
    let b = small_rectangular(0.01);
    let no_curl = trial(&config(b.clone(), Method::TactileNoCurl, 0.0, 10.0, 5));
    let no_diff = trial(&config(b.clone(), Method::TactileNoDiff, 10.0, 0.0, 5));
    let full = trial(&config(b, Method::Tactile, 10.0, 10.0, 5));
    for (name, r) in [
        ("no-curl", &no_curl),
        ("no-diff", &no_diff),
        ("full", &full),
    ] {
        eprintln!(
            "{name}: error roll {:.2} pitch {:.2} deg, {}, frames {}",
            r.final_roll_error_deg, r.final_pitch_error_deg, r.end, r.tactile_frames
        );
        assert!(r.tactile_frames > 20, "{name}: {r:?}");
    }
    assert!(no_curl.final_pitch_error_deg > 5.0, "{no_curl:?}");
    assert!(no_diff.final_roll_error_deg > 5.0, "{no_diff:?}");
    assert!(
        full.final_roll_error_deg < 1.0 && full.final_pitch_error_deg < 1.0,
        "{full:?}"
    );
}

/// The trial says how it ended: under the paper's fixed time, "time"; with the early stop on,
/// "settled" for a placing that settles; the early stop's tolerances are never below three
/// times the method's own noise floor.
#[test]
fn every_trial_says_how_it_ended_and_early_stop_respects_the_noise_floor() {
    let b = large_rectangular(0.01);
    let fixed = trial(&config(b.clone(), Method::Ft, 10.0, 10.0, 6));
    assert_eq!(fixed.end, "time", "{fixed:?}");
    for method in [Method::Ft, Method::Tactile] {
        let mut cfg = config(b.clone(), method, 10.0, 10.0, 6);
        cfg.stop = tacflow_sim::StopRule::Settled;
        let r = trial(&cfg);
        eprintln!(
            "{method}: end {}, floor {:?}, tolerance {:?}, placed for {:.1} s",
            r.end, r.noise_floor, r.stop_tolerance, r.place_duration_s
        );
        for a in 0..2 {
            assert!(r.noise_floor[a] > 0.0, "{method}: no noise measured: {r:?}");
            assert!(
                r.stop_tolerance[a] >= 3.0 * r.noise_floor[a],
                "{method}: tolerance below the noise floor: {r:?}"
            );
        }
        assert!(["settled", "time"].contains(&r.end.as_str()), "{r:?}");
    }
}
