//! Host side of `shaders/poisson.wgsl` (twin: `src/cpu/poisson.rs`): the depth module's
//! Poisson solve. Buffers, cosine tables and the bind group are made once per frame size; the
//! gradients come from `shaders/depth_lookup.wgsl` in the same submission
//! (`src/gpu/depth_lookup.rs` records both and reads the height back).

use std::sync::Arc;

use bytemuck::{Pod, Zeroable};

use super::context::GpuContext;
use super::kernels::{Bound, Kernels, STORAGE};
use super::shaders::{self, entry::poisson as ep};
use crate::error::Result;

/// The shader's uniform. Keep in sync with `struct PoissonParams` in `shaders/poisson.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub(crate) struct PoissonParams {
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) _pad0: u32,
    pub(crate) _pad1: u32,
}
const _: () = assert!(std::mem::size_of::<PoissonParams>() == 16);

/// Workgroup side of the shader's 2-D dispatches (`WG_2D` of `shaders/common.wgsl`).
const WG: u32 = 16;

/// The cosine tables and eigenvalues in the shader's `basis` layout (its header).
pub(crate) fn basis(w: usize, h: usize) -> Vec<f32> {
    use std::f64::consts::PI;
    let mut v = Vec::with_capacity(2 * (w * w + h * h) + w + h);
    let fwd = |n: usize, v: &mut Vec<f32>| {
        for k in 0..n {
            for i in 0..n {
                v.push((PI * k as f64 * (2 * i + 1) as f64 / (2 * n) as f64).cos() as f32);
            }
        }
    };
    let inv = |n: usize, v: &mut Vec<f32>| {
        for i in 0..n {
            for k in 0..n {
                let wk = if k == 0 { 0.5 } else { 1.0 };
                let c = (PI * k as f64 * (2 * i + 1) as f64 / (2 * n) as f64).cos();
                v.push((2.0 / n as f64 * wk * c) as f32);
            }
        }
    };
    fwd(w, &mut v);
    fwd(h, &mut v);
    inv(w, &mut v);
    inv(h, &mut v);
    v.extend((0..w).map(|k| crate::cpu::poisson::eigenvalue(k, w)));
    v.extend((0..h).map(|k| crate::cpu::poisson::eigenvalue(k, h)));
    v
}

/// The GPU Poisson solver of one frame size.
pub(crate) struct GpuPoisson {
    kernels: Kernels,
    bound: Bound,
    grad: wgpu::Buffer,
    height: wgpu::Buffer,
    w: u32,
    h: u32,
}

impl GpuPoisson {
    pub(crate) fn new(ctx: &Arc<GpuContext>, w: u32, h: u32) -> Result<Self> {
        let n = (w * h) as u64;
        let kernels = Kernels::new(ctx, &shaders::POISSON)?;
        let params = PoissonParams {
            width: w,
            height: h,
            _pad0: 0,
            _pad1: 0,
        };
        let params = ctx.create_buffer_with(
            "poisson_params",
            bytemuck::bytes_of(&params),
            wgpu::BufferUsages::UNIFORM,
        );
        let basis = ctx.create_buffer_with(
            "poisson_basis",
            bytemuck::cast_slice(&basis(w as usize, h as usize)),
            STORAGE,
        );
        let grad = ctx.create_buffer("poisson_grad", 8 * n, STORAGE);
        let work_a = ctx.create_buffer("poisson_work_a", 4 * n, STORAGE);
        let work_b = ctx.create_buffer("poisson_work_b", 4 * n, STORAGE);
        let height = ctx.create_buffer("poisson_height", 4 * n, STORAGE);
        let bound = kernels.bind(
            ctx,
            &[
                ("pp", &params),
                ("grad", &grad),
                ("basis", &basis),
                ("work_a", &work_a),
                ("work_b", &work_b),
                ("height", &height),
            ],
        );
        Ok(Self {
            kernels,
            bound,
            grad,
            height,
            w,
            h,
        })
    }

    /// The gradient buffer (`[gx, gy]` f32 per pixel, px per px) the solve reads.
    pub(crate) fn grad(&self) -> &wgpu::Buffer {
        &self.grad
    }

    /// The height buffer (f32 per pixel, px, zero mean) the solve writes.
    pub(crate) fn height(&self) -> &wgpu::Buffer {
        &self.height
    }

    /// Records the solve's five dispatches into `pass`: the zero-mean least-squares height of
    /// the gradient buffer into the height buffer.
    pub(crate) fn encode(&self, pass: &mut wgpu::ComputePass<'_>) {
        pass.set_bind_group(0, &self.bound.group, &[]);
        let groups = (self.w.div_ceil(WG), self.h.div_ceil(WG));
        for name in [
            ep::DIVERGENCE,
            ep::ROWS_FORWARD,
            ep::COLS_FORWARD_SOLVE,
            ep::COLS_INVERSE,
            ep::ROWS_INVERSE,
        ] {
            self.kernels.dispatch(pass, name, groups);
        }
    }
}
