//! Per frame: gradients from the lookup table, markers filled, the Poisson solve, the height map
//! in mm, normals and the contact mask.

use std::sync::Arc;

use image::RgbImage;

use super::calibration::DepthCalibration;
use super::error::DepthError;
use super::lut::CornerTable;
use crate::cpu::depth_lookup::{
    fill_markers, key_gradients, KeyPlanes, KeyToTable, MarkerFill, PixelKeys, FOREIGN_CHANGE,
};
use crate::cpu::poisson::PoissonSolver;
use crate::cpu::simd::multiversion;
use crate::BackendChoice;

/// A frame where more than this fraction of the pixels change colour by more than
/// [`FOREIGN_CHANGE`] (relative, summed over R, G, B) is not of the calibrated sensor: a ball or finger changes a few
/// percent of the gel that much, a plate pressed flat changes nothing.
const FOREIGN_FRACTION: f32 = 0.5;
/// A pixel is in contact where its height exceeds this many times the height noise (RMS over
/// the untouched pixels).
const CONTACT_NOISE_MULTIPLE: f32 = 4.0;
/// ...and at least this many px of depth (in px units of the image): a tenth of a pixel is
/// below what the gradients resolve.
const MIN_CONTACT_DEPTH_PX: f32 = 0.1;

/// Which backend computed a frame's gradients and solved its Poisson equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthBackendKind {
    /// The CPU (the lookup in `src/cpu/depth_lookup.rs`, the solve by rustdct).
    Cpu,
    /// WGSL compute shaders (`shaders/depth_lookup.wgsl`, then `shaders/poisson.wgsl`): the
    /// frame's bytes go up, the height, change and gradient planes come back.
    Gpu,
}

/// One frame's shape: height, normals and contact, each row-major `width` x `height`.
///
/// Height `h` is how far the gel surface is pushed in, mm, positive into the gel (away from the
/// camera), 0 where nothing touches. Normals are unit vectors in the camera frame (x right, y
/// down, z into the gel), pointing out of the gel toward the camera: `(dh/dx, dh/dy, -1)`
/// normalised; `(0, 0, -1)` on flat gel.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthMap {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Height per pixel, mm (positive into the gel).
    pub height_mm: Vec<f32>,
    /// Unit normal per pixel (camera frame, see above).
    pub normals: Vec<[f32; 3]>,
    /// True where the gel is pressed in (height above the noise).
    pub contact: Vec<bool>,
    /// Largest height, mm.
    pub max_height_mm: f32,
    /// Pixels in contact.
    pub contact_px: usize,
    /// Height noise: RMS height over the untouched pixels, mm (0 when none is untouched).
    pub noise_mm: f32,
    /// Size of one pixel on the gel, mm per px (the calibration's).
    pub mm_per_px: f64,
    /// The backend of the Poisson solve.
    pub backend: DepthBackendKind,
}

impl DepthMap {
    fn empty(w: u32, h: u32, mm_per_px: f64, backend: DepthBackendKind) -> Self {
        let n = (w * h) as usize;
        Self {
            width: w,
            height: h,
            height_mm: vec![0.0; n],
            normals: vec![[0.0, 0.0, -1.0]; n],
            contact: vec![false; n],
            max_height_mm: 0.0,
            contact_px: 0,
            noise_mm: 0.0,
            mm_per_px,
            backend,
        }
    }
}

enum Solver {
    Cpu(PoissonSolver),
    #[cfg(feature = "gpu")]
    Gpu(Box<crate::gpu::depth_lookup::GpuDepth>),
}

/// Turns frames of the calibrated sensor into [`DepthMap`]s. Every buffer is made once; a
/// frame allocates nothing on the CPU backend but its output (use
/// [`DepthEstimator::process_into`] to reuse that too).
pub struct DepthEstimator {
    cal: Arc<DepthCalibration>,
    /// Per pixel: what its key and marker test need.
    pixels: PixelKeys,
    /// The lookup table in its per-frame layout.
    corners: CornerTable,
    /// Key to table coordinates.
    key_to_table: KeyToTable,
    dark: Vec<bool>,
    gx: Vec<f32>,
    gy: Vec<f32>,
    change: Vec<f32>,
    height_px: Vec<f32>,
    fill: MarkerFill,
    solver: Solver,
    backend_notice: Option<String>,
}

impl std::fmt::Debug for DepthEstimator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DepthEstimator")
            .field("frame_size", &self.cal.frame_size())
            .field("backend", &self.backend())
            .finish_non_exhaustive()
    }
}

impl DepthEstimator {
    /// An estimator for `calibration`'s sensor on `backend` (`Auto`: a hardware GPU if one
    /// opens, else the CPU, with [`DepthEstimator::backend_notice`] saying why).
    pub fn new(
        calibration: Arc<DepthCalibration>,
        backend: BackendChoice,
    ) -> Result<Self, DepthError> {
        let (w, h) = calibration.frame_size();
        let n = (w * h) as usize;
        let pixels = PixelKeys::new(&calibration.reference, calibration.marker_ratio);
        let lut = &calibration.lut;
        let key_to_table = KeyToTable {
            inv_step: lut.inv_step,
            t_of_zero: [0, 1, 2].map(|c| -lut.lo[c] * lut.inv_step[c] - 0.5),
        };
        let corners = CornerTable::new(lut);
        let (solver, backend_notice) =
            open_solver(&calibration, &pixels, &corners, key_to_table, backend)?;
        Ok(Self {
            corners,
            key_to_table,
            pixels,
            cal: calibration,
            dark: vec![false; n],
            gx: vec![0.0; n],
            gy: vec![0.0; n],
            change: vec![0.0; n],
            height_px: vec![0.0; n],
            fill: MarkerFill::new(n),
            solver,
            backend_notice,
        })
    }

    /// The calibration.
    pub fn calibration(&self) -> &DepthCalibration {
        &self.cal
    }

    /// The backend solving the Poisson equation.
    pub fn backend(&self) -> DepthBackendKind {
        match self.solver {
            Solver::Cpu(_) => DepthBackendKind::Cpu,
            #[cfg(feature = "gpu")]
            Solver::Gpu(_) => DepthBackendKind::Gpu,
        }
    }

    /// The GPU resources created so far (on the GPU backend): a steady stream of frames
    /// creates none.
    #[cfg(feature = "gpu")]
    pub fn gpu_counters(&self) -> Option<crate::GpuCounters> {
        match &self.solver {
            Solver::Cpu(_) => None,
            Solver::Gpu(g) => Some(g.counters()),
        }
    }

    /// The GPU adapter's name (on the GPU backend).
    #[cfg(feature = "gpu")]
    pub fn adapter_name(&self) -> Option<&str> {
        match &self.solver {
            Solver::Cpu(_) => None,
            Solver::Gpu(g) => Some(g.adapter_name()),
        }
    }

    /// Why `Auto` fell back to the CPU, if it did.
    pub fn backend_notice(&self) -> Option<&str> {
        self.backend_notice.as_deref()
    }

    /// The shape of `frame`.
    pub fn process(&mut self, frame: &RgbImage) -> Result<DepthMap, DepthError> {
        let (w, h) = self.cal.frame_size();
        let mut out = DepthMap::empty(w, h, self.cal.mm_per_px, self.backend());
        self.process_into(frame, &mut out)?;
        Ok(out)
    }

    /// The shape of `frame` into `out` (resized if needed).
    pub fn process_into(&mut self, frame: &RgbImage, out: &mut DepthMap) -> Result<(), DepthError> {
        let (w, h) = self.cal.frame_size();
        if frame.dimensions() != (w, h) {
            return Err(DepthError::FrameSize {
                got_width: frame.width(),
                got_height: frame.height(),
                want_width: w,
                want_height: h,
            });
        }
        let (wu, hu) = (w as usize, h as usize);
        let n = wu * hu;
        if matches!(self.solver, Solver::Cpu(_)) {
            self.gradients(frame)?;
        }
        match &mut self.solver {
            Solver::Cpu(s) => s.solve(&self.gx, &self.gy, &mut self.height_px),
            #[cfg(feature = "gpu")]
            Solver::Gpu(g) => {
                let foreign = g.process(
                    frame.as_raw(),
                    crate::gpu::depth_lookup::DepthPlanes {
                        height_px: &mut self.height_px,
                        change: &mut self.change,
                        gx: &mut self.gx,
                        gy: &mut self.gy,
                    },
                )?;
                check_foreign(foreign, n)?;
            }
        }
        let s = self.cal.mm_per_px as f32;
        out.width = w;
        out.height = h;
        out.height_mm.resize(n, 0.0);
        out.normals.resize(n, [0.0, 0.0, -1.0]);
        out.contact.resize(n, false);
        let (max, contact_px, noise) = shape_planes(
            &self.height_px,
            &self.change,
            &self.gx,
            &self.gy,
            self.cal.untouched_change,
            s,
            out,
        );
        out.max_height_mm = max;
        out.contact_px = contact_px;
        out.noise_mm = noise;
        out.mm_per_px = self.cal.mm_per_px;
        out.backend = self.backend();
        Ok(())
    }

    /// Gradients (px per px) and colour change per pixel, markers filled (the CPU backend).
    fn gradients(&mut self, frame: &RgbImage) -> Result<(), DepthError> {
        let (w, h) = self.cal.frame_size();
        let (wu, hu) = (w as usize, h as usize);
        let foreign = key_gradients(
            frame.as_raw(),
            &self.pixels,
            &self.corners,
            self.key_to_table,
            KeyPlanes {
                dark: &mut self.dark,
                change: &mut self.change,
                gx: &mut self.gx,
                gy: &mut self.gy,
            },
        );
        check_foreign(foreign, wu * hu)?;
        if self.cal.marker_ratio > 0.0 {
            fill_markers(
                &self.dark,
                &mut self.gx,
                &mut self.gy,
                &mut self.change,
                wu,
                hu,
                self.cal.fill_radius_px as usize,
                &mut self.fill,
            );
        }
        Ok(())
    }
}

/// A frame of `n` pixels of which `foreign` change by more than [`FOREIGN_CHANGE`] is not of
/// the calibrated sensor when they are more than [`FOREIGN_FRACTION`] of it.
fn check_foreign(foreign: usize, n: usize) -> Result<(), DepthError> {
    if foreign as f32 > FOREIGN_FRACTION * n as f32 {
        return Err(DepthError::ForeignFrame {
            changed_percent: 100.0 * foreign as f32 / n as f32,
            limit: 100.0 * FOREIGN_CHANGE,
        });
    }
    Ok(())
}

/// Pixels per block of [`shape_planes`]' sums: partial sums in f32 lanes over a block, then
/// added in f64 (a block's f32 sum of heights of a few px keeps about 1e-6 px).
const SUM_BLOCK: usize = 64;

multiversion! {
    /// The height map (mm, `(height_px - baseline) * mm_per_px`), normals and contact mask of
    /// `out` from the solved height (px) and gradients; returns the largest height, the
    /// pixels in contact and the noise (RMS height of the untouched pixels, those changing by
    /// less than `untouched_change`), mm. Baseline: the untouched pixels sit at 0; with none
    /// untouched (a plate over the whole gel) the shallowest pixel does. Lane sums in blocks,
    /// so that the compiler vectorises them.
    fn shape_planes(
        height_px: &[f32],
        change: &[f32],
        gx: &[f32],
        gy: &[f32],
        untouched_change: f32,
        mm_per_px: f32,
        out: &mut DepthMap,
    ) -> (f32, usize, f32) {
        const L: usize = 8;
        let n = height_px.len();
        // Sum and count of untouched heights, smallest height.
        let (mut sum, mut cnt) = (0.0f64, 0usize);
        let mut min = [f32::INFINITY; L];
        for (hb, cb) in height_px.chunks(SUM_BLOCK).zip(change.chunks(SUM_BLOCK)) {
            let mut acc = [0.0f32; L];
            let mut c = [0u32; L];
            for (hs, cs) in hb.chunks(L).zip(cb.chunks(L)) {
                for l in 0..hs.len() {
                    let u = cs[l] < untouched_change;
                    acc[l] += if u { hs[l] } else { 0.0 };
                    c[l] += u as u32;
                    min[l] = if hs[l] < min[l] { hs[l] } else { min[l] };
                }
            }
            sum += acc.iter().map(|&v| v as f64).sum::<f64>();
            cnt += c.iter().sum::<u32>() as usize;
        }
        let min = min.iter().fold(f32::INFINITY, |a, &b| a.min(b));
        let baseline = if cnt > 0 { (sum / cnt as f64) as f32 } else { min };
        let mut sq = 0.0f64;
        for ((hb, cb), ob) in height_px
            .chunks(SUM_BLOCK)
            .zip(change.chunks(SUM_BLOCK))
            .zip(out.height_mm.chunks_mut(SUM_BLOCK))
        {
            let mut acc = [0.0f32; L];
            for ((hs, cs), os) in hb.chunks(L).zip(cb.chunks(L)).zip(ob.chunks_mut(L)) {
                for l in 0..hs.len() {
                    let v = (hs[l] - baseline) * mm_per_px;
                    os[l] = v;
                    acc[l] += if cs[l] < untouched_change { v * v } else { 0.0 };
                }
            }
            sq += acc.iter().map(|&v| v as f64).sum::<f64>();
        }
        let noise = if cnt > 0 { (sq / cnt as f64).sqrt() as f32 } else { 0.0 };
        let contact_thr = (CONTACT_NOISE_MULTIPLE * noise).max(MIN_CONTACT_DEPTH_PX * mm_per_px);
        let mut max = [0.0f32; L];
        let mut contact_px = 0usize;
        for (i, ((v, c), nrm)) in out
            .height_mm
            .iter()
            .zip(out.contact.iter_mut())
            .zip(out.normals.iter_mut())
            .enumerate()
        {
            let l = i % L;
            max[l] = if *v > max[l] { *v } else { max[l] };
            *c = *v > contact_thr;
            contact_px += *c as usize;
            let (p, q) = (gx[i], gy[i]);
            let inv = 1.0 / (1.0 + p * p + q * q).sqrt();
            *nrm = [p * inv, q * inv, -inv];
        }
        debug_assert_eq!(out.height_mm.len(), n);
        (max.iter().fold(0.0f32, |a, &b| a.max(b)), contact_px, noise)
    }
}

fn open_solver(
    cal: &DepthCalibration,
    pixels: &PixelKeys,
    corners: &CornerTable,
    key_to_table: KeyToTable,
    backend: BackendChoice,
) -> Result<(Solver, Option<String>), DepthError> {
    let (w, h) = cal.frame_size();
    let cpu = || Solver::Cpu(PoissonSolver::new(w as usize, h as usize));
    #[cfg(not(feature = "gpu"))]
    let _ = (pixels, corners, key_to_table);
    match backend {
        BackendChoice::Cpu => Ok((cpu(), None)),
        #[cfg(feature = "gpu")]
        BackendChoice::Gpu | BackendChoice::Auto => {
            use crate::gpu::depth_lookup::{DepthLookupTables, GpuDepth};
            use crate::gpu::{AdapterPolicy, GpuContext};
            let policy = if backend == BackendChoice::Auto {
                AdapterPolicy::HardwareUnlessNamed
            } else {
                AdapterPolicy::Any
            };
            let tables = DepthLookupTables {
                pixels,
                corners,
                key_to_table,
                fill_radius: (cal.marker_ratio > 0.0).then_some(cal.fill_radius_px),
            };
            let opened =
                GpuContext::open(policy).and_then(|ctx| GpuDepth::new(Arc::new(ctx), w, h, tables));
            match opened {
                Ok(g) => Ok((Solver::Gpu(Box::new(g)), None)),
                Err(e) if backend == BackendChoice::Auto => {
                    Ok((cpu(), Some(format!("depth on the CPU: {e}"))))
                }
                Err(e) => Err(e.into()),
            }
        }
        #[cfg(not(feature = "gpu"))]
        BackendChoice::Gpu => Err(DepthError::Backend(crate::TacflowError::NoAdapter(
            "tacflow was built without its `gpu` feature".into(),
        ))),
        #[cfg(not(feature = "gpu"))]
        BackendChoice::Auto => Ok((
            cpu(),
            Some("depth on the CPU: tacflow was built without its `gpu` feature".into()),
        )),
    }
}

/// A sphere fitted to a height map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereFit {
    /// Centre, image x and y, px.
    pub center_px: [f64; 2],
    /// Radius, mm.
    pub radius_mm: f64,
    /// RMS distance of the fitted points from the sphere, mm.
    pub rms_mm: f64,
    /// Points fitted.
    pub points: usize,
}

/// The fraction of the largest height above which [`fit_sphere`] takes points: the cap's
/// upper part, clear of the contact's blurred rim.
pub const SPHERE_FIT_MIN_HEIGHT_FRACTION: f32 = 0.3;

/// The least-squares sphere (algebraic fit, then its RMS) through the contact pixels of `map`
/// higher than [`SPHERE_FIT_MIN_HEIGHT_FRACTION`] of its largest height; `None` with fewer than
/// 10 such pixels.
pub fn fit_sphere(map: &DepthMap) -> Option<SphereFit> {
    let s = map.mm_per_px;
    let w = map.width as usize;
    let thr = SPHERE_FIT_MIN_HEIGHT_FRACTION * map.max_height_mm;
    let pts: Vec<[f64; 3]> = (0..map.height_mm.len())
        .filter(|&i| map.contact[i] && map.height_mm[i] > thr)
        .map(|i| {
            [
                (i % w) as f64 * s,
                (i / w) as f64 * s,
                // The surface is pushed in: a point of the ball is at z = -h.
                -map.height_mm[i] as f64,
            ]
        })
        .collect();
    if pts.len() < 10 {
        return None;
    }
    // x^2 + y^2 + z^2 = 2 a x + 2 b y + 2 c z + d, linear in (a, b, c, d).
    let n = pts.len() as f64;
    let mean = [0, 1, 2].map(|k| pts.iter().map(|p| p[k]).sum::<f64>() / n);
    let mut ata = small_solve::Mat4::default();
    let mut atb = [0.0f64; 4];
    for p in &pts {
        let q = [p[0] - mean[0], p[1] - mean[1], p[2] - mean[2]];
        let row = [2.0 * q[0], 2.0 * q[1], 2.0 * q[2], 1.0];
        let rhs = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
        for a in 0..4 {
            atb[a] += row[a] * rhs;
            for b in 0..4 {
                ata.0[a][b] += row[a] * row[b];
            }
        }
    }
    let sol = ata.solve(atb)?;
    let c = [sol[0] + mean[0], sol[1] + mean[1], sol[2] + mean[2]];
    let r2 = sol[3] + sol[0] * sol[0] + sol[1] * sol[1] + sol[2] * sol[2];
    if r2.is_nan() || r2 <= 0.0 {
        return None;
    }
    let r = r2.sqrt();
    let rms = (pts
        .iter()
        .map(|p| {
            let d = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
            (d - r).powi(2)
        })
        .sum::<f64>()
        / n)
        .sqrt();
    Some(SphereFit {
        center_px: [c[0] / s, c[1] / s],
        radius_mm: r,
        rms_mm: rms,
        points: pts.len(),
    })
}

/// A 4 x 4 solve by Gaussian elimination with partial pivoting (the core crate has no linear
/// algebra dependency).
mod small_solve {
    #[derive(Default)]
    pub(super) struct Mat4(pub(super) [[f64; 4]; 4]);

    impl Mat4 {
        // Rows `row` and `col` of one array are read and written together: indices read best.
        #[allow(clippy::needless_range_loop)]
        pub(super) fn solve(mut self, mut b: [f64; 4]) -> Option<[f64; 4]> {
            let a = &mut self.0;
            for col in 0..4 {
                let piv = (col..4).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
                if a[piv][col].abs() < 1e-12 {
                    return None;
                }
                a.swap(col, piv);
                b.swap(col, piv);
                for row in col + 1..4 {
                    let f = a[row][col] / a[col][col];
                    for k in col..4 {
                        a[row][k] -= f * a[col][k];
                    }
                    b[row] -= f * b[col];
                }
            }
            let mut x = [0.0; 4];
            for row in (0..4).rev() {
                let s: f64 = (row + 1..4).map(|k| a[row][k] * x[k]).sum();
                x[row] = (b[row] - s) / a[row][row];
            }
            Some(x)
        }
    }
}
