//! The wrist F/T sensor model: the paper's Leptrino FFS055YA501U6 (section V-A: +-500 N,
//! +-4 N m rated, resolution 1/2000 of rated, 200 Hz), and the cable that crosses it.
//!
//! reading = quantise(true wrench at the sensor + cable wrench + white noise), sensor frame.
//!
//! - The true wrench is the physics' gel wrench on the gripper, moved to the sensor origin by the
//!   inverse of paper eq. 2 ([`FtMount::wrench_at_sensor`]).
//! - **Noise against a large rated range** (the paper's first cause). The paper gives the
//!   sensor's range and resolution but no noise figure, and we found none published; the noise
//!   is **derived from the stated resolution**: white, one resolution step per component
//!   (standard deviation 0.25 N and 0.002 N m, [`FtNoise::STATED`]), i.e. the sensor resolves
//!   what it is specified to resolve and no better. The rated range is what makes it large
//!   against placing: the sensor sits [`FtMount`]'s 0.1 m above the force application point, so
//!   its force noise alone is 0.25 N x 0.1 m = 0.025 N m of torque at the fingertips, about
//!   half the torque a 5 N press on a 10 mm lever makes.
//! - **Cable tension that changes with the robot's pose** (the second cause): [`CableModel`],
//!   an elastic cable from the gripper (tool side of the sensor) to a clamp on the arm. Its
//!   pull at the pose where the offset is taken is removed with the offset; every move from
//!   that pose (the descent, the corrective turn) changes it, and the reading with it.
//!
//! Every level is a stated assumption or derivation, none fitted to the paper's results;
//! `tacflow reproduce --ft-noise-sweep` and `--ft-cable-sweep` show how the outcome depends on
//! them.

use tacflow::SplitMix64;
use tacflow_control::{Base, Ee, FtMount, FtSensor, Rot, Wrench, V3};

/// Rated torque, N m (the paper, section V-A).
pub const RATED_TORQUE_NM: f64 = 4.0;
/// Rated force, N (the paper, section V-A).
pub const RATED_FORCE_N: f64 = 500.0;
/// Resolution as a fraction of the rated range (the paper: "+-1/2000").
pub const RESOLUTION: f64 = 1.0 / 2000.0;
/// Standard gravity, m/s^2.
const G: f64 = 9.81;

/// Noise and cable level of the F/T sensor model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FtNoise {
    /// White noise on each force component, N (standard deviation).
    pub force_sigma_n: f64,
    /// White noise on each torque component, N m (standard deviation).
    pub torque_sigma_nm: f64,
    /// Multiplies the stated cable's stiffness and weight ([`CableModel::STATED`]); 0: no
    /// cable.
    pub cable_scale: f64,
}

impl FtNoise {
    /// Derived from the paper's resolution (module docs): one step of rated / 2000 on each
    /// component, 500 N / 2000 = 0.25 N and 4 N m / 2000 = 0.002 N m; the stated cable.
    pub const STATED: FtNoise = FtNoise {
        force_sigma_n: RATED_FORCE_N * RESOLUTION,
        torque_sigma_nm: RATED_TORQUE_NM * RESOLUTION,
        cable_scale: 1.0,
    };
    /// Noise and cable multiplied by `s` (0 gives [`FtNoise::NONE`]).
    pub fn scaled(self, s: f64) -> FtNoise {
        self.noise_scaled(s).cable_scaled(s)
    }
    /// Only the white noise multiplied by `s`.
    pub fn noise_scaled(self, s: f64) -> FtNoise {
        FtNoise {
            force_sigma_n: self.force_sigma_n * s,
            torque_sigma_nm: self.torque_sigma_nm * s,
            ..self
        }
    }
    /// Only the cable multiplied by `s`.
    pub fn cable_scaled(self, s: f64) -> FtNoise {
        FtNoise {
            cable_scale: self.cable_scale * s,
            ..self
        }
    }
    /// An ideal sensor (still quantised), no cable.
    pub const NONE: FtNoise = FtNoise {
        force_sigma_n: 0.0,
        torque_sigma_nm: 0.0,
        cable_scale: 0.0,
    };
}

/// The cable crossing the F/T sensor: the gripper's cables (the two GelSight Minis' USB cables
/// and the gripper's own) leave the gripper body below the sensor and run up along the wrist to
/// a clamp on the arm, so whatever they pull with acts on the tool side and the sensor reads
/// it.
///
/// Model: an elastic beam (Euler-Bernoulli, bending stiffness `EI`) of free length `L`,
/// clamped at the arm and held at the gripper, straight along the wrist axis at the offset pose
/// (EE -z from the clamp down to the gripper). The clamp is taken as fixed in the base frame
/// while placing (the wrist moves millimetres and degrees; the arm's links carrying the clamp
/// move less). When the gripper end moves by `delta` (m, base frame) and turns by `phi` (rad,
/// rotation vector) from the offset pose, the end's stiffness is the clamped beam's
/// (`u` the cable's direction at the gripper end, `s = phi x u` the change of its slope):
///
/// ```text
/// force needed  F =  12 EI / L^3 delta  -  6 EI / L^2 s
/// moment needed M = -6 EI / L^2 (u x delta)  +  4 EI / L phi_perp  +  GJ / L (phi . u) u
/// ```
///
/// and the cable acts on the gripper with `-F` at its end and `-M`: it **resists every move
/// from the offset pose** (turning the wrist by +theta about EE x reads a torque of sign
/// -theta about EE x; lowering it reads an upward force). Translation along `u` is given the
/// lateral stiffness too (a cable that loops to its clamp bends whichever way it is pushed).
/// Its weight (half the free span, carried at the gripper end) is a constant base-frame force,
/// so it too reads differently once the wrist turns; a gravity compensation of the gripper's
/// rigid mass (assumed exact) does not remove it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CableModel {
    /// Where the cable leaves the gripper, EE frame, m.
    pub attach_in_ee_m: [f64; 3],
    /// Free length from the gripper to the clamp on the arm, m.
    pub free_length_m: f64,
    /// Bending stiffness of the bundle, N m^2.
    pub bending_stiffness_nm2: f64,
    /// Torsional over bending stiffness, GJ / EI (dimensionless).
    pub torsion_ratio: f64,
    /// Mass per length of the bundle, kg/m.
    pub mass_per_m_kg: f64,
}

impl CableModel {
    /// The stated cable (assumptions, order of magnitude; none fitted):
    ///
    /// | quantity | value | why |
    /// |---|---|---|
    /// | bundle | 3 cables of 4.5 mm | two GelSight Mini USB cables and the gripper's |
    /// | `EI` | 3e-3 N m^2 | 1e-3 per cable: a 4.5 mm PVC jacket (E ~ 30 MPa) gives `E pi d^4 / 64` ~ 6e-4, the stranded conductors about as much again |
    /// | `L` | 0.15 m | gripper to the first cable clamp on the last link |
    /// | leaves the gripper | 30 mm behind the grasp axis (EE -x), 60 mm above the fingertips | 40 mm below the sensor (0.1 m up) |
    /// | `GJ / EI` | 1 / (1 + nu), nu = 0.4 | isotropic jacket |
    /// | mass | 0.03 kg/m | 10 g/m per cable |
    ///
    /// End stiffnesses: 12 EI / L^3 = 10.7 N/m, 6 EI / L^2 = 0.80 N/rad, 4 EI / L =
    /// 0.080 N m/rad; a 0.17 rad (10 degree) turn of the wrist about EE x reads about
    /// 0.2 N m/rad x 0.17 rad ~ 0.04 N m at the fingertips (see the test).
    pub const STATED: CableModel = CableModel {
        attach_in_ee_m: [-0.03, 0.0, 0.06],
        free_length_m: 0.15,
        bending_stiffness_nm2: 3e-3,
        torsion_ratio: 1.0 / 1.4,
        mass_per_m_kg: 0.03,
    };

    /// The wrench the cable applies to the gripper, about the EE origin, EE frame (N, N m),
    /// with the EE at `now` and the cable relaxed at `hold` (the offset pose), stiffness and
    /// weight multiplied by `scale`.
    pub fn wrench_on_gripper(&self, hold: &EePose, now: &EePose, scale: f64) -> Wrench<Ee> {
        if scale == 0.0 {
            return Wrench::zeros();
        }
        let ei = self.bending_stiffness_nm2 * scale;
        let l = self.free_length_m;
        let k_t = 12.0 * ei / l.powi(3);
        let k_c = 6.0 * ei / l.powi(2);
        let k_r = 4.0 * ei / l;
        let k_tor = self.torsion_ratio * ei / l;
        let a_ee = V3::<Ee>::new(
            self.attach_in_ee_m[0],
            self.attach_in_ee_m[1],
            self.attach_in_ee_m[2],
        );
        let attach = |p: &EePose| (p.position_m + p.rotation * a_ee).v;
        let delta = attach(now) - attach(hold);
        // Base-frame rotation vector from the hold pose to now.
        let phi = (now.rotation.q * hold.rotation.q.inverse()).scaled_axis();
        // The cable runs from the clamp down the wrist to the gripper: EE -z at the hold.
        let u = (hold.rotation * V3::<Ee>::new(0.0, 0.0, -1.0)).v;
        let s = phi.cross(&u);
        let phi_u = phi.dot(&u);
        let phi_perp = phi - u * phi_u;
        let f_needed = delta * k_t - s * k_c;
        let m_needed = -u.cross(&delta) * k_c + phi_perp * k_r + u * (phi_u * k_tor);
        let weight = nalgebra::Vector3::new(0.0, 0.0, -0.5 * self.mass_per_m_kg * scale * l * G);
        let f_base = -f_needed + weight;
        let m_base = -m_needed;
        // About the EE origin, then EE frame.
        let lever = attach(now) - now.position_m.v;
        let t_base = m_base + lever.cross(&f_base);
        let to_ee = now.rotation.inverse();
        Wrench::new(
            to_ee * V3::<Base>::from_vector(f_base),
            to_ee * V3::<Base>::from_vector(t_base),
        )
    }
}

/// The EE (force application point) pose in the base frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EePose {
    /// Orientation.
    pub rotation: Rot<Base, Ee>,
    /// Position, m.
    pub position_m: V3<Base>,
}

fn quantise(v: f64, step: f64, rated: f64) -> f64 {
    ((v / step).round() * step).clamp(-rated, rated)
}

/// The sensor model.
#[derive(Clone, Debug)]
pub struct FtSensorModel {
    /// Where the sensor sits relative to the EE.
    pub mount: FtMount,
    /// Its noise and cable level.
    pub noise: FtNoise,
    /// The cable crossing it.
    pub cable: CableModel,
    /// The EE pose where the offset is taken (the hold pose): the cable is relaxed there.
    pub offset_pose: EePose,
    rng: SplitMix64,
}

impl FtSensorModel {
    /// A sensor with the stated cable whose offset is taken at `offset_pose`; `seed` seeds its
    /// noise.
    pub fn new(mount: FtMount, noise: FtNoise, offset_pose: EePose, seed: u64) -> Self {
        Self {
            mount,
            noise,
            cable: CableModel::STATED,
            offset_pose,
            rng: SplitMix64(seed),
        }
    }

    /// The cable's wrench on the gripper with the EE at `ee`, about the EE origin, EE frame
    /// (N, N m).
    pub fn cable_wrench(&self, ee: &EePose) -> Wrench<Ee> {
        self.cable
            .wrench_on_gripper(&self.offset_pose, ee, self.noise.cable_scale)
    }

    /// One reading (sensor frame, N, N m) for the true external wrench of the object at the
    /// force application point (EE frame) with the EE at `ee`.
    pub fn read(&mut self, at_ee: &Wrench<Ee>, ee: &EePose) -> Wrench<FtSensor> {
        let total = *at_ee + self.cable_wrench(ee);
        let w = self.mount.wrench_at_sensor(&total);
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
