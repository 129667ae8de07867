//! The integration tests of the core crate, one test binary (one link) with a module per
//! subject. Two files stay binaries of their own, because they need a process to themselves:
//! `tests/no_alloc.rs` installs a counting global allocator (every allocation of a test running
//! beside it would be counted), and `tests/backend_auto.rs` sets `WGPU_ADAPTER_NAME`, which every
//! GPU adapter opened beside it would read.

mod bad_input;
mod contact;
mod depth_bad_input;
mod depth_gpu;
mod depth_ground_truth;
mod depth_real;
mod foreign_frames;
mod frame_integrity;
mod fuzz_frames;
mod gpu_backend;
mod gpu_batch;
mod gpu_equality;
mod ground_truth;
mod real_sequences;
mod simd_levels;
mod tracking_slip;
mod uneven_dots;
