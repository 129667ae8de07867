//! Typed coordinate frames, vectors, rotations, wrenches and twists.
//!
//! Every vector carries the frame it is expressed in as a zero-sized type parameter, so that a
//! force in the F/T sensor frame cannot be added to one in the end-effector frame by mistake;
//! the only way between frames is a [`Rot`] whose type says which way it maps.
//!
//! # The frames
//! - [`Base`]: the robot base. Origin at the base of the arm, z up (against gravity, along the
//!   desk normal). The descend motion is along -z of this frame.
//! - [`Ee`]: the end-effector frame. Origin at the *force application point*, the middle of the
//!   two fingertip contacts. Its axes are anchored to tactile sensor 1 (see
//!   [`tacflow::pair_features`]):
//!   - +x: sensor 1's image x (right), along the fingertip pad, parallel to the tactile x axis;
//!   - +z: sensor 1's image up (the tactile sensor frame's z), along the fingers towards the
//!     wrist, so it points up when the gripper points down at the desk;
//!   - +y = z cross x: sensor 1's viewing direction, from finger 1 towards finger 2 (the grasp
//!     axis, the gel normal).
//!
//!   With the gripper pointing straight down and upright, the EE rotation in the base frame is
//!   a pure rotation about the base z axis. A robot whose flange frame differs (a Panda's
//!   flange z points down) composes its forward kinematics with one fixed rotation.
//! - [`Tactile`]: the tactile sensor frame of the paper. The robot base frame rotated about its
//!   z axis so that its x axis is parallel to the EE x axis (the horizontal projection of EE x
//!   when the EE is pitched), its z axis vertical. Same origin as [`Ee`] (torques in it are
//!   about the force application point). Diff (paper eq. 4) is a roll torque about its x axis.
//! - [`FtSensor`]: the wrist force/torque sensor's own frame, origin at the sensor's measuring
//!   point. Readings are the external wrench acting on the tool side (gripper, object),
//!   N and N m about that origin.
//!
//! # Units
//! Positions m, forces N, torques N m, linear velocities m/s, angular velocities rad/s,
//! angles rad.

use std::fmt;
use std::marker::PhantomData;
use std::ops::{Add, Mul, Neg, Sub};

use nalgebra::{Unit, UnitQuaternion, Vector3};

/// A coordinate frame (a zero-sized marker type).
pub trait Frame: Copy + fmt::Debug + Default + PartialEq + 'static {
    /// Short name for diagnostics.
    const NAME: &'static str;
}

/// Robot base frame: z up. See the [module docs](self).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Base;
/// End-effector frame at the force application point. See the [module docs](self).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Ee;
/// Tactile sensor frame: base rotated about z, x parallel to EE x. See the [module docs](self).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tactile;
/// Wrist F/T sensor frame. See the [module docs](self).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FtSensor;

impl Frame for Base {
    const NAME: &'static str = "base";
}
impl Frame for Ee {
    const NAME: &'static str = "ee";
}
impl Frame for Tactile {
    const NAME: &'static str = "tactile";
}
impl Frame for FtSensor {
    const NAME: &'static str = "ft_sensor";
}

/// A 3-vector expressed in frame `F`. The unit is that of the quantity it holds.
#[derive(Clone, Copy, PartialEq)]
pub struct V3<F> {
    /// The components, in `F`'s axes.
    pub v: Vector3<f64>,
    frame: PhantomData<fn() -> F>,
}

impl<F: Frame> fmt::Debug for V3<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "V3<{}>({}, {}, {})",
            F::NAME,
            self.v.x,
            self.v.y,
            self.v.z
        )
    }
}

impl<F: Frame> Default for V3<F> {
    fn default() -> Self {
        Self::zeros()
    }
}

impl<F: Frame> V3<F> {
    /// From components along `F`'s x, y, z axes.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self::from_vector(Vector3::new(x, y, z))
    }
    /// From an nalgebra vector of components in `F`.
    pub fn from_vector(v: Vector3<f64>) -> Self {
        Self {
            v,
            frame: PhantomData,
        }
    }
    /// The zero vector.
    pub fn zeros() -> Self {
        Self::from_vector(Vector3::zeros())
    }
    /// Component along `F`'s x axis.
    pub fn x(&self) -> f64 {
        self.v.x
    }
    /// Component along `F`'s y axis.
    pub fn y(&self) -> f64 {
        self.v.y
    }
    /// Component along `F`'s z axis.
    pub fn z(&self) -> f64 {
        self.v.z
    }
    /// Euclidean norm (the unit of the quantity).
    pub fn norm(&self) -> f64 {
        self.v.norm()
    }
    /// Dot product; both vectors must be in the same frame.
    pub fn dot(&self, other: &Self) -> f64 {
        self.v.dot(&other.v)
    }
    /// Cross product; both vectors must be in the same frame.
    pub fn cross(&self, other: &Self) -> Self {
        Self::from_vector(self.v.cross(&other.v))
    }
    /// True when all components are finite.
    pub fn is_finite(&self) -> bool {
        self.v.iter().all(|c| c.is_finite())
    }
    /// Component-wise product (diagonal gains).
    pub fn component_mul(&self, other: &Vector3<f64>) -> Self {
        Self::from_vector(self.v.component_mul(other))
    }
    /// Scales the vector down so that its norm is at most `max` (direction kept).
    pub fn clamp_norm(&self, max: f64) -> Self {
        let n = self.norm();
        if n > max && n > 0.0 {
            Self::from_vector(self.v * (max / n))
        } else {
            *self
        }
    }
}

impl<F: Frame> Add for V3<F> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::from_vector(self.v + o.v)
    }
}
impl<F: Frame> Sub for V3<F> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::from_vector(self.v - o.v)
    }
}
impl<F: Frame> Neg for V3<F> {
    type Output = Self;
    fn neg(self) -> Self {
        Self::from_vector(-self.v)
    }
}
impl<F: Frame> Mul<f64> for V3<F> {
    type Output = Self;
    fn mul(self, s: f64) -> Self {
        Self::from_vector(self.v * s)
    }
}

/// A rotation that maps vectors expressed in frame `From` to the same vectors expressed in frame
/// `To` (the orientation of `From` seen from `To`). Its columns are `From`'s axes in `To`.
#[derive(Clone, Copy, PartialEq)]
pub struct Rot<To, From> {
    /// The rotation as a quaternion. Meant to be unit: [`crate::PlacingController::step`]
    /// refuses a `ee_in_base` whose norm is off by more than
    /// [`crate::validate::UNIT_QUATERNION_TOLERANCE`] (nalgebra's `new_unchecked` can build one).
    pub q: UnitQuaternion<f64>,
    frames: PhantomData<fn() -> (To, From)>,
}

impl<To: Frame, From: Frame> fmt::Debug for Rot<To, From> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (r, p, y) = self.q.euler_angles();
        write!(
            f,
            "Rot<{} <- {}>(roll {r} rad, pitch {p} rad, yaw {y} rad)",
            To::NAME,
            From::NAME
        )
    }
}

impl<To: Frame, From: Frame> Default for Rot<To, From> {
    fn default() -> Self {
        Self::identity()
    }
}

impl<To: Frame, From: Frame> Rot<To, From> {
    /// From a unit quaternion mapping `From` components to `To` components.
    pub fn from_quaternion(q: UnitQuaternion<f64>) -> Self {
        Self {
            q,
            frames: PhantomData,
        }
    }
    /// No rotation (the frames' axes coincide).
    pub fn identity() -> Self {
        Self::from_quaternion(UnitQuaternion::identity())
    }
    /// Roll about x, then pitch about y, then yaw about z, all about the fixed `To` axes
    /// (nalgebra's `from_euler_angles`), rad.
    pub fn from_euler_angles(roll: f64, pitch: f64, yaw: f64) -> Self {
        Self::from_quaternion(UnitQuaternion::from_euler_angles(roll, pitch, yaw))
    }
    /// Rotation by `angle` rad about `axis` (expressed in `To`; need not be normalised). A zero
    /// or non-finite axis gives the identity.
    pub fn from_axis_angle(axis: Vector3<f64>, angle: f64) -> Self {
        match Unit::try_new(axis, 1e-12) {
            Some(a) if angle.is_finite() => {
                Self::from_quaternion(UnitQuaternion::from_axis_angle(&a, angle))
            }
            _ => Self::identity(),
        }
    }
    /// The rotation the other way, `To` to `From`.
    pub fn inverse(&self) -> Rot<From, To> {
        Rot::from_quaternion(self.q.inverse())
    }
    /// Rotation angle, rad, in [0, pi].
    pub fn angle(&self) -> f64 {
        self.q.angle()
    }
    /// `From`'s x axis expressed in `To` (a unit vector).
    pub fn axis_x(&self) -> V3<To> {
        V3::from_vector(self.q * Vector3::x())
    }
    /// `From`'s y axis expressed in `To` (a unit vector).
    pub fn axis_y(&self) -> V3<To> {
        V3::from_vector(self.q * Vector3::y())
    }
    /// `From`'s z axis expressed in `To` (a unit vector).
    pub fn axis_z(&self) -> V3<To> {
        V3::from_vector(self.q * Vector3::z())
    }
    /// True when the quaternion is finite.
    pub fn is_finite(&self) -> bool {
        self.q.coords.iter().all(|c| c.is_finite())
    }
}

impl<To: Frame, From: Frame> Mul<V3<From>> for Rot<To, From> {
    type Output = V3<To>;
    fn mul(self, v: V3<From>) -> V3<To> {
        V3::from_vector(self.q * v.v)
    }
}

impl<A: Frame, B: Frame, C: Frame> Mul<Rot<B, C>> for Rot<A, B> {
    type Output = Rot<A, C>;
    fn mul(self, r: Rot<B, C>) -> Rot<A, C> {
        Rot::from_quaternion(self.q * r.q)
    }
}

/// Force (N) and torque (N m) in frame `F`, the torque about `F`'s origin (the force application
/// point for [`Ee`] and [`Tactile`], the sensor's measuring point for [`FtSensor`]).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Wrench<F: Frame> {
    /// N.
    pub force: V3<F>,
    /// N m.
    pub torque: V3<F>,
}

impl<F: Frame> Wrench<F> {
    /// From a force (N) and a torque (N m) about `F`'s origin.
    pub fn new(force: V3<F>, torque: V3<F>) -> Self {
        Self { force, torque }
    }
    /// No force, no torque.
    pub fn zeros() -> Self {
        Self::default()
    }
    /// True when all six components are finite.
    pub fn is_finite(&self) -> bool {
        self.force.is_finite() && self.torque.is_finite()
    }
    /// The same wrench with both parts rotated into frame `To`. The reference point is not moved:
    /// only valid between frames that share an origin, or for the rotation part of eq. 2.
    pub fn rotate<To: Frame>(&self, r: &Rot<To, F>) -> Wrench<To> {
        Wrench::new(*r * self.force, *r * self.torque)
    }
}

impl<F: Frame> Add for Wrench<F> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.force + o.force, self.torque + o.torque)
    }
}
impl<F: Frame> Sub for Wrench<F> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.force - o.force, self.torque - o.torque)
    }
}

/// Linear (m/s) and angular (rad/s) velocity of the end-effector, expressed in frame `F`. The
/// linear part is the velocity of the force application point.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Twist<F: Frame> {
    /// m/s.
    pub linear: V3<F>,
    /// rad/s (right-hand rule about each axis).
    pub angular: V3<F>,
}

impl<F: Frame> Twist<F> {
    /// From a linear (m/s) and an angular (rad/s) velocity.
    pub fn new(linear: V3<F>, angular: V3<F>) -> Self {
        Self { linear, angular }
    }
    /// Standing still.
    pub fn zeros() -> Self {
        Self::default()
    }
    /// True when all six components are exactly zero.
    pub fn is_zero(&self) -> bool {
        self.linear.v == Vector3::zeros() && self.angular.v == Vector3::zeros()
    }
    /// True when all six components are finite.
    pub fn is_finite(&self) -> bool {
        self.linear.is_finite() && self.angular.is_finite()
    }
    /// The same twist expressed in frame `To` (same reference point).
    pub fn rotate<To: Frame>(&self, r: &Rot<To, F>) -> Twist<To> {
        Twist::new(*r * self.linear, *r * self.angular)
    }
}

/// The tactile sensor frame for an EE orientation: the base frame rotated about base z by the
/// heading of the EE x axis. `None` when EE x is (nearly) vertical, where the heading is
/// undefined (EE tilted by about 90 degrees).
pub fn tactile_in_base(ee_in_base: &Rot<Base, Ee>) -> Option<Rot<Base, Tactile>> {
    let x = ee_in_base.axis_x();
    let horizontal = (x.x() * x.x() + x.y() * x.y()).sqrt();
    if horizontal.is_nan() || horizontal <= 1e-6 {
        return None;
    }
    let heading = x.y().atan2(x.x());
    Some(Rot::from_axis_angle(Vector3::z(), heading))
}

/// Rotation from the tactile sensor frame to the EE frame (`None` as for [`tactile_in_base`]).
pub fn tactile_to_ee(ee_in_base: &Rot<Base, Ee>) -> Option<Rot<Ee, Tactile>> {
    tactile_in_base(ee_in_base).map(|t| ee_in_base.inverse() * t)
}

/// Tilt of the EE from upright: the angle between EE z and base z, rad, in [0, pi].
pub fn tilt_from_vertical(ee_in_base: &Rot<Base, Ee>) -> f64 {
    ee_in_base.axis_z().z().clamp(-1.0, 1.0).acos()
}

/// The EE orientation after turning with `angular_ee` (rad/s, EE frame) for `dt` s: the
/// rotation is applied about the moving EE axes (right multiplication).
pub fn integrate_rotation(
    ee_in_base: &Rot<Base, Ee>,
    angular_ee: &V3<Ee>,
    dt: f64,
) -> Rot<Base, Ee> {
    let delta = UnitQuaternion::from_scaled_axis(angular_ee.v * dt);
    Rot::from_quaternion(ee_in_base.q * delta)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn close(a: Vector3<f64>, b: Vector3<f64>) -> bool {
        (a - b).norm() < 1e-12
    }

    #[test]
    fn rotation_composes_and_inverts_by_type() {
        let a: Rot<Base, Ee> = Rot::from_axis_angle(Vector3::z(), FRAC_PI_2);
        let v = V3::<Ee>::new(1.0, 0.0, 0.0);
        let in_base: V3<Base> = a * v;
        assert!(close(in_base.v, Vector3::new(0.0, 1.0, 0.0)));
        let back: V3<Ee> = a.inverse() * in_base;
        assert!(close(back.v, v.v));
        let b: Rot<Ee, FtSensor> = Rot::from_axis_angle(Vector3::x(), FRAC_PI_2);
        let c: Rot<Base, FtSensor> = a * b;
        let f = V3::<FtSensor>::new(0.0, 1.0, 0.0);
        assert!(close((c * f).v, (a * (b * f)).v));
    }

    #[test]
    fn tactile_frame_is_base_turned_to_ee_heading() {
        // EE yawed by 30 degrees and rolled by 10 degrees: tactile = base yawed by 30 degrees.
        let yaw = 30f64.to_radians();
        let ee: Rot<Base, Ee> = Rot::from_euler_angles(0.0, 0.0, yaw)
            * Rot::<Ee, Ee>::from_axis_angle(Vector3::x(), 10f64.to_radians());
        let t = tactile_in_base(&ee).unwrap();
        assert!(close(t.axis_z().v, Vector3::z()));
        // x axes parallel (EE x is horizontal under roll only).
        assert!((t.axis_x().dot(&ee.axis_x()) - 1.0).abs() < 1e-12);
        // Roll only: tactile x and EE x coincide, so x components map unchanged.
        let te = tactile_to_ee(&ee).unwrap();
        assert!(close(
            (te * V3::<Tactile>::new(1.0, 0.0, 0.0)).v,
            Vector3::x()
        ));
        // Under a pitch, tactile x is the horizontal projection of EE x.
        let pitched: Rot<Base, Ee> = Rot::from_euler_angles(0.0, 0.3, yaw);
        let tp = tactile_in_base(&pitched).unwrap();
        let mut proj = pitched.axis_x().v;
        proj.z = 0.0;
        assert!(close(tp.axis_x().v, proj.normalize()));
        // Degenerate: EE x vertical.
        let vertical: Rot<Base, Ee> = Rot::from_axis_angle(Vector3::y(), -FRAC_PI_2);
        assert!(tactile_in_base(&vertical).is_none());
    }

    #[test]
    fn tilt_and_integration() {
        let upright = Rot::<Base, Ee>::identity();
        assert_eq!(tilt_from_vertical(&upright), 0.0);
        let w = V3::<Ee>::new(0.2, 0.0, 0.0);
        let r = integrate_rotation(&upright, &w, 0.5);
        assert!((tilt_from_vertical(&r) - 0.1).abs() < 1e-12);
        assert!((r.angle() - 0.1).abs() < 1e-12);
    }

    #[test]
    fn clamp_norm_keeps_direction() {
        let v = V3::<Ee>::new(3.0, 4.0, 0.0).clamp_norm(1.0);
        assert!(close(v.v, Vector3::new(0.6, 0.8, 0.0)));
        let w = V3::<Ee>::new(0.1, 0.0, 0.0).clamp_norm(1.0);
        assert_eq!(w.v, Vector3::new(0.1, 0.0, 0.0));
    }
}
