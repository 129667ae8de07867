//! The CPU twins of the WGSL stages and the CPU backend that runs them, [`CpuPipeline`]
//! (`pipeline.rs`, beside `src/gpu/pipeline.rs`).
//!
//! Each module here has the name of a shader in `shaders/` and reads like it: the same passes,
//! the same arithmetic in f32, the same tie-breaking. The twins are the oracle of the GPU tests
//! and the `cpu` backend for machines without a GPU. [`lsq`] is the twin of the least-squares
//! solve in `shaders/common.wgsl`. [`poisson`] (feature `depth`) is the twin of
//! `shaders/poisson.wgsl`, the height map's Poisson solve; `depth_lookup` (feature `depth`) of
//! `shaders/depth_lookup.wgsl`, the colour change to gradient lookup and the marker fill.

pub mod contact;
#[cfg(feature = "depth")]
pub(crate) mod depth_lookup;
pub mod detect;
pub mod field;
pub mod lsq;
pub mod match_dots;
mod pipeline;
#[cfg(feature = "depth")]
pub mod poisson;
pub mod preprocess;
pub mod reduce;
pub(crate) mod simd;

pub(crate) use pipeline::CpuPipeline;
pub use simd::{simd_level, with_simd_level, SimdLevel};
