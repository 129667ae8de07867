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
//! (x along the pad = EE x, y = the pad's normal, z = EE z): stiffness
//! `diag(k_shear, k_normal, k_shear)` N/m on the anchor's offset and
//! `diag(k_tilt_x, k_twist, k_tilt_z)` N m/rad on the relative rotation vector, plus damping.
//! Every stiffness is derived from the elastomer's modulus and thickness and the contact patch
//! ([`GelParams::stiffness`], sources in [`GelParams`]). The force and torque are applied to the
//! object by us (rapier integrates them); the opposite wrench acts on the finger, where the F/T
//! sensor sees it.
//!
//! The grasp holds the object as a parallel gripper does: the object moves against the finger
//! only by the gel's deformation (which is what the tactile images show) until a friction limit
//! is reached: shear beyond `mu N`, or twist beyond `mu N r_mean` (N the grip force, `r_mean`
//! the patch's mean radius), slides; the anchor then moves so the spring stays at the limit
//! (Coulomb slip in the grasp), and the step is flagged ([`Gel::slipping`]).

use rapier3d_f64::dynamics::{
    IntegrationParameters, RigidBodyBuilder, RigidBodyHandle, SpringCoefficients,
};
use rapier3d_f64::geometry::{ColliderBuilder, SharedShape};
use rapier3d_f64::math::{Pose, Rotation, Vector};
use rapier3d_f64::parry::mass_properties::MassProperties;
use rapier3d_f64::pipeline::PhysicsWorld;

use super::objects::{ObjectSpec, Part};

/// The gel and the grasp from physical quantities: each stiffness below is derived from the
/// elastomer's modulus and thickness and the contact patch (see [`GelParams::stiffness`]); none
/// is fitted to the paper's results.
///
/// | quantity | value | source |
/// |---|---|---|
/// | pad (sensing area) | 18.6 x 14.3 mm | GelSight Mini datasheet (field of view) |
/// | elastomer thickness | 3 mm | assumption: GelSight does not publish it; GelSight-type gels are 2-4 mm thick |
/// | Young's modulus | 0.3 MPa | assumption: soft silicone of Shore 00-50 to A-10 (the range quoted for GelSight elastomers), E ~ 0.1-0.5 MPa |
/// | Poisson's ratio | 0.5 | silicone rubber is incompressible: G = E / 3 |
/// | grip force | 10 N per finger | stated: holds the heaviest object (0.32 kg) with a 2x margin at friction 0.8 (2 mu N > 2 m g) |
/// | friction | per object | [`crate::objects::Material::silicone_friction`] |
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GelParams {
    /// Young's modulus of the elastomer, Pa.
    pub youngs_modulus_pa: f64,
    /// Thickness of the elastomer layer (bonded to the rigid window behind it), m.
    pub thickness_m: f64,
    /// Width of the pad along EE x, m (the image's 320 px).
    pub pad_width_m: f64,
    /// Height of the pad along EE z, m (the image's 240 px).
    pub pad_height_m: f64,
    /// Grip force of each finger, N (the normal force on each pad).
    pub grip_force_n: f64,
    /// Damping ratio of each gel mode against the object's mass and inertia (dimensionless);
    /// silicone's loss factor is of the order of 0.1-0.3.
    pub damping_ratio: f64,
}

impl Default for GelParams {
    fn default() -> Self {
        Self {
            youngs_modulus_pa: 0.3e6,
            thickness_m: 0.003,
            pad_width_m: 0.0186,
            pad_height_m: 0.0143,
            grip_force_n: 10.0,
            damping_ratio: 0.3,
        }
    }
}

/// One pad's stiffness and friction limits for a contact patch, derived by
/// [`GelParams::stiffness`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GelStiffness {
    /// Contact area, m^2 (the object's face inside the pad).
    pub area_m2: f64,
    /// Shear stiffness (pad x and z), N/m: `G A / t`.
    pub shear_n_per_m: f64,
    /// Normal stiffness, N/m: `E_c A / t`, `E_c = E (1 + 2 S^2)` the compression modulus of a
    /// bonded layer (Gent and Lindley 1959), `S = A / (perimeter t)` its shape factor.
    pub normal_n_per_m: f64,
    /// Twist stiffness about the pad normal, N m/rad: `G J / t`, `J` the patch's polar moment.
    pub twist_nm_per_rad: f64,
    /// Tilt stiffness about pad x (compression varying along z) and about pad z, N m/rad:
    /// `E_b I / t` with the bending modulus `E_b = E (1 + 2 S^2 / 3)` (Gent and Lindley).
    pub tilt_x_nm_per_rad: f64,
    /// See `tilt_x_nm_per_rad`.
    pub tilt_z_nm_per_rad: f64,
    /// Largest shear force before the pad slides, N: `mu N`.
    pub shear_limit_n: f64,
    /// Largest twist torque before the pad turns on the object, N m: `mu N r_mean`, `r_mean` the
    /// mean distance of the (uniformly pressed) patch from its centre.
    pub twist_limit_nm: f64,
}

impl GelParams {
    /// The stiffness and friction limits of one pad on a contact patch `half_x` (m, half width
    /// along pad x, centred) by `z` (m, range along pad z about the pad centre), both clipped
    /// to the pad, with friction `mu` between the gel and the object.
    pub fn stiffness(&self, half_x: f64, z: [f64; 2], mu: f64) -> GelStiffness {
        let hx = half_x.min(self.pad_width_m / 2.0).max(1e-4);
        let z0 = z[0].max(-self.pad_height_m / 2.0);
        let z1 = z[1].min(self.pad_height_m / 2.0).max(z0 + 2e-4);
        let a = 2.0 * hx; // along x
        let b = z1 - z0; // along z
        let area = a * b;
        let t = self.thickness_m;
        let e = self.youngs_modulus_pa;
        let g = e / 3.0;
        let shape = area / (2.0 * (a + b) * t);
        let e_c = e * (1.0 + 2.0 * shape * shape);
        let e_b = e * (1.0 + 2.0 * shape * shape / 3.0);
        // Moments about the patch centre (its z centre is where the gel's rotation acts).
        let ix = a * b.powi(3) / 12.0; // compression varying along z (tilt about pad x)
        let iz = b * a.powi(3) / 12.0; // along x (tilt about pad z)
        let j = ix + iz;
        // Mean distance of the patch's points from its centre (uniform pressure), by a grid.
        const N: usize = 24;
        let mut r_sum = 0.0;
        for i in 0..N {
            for k in 0..N {
                let x = (i as f64 + 0.5) / N as f64 * a - a / 2.0;
                let zz = (k as f64 + 0.5) / N as f64 * b - b / 2.0;
                r_sum += x.hypot(zz);
            }
        }
        let r_mean = r_sum / (N * N) as f64;
        GelStiffness {
            area_m2: area,
            shear_n_per_m: g * area / t,
            normal_n_per_m: e_c * area / t,
            twist_nm_per_rad: g * j / t,
            tilt_x_nm_per_rad: e_b * ix / t,
            tilt_z_nm_per_rad: e_b * iz / t,
            shear_limit_n: mu * self.grip_force_n,
            twist_limit_nm: mu * self.grip_force_n * r_mean,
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
    /// Force the gel applies to the object, world frame, N.
    pub force_on_object: Vector,
    /// Torque the gel applies to the object (besides the force's moment), world frame, N m.
    pub torque_on_object: Vector,
    /// Where the force acts (the anchor), world frame, m.
    pub point_world: Vector,
    /// Whether the pad slid (shear at its friction limit) or turned on the object (twist at its
    /// limit) in the last physics step.
    pub slipping: bool,
    /// The larger of shear / shear limit and twist / twist limit in the last step
    /// (dimensionless; 1 = slipping).
    pub friction_use: f64,
}

/// The simulated scene.
pub struct World {
    /// rapier's bodies, colliders and pipeline.
    pub phys: PhysicsWorld,
    /// The object's body.
    pub object: RigidBodyHandle,
    /// The two kinematic fingertips (finger 1 on EE -y, finger 2 on EE +y).
    pub fingers: [RigidBodyHandle; 2],
    /// The two gels' state.
    pub gels: [Gel; 2],
    /// The gel's physical parameters.
    pub gel: GelParams,
    /// One pad's stiffness and friction limits on this object's contact patch.
    pub stiffness: GelStiffness,
    /// The object.
    pub spec: ObjectSpec,
    /// Whether the gels hold the object (false after release).
    pub grasping: bool,
    /// EE pose (force application point), world frame.
    pub ee: Pose,
    /// EE linear velocity being executed, world frame, m/s of the EE origin.
    pub ee_lin: Vector,
    /// EE angular velocity being executed, world frame, rad/s.
    pub ee_ang: Vector,
    /// The liquid's current centre, body frame, m.
    pub liquid_center: Vector,
    /// Simulated time since the world was made, s.
    pub time_s: f64,
    /// Set by every physics step in which a gel slipped; cleared by whoever reads it.
    pub slip_latch: bool,
    /// The object's principal inertia, kg m^2 (see `inertia`).
    inertia: Vector,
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
            Part::LeaningCylinder {
                center,
                radius,
                half_height,
                angle_rad,
            } => (
                Pose::from_parts(
                    v3(center),
                    Rotation::from_axis_angle(Vector::Y, angle_rad)
                        * Rotation::from_axis_angle(Vector::X, std::f64::consts::FRAC_PI_2),
                ),
                SharedShape::cylinder(half_height, radius),
            ),
            Part::DomedBulb {
                center,
                radius,
                bottom_radius,
                junction_radius,
            } => (
                Pose::from_translation(v3(center)),
                domed_bulb(radius, bottom_radius, junction_radius),
            ),
            Part::Ball { center, radius } => (
                Pose::from_translation(v3(center)),
                SharedShape::ball(radius),
            ),
        })
        .collect()
}

/// Rings and segments of the domed bulb's hull: facets of about 3 degrees on the dome, so
/// the contact point moves almost continuously as the bulb rocks.
const BULB_RINGS: usize = 20;
const BULB_SEGMENTS: usize = 64;

/// The convex hull of a sphere of `radius` (centred at the origin) above the circle where a
/// dome of curvature `bottom_radius` below it meets it, `junction` from the axis, and that dome.
fn domed_bulb(radius: f64, bottom_radius: f64, junction: f64) -> SharedShape {
    let z_junction = -(radius * radius - junction * junction).sqrt();
    // The dome's centre of curvature, on the axis above the junction circle.
    let dome_center = z_junction + (bottom_radius * bottom_radius - junction * junction).sqrt();
    let mut points = vec![Vector::new(0.0, 0.0, dome_center - bottom_radius)];
    let ring = |points: &mut Vec<Vector>, rho: f64, z: f64| {
        for k in 0..BULB_SEGMENTS {
            let a = k as f64 / BULB_SEGMENTS as f64 * std::f64::consts::TAU;
            points.push(Vector::new(rho * a.cos(), rho * a.sin(), z));
        }
    };
    for i in 1..=BULB_RINGS {
        let rho = junction * i as f64 / BULB_RINGS as f64;
        ring(
            &mut points,
            rho,
            dome_center - (bottom_radius * bottom_radius - rho * rho).sqrt(),
        );
    }
    // The sphere from the junction's polar angle to the top.
    let a0 = (junction / radius).asin();
    for i in 1..=2 * BULB_RINGS {
        let polar = a0 + (std::f64::consts::PI - a0) * i as f64 / (2 * BULB_RINGS) as f64;
        ring(&mut points, radius * polar.sin(), -radius * polar.cos());
    }
    points.push(Vector::new(0.0, 0.0, radius));
    SharedShape::convex_hull(&points).expect("the bulb's points span a volume")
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
            slipping: false,
            friction_use: 0.0,
        };
        let stiffness = gel.stiffness(
            spec.patch_half_x_m,
            spec.patch_z_m,
            spec.material.silicone_friction(),
        );
        let liquid_center = spec.liquid.map_or(Vector::ZERO, |l| v3(l.rest_center_m));
        Self {
            phys,
            object,
            fingers,
            gels: [gel_state(pads[0]), gel_state(pads[1])],
            gel,
            stiffness,
            spec: spec.clone(),
            grasping: false,
            ee,
            ee_lin: Vector::ZERO,
            ee_ang: Vector::ZERO,
            liquid_center,
            time_s: 0.0,
            slip_latch: false,
            inertia: inertia(spec),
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

    /// Linear (N s/m) and angular (N m s/rad) damping of each gel: the damping ratio against
    /// the object's mass (half of it per pad) and its smallest principal inertia, per mode
    /// (`c = 2 zeta sqrt(k m)`), from the shear and the twist stiffness.
    fn damping(&self) -> (Vector, Vector) {
        let st = &self.stiffness;
        let m = 0.5 * super::objects::total_mass(&self.spec);
        let i = self.inertia;
        let i_min = 0.5 * i.x.min(i.y).min(i.z);
        let z = self.gel.damping_ratio;
        let c = |k: f64, m: f64| 2.0 * z * (k * m).sqrt();
        (
            Vector::new(
                c(st.shear_n_per_m, m),
                c(st.normal_n_per_m, m),
                c(st.shear_n_per_m, m),
            ),
            Vector::new(
                c(st.tilt_x_nm_per_rad, i_min),
                c(st.twist_nm_per_rad, i_min),
                c(st.tilt_z_nm_per_rad, i_min),
            ),
        )
    }

    /// Whether either gel slid or turned on the object in the last physics step.
    pub fn slipping(&self) -> bool {
        self.grasping && self.gels.iter().any(|g| g.slipping)
    }

    /// The larger friction use of the two gels in the last step (1 = at the limit).
    pub fn friction_use(&self) -> f64 {
        if !self.grasping {
            return 0.0;
        }
        self.gels.iter().map(|g| g.friction_use).fold(0.0, f64::max)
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
        let (c_lin, c_ang) = self.damping();
        for i in 0..2 {
            let pad = self.pad_pose(i);
            let st = self.stiffness;
            let g = &mut self.gels[i];
            let r_pad = pad.rotation;
            let anchor_w = obj.transform_point(g.anchor_body);
            let mut u = r_pad.inverse() * (anchor_w - pad.translation);
            let rel = r_pad.inverse() * obj.rotation * g.rest_rel.inverse();
            let mut phi = rel.to_scaled_axis();
            let scale = self.spec.compliance_scale;
            let k_lin = Vector::new(
                st.shear_n_per_m * scale,
                st.normal_n_per_m,
                st.shear_n_per_m * scale,
            );
            let k_ang = Vector::new(
                st.tilt_x_nm_per_rad,
                st.twist_nm_per_rad * scale,
                st.tilt_z_nm_per_rad,
            );
            // Coulomb slip: shear (pad x, z) and twist (pad y) at most their friction limits;
            // beyond, the contact slides and the spring stays at the limit.
            let shear = (k_lin.x * u.x).hypot(k_lin.z * u.z);
            let twist = (k_ang.y * phi.y).abs();
            g.friction_use = (shear / st.shear_limit_n).max(twist / st.twist_limit_nm);
            g.slipping = false;
            if shear > st.shear_limit_n {
                let s = st.shear_limit_n / shear;
                u.x *= s;
                u.z *= s;
                let anchor_new = pad.translation + r_pad * u;
                g.anchor_body = obj.inverse_transform_point(anchor_new);
                g.slipping = true;
            }
            if twist > st.twist_limit_nm {
                phi.y = phi.y.signum() * st.twist_limit_nm / k_ang.y;
                let rel_new = Rotation::from_scaled_axis(phi);
                // rel = pad^-1 obj rest^-1  =>  rest = (pad rel)^-1 obj
                g.rest_rel = (r_pad * rel_new).inverse() * obj.rotation;
                g.slipping = true;
            }
            let anchor_w = obj.transform_point(g.anchor_body);
            // Relative velocity of the anchor against the pad, pad frame.
            let v_obj = linvel + angvel.cross(anchor_w - com_world);
            let v_pad = self.ee_lin + self.ee_ang.cross(pad.translation - self.ee.translation);
            let du = r_pad.inverse() * (v_obj - v_pad);
            let dphi = r_pad.inverse() * (angvel - self.ee_ang);
            let f_pad = -(k_lin * u) - du * c_lin;
            let t_pad = -(k_ang * phi) - dphi * c_ang;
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
        self.slip_latch |= self.slipping();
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
