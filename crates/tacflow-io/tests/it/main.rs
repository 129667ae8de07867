//! The integration tests of the frame sources, one test binary (one link) with a module per
//! subject.

mod image_files;
mod sources;
