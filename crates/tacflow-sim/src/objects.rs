//! The simulated objects: the two blocks of Table I and one stand-in for each of the 18 objects of
//! Table II.
//!
//! Every entry is a named, documented assumption. The paper gives the blocks' sizes and mass
//! (30 x 30 x 70 mm and 50 x 50 x 70 mm, 142 g); for every other object it gives only a photo and
//! a category, so the stand-ins' shapes, sizes, masses and grasp points below are our estimates
//! of such an object (say so whenever a number is quoted), chosen to keep each one's defining
//! trait: support polygon size, centre of mass height, asymmetry, point contacts, a round
//! bottom, a liquid, a soft body.
//!
//! # Where the stand-ins are grasped
//! A placer that drives the contact torque to zero (tactile or F/T) ends with the desk's force
//! passing under the grasp point. Two consequences fix the grasps: the grasp point must lie
//! above the support polygon (else either method levers the object onto an edge), and the
//! support edge must lie farther than about `h tan(tilt)` from the grasp point's vertical, `h`
//! the grasp height: closer, the tilted object's lowest corner touches the desk almost under the
//! grasp, the torque (so Curl and Diff) is close to zero and nothing tells the tilt. Every
//! stand-in keeps `margin / h` above tan(11 deg) ~ 0.2 in both axes, as a grasp the paper's
//! successful placings imply; the Joint, grasped at the tip of its V as the paper grasps it,
//! keeps 16 mm across a 50 mm grasp height (0.32). The exception is the round-bottom flask,
//! which touches the desk at one point: the desk's force passes through its bottom's centre of
//! curvature, and what tells its tilt is that centre's height above the grasp.
//!
//! # Body frame
//! Metres. Origin on the desk plane under the object in its nominal stable pose, z up, x along
//! the fingertip pad (EE x), y along the grasp axis (EE y). The object is created in this pose
//! and settles under gravity first; the pose it settles in is its *stable pose*, the one the
//! final error is measured against (the paper measures the pose of the object placed by hand).

/// One convex part of an object, body frame, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Part {
    /// A box: centre, half extents.
    Cuboid {
        /// Centre, body frame, m.
        center: [f64; 3],
        /// Half extents along body x, y, z, m.
        half: [f64; 3],
    },
    /// A cylinder with its axis along body z: centre, radius, half height.
    Cylinder {
        /// Centre, body frame, m.
        center: [f64; 3],
        /// Radius, m.
        radius: f64,
        /// Half height along body z, m.
        half_height: f64,
    },
    /// A box turned by `angle_rad` about body x (the V shapes' arms).
    TiltedCuboid {
        /// Centre, body frame, m.
        center: [f64; 3],
        /// Half extents in the box's own axes, m.
        half: [f64; 3],
        /// Turn about body x, rad.
        angle_rad: f64,
    },
    /// A cylinder whose axis leans from body z by `angle_rad` about body y (positive: its top
    /// towards +x): the Joint's arms.
    LeaningCylinder {
        /// Centre, body frame, m.
        center: [f64; 3],
        /// Radius, m.
        radius: f64,
        /// Half length along its own axis, m.
        half_height: f64,
        /// Lean about body y, rad.
        angle_rad: f64,
    },
    /// A flask's bulb: a sphere (centre, radius) whose bottom, inside `junction_radius` of its
    /// axis (body z), is a shallower dome of curvature radius `bottom_radius` meeting the sphere
    /// there. A convex hull of the two surfaces.
    DomedBulb {
        /// Centre of the sphere, body frame, m.
        center: [f64; 3],
        /// Sphere radius, m.
        radius: f64,
        /// Curvature radius of the bottom dome, m (larger than `radius`).
        bottom_radius: f64,
        /// Distance from the axis where the dome meets the sphere, m.
        junction_radius: f64,
    },
    /// A sphere: centre, radius.
    Ball {
        /// Centre, body frame, m.
        center: [f64; 3],
        /// Radius, m.
        radius: f64,
    },
}

/// A liquid inside a container: its mass rides on a point that moves towards the low side when
/// the container tilts (first-order lag), a moving centre of mass. No slosh waves, no inertia.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Liquid {
    /// Liquid mass, kg.
    pub mass_kg: f64,
    /// Centre of the liquid at rest, body frame, m.
    pub rest_center_m: [f64; 3],
    /// Horizontal shift of the liquid's centre per radian of container tilt, m/rad.
    pub shift_m_per_rad: f64,
    /// Time constant of the shift, s.
    pub time_constant_s: f64,
}

/// How the paper draws the pre-placing tilt for an object (Table II, section VI-B). Means in
/// degrees; `*_random_sign`: the sign is drawn uniformly, else the mean's own sign is used. The
/// standard deviation is 1 degree for all (the paper's variance 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TiltSpec {
    /// Mean roll, degrees.
    pub roll_mean_deg: f64,
    /// Whether the roll's sign is drawn.
    pub roll_random_sign: bool,
    /// Mean pitch, degrees.
    pub pitch_mean_deg: f64,
    /// Whether the pitch's sign is drawn.
    pub pitch_random_sign: bool,
}

impl TiltSpec {
    /// +-10 degrees in roll and pitch, random signs: the paper's default.
    pub const DEFAULT: TiltSpec = TiltSpec {
        roll_mean_deg: 10.0,
        roll_random_sign: true,
        pitch_mean_deg: 10.0,
        pitch_random_sign: true,
    };
}

/// What an object's gripped surface is made of: sets the friction of the gel's silicone on it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Material {
    /// 3D-printed PLA (the paper's blocks and V block).
    Pla,
    /// Planed, unfinished wood.
    Wood,
    /// Glass (beaker, flask).
    Glass,
    /// Machined aluminium or steel.
    Metal,
    /// Moulded ABS (LEGO).
    Abs,
    /// Soft or smooth polyolefin/PVC plastic (tubes, bottle, pipe fittings).
    Plastic,
}

impl Material {
    /// Coulomb friction coefficient of the gel's silicone on this material (dimensionless).
    ///
    /// Estimates, not measurements: engineering tables give 0.5-1.0 for soft rubber on dry,
    /// hard surfaces, higher on rough or matte ones (printed PLA, wood) and lower on smooth,
    /// hard ones (glass, polished metal) and on waxy plastics. The GelSight Mini's gel carries
    /// a pigmented silicone coating whose friction is not published.
    pub fn silicone_friction(self) -> f64 {
        match self {
            Material::Pla => 0.8,
            Material::Wood => 0.7,
            Material::Glass => 0.5,
            Material::Metal => 0.6,
            Material::Abs => 0.7,
            Material::Plastic => 0.5,
        }
    }

    /// Lower-case name for tables and `--list`.
    pub fn as_str(self) -> &'static str {
        match self {
            Material::Pla => "pla",
            Material::Wood => "wood",
            Material::Glass => "glass",
            Material::Metal => "metal",
            Material::Abs => "abs",
            Material::Plastic => "plastic",
        }
    }
}

/// One object: geometry, mass, grasp, and how it is tilted.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectSpec {
    /// Slug used on the command line.
    pub slug: &'static str,
    /// The paper's name.
    pub name: &'static str,
    /// The paper's category (Table II's "Object type").
    pub category: &'static str,
    /// Convex parts, body frame.
    pub parts: Vec<Part>,
    /// Mass of the rigid body, kg (a liquid's mass is extra).
    pub mass_kg: f64,
    /// Centre of mass of the rigid body, body frame, m.
    pub com_m: [f64; 3],
    /// Support polygon in words (what touches the desk).
    pub support: &'static str,
    /// Smallest distance from the grasp's vertical to the support polygon's edge, m (documented
    /// figure, for --list; the physics uses the shapes).
    pub support_margin_m: f64,
    /// Force application point (middle of the fingertips), body frame, m. Its z is the grasp
    /// height above the desk.
    pub grasp_m: [f64; 3],
    /// Distance between the two fingertip pads (object width along the grasp axis), m.
    pub grasp_width_m: f64,
    /// The part of each pad the object covers, relative to the pad centre: half width along x,
    /// and the z range [below, above] (negative below), m.
    pub patch_half_x_m: f64,
    /// See `patch_half_x_m`.
    pub patch_z_m: [f64; 2],
    /// Coulomb friction of the object on the desk.
    pub friction: f64,
    /// What the gripped surface is made of (the gel's friction on it).
    pub material: Material,
    /// Multiplies the gel's shear and twist stiffness: below 1 for soft objects whose own
    /// compliance adds in series with the gel.
    pub compliance_scale: f64,
    /// A liquid inside, if any.
    pub liquid: Option<Liquid>,
    /// How the pre-placing tilt is drawn (Table II).
    pub tilt: TiltSpec,
    /// What the stand-in approximates, in words.
    pub note: &'static str,
    /// Where the stand-in must differ from the object the paper describes, why (tables mark
    /// such rows); `None` when it follows the paper's description.
    pub changed: Option<&'static str>,
}

fn block(slug: &'static str, name: &'static str, side: f64, grasp_h: f64) -> ObjectSpec {
    let h = 0.07;
    ObjectSpec {
        slug,
        name,
        category: "Elongated shape",
        parts: vec![Part::Cuboid {
            center: [0.0, 0.0, h / 2.0],
            half: [side / 2.0, side / 2.0, h / 2.0],
        }],
        mass_kg: 0.142,
        com_m: [0.0, 0.0, h / 2.0],
        support: "full square face",
        support_margin_m: side / 2.0,
        grasp_m: [0.0, 0.0, grasp_h],
        grasp_width_m: side,
        patch_half_x_m: side / 2.0,
        patch_z_m: [-grasp_h, h - grasp_h],
        friction: 0.5,
        material: Material::Pla,
        compliance_scale: 1.0,
        liquid: None,
        tilt: TiltSpec::DEFAULT,
        note: "the paper's 3D-printed block: size and mass as published",
        changed: None,
    }
}

/// Grasp height of the Table II runs for the blocks, m (the paper does not give it; we take the
/// middle of Table I's two heights' range, 2.0 cm).
pub const TABLE2_BLOCK_GRASP_M: f64 = 0.02;

/// The small block (30 x 30 x 70 mm, 142 g) grasped `grasp_h` m above the desk.
pub fn small_rectangular(grasp_h: f64) -> ObjectSpec {
    block("small-rectangular", "Small rectangular", 0.03, grasp_h)
}

/// The large block (50 x 50 x 70 mm, 142 g) grasped `grasp_h` m above the desk.
pub fn large_rectangular(grasp_h: f64) -> ObjectSpec {
    block("large-rectangular", "Large rectangular", 0.05, grasp_h)
}

fn cuboid(center: [f64; 3], half: [f64; 3]) -> Part {
    Part::Cuboid { center, half }
}

fn cylinder(center: [f64; 3], radius: f64, half_height: f64) -> Part {
    Part::Cylinder {
        center,
        radius,
        half_height,
    }
}

#[allow(clippy::too_many_arguments)]
fn spec(
    slug: &'static str,
    name: &'static str,
    category: &'static str,
    parts: Vec<Part>,
    mass_kg: f64,
    com_m: [f64; 3],
    support: &'static str,
    support_margin_m: f64,
    grasp_m: [f64; 3],
    grasp_width_m: f64,
    patch_half_x_m: f64,
    note: &'static str,
) -> ObjectSpec {
    ObjectSpec {
        slug,
        name,
        category,
        parts,
        mass_kg,
        com_m,
        support,
        support_margin_m,
        grasp_m,
        grasp_width_m,
        patch_half_x_m,
        patch_z_m: [-0.007, 0.007],
        friction: 0.5,
        material: Material::Pla,
        compliance_scale: 1.0,
        liquid: None,
        tilt: TiltSpec::DEFAULT,
        note,
        changed: None,
    }
}

/// The 18 objects of Table II, in the table's order.
pub fn table2_objects() -> Vec<ObjectSpec> {
    let g = TABLE2_BLOCK_GRASP_M;
    let mut v = vec![small_rectangular(g), large_rectangular(g)];
    v.push(spec(
        "wooden-rectangular",
        "Wooden rectangular",
        "Elongated shape",
        vec![cuboid([0.0, 0.0, 0.045], [0.02, 0.0125, 0.045])],
        0.054,
        [0.0, 0.0, 0.045],
        "40 x 25 mm face",
        0.0125,
        [0.0, 0.0, 0.03],
        0.025,
        0.02,
        "assumed 40 x 25 x 90 mm pine block (0.6 g/cm^3), grasped across its 25 mm side",
    ));
    v.push(spec(
        "wooden-cylinder",
        "Wooden cylinder",
        "Elongated shape",
        vec![cylinder([0.0, 0.0, 0.045], 0.015, 0.045)],
        0.05,
        [0.0, 0.0, 0.045],
        "30 mm disc",
        0.015,
        [0.0, 0.0, 0.03],
        0.03,
        0.004,
        "assumed 30 mm x 90 mm beech dowel; the round side touches each pad along a 8 mm strip",
    ));
    v.push(spec(
        "beaker",
        "Beaker",
        "Elongated shape",
        vec![cylinder([0.0, 0.0, 0.04], 0.026, 0.04)],
        0.06,
        [0.0, 0.0, 0.03],
        "52 mm ring (rim of the base)",
        0.026,
        [0.0, 0.0, 0.035],
        0.052,
        0.005,
        "assumed 100 ml glass beaker, 52 x 80 mm, 60 g, centre of mass low (thick base)",
    ));
    v.push(spec(
        "metal-rectangular",
        "Metal rectangular",
        "Elongated shape",
        vec![cuboid([0.0, 0.0, 0.025], [0.03, 0.02, 0.025])],
        0.32,
        [0.0, 0.0, 0.025],
        "60 x 40 mm face",
        0.02,
        [0.0, 0.0, 0.025],
        0.04,
        0.03,
        "assumed 60 x 40 x 50 mm aluminium block, 320 g",
    ));
    // V block: two arms leaning 30 degrees out from a ridge, standing on their feet.
    let arm = |s: f64| Part::TiltedCuboid {
        center: [0.0, s * 0.017, 0.03],
        half: [0.02, 0.005, 0.032],
        angle_rad: s * std::f64::consts::FRAC_PI_6,
    };
    let mut vb = spec(
        "v-block",
        "V block",
        "V shape",
        vec![arm(1.0), arm(-1.0)],
        0.06,
        [0.0, 0.0, 0.03],
        "two 40 x 10 mm feet 66 mm apart (along y)",
        0.02,
        [0.0, 0.0, 0.03],
        0.012,
        0.012,
        "assumed 3D-printed inverted V, 40 mm deep, arms 10 mm thick, grasped across the ridge",
    );
    vb.grasp_m = [0.0, 0.0, 0.055];
    vb.patch_z_m = [-0.005, 0.005];
    v.push(vb);
    // Joint: a PVC pipe elbow standing as an inverted V on its two socket ends, grasped at
    // the tip of the V (the bend), high above and far from its centre of mass (the paper,
    // VI-B). The V lies in the pad's plane (body x-z): along x it stands on two feet 48 mm
    // apart, across the grasp (y, the roll axis) only on a socket's 32 mm diameter.
    let elbow_arm = |s: f64| Part::LeaningCylinder {
        center: [s * 0.012, 0.0, 0.0288],
        radius: 0.013,
        half_height: 0.024,
        angle_rad: -s * std::f64::consts::FRAC_PI_6,
    };
    let elbow_socket = |s: f64| cylinder([s * 0.024, 0.0, 0.004], 0.016, 0.004);
    let mut joint = spec(
        "joint",
        "Joint",
        "V shape",
        vec![
            elbow_arm(1.0),
            elbow_arm(-1.0),
            elbow_socket(1.0),
            elbow_socket(-1.0),
            // The bend at the tip, where the pads close on it.
            cuboid([0.0, 0.0, 0.0496], [0.013, 0.013, 0.01]),
        ],
        0.045,
        [0.0, 0.0, 0.03],
        "two 32 mm socket ends 48 mm apart (along x)",
        0.016,
        [0.0, 0.0, 0.0496],
        0.026,
        0.008,
        "assumed PVC elbow for 26 mm pipe, 60 degree V, 48 mm arms standing on their two 32 mm socket ends, 45 g, grasped at the tip of the V (50 mm up, centre of mass 20 mm below the grasp)",
    );
    joint.tilt = TiltSpec {
        roll_mean_deg: 10.0,
        roll_random_sign: false,
        pitch_mean_deg: -5.0,
        pitch_random_sign: false,
    };
    v.push(joint);
    v.push(spec(
        "lego-blocks",
        "LEGO blocks",
        "Asymmetry",
        vec![
            cuboid([0.0, 0.0, 0.0144], [0.016, 0.008, 0.0144]),
            cuboid([0.008, 0.0, 0.0384], [0.008, 0.008, 0.0096]),
        ],
        0.03,
        [0.0027, 0.0, 0.021],
        "32 x 16 mm brick base",
        0.008,
        [0.0, 0.0, 0.02],
        0.016,
        0.016,
        "assumed stack of 2x4 bricks with a 2x2 brick off-centre on top, 30 g",
    ));
    v.push(spec(
        "metal-object",
        "Metal object",
        "Asymmetry",
        vec![
            cuboid([0.0, 0.0, 0.004], [0.02, 0.01, 0.004]),
            cuboid([-0.014, 0.0, 0.03], [0.006, 0.01, 0.022]),
        ],
        0.09,
        [-0.008, 0.0, 0.018],
        "40 x 20 mm plate",
        0.01,
        [-0.014, 0.0, 0.02],
        0.02,
        0.006,
        "assumed L bracket in steel: 40 x 20 x 8 mm base, 12 mm post on one end, grasped low on the post (20 mm up)",
    ));
    let foot = |x: f64, y: f64| cuboid([x, y, 0.002], [0.003, 0.003, 0.002]);
    v.push(spec(
        "metal-pedestal",
        "Metal pedestal",
        "Non-surface contact",
        vec![
            foot(0.025, 0.025),
            foot(-0.025, 0.025),
            foot(0.025, -0.025),
            foot(-0.025, -0.025),
            cuboid([0.0, 0.0, 0.009], [0.03, 0.03, 0.005]),
            cylinder([0.0, 0.0, 0.034], 0.012, 0.02),
        ],
        0.25,
        [0.0, 0.0, 0.016],
        "four 6 mm feet on a 50 mm square",
        0.022,
        [0.0, 0.0, 0.035],
        0.024,
        0.006,
        "assumed steel pedestal: 60 mm square plate on four feet, 24 mm post",
    ));
    let mut conn = spec(
        "conversion-connector",
        "Conversion connector",
        "Non-surface contact",
        vec![
            cylinder([0.0, 0.0, 0.03], 0.012, 0.025),
            // The foot's face is cut 10 degrees to the body axis (lowest corner at z = 0): the
            // body stands tilted in its stable pose. The foot is wider than the body's
            // footprint, so the body's rim never touches the desk first (a second contact
            // would make a second, tilted rest the placer could stop in).
            Part::TiltedCuboid {
                center: [0.0, 0.0, 0.00573],
                half: [0.016, 0.016, 0.003],
                angle_rad: 10f64.to_radians(),
            },
        ],
        0.04,
        [0.0, 0.0, 0.03],
        "a 32 x 32 mm foot cut 10 degrees to the body",
        0.015,
        [0.0, 0.0, 0.035],
        0.024,
        0.005,
        "assumed adapter body on a foot whose face is cut 10 degrees to its axis: it stands tilted; its stable pose is where it settles",
    );
    conn.tilt = TiltSpec {
        roll_mean_deg: 10.0,
        roll_random_sign: true,
        pitch_mean_deg: 3.0,
        pitch_random_sign: true,
    };
    v.push(conn);
    let tube = |slug, name, cap_r: f64, len: f64, mass, note| {
        let mut t = spec(
            slug,
            name,
            "Soft material",
            vec![
                cylinder([0.0, 0.0, 0.006], cap_r, 0.006),
                cuboid([0.0, 0.0, 0.012 + len / 2.0], [0.02, 0.008, len / 2.0]),
            ],
            mass,
            [0.0, 0.0, 0.012 + 0.4 * len],
            "cap disc",
            cap_r,
            [0.0, 0.0, 0.03],
            0.016,
            0.02,
            note,
        );
        t.compliance_scale = 0.4;
        t
    };
    v.push(tube(
        "wood-bond-tube",
        "Wood bond tube",
        0.012,
        0.1,
        0.06,
        "assumed glue tube standing on a 24 mm cap, rigid body with a soft grasp (gel stiffness x0.4)",
    ));
    let mut cream = tube(
        "hand-cream-tube",
        "Hand cream tube",
        0.01,
        0.09,
        0.05,
        "assumed cream tube on a 20 mm cap, rigid body with a soft grasp (gel stiffness x0.4)",
    );
    cream.tilt = TiltSpec {
        roll_mean_deg: 5.0,
        roll_random_sign: true,
        pitch_mean_deg: 5.0,
        pitch_random_sign: true,
    };
    v.push(cream);
    let leg = |x: f64, y: f64| cuboid([x, y, 0.02], [0.004, 0.004, 0.02]);
    v.push(spec(
        "test-tube-stand",
        "Test tube stand",
        "Fewer contact",
        vec![
            leg(0.05, 0.025),
            leg(-0.05, 0.025),
            leg(0.05, -0.025),
            leg(-0.05, -0.025),
            cuboid([0.0, 0.0, 0.043], [0.055, 0.03, 0.003]),
        ],
        0.12,
        [0.0, 0.0, 0.03],
        "four legs on a 100 x 50 mm rectangle",
        0.025,
        [0.0, 0.0, 0.043],
        0.006,
        0.02,
        "assumed wire-and-plate rack on four legs, grasped at the top plate's edge",
    ));
    v.push(spec(
        "metal-part",
        "Metal part",
        "Fewer contact",
        vec![
            cuboid([0.03, 0.0, 0.003], [0.004, 0.025, 0.003]),
            cuboid([-0.03, 0.015, 0.003], [0.004, 0.004, 0.003]),
            cuboid([-0.03, -0.015, 0.003], [0.004, 0.004, 0.003]),
            cuboid([0.0, 0.0, 0.012], [0.035, 0.025, 0.006]),
        ],
        0.2,
        [0.0, 0.0, 0.011],
        "three pads (a bar and two bosses) over 60 x 50 mm",
        0.02,
        [0.0, 0.0, 0.012],
        0.05,
        0.02,
        "assumed machined steel part resting on three pads",
    ));
    // Round-bottom flask on its round bottom: the desk touches the bulb at one point, and for
    // small tilts the desk's force passes through the bottom's centre of curvature. A bottom
    // of the sphere's own 29 mm radius cannot carry it: the neck puts the centre of mass above
    // that centre (and a liquid inside, whose weight always hangs under the sphere's centre,
    // passes through the contact and does not help), so such a flask rolls over. The paper's
    // flask stood: its bottom is taken as a dome of twice the sphere's radius.
    let bulb_r: f64 = 0.029;
    let dome_r = 2.0 * bulb_r;
    let junction: f64 = 0.02;
    let bulb_z = (bulb_r * bulb_r - junction * junction).sqrt() + dome_r
        - (dome_r * dome_r - junction * junction).sqrt();
    let mut flask = spec(
        "round-bottom-flask",
        "Round bottom flask",
        "Round shape",
        vec![
            Part::DomedBulb {
                center: [0.0, 0.0, bulb_z],
                radius: bulb_r,
                bottom_radius: dome_r,
                junction_radius: junction,
            },
            cylinder([0.0, 0.0, 0.0625], 0.013, 0.0175),
        ],
        0.05,
        // Bulb 42 g at its centre, neck 8 g at its middle.
        [0.0, 0.0, (0.042 * bulb_z + 0.008 * 0.0625) / 0.05],
        "one point of a round bottom (curvature radius 58 mm)",
        0.0,
        [0.0, 0.0, bulb_z],
        2.0 * bulb_r,
        0.004,
        "assumed 100 ml flask: 58 mm bulb (42 g of glass) and a 26 mm neck (8 g), standing on its round bottom, grasped at the bulb's equator; the round side touches each pad along a 8 mm strip",
    );
    flask.changed = Some(
        "its round bottom is a dome of 58 mm curvature radius, not the bulb's 29 mm: with the neck's glass the centre of mass (31 mm up) lies above a 29 mm bottom's centre of curvature and the flask rolls over; the paper's flask stood",
    );
    v.push(flask);
    let mut bottle = spec(
        "bottle-with-liquid",
        "Bottle with liquid",
        "Liquid",
        vec![cylinder([0.0, 0.0, 0.06], 0.025, 0.06)],
        0.05,
        [0.0, 0.0, 0.055],
        "50 mm disc",
        0.025,
        [0.0, 0.0, 0.04],
        0.05,
        0.005,
        "assumed 50 x 120 mm plastic bottle, 50 g, half full (100 g of water)",
    );
    bottle.liquid = Some(Liquid {
        mass_kg: 0.1,
        rest_center_m: [0.0, 0.0, 0.025],
        shift_m_per_rad: 0.02,
        time_constant_s: 0.3,
    });
    v.push(bottle);
    for o in &mut v {
        o.material = material_of(o.slug);
    }
    v
}

/// The gripped material of each stand-in (our reading of the paper's photo and names).
fn material_of(slug: &str) -> Material {
    match slug {
        "wooden-rectangular" | "wooden-cylinder" => Material::Wood,
        "beaker" | "round-bottom-flask" => Material::Glass,
        "metal-rectangular" | "metal-object" | "metal-pedestal" | "metal-part"
        | "test-tube-stand" => Material::Metal,
        "lego-blocks" => Material::Abs,
        "joint"
        | "conversion-connector"
        | "wood-bond-tube"
        | "hand-cream-tube"
        | "bottle-with-liquid" => Material::Plastic,
        _ => Material::Pla,
    }
}

/// Looks an object up by slug. The blocks take `grasp_h` (m) when given; the others use their
/// own grasp point unless `grasp_h` is given.
pub fn object_by_slug(slug: &str, grasp_h: Option<f64>) -> Option<ObjectSpec> {
    match slug {
        "small-rectangular" => Some(small_rectangular(grasp_h.unwrap_or(0.01))),
        "large-rectangular" => Some(large_rectangular(grasp_h.unwrap_or(0.01))),
        _ => {
            let mut o = table2_objects().into_iter().find(|o| o.slug == slug)?;
            if let Some(h) = grasp_h {
                o.grasp_m[2] = h;
            }
            Some(o)
        }
    }
}

/// Total mass including any liquid, kg.
pub fn total_mass(o: &ObjectSpec) -> f64 {
    o.mass_kg + o.liquid.map_or(0.0, |l| l.mass_kg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::object_shapes;

    /// The footprint of the parts that reach the desk in the nominal pose (bounding box of
    /// their bottoms, the support polygon's extent for these shapes), m: x range, y range.
    fn footprint(o: &ObjectSpec) -> ([f64; 2], [f64; 2]) {
        let mut x = [f64::MAX, f64::MIN];
        let mut y = [f64::MAX, f64::MIN];
        for (pose, shape) in object_shapes(o) {
            let aabb = shape.compute_aabb(&pose);
            if aabb.mins.z > 0.001 {
                continue;
            }
            x = [x[0].min(aabb.mins.x), x[1].max(aabb.maxs.x)];
            y = [y[0].min(aabb.mins.y), y[1].max(aabb.maxs.y)];
        }
        (x, y)
    }

    /// See the module docs: every stand-in is grasped above its support, with the support edge
    /// at least `h tan(11 deg)` from the grasp's vertical in both axes. The conversion connector
    /// is left out: it is built to tip into a tilted stable pose, so its nominal-pose footprint
    /// is not its support. So is the round-bottom flask: it touches the desk at one point; what
    /// tells its tilt is the grasp's height above the sphere's centre (the desk's force passes
    /// through the centre, `h_c sin(tilt)` from the grasp's vertical), not a support edge.
    #[test]
    fn every_stand_in_is_grasped_well_inside_its_support() {
        let need = 11f64.to_radians().tan();
        let mut objs = vec![small_rectangular(0.025), large_rectangular(0.025)];
        objs.extend(table2_objects());
        let mut too_close = Vec::new();
        for o in objs
            .iter()
            .filter(|o| !["conversion-connector", "round-bottom-flask"].contains(&o.slug))
        {
            let (x, y) = footprint(o);
            let g = o.grasp_m;
            let mx = (g[0] - x[0]).min(x[1] - g[0]);
            let my = (g[1] - y[0]).min(y[1] - g[1]);
            let h = g[2];
            eprintln!(
                "{:<22} margin x {:.1} y {:.1} mm, grasp {:.1} mm: {:.2} {:.2}",
                o.slug,
                mx * 1e3,
                my * 1e3,
                h * 1e3,
                mx / h,
                my / h
            );
            if !(mx / h > need && my / h > need) {
                too_close.push(o.slug);
            }
        }
        assert!(
            too_close.is_empty(),
            "support edge too close: {too_close:?}"
        );
    }

    /// The paper grasps the Joint at the tip of its V, far from its centre of gravity: the
    /// grasp is the stand-in's highest part, at least 15 mm above the centre of mass.
    #[test]
    fn the_joint_is_grasped_at_the_tip_of_its_v() {
        let j = object_by_slug("joint", None).unwrap();
        let top = object_shapes(&j)
            .iter()
            .map(|(p, s)| s.compute_aabb(p).maxs.z)
            .fold(f64::MIN, f64::max);
        let tip = j.parts.last().unwrap();
        let Part::Cuboid { center, half } = *tip else {
            panic!("the tip is the bend: {tip:?}")
        };
        assert!((center[2] + half[2] - top).abs() < 1e-9, "tip not on top");
        assert_eq!(j.grasp_m[2], center[2], "grasped at the bend");
        assert!(j.grasp_m[2] - j.com_m[2] > 0.015, "{:?}", j.grasp_m);
        assert_eq!(j.changed, None);
    }

    /// The flask stands on a round bottom: its lowest point is a single point on its axis
    /// (the shapes rise on every side of it), and its centre of mass lies below the bottom's
    /// centre of curvature, so it stands (the stated dome, see `changed`).
    #[test]
    fn the_flask_stands_on_a_round_bottom() {
        let f = object_by_slug("round-bottom-flask", None).unwrap();
        let shapes = object_shapes(&f);
        let (pose, bulb) = &shapes[0];
        let lowest = bulb.compute_aabb(pose).mins.z;
        assert!(lowest.abs() < 1e-6, "bottom at {lowest}");
        let Part::DomedBulb {
            bottom_radius,
            junction_radius,
            ..
        } = f.parts[0]
        else {
            panic!("{:?}", f.parts[0])
        };
        // 2 mm off the axis the bottom has risen by about d^2 / (2 R): a curve, not a flat.
        let probe = |x: f64| {
            let mut z = 0.0;
            while !bulb.contains_point(pose, rapier3d_f64::math::Vector::new(x, 0.0, z)) {
                z += 1e-5;
            }
            z
        };
        let d = 0.01;
        let rise = probe(d);
        let expected = d * d / (2.0 * bottom_radius);
        assert!(
            (rise - expected).abs() < 0.3 * expected,
            "rise {rise} vs {expected}"
        );
        assert!(junction_radius > d);
        assert!(f.com_m[2] < bottom_radius, "{:?}", f.com_m);
        assert!(f.changed.is_some());
    }
}
