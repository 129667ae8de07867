//! The long controller fuzzing run (issue 14, item 9): seeded episodes for a given wall-clock
//! duration, then the counts by class (outcomes, refused samples, mutations, invariant
//! breaches). Exits with status 1 when a panic or an invariant breach occurred.
//!
//! ```text
//! cargo run --release -p tacflow-control --example fuzz_controller -- --seconds 600 --seed 1
//! ```
//!
//! The CI suite (`tests/it/fuzz.rs`) runs the same episodes, a fixed number of them.

#[path = "../tests/it/fuzz_common/mod.rs"]
mod fuzz_common;

use std::process::ExitCode;

fn main() -> ExitCode {
    let mut seconds = 60.0;
    let mut seed = 1u64;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let value = args.next();
        let parsed = match (a.as_str(), value.as_deref()) {
            ("--seconds", Some(v)) => v
                .parse::<f64>()
                .ok()
                .filter(|s| s.is_finite() && *s > 0.0 && *s <= 86_400.0)
                .map(|s| seconds = s),
            ("--seed", Some(v)) => v.parse::<u64>().ok().map(|s| seed = s),
            _ => None,
        };
        if parsed.is_none() {
            eprintln!("usage: fuzz_controller [--seconds S (0..86400]] [--seed N]");
            return ExitCode::from(2);
        }
    }
    let start = std::time::Instant::now();
    let report = fuzz_common::fuzz_for(seed, seconds);
    println!(
        "fuzz_controller: seed {seed}, {:.1} s wall",
        start.elapsed().as_secs_f64()
    );
    for line in report.lines() {
        println!("  {line}");
    }
    if report.panics > 0 || report.violation_count > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}
