//! The admittance law `v_ee = k (w_current - w_target)` (paper eq. 1).
//!
//! - `w_target = (0, 0, F_tz, 0, 0, 0)`: force `(0, 0, F_tz)` in the **base** frame, where the
//!   paper defines it (the desk's reaction when pressing with F_tz = 5 N), zero torque about the
//!   force application point.
//! - The force error is taken in the base frame, the torque error in the EE frame; the twist is
//!   returned in the EE frame (linear part: velocity of the force application point).
//! - `k` is diagonal with positive entries: the EE yields to the external wrench. Pressing too
//!   little (`F_z < F_tz`) gives `v_z < 0` in the base frame (down); an external torque about an
//!   axis turns the EE about that same axis, which is the direction of corrective rotation (see
//!   [`crate`]).
//! - A dead band per component: `e - clamp(e, -b, b)` (continuous, zero inside the band), then
//!   the gains, then the linear and the angular parts are each scaled down to their speed limit
//!   (direction kept).

use nalgebra::Vector3;

use super::frames::{Base, Ee, Rot, Twist, Wrench, V3};

/// Diagonal admittance gains, one set for all objects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdmittanceGains {
    /// Linear gain per base-frame axis, m/s per N.
    pub force_m_s_per_n: Vector3<f64>,
    /// Angular gain per EE-frame axis (roll x, pitch y, yaw z), rad/s per N m. Yaw defaults to
    /// 0: the paper corrects roll and pitch only, and the tactile features do not see yaw.
    pub torque_rad_s_per_nm: Vector3<f64>,
}

impl Default for AdmittanceGains {
    fn default() -> Self {
        Self {
            force_m_s_per_n: Vector3::new(0.001, 0.001, 0.001),
            torque_rad_s_per_nm: Vector3::new(1.0, 1.0, 0.0),
        }
    }
}

/// Settings of the admittance law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdmittanceConfig {
    /// F_tz, N: the pushing force held during placing (paper: 5 N).
    pub target_force_n: f64,
    /// The diagonal gains `k`.
    pub gains: AdmittanceGains,
    /// Dead band on each force error component, N.
    pub force_dead_band_n: f64,
    /// Dead band on each torque error component, N m.
    pub torque_dead_band_nm: f64,
    /// Limit on the norm of the linear velocity, m/s.
    pub max_linear_m_s: f64,
    /// Limit on the norm of the angular velocity, rad/s.
    pub max_angular_rad_s: f64,
}

impl Default for AdmittanceConfig {
    fn default() -> Self {
        Self {
            target_force_n: 5.0,
            gains: AdmittanceGains::default(),
            force_dead_band_n: 0.2,
            torque_dead_band_nm: 0.002,
            max_linear_m_s: 0.01,
            max_angular_rad_s: 0.2,
        }
    }
}

/// `e - clamp(e, -band, band)`: zero inside the band, continuous outside. A negative or NaN
/// band counts as zero.
pub fn dead_band(e: f64, band: f64) -> f64 {
    let b = if band > 0.0 { band } else { 0.0 };
    e - e.clamp(-b, b)
}

fn dead_band_v<F: super::frames::Frame>(v: &V3<F>, band: f64) -> V3<F> {
    V3::new(
        dead_band(v.x(), band),
        dead_band(v.y(), band),
        dead_band(v.z(), band),
    )
}

/// The wrench error `w_current - w_target`, force in the base frame (N), torque about the force
/// application point in the EE frame (N m).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct WrenchError {
    /// Force error, base frame, N.
    pub force_base: V3<Base>,
    /// Torque error about the force application point, EE frame, N m.
    pub torque_ee: V3<Ee>,
}

impl AdmittanceConfig {
    /// The target force `(0, 0, F_tz)`, base frame, N.
    pub fn target_force_base(&self) -> V3<Base> {
        V3::new(0.0, 0.0, self.target_force_n)
    }

    /// `w_current - w_target` for a wrench at the force application point (EE frame) and the EE
    /// orientation.
    pub fn error(&self, w_ee: &Wrench<Ee>, ee_in_base: &Rot<Base, Ee>) -> WrenchError {
        WrenchError {
            force_base: *ee_in_base * w_ee.force - self.target_force_base(),
            torque_ee: w_ee.torque,
        }
    }

    /// The commanded twist (EE frame) for a wrench error: dead band, gains, speed limits.
    pub fn twist_for_error(&self, e: &WrenchError, ee_in_base: &Rot<Base, Ee>) -> Twist<Ee> {
        let g = &self.gains;
        let v_base = dead_band_v(&e.force_base, self.force_dead_band_n)
            .component_mul(&g.force_m_s_per_n)
            .clamp_norm(self.max_linear_m_s.max(0.0));
        let w_ee = dead_band_v(&e.torque_ee, self.torque_dead_band_nm)
            .component_mul(&g.torque_rad_s_per_nm)
            .clamp_norm(self.max_angular_rad_s.max(0.0));
        Twist::new(ee_in_base.inverse() * v_base, w_ee)
    }

    /// Paper eq. 1: `v_ee = k (w_current - w_target)`, EE frame, m/s and rad/s.
    pub fn twist(&self, w_ee: &Wrench<Ee>, ee_in_base: &Rot<Base, Ee>) -> Twist<Ee> {
        self.twist_for_error(&self.error(w_ee, ee_in_base), ee_in_base)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dead_band_is_continuous_and_zero_inside() {
        assert_eq!(dead_band(0.1, 0.2), 0.0);
        assert_eq!(dead_band(-0.2, 0.2), 0.0);
        assert!((dead_band(0.5, 0.2) - 0.3).abs() < 1e-15);
        assert!((dead_band(-0.5, 0.2) + 0.3).abs() < 1e-15);
        assert_eq!(dead_band(0.5, -1.0), 0.5);
        assert_eq!(dead_band(0.5, f64::NAN), 0.5);
    }

    #[test]
    fn pressing_too_little_moves_down_too_much_moves_up() {
        let c = AdmittanceConfig::default();
        let r = Rot::identity();
        let light = c.twist(&Wrench::new(V3::new(0.0, 0.0, 2.0), V3::zeros()), &r);
        assert!(light.linear.z() < 0.0);
        let hard = c.twist(&Wrench::new(V3::new(0.0, 0.0, 8.0), V3::zeros()), &r);
        assert!(hard.linear.z() > 0.0);
        // k (3 N - 0.2 N dead band) = 0.001 * 2.8 m/s.
        assert!((hard.linear.z() - 0.0028).abs() < 1e-12);
    }

    #[test]
    fn torque_turns_about_the_same_axis_and_is_clamped() {
        let c = AdmittanceConfig::default();
        let r = Rot::identity();
        let t = c.twist(
            &Wrench::new(V3::new(0.0, 0.0, 5.0), V3::new(0.05, -0.03, 0.0)),
            &r,
        );
        assert!(t.angular.x() > 0.0 && t.angular.y() < 0.0);
        assert_eq!(t.linear.v, Vector3::zeros());
        let big = c.twist(
            &Wrench::new(V3::new(0.0, 0.0, 500.0), V3::new(3.0, 4.0, 0.0)),
            &r,
        );
        assert!((big.angular.norm() - c.max_angular_rad_s).abs() < 1e-12);
        assert!((big.linear.norm() - c.max_linear_m_s).abs() < 1e-12);
        // Direction kept by the clamp.
        assert!((big.angular.x() / big.angular.y() - 2.998 / 3.998).abs() < 1e-9);
    }

    #[test]
    fn target_is_in_the_base_frame() {
        // EE rolled by 0.2 rad: the EE-frame force that is (0, 0, 5) N in the base frame gives
        // no linear motion.
        let c = AdmittanceConfig::default();
        let r: Rot<Base, Ee> = Rot::from_euler_angles(0.2, 0.0, 0.0);
        let f_ee = r.inverse() * V3::<Base>::new(0.0, 0.0, 5.0);
        let t = c.twist(&Wrench::new(f_ee, V3::zeros()), &r);
        assert!(t.is_zero(), "{t:?}");
    }
}
