//! The wrist F/T sensor model (a Leptrino FFS055YA501U6 as in the paper: +-500 N, +-4 N m rated,
//! resolution 1/2000 of rated, 200 Hz).
//!
//! reading = quantise(true wrench at the sensor + cable bias + white noise), sensor frame.
//!
//! - The true wrench is the physics' gel wrench on the gripper, moved to the sensor origin by the
//!   inverse of paper eq. 2 ([`FtMount::wrench_at_sensor`]).
//! - Cable bias: the sensor cable bends as the wrist turns away from the pose where the offset
//!   was taken and pulls on the tool side with a torque `-k_cable * phi` (sensor frame), `phi`
//!   the rotation vector from the offset pose to now. It is zero in the offset pose, so the
//!   offset does not remove it.
//! - Noise and bias levels are **stated assumptions** ([`FtNoise::STATED`]), not fitted to the
//!   paper's results; `tacflow reproduce --ft-noise-sweep` shows how the outcome depends on them.

use tacflow::synth::SplitMix64;
use tacflow_control::{Ee, FtMount, FtSensor, Rot, Wrench, V3};

/// Rated torque, N m.
pub const RATED_TORQUE_NM: f64 = 4.0;
/// Rated force, N.
pub const RATED_FORCE_N: f64 = 500.0;
/// Resolution as a fraction of the rated range.
pub const RESOLUTION: f64 = 1.0 / 2000.0;

/// Noise and bias of the F/T sensor model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FtNoise {
    /// White noise on each force component, N (standard deviation).
    pub force_sigma_n: f64,
    /// White noise on each torque component, N m (standard deviation).
    pub torque_sigma_nm: f64,
    /// Cable torque per radian of wrist rotation from the offset pose, N m/rad.
    pub cable_nm_per_rad: f64,
}

impl FtNoise {
    /// The stated assumptions: noise of about one resolution step (0.25 N, 0.002 N m: a
    /// strain-gauge sensor of this class is noisy at about its resolution), and a cable that
    /// pulls back with 0.2 N m per radian of wrist turn (a 6 mm sensor cable clamped about 0.2 m
    /// from the wrist; an order-of-magnitude estimate).
    pub const STATED: FtNoise = FtNoise {
        force_sigma_n: 0.25,
        torque_sigma_nm: 0.002,
        cable_nm_per_rad: 0.2,
    };
    /// Every level multiplied by `s` (for sweeps; 0 gives [`FtNoise::NONE`]).
    pub fn scaled(self, s: f64) -> FtNoise {
        FtNoise {
            force_sigma_n: self.force_sigma_n * s,
            torque_sigma_nm: self.torque_sigma_nm * s,
            cable_nm_per_rad: self.cable_nm_per_rad * s,
        }
    }
    /// An ideal sensor (still quantised).
    pub const NONE: FtNoise = FtNoise {
        force_sigma_n: 0.0,
        torque_sigma_nm: 0.0,
        cable_nm_per_rad: 0.0,
    };
}

fn quantise(v: f64, step: f64, rated: f64) -> f64 {
    ((v / step).round() * step).clamp(-rated, rated)
}

/// The sensor model.
#[derive(Clone, Debug)]
pub struct FtSensorModel {
    /// Where the sensor sits relative to the EE.
    pub mount: FtMount,
    /// Its noise and cable model.
    pub noise: FtNoise,
    /// The wrist orientation where the offset is taken (the hold pose).
    pub offset_pose: Rot<tacflow_control::Base, Ee>,
    rng: SplitMix64,
}

impl FtSensorModel {
    /// A sensor whose offset is taken in `offset_pose`; `seed` seeds its noise.
    pub fn new(
        mount: FtMount,
        noise: FtNoise,
        offset_pose: Rot<tacflow_control::Base, Ee>,
        seed: u64,
    ) -> Self {
        Self {
            mount,
            noise,
            offset_pose,
            rng: SplitMix64(seed),
        }
    }

    /// One reading (sensor frame, N, N m) for the true external wrench at the force application
    /// point (EE frame) and the current EE orientation.
    pub fn read(
        &mut self,
        at_ee: &Wrench<Ee>,
        ee_in_base: &Rot<tacflow_control::Base, Ee>,
    ) -> Wrench<FtSensor> {
        let mut w = self.mount.wrench_at_sensor(at_ee);
        // Rotation from the offset pose, EE frame, then sensor frame.
        let turn = (self.offset_pose.inverse() * *ee_in_base).q.scaled_axis();
        let turn_ee = V3::<Ee>::from_vector(turn);
        let turn_ft: V3<FtSensor> = self.mount.ee_from_ft.inverse() * turn_ee;
        w.torque = w.torque - turn_ft * self.noise.cable_nm_per_rad;
        let fs = RATED_FORCE_N * RESOLUTION;
        let ts = RATED_TORQUE_NM * RESOLUTION;
        let n = self.noise;
        let mut r = || self.rng.normal();
        let f = w.force.v;
        let t = w.torque.v;
        Wrench::new(
            V3::new(
                quantise(f.x + n.force_sigma_n * r(), fs, RATED_FORCE_N),
                quantise(f.y + n.force_sigma_n * r(), fs, RATED_FORCE_N),
                quantise(f.z + n.force_sigma_n * r(), fs, RATED_FORCE_N),
            ),
            V3::new(
                quantise(t.x + n.torque_sigma_nm * r(), ts, RATED_TORQUE_NM),
                quantise(t.y + n.torque_sigma_nm * r(), ts, RATED_TORQUE_NM),
                quantise(t.z + n.torque_sigma_nm * r(), ts, RATED_TORQUE_NM),
            ),
        )
    }
}
