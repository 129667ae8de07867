//! The tests of the `tacflow` program, one test binary (one link) with a module per command or
//! subject. Each runs the real binary built by Cargo, through [`tacflow`].

mod cli_annotate;
mod cli_bench;
mod cli_bounds;
mod cli_depth;
mod cli_features;
mod cli_gpu;
mod cli_hardening;
mod cli_interrupt;
mod cli_jobs;
mod cli_live;
mod cli_newcomer;
mod cli_sim;
mod cli_sources;
mod docs_commands;
mod synthetic;

use std::ffi::OsStr;
use std::process::{Command, Output};

/// The `tacflow` program of this package, with a private `XDG_RUNTIME_DIR`
/// ([`tacflow_test_support::tacflow_command`]).
fn tacflow() -> Command {
    tacflow_test_support::tacflow_command(env!("CARGO_BIN_EXE_tacflow"))
}

/// Runs `tacflow` with `args` to its end, its output captured.
fn run<S: AsRef<OsStr>>(args: &[S]) -> Output {
    tacflow_test_support::output(tacflow().args(args))
}
