//! The integration tests of the placing controller, one test binary (one link) with a module per
//! subject; `fuzz_common` is the seeded fuzzing shared with `examples/fuzz_controller.rs`.

mod control;
mod fuzz;
mod fuzz_common;
mod hardening;
