//! Rigid-body physics (rapier3d, f64): the desk, the grasped object, two kinematic fingertips
//! and the compliant gels between them.
//!
//! # Frames and units
//! World = the controller's [`tacflow_control::Base`] frame: metres, z up, the desk top is the
//! plane z = 0. rapier's own vector types (glam `DVec3`, `DQuat`) are used inside this module;
//! [`to_rot`] converts a rotation to the controller's nalgebra type at the boundary.
//!
//! # The gel
//! Each fingertip holds the object through a gel modelled as a 6-DoF linear spring-damper
//! between a pad frame on the finger and an anchor frame on the object, written in the pad frame
//! (x along the pad = EE x, y = the pad's inward normal for finger 1 (EE +y), z = EE z):
//! stiffness `K = diag(k_shear, k_normal, k_shear)` N/m on the anchor's offset and
//! `diag(k_tilt, k_twist, k_tilt)` N m/rad on the relative rotation vector, plus damping. The
//! force and torque are applied to the object by us (rapier integrates them); the opposite
//! wrench acts on the finger, where the F/T sensor sees it. Shear beyond `mu * grip force` (and
//! twist beyond `mu * grip force * r_eff`) slides: the anchor moves so the spring stays at the
//! friction limit (Coulomb slip in the grasp).

use rapier3d_f64::dynamics::{
    IntegrationParameters, RigidBodyBuilder, RigidBodyHandle, RigidBodyType, SpringCoefficients,
};
use rapier3d_f64::geometry::{ColliderBuilder, SharedShape};
use rapier3d_f64::math::{Pose, Rotation, Vector};
use rapier3d_f64::parry::mass_properties::MassProperties;
use rapier3d_f64::pipeline::PhysicsWorld;

use super::objects::{ObjectSpec, Part};

/// Gel and grasp constants, stated assumptions (not fitted to the paper).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GelParams {
    /// Shear stiffness of one gel pad, N/m. 4000 N/m: 1 N of shear moves the surface 0.25 mm,
    /// the order of a GelSight Mini's elastomer (a few px of marker motion per newton).
    pub k_shear_n_per_m: f64,
    /// Normal stiffness, N/m.
    pub k_normal_n_per_m: f64,
    /// Twist stiffness about the pad normal, N m/rad. 0.18 N m/rad is what the shear stiffness
    /// implies for one uniform elastomer layer under the whole 18.6 x 14 mm pad:
    /// `k_twist = k_shear * J / A = k_shear * (a^2 + b^2) / 12`.
    pub k_twist_nm_per_rad: f64,
    /// Tilt stiffness about the pad's in-plane axes, N m/rad. 0.15 N m/rad: the same layer's
    /// `k_normal * I / A`, between `k_normal * b^2 / 12` (0.13, about x) and `k_normal * a^2 / 12`
    /// (0.23, about z).
    pub k_tilt_nm_per_rad: f64,
    /// Linear damping, N s/m.
    pub c_lin_n_s_per_m: f64,
    /// Angular damping, N m s/rad.
    pub c_ang_nm_s_per_rad: f64,
    /// Grip force of each finger, N.
    pub grip_force_n: f64,
    /// Gel-object friction coefficient.
    pub mu: f64,
    /// Effective radius of the torsional friction, m.
    pub twist_radius_m: f64,
}

impl Default for GelParams {
    fn default() -> Self {
        Self {
            k_shear_n_per_m: 4000.0,
            k_normal_n_per_m: 8000.0,
            k_twist_nm_per_rad: 0.18,
            k_tilt_nm_per_rad: 0.15,
            c_lin_n_s_per_m: 8.0,
            c_ang_nm_s_per_rad: 0.004,
            grip_force_n: 10.0,
            mu: 1.0,
            twist_radius_m: 0.006,
        }
    }
}

/// rapier's length scale (its tolerances scale with it): these objects are centimetres in size.
pub const LENGTH_UNIT: f64 = 0.05;
/// Natural frequency of the desk contact constraint, Hz (rapier's default: 60).
pub const DESK_CONTACT_HZ: f64 = 400.0;

/// The physics time step, s (10 sub-steps per 200 Hz control step).
pub const PHYSICS_DT_S: f64 = 0.0005;

/// One gel pad's state.
#[derive(Clone, Copy, Debug)]
pub struct Gel {
    /// Pad centre in the EE frame, m.
    pub pad_in_ee: Vector,
    /// Anchor point on the object, object body frame, m.
    pub anchor_body: Vector,
    /// Rest relative rotation `pad^-1 * object` (changes when the gel slips).
    pub rest_rel: Rotation,
    /// Offset of the anchor from the pad centre, pad frame, m (the gel's shear and compression).
    pub offset_m: Vector,
    /// Relative rotation vector, pad frame, rad (twist about pad y, tilts about x and z).
    pub rotation_rad: Vector,
    /// Force the gel applies to the object, world frame, N, and where.
    pub force_on_object: Vector,
    pub torque_on_object: Vector,
    pub point_world: Vector,
}

/// The simulated scene.
pub struct World {
    pub phys: PhysicsWorld,
    pub object: RigidBodyHandle,
    pub fingers: [RigidBodyHandle; 2],
    pub gels: [Gel; 2],
    pub gel: GelParams,
    pub spec: ObjectSpec,
    /// Whether the gels hold the object (false after release).
    pub grasping: bool,
    /// EE pose (force application point), world frame.
    pub ee: Pose,
    /// EE twist being executed, world frame (m/s of the EE origin, rad/s).
    pub ee_lin: Vector,
    pub ee_ang: Vector,
    /// The liquid's current centre, body frame, m.
    pub liquid_center: Vector,
    pub time_s: f64,
}

fn v3(a: [f64; 3]) -> Vector {
    Vector::new(a[0], a[1], a[2])
}

/// The shapes of an object, body frame.
pub fn object_shapes(spec: &ObjectSpec) -> Vec<(Pose, SharedShape)> {
    spec.parts
        .iter()
        .map(|p| match *p {
            Part::Cuboid { center, half } => (
                Pose::from_translation(v3(center)),
                SharedShape::cuboid(half[0], half[1], half[2]),
            ),
            Part::TiltedCuboid {
                center,
                half,
                angle_rad,
            } => (
                Pose::from_parts(v3(center), Rotation::from_axis_angle(Vector::X, angle_rad)),
                SharedShape::cuboid(half[0], half[1], half[2]),
            ),
            // rapier's cylinders run along their local y: turn them onto body z.
            Part::Cylinder {
                center,
                radius,
                half_height,
            } => (
                Pose::from_parts(
                    v3(center),
                    Rotation::from_axis_angle(Vector::X, std::f64::consts::FRAC_PI_2),
                ),
                SharedShape::cylinder(half_height, radius),
            ),
            Part::Ball { center, radius } => (
                Pose::from_translation(v3(center)),
                SharedShape::ball(radius),
            ),
        })
        .collect()
}

/// Principal inertia of a solid box of the object's bounding size and mass, kg m^2, about the
/// centre of mass (an approximation: the true distribution of the stand-in is not modelled).
fn inertia(spec: &ObjectSpec) -> Vector {
    let mut lo = Vector::splat(f64::MAX);
    let mut hi = Vector::splat(f64::MIN);
    for (pose, shape) in object_shapes(spec) {
        let aabb = shape.compute_aabb(&pose);
        lo = lo.min(aabb.mins);
        hi = hi.max(aabb.maxs);
    }
    let d = hi - lo;
    let m = spec.mass_kg;
    Vector::new(
        m * (d.y * d.y + d.z * d.z) / 12.0,
        m * (d.x * d.x + d.z * d.z) / 12.0,
        m * (d.x * d.x + d.y * d.y) / 12.0,
    )
}

impl World {
    /// The desk, the object resting in its nominal pose, the fingers closed on it at the grasp
    /// point with relaxed gels, gravity.
    pub fn new(spec: &ObjectSpec, gel: GelParams) -> Self {
        let mut phys = PhysicsWorld::new();
        phys.gravity = Vector::new(0.0, 0.0, -9.81);
        phys.integration_parameters = IntegrationParameters {
            dt: PHYSICS_DT_S,
            // rapier's tolerances are tuned for metre-sized bodies (5 mm slop, 20 mm predictive
            // contacts): scale them to these centimetre-sized objects.
            length_unit: LENGTH_UNIT,
            // A rigid desk: rapier's default soft contact against a fixed body (60 Hz) is a
            // spring of m (2 pi 60 Hz)^2, so a 40 g object pressed with 5 N sank 1.4 mm into
            // the desk and rocked on it.
            static_contact_softness: SpringCoefficients {
                natural_frequency: DESK_CONTACT_HZ,
                damping_ratio: 10.0,
            },
            ..IntegrationParameters::default()
        };
        // Desk: a fixed slab whose top is z = 0.
        let (_desk, _) = phys.insert(
            RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.05)),
            ColliderBuilder::cuboid(0.5, 0.5, 0.05).friction(spec.friction),
        );
        let mprops = MassProperties::new(v3(spec.com_m), spec.mass_kg, inertia(spec));
        let body = RigidBodyBuilder::dynamic()
            .additional_mass_properties(mprops)
            .can_sleep(false)
            .build();
        let object = phys.bodies.insert(body);
        for (pose, shape) in object_shapes(spec) {
            let c = ColliderBuilder::new(shape)
                .position(pose)
                .density(0.0)
                .friction(spec.friction);
            phys.colliders
                .insert_with_parent(c, object, &mut phys.bodies);
        }
        let ee = Pose::from_translation(v3(spec.grasp_m));
        let half_w = spec.grasp_width_m / 2.0;
        let pads = [
            Vector::new(0.0, -half_w, 0.0),
            Vector::new(0.0, half_w, 0.0),
        ];
        let mut fingers = [RigidBodyHandle::invalid(); 2];
        for (f, pad) in fingers.iter_mut().zip(pads) {
            let b = RigidBodyBuilder::kinematic_position_based()
                .pose(ee * Pose::from_translation(pad))
                .build();
            *f = phys.bodies.insert(b);
        }
        let gel_state = |pad: Vector| Gel {
            pad_in_ee: pad,
            anchor_body: v3(spec.grasp_m) + pad,
            rest_rel: Rotation::IDENTITY,
            offset_m: Vector::ZERO,
            rotation_rad: Vector::ZERO,
            force_on_object: Vector::ZERO,
            torque_on_object: Vector::ZERO,
            point_world: v3(spec.grasp_m) + pad,
        };
        let liquid_center = spec.liquid.map_or(Vector::ZERO, |l| v3(l.rest_center_m));
        Self {
            phys,
            object,
            fingers,
            gels: [gel_state(pads[0]), gel_state(pads[1])],
            gel,
            spec: spec.clone(),
            grasping: false,
            ee,
            ee_lin: Vector::ZERO,
            ee_ang: Vector::ZERO,
            liquid_center,
            time_s: 0.0,
        }
    }

    /// Object pose, world frame.
    pub fn object_pose(&self) -> Pose {
        *self.phys.bodies[self.object].position()
    }

    /// Closes the gels on the object where it is now: anchors at the pads, springs relaxed.
    pub fn grasp(&mut self) {
        let obj = self.object_pose();
        for g in &mut self.gels {
            let pad = self.ee * Pose::from_translation(g.pad_in_ee);
            g.anchor_body = obj.inverse_transform_point(pad.translation);
            g.rest_rel = pad.rotation.inverse() * obj.rotation;
        }
        self.grasping = true;
    }

    /// Opens the gripper: the gels stop acting.
    pub fn release(&mut self) {
        self.grasping = false;
        for g in &mut self.gels {
            g.force_on_object = Vector::ZERO;
            g.torque_on_object = Vector::ZERO;
        }
    }

    fn pad_pose(&self, i: usize) -> Pose {
        self.ee * Pose::from_translation(self.gels[i].pad_in_ee)
    }

    /// Gel forces on the object for the current poses and velocities; slips at the friction
    /// limit.
    fn gel_forces(&mut self) {
        let (obj, linvel, angvel) = {
            let b = &self.phys.bodies[self.object];
            (*b.position(), b.linvel(), b.angvel())
        };
        let com_world = obj.transform_point(v3(self.spec.com_m));
        for i in 0..2 {
            let pad = self.pad_pose(i);
            let p = &self.gel;
            let g = &mut self.gels[i];
            let r_pad = pad.rotation;
            let anchor_w = obj.transform_point(g.anchor_body);
            let mut u = r_pad.inverse() * (anchor_w - pad.translation);
            let rel = r_pad.inverse() * obj.rotation * g.rest_rel.inverse();
            let mut phi = rel.to_scaled_axis();
            let scale = self.spec.compliance_scale;
            let k_lin = Vector::new(
                p.k_shear_n_per_m * scale,
                p.k_normal_n_per_m,
                p.k_shear_n_per_m * scale,
            );
            let k_ang = Vector::new(
                p.k_tilt_nm_per_rad,
                p.k_twist_nm_per_rad * scale,
                p.k_tilt_nm_per_rad,
            );
            // Coulomb slip: shear (pad x, z) and twist (pad y) at most the friction limit.
            let shear_max = p.mu * p.grip_force_n;
            let shear = (k_lin.x * u.x).hypot(k_lin.z * u.z);
            if shear > shear_max {
                let s = shear_max / shear;
                u.x *= s;
                u.z *= s;
                let anchor_new = pad.translation + r_pad * u;
                g.anchor_body = obj.inverse_transform_point(anchor_new);
            }
            let twist_max = p.mu * p.grip_force_n * p.twist_radius_m;
            if (k_ang.y * phi.y).abs() > twist_max {
                phi.y = phi.y.signum() * twist_max / k_ang.y;
                let rel_new = Rotation::from_scaled_axis(phi);
                // rel = pad^-1 obj rest^-1  =>  rest = (pad rel)^-1 obj
                g.rest_rel = (r_pad * rel_new).inverse() * obj.rotation;
            }
            let anchor_w = obj.transform_point(g.anchor_body);
            // Relative velocity of the anchor against the pad, pad frame.
            let v_obj = linvel + angvel.cross(anchor_w - com_world);
            let v_pad = self.ee_lin + self.ee_ang.cross(pad.translation - self.ee.translation);
            let du = r_pad.inverse() * (v_obj - v_pad);
            let dphi = r_pad.inverse() * (angvel - self.ee_ang);
            let f_pad = -(k_lin * u) - du * p.c_lin_n_s_per_m;
            let t_pad = -(k_ang * phi) - dphi * p.c_ang_nm_s_per_rad;
            g.offset_m = u;
            g.rotation_rad = phi;
            g.force_on_object = r_pad * f_pad;
            g.torque_on_object = r_pad * t_pad;
            g.point_world = anchor_w;
        }
    }

    /// Moves the liquid's centre towards where the tilt puts it (first-order lag) and returns its
    /// weight's force and application point, world frame.
    fn liquid_force(&mut self, dt: f64) -> Option<(Vector, Vector)> {
        let l = self.spec.liquid?;
        let obj = self.object_pose();
        // Gravity's direction in the body frame; its horizontal part points to the low side.
        let down_body = obj.rotation.inverse() * Vector::new(0.0, 0.0, -1.0);
        let tilt = Vector::new(down_body.x, down_body.y, 0.0);
        let target = v3(l.rest_center_m) + tilt * l.shift_m_per_rad;
        let a = 1.0 - (-dt / l.time_constant_s).exp();
        self.liquid_center += (target - self.liquid_center) * a;
        let point = obj.transform_point(self.liquid_center);
        Some((Vector::new(0.0, 0.0, -9.81 * l.mass_kg), point))
    }

    /// One physics step of [`PHYSICS_DT_S`] with the EE moving at its current twist.
    pub fn step(&mut self) {
        let dt = PHYSICS_DT_S;
        // Kinematic fingers: integrate the EE pose, tell rapier where the pads go.
        let rot = Rotation::from_scaled_axis(self.ee_ang * dt) * self.ee.rotation;
        self.ee = Pose::from_parts(self.ee.translation + self.ee_lin * dt, rot.normalize());
        for i in 0..2 {
            let pose = self.pad_pose(i);
            self.phys.bodies[self.fingers[i]].set_next_kinematic_position(pose);
        }
        let liquid = self.liquid_force(dt);
        if self.grasping {
            self.gel_forces();
        }
        let b = &mut self.phys.bodies[self.object];
        b.reset_forces(true);
        b.reset_torques(true);
        if self.grasping {
            for g in &self.gels {
                b.add_force_at_point(g.force_on_object, g.point_world, true);
                b.add_torque(g.torque_on_object, true);
            }
        }
        if let Some((f, p)) = liquid {
            b.add_force_at_point(f, p, true);
        }
        self.phys.step();
        self.time_s += dt;
    }

    /// The wrench the object exerts on the gripper through the gels, about the EE origin, world
    /// frame (N, N m): minus the gels' wrench on the object. This is the external wrench the
    /// wrist F/T sensor sees (the gripper's own weight is assumed compensated).
    pub fn wrench_on_gripper(&self) -> (Vector, Vector) {
        let mut f = Vector::ZERO;
        let mut t = Vector::ZERO;
        if !self.grasping {
            return (f, t);
        }
        for g in &self.gels {
            f -= g.force_on_object;
            t -=
                g.torque_on_object + (g.point_world - self.ee.translation).cross(g.force_on_object);
        }
        (f, t)
    }

    /// Lowest point of the object if it moved rigidly with the EE to `ee_new`, m.
    pub fn lowest_z_if_ee(&self, ee_new: &Pose) -> f64 {
        let rel = self.ee.inverse() * self.object_pose();
        let obj = *ee_new * rel;
        object_shapes(&self.spec)
            .iter()
            .map(|(p, s)| s.compute_aabb(&(obj * *p)).mins.z)
            .fold(f64::MAX, f64::min)
    }

    /// Whether the object body is dynamic (for sanity checks).
    pub fn object_is_dynamic(&self) -> bool {
        self.phys.bodies[self.object].body_type() == RigidBodyType::Dynamic
    }
}

/// A rapier rotation as the controller's typed rotation.
pub fn to_rot<To: tacflow_control::Frame, From: tacflow_control::Frame>(
    q: &Rotation,
) -> tacflow_control::Rot<To, From> {
    let q =
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z));
    tacflow_control::Rot::from_quaternion(q)
}

/// A rapier vector as an nalgebra vector.
pub fn to_na(v: Vector) -> nalgebra::Vector3<f64> {
    nalgebra::Vector3::new(v.x, v.y, v.z)
}

/// An nalgebra vector as a rapier vector.
pub fn from_na(v: nalgebra::Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}
