//! Seeded property suite (issue 14, item 9): thousands of fuzzed controller episodes, every
//! command checked (see `fuzz_common`). `examples/fuzz_controller.rs` runs the same fuzzing for
//! a given duration and prints the counts by class.

use crate::fuzz_common;

/// Episodes of the CI suite: 5,000 episodes, about 1.5 million steps (4 s here), well under a minute
/// with the test profile's optimisation on 2 cores.
const EPISODES: u64 = 5000;

#[test]
fn fuzzed_episodes_never_panic_and_every_command_is_finite_and_bounded() {
    let report = fuzz_common::fuzz(0x7AC7_F10E, EPISODES);
    let lines = report.lines().join("\n");
    eprintln!("{lines}");
    assert_eq!(report.episodes, EPISODES);
    assert_eq!(report.panics, 0, "{lines}");
    assert_eq!(report.violation_count, 0, "{lines}");
    // The run covered what it claims to: every class of mutation was applied, samples were
    // refused, configurations refused, and episodes ended each way.
    assert_eq!(report.mutations.len(), 10, "{lines}");
    for key in [
        "config refused",
        "fault: FrozenFt",
        "fault: NonUnitRotation",
    ] {
        assert!(
            report.outcomes.contains_key(key),
            "no '{key}' outcome:\n{lines}"
        );
    }
    assert!(
        report
            .outcomes
            .keys()
            .any(|k| k.starts_with("done after release: Settled")),
        "no episode settled:\n{lines}"
    );
    for key in ["OutOfOrder", "Stale", "Implausible", "Frozen", "NotUsable"] {
        assert!(
            report.refusals.contains_key(key),
            "no '{key}' refusal:\n{lines}"
        );
    }
}
