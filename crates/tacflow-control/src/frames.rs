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

use nalgebra::{Matrix3, Quaternion, Rotation3, Unit, UnitQuaternion, Vector3};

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
    /// [`crate::validate::UNIT_QUATERNION_TOLERANCE`] (nalgebra's `new_unchecked` can build one,
    /// and [`Rot::from_matrix`] gives one for a matrix that is not a rotation).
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
    /// From a 3x3 matrix whose columns are `From`'s axes in `To` (the rotation part of a
    /// forward kinematics result), **not repaired**: the matrix is judged by
    /// [`crate::PlacingController::step`] exactly as a quaternion is, by
    /// [`crate::placing::UNIT_QUATERNION_TOLERANCE`].
    ///
    /// A quaternion of norm `n` maps every vector to `n^2` times its rotated self, so the
    /// matrices a quaternion can stand for are the rotations scaled by `n^2 >= 0`. For any
    /// other matrix `m`, each principal axis (the singular values `s_i` of `m`, the smallest one
    /// negative when `det m < 0`, an axis turned inside out) gets the norm `n_i = sqrt(s_i)` of
    /// the quaternion that would scale that axis alike (0 for a collapsed or inverted axis). The
    /// result is the nearest rotation's unit quaternion times the `n_i` farthest from 1; its
    /// norm is that `n_i`. So:
    /// - a rotation (rounded by forward kinematics: `s_i` about 1e-15 off in f64, 1e-7 in f32)
    ///   has norm 1 to within that rounding and is accepted;
    /// - a rotation scaled by `k > 0` has norm `sqrt(k)`, exactly the quaternion that scales
    ///   alike (scaled by 2: norm 1.414...); the zero matrix has norm 0, as the zero quaternion;
    /// - a reflection (`det < 0`) or a singular matrix has norm 0; a shear has the norm of its
    ///   most stretched or squeezed axis.
    ///
    /// The step then refuses any matrix with an `n_i` off 1 by more than the quaternion
    /// tolerance (every `s_i` must lie within `[(1 - 1e-6)^2, (1 + 1e-6)^2]`, about 1 +- 2e-6),
    /// with the quaternion's own fault, [`crate::StopReason::NonUnitRotation`]. A non-finite
    /// matrix gives a non-finite rotation ([`crate::StopReason::InvalidInput`]).
    pub fn from_matrix(m: &Matrix3<f64>) -> Self {
        let raw = |q: Quaternion<f64>| Self::from_quaternion(UnitQuaternion::new_unchecked(q));
        if !m.iter().all(|v| v.is_finite()) {
            return raw(Quaternion::new(f64::NAN, f64::NAN, f64::NAN, f64::NAN));
        }
        // Scaled to entries of at most 1, so that m^T m cannot overflow; undone on the norms.
        let scale = m.amax();
        if scale == 0.0 {
            return raw(Quaternion::new(0.0, 0.0, 0.0, 0.0));
        }
        let a = m / scale;
        let det = a.determinant();
        // m^T m = V diag(s_i^2) V^T. 3x3 symmetric: converges in a few sweeps; None (never seen)
        // refuses the matrix as collapsed.
        let Some(eig) = (a.transpose() * a).try_symmetric_eigen(f64::EPSILON, 1000) else {
            return raw(Quaternion::new(0.0, 0.0, 0.0, 0.0));
        };
        let lambda = eig.eigenvalues;
        let smallest = lambda.imin();
        let norms = (0..3).map(|i| {
            if i == smallest && det <= 0.0 {
                0.0
            } else {
                // n_i = sqrt(s_i) = (s_i^2)^(1/4), with the scale put back.
                scale.sqrt() * lambda[i].max(0.0).sqrt().sqrt()
            }
        });
        let n = norms.fold(1.0, |worst: f64, n| {
            if (n - 1.0).abs() > (worst - 1.0).abs() {
                n
            } else {
                worst
            }
        });
        // The nearest rotation (polar factor m (m^T m)^(-1/2)) where there is one; otherwise
        // any direction will do, the norm refuses the matrix.
        let direction = if det > 0.0 && lambda.min() > 0.0 {
            let inv_sqrt = lambda.map(|l| 1.0 / l.sqrt());
            let r = a
                * eig.eigenvectors
                * Matrix3::from_diagonal(&inv_sqrt)
                * eig.eigenvectors.transpose();
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r))
                .into_inner()
                .normalize()
        } else {
            Quaternion::identity()
        };
        raw(direction * n)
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

    /// The norm `Rot::from_matrix` gives `m`: what the controller's unit-norm check judges.
    fn matrix_norm(m: Matrix3<f64>) -> f64 {
        Rot::<Base, Ee>::from_matrix(&m).q.coords.norm()
    }

    #[test]
    fn a_rotation_matrix_gives_its_unit_quaternion_unrepaired() {
        let q = UnitQuaternion::from_euler_angles(0.3, -0.7, 2.1);
        let r = *q.to_rotation_matrix().matrix();
        let got = Rot::<Base, Ee>::from_matrix(&r);
        assert!((got.q.coords.norm() - 1.0).abs() < 1e-15);
        assert!(got.q.angle_to(&q) < 1e-12, "{got:?}");
        assert_eq!(
            Rot::<Base, Ee>::from_matrix(&Matrix3::identity()).q,
            UnitQuaternion::identity()
        );
        // Rounded to f32 (a driver's float32 forward kinematics): about 1e-7 off, a rotation.
        let r32 = r.map(|v| v as f32 as f64);
        assert!((matrix_norm(r32) - 1.0).abs() < 1e-6);
        assert!(Rot::<Base, Ee>::from_matrix(&r32).q.angle_to(&q) < 1e-6);
    }

    #[test]
    fn a_matrix_that_is_no_rotation_carries_how_far_off_it_is_in_the_norm() {
        let r = *UnitQuaternion::from_euler_angles(0.3, -0.7, 2.1)
            .to_rotation_matrix()
            .matrix();
        // Scaled: the quaternion that scales alike, norm sqrt(k).
        assert!((matrix_norm(r * 2.0) - 2f64.sqrt()).abs() < 1e-12);
        assert!((matrix_norm(r * 0.5) - 0.5f64.sqrt()).abs() < 1e-12);
        // Collapsed or inverted: 0, as the zero quaternion.
        assert_eq!(matrix_norm(Matrix3::zeros()), 0.0);
        let mirror = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        assert_eq!(matrix_norm(mirror), 0.0);
        assert_eq!(matrix_norm(r * mirror), 0.0);
        assert_eq!(matrix_norm(-r), 0.0);
        let mut flat = r;
        flat.set_column(2, &Vector3::zeros());
        assert_eq!(matrix_norm(flat), 0.0);
        // A shear by k stretches one axis by about k / 2: n about 1 + k / 4.
        let mut shear = Matrix3::identity();
        shear[(0, 1)] = 1e-3;
        let n = matrix_norm(r * shear);
        assert!((n - 1.0 - 0.25e-3).abs() < 1e-6, "{n}");
        // Huge but finite: a finite norm, no overflow.
        let n = matrix_norm(r * 1e300);
        assert!(n.is_finite() && (n / 1e150 - 1.0).abs() < 1e-12, "{n}");
        // Non-finite: a non-finite rotation.
        let mut nan = r;
        nan[(1, 2)] = f64::NAN;
        assert!(!Rot::<Base, Ee>::from_matrix(&nan).is_finite());
        nan[(1, 2)] = f64::INFINITY;
        assert!(!Rot::<Base, Ee>::from_matrix(&nan).is_finite());
    }

    #[test]
    fn a_matrix_is_judged_by_the_quaternion_tolerance_axis_by_axis() {
        use crate::placing::UNIT_QUATERNION_TOLERANCE as TOL;
        let r = *UnitQuaternion::from_euler_angles(0.1, 0.2, -0.4)
            .to_rotation_matrix()
            .matrix();
        // One axis stretched or squeezed so that its n_i is just inside or outside the
        // tolerance: n_i = sqrt(s_i), s_i = n_i^2.
        for sign in [1.0, -1.0] {
            for (frac, inside) in [(0.9, true), (1.1, false)] {
                let n_i: f64 = 1.0 + sign * frac * TOL;
                let axis = Matrix3::from_diagonal(&Vector3::new(1.0, n_i * n_i, 1.0));
                let n = matrix_norm(r * axis);
                assert!((n - n_i).abs() < 1e-12, "{n} vs {n_i}");
                assert_eq!((n - 1.0).abs() <= TOL, inside, "{n}");
            }
        }
    }

    #[test]
    fn clamp_norm_keeps_direction() {
        let v = V3::<Ee>::new(3.0, 4.0, 0.0).clamp_norm(1.0);
        assert!(close(v.v, Vector3::new(0.6, 0.8, 0.0)));
        let w = V3::<Ee>::new(0.1, 0.0, 0.0).clamp_norm(1.0);
        assert_eq!(w.v, Vector3::new(0.1, 0.0, 0.0));
    }
}
