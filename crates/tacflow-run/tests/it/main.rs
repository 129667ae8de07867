//! Integration tests of the run layer (one test binary: `tests/it/`, a module a topic).

mod runner;
