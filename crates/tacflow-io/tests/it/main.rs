//! The integration tests of the frame sources, one test binary (one link) with a module per
//! subject.

mod avi;
mod fuzz_containers;
mod image_files;
#[cfg(feature = "mcap")]
mod mcap;
mod sources;
