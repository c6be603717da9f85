//! The Franka Emika Panda as data, from published figures (Franka's documentation of the
//! control parameters and kinematics, and Gaz et al. 2019 for the inertials), and [`urdf`],
//! which writes our own URDF from them.
//!
//! Nothing here is copied from a third-party model: joint origins are derived from the
//! modified DH rows, collision and visual shapes are our own rough primitives.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
use std::fmt::Write as _;

/// Number of arm joints.
pub const DOF: usize = 7;

/// One row of the modified (Craig) DH table:
/// `T(i-1, i) = RotX(alpha) * TransX(a) * RotZ(theta) * TransZ(d)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhRow {
    pub a: f64,
    pub d: f64,
    pub alpha: f64,
}

/// Joints 1 to 7, then the fixed flange row (link 8).
#[rustfmt::skip]
pub const DH: [DhRow; DOF + 1] = [
    DhRow { a: 0.0, d: 0.333, alpha: 0.0 },
    DhRow { a: 0.0, d: 0.0, alpha: -FRAC_PI_2 },
    DhRow { a: 0.0, d: 0.316, alpha: FRAC_PI_2 },
    DhRow { a: 0.0825, d: 0.0, alpha: FRAC_PI_2 },
    DhRow { a: -0.0825, d: 0.384, alpha: -FRAC_PI_2 },
    DhRow { a: 0.0, d: 0.0, alpha: FRAC_PI_2 },
    DhRow { a: 0.088, d: 0.0, alpha: FRAC_PI_2 },
    DhRow { a: 0.0, d: 0.107, alpha: 0.0 },
];

impl DhRow {
    /// The URDF joint origin of this row: `RotX(alpha) * TransX(a) * TransZ(d)` is a
    /// translation of `(a, -d sin(alpha), d cos(alpha))` followed by a roll of `alpha`; the
    /// joint then turns about its own z (the URDF axis `0 0 1`).
    pub fn origin(&self) -> ([f64; 3], [f64; 3]) {
        let (s, c) = self.alpha.sin_cos();
        ([self.a, -self.d * s, self.d * c], [self.alpha, 0.0, 0.0])
    }
}

/// Per-joint limits (Franka's control parameters for the Panda).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub q_min: f64,
    pub q_max: f64,
    /// rad/s
    pub qd: f64,
    /// rad/s²
    pub qdd: f64,
    /// rad/s³
    pub qddd: f64,
    /// N m
    pub tau: f64,
}

const fn lim(q_min: f64, q_max: f64, qd: f64, qdd: f64, qddd: f64, tau: f64) -> JointLimits {
    JointLimits {
        q_min,
        q_max,
        qd,
        qdd,
        qddd,
        tau,
    }
}

#[rustfmt::skip]
pub const LIMITS: [JointLimits; DOF] = [
    lim(-2.8973, 2.8973, 2.175, 15.0, 7500.0, 87.0),
    lim(-1.7628, 1.7628, 2.175, 7.5, 3750.0, 87.0),
    lim(-2.8973, 2.8973, 2.175, 10.0, 5000.0, 87.0),
    lim(-3.0718, -0.0698, 2.175, 12.5, 6250.0, 87.0),
    lim(-2.8973, 2.8973, 2.61, 15.0, 7500.0, 12.0),
    lim(-0.0175, 3.7525, 2.61, 20.0, 10000.0, 12.0),
    lim(-2.8973, 2.8973, 2.61, 20.0, 10000.0, 12.0),
];

/// Torque rate limit on every joint, N m/s.
pub const TAU_RATE_MAX: f64 = 1000.0;

/// The "ready" pose of panda.md's check values.
pub const Q_READY: [f64; DOF] = [
    0.0,
    -FRAC_PI_4,
    0.0,
    -3.0 * FRAC_PI_4,
    0.0,
    FRAC_PI_2,
    FRAC_PI_4,
];

/// The hand's orientation on the flange (roll, pitch, yaw).
pub const HAND_RPY: [f64; 3] = [0.0, 0.0, -FRAC_PI_4];
/// The TCP lies this far along the hand's z.
pub const TCP_OFFSET: f64 = 0.1034;
/// Origin of both finger joints in the hand frame.
pub const FINGER_ORIGIN: [f64; 3] = [0.0, 0.0, 0.0584];
/// Each finger travels 0 to this far (m), so the hand opens twice this.
pub const FINGER_TRAVEL: f64 = 0.04;
/// Finger speed limit, m/s.
pub const FINGER_SPEED: f64 = 0.2;
/// The finger joints have no published force figure here; the Franka hand's continuous grasp
/// force is 70 N, which we use as the prismatic joints' effort limit.
pub const FINGER_FORCE: f64 = 70.0;

/// Mass (kg), centre of mass (m) and inertia about it (kg m², `[ixx, ixy, ixz, iyy, iyz,
/// izz]`), in the link's own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    pub mass: f64,
    pub com: [f64; 3],
    pub inertia: [f64; 6],
}

const fn inertial(mass: f64, com: [f64; 3], inertia: [f64; 6]) -> Inertial {
    Inertial { mass, com, inertia }
}

/// Links 1 to 7 (Gaz et al. 2019), in the DH link frames.
#[rustfmt::skip]
pub const LINK_INERTIALS: [Inertial; DOF] = [
    inertial(4.970684, [0.003875, 0.002081, -0.04762], [0.70337, -1.39e-4, 6.772e-3, 0.70661, 1.9169e-2, 9.117e-3]),
    inertial(0.646926, [-0.003141, -0.02872, 0.003495], [7.962e-3, -3.925e-3, 1.0254e-2, 2.811e-2, 7.04e-4, 2.5995e-2]),
    inertial(3.228604, [0.027518, 0.039252, -0.066502], [3.7242e-2, -4.761e-3, -1.1396e-2, 3.6155e-2, -1.2805e-2, 1.083e-2]),
    inertial(3.587895, [-0.05317, 0.104419, 0.027454], [2.5853e-2, 7.796e-3, -1.332e-3, 1.9552e-2, 8.641e-3, 2.8323e-2]),
    inertial(1.225946, [-0.011953, 0.041065, -0.038437], [3.5549e-2, -2.117e-3, -4.037e-3, 2.9474e-2, 2.29e-4, 8.627e-3]),
    inertial(1.666555, [0.060149, -0.014117, -0.010517], [1.964e-3, 1.09e-4, -1.158e-3, 4.354e-3, 3.41e-4, 5.433e-3]),
    inertial(0.735522, [0.010517, -0.004252, 0.061597], [1.2516e-2, -4.28e-4, -1.196e-3, 1.0027e-2, -7.41e-4, 4.815e-3]),
];

/// Link 0: only its mass is published. It is bolted to the world, so its centre of mass and
/// inertia never enter the dynamics; we use a solid cylinder of the base's size (r 0.06 m,
/// h 0.14 m) centred on its axis.
pub const LINK0_INERTIAL: Inertial = {
    let (m, r, h) = (0.629769, 0.06, 0.14);
    let side = m * (3.0 * r * r + h * h) / 12.0;
    inertial(
        m,
        [0.0, 0.0, 0.07],
        [side, 0.0, 0.0, side, 0.0, m * r * r / 2.0],
    )
};

/// The hand (published: mass, centre of mass and diagonal inertia).
pub const HAND_INERTIAL: Inertial = inertial(
    0.73,
    [-0.01, 0.0, 0.03],
    [0.001, 0.0, 0.0, 0.0025, 0.0, 0.0017],
);

/// Finger pad box (x, y, z) in m; the inner face lies on the finger frame's origin plane, so
/// the opening between the pads is twice the joint position.
pub const FINGER_PAD: [f64; 3] = [0.021, 0.02, 0.054];

/// Each finger: 0.015 kg (published); inertia of a solid box the size of the pad, ours.
pub const fn finger_inertial(side: f64) -> Inertial {
    let m = 0.015;
    let [x, y, z] = FINGER_PAD;
    inertial(
        m,
        [0.0, side * y / 2.0, z / 2.0],
        [
            m * (y * y + z * z) / 12.0,
            0.0,
            0.0,
            m * (x * x + z * z) / 12.0,
            0.0,
            m * (x * x + y * y) / 12.0,
        ],
    )
}

/// Link names, base to tip.
pub const BASE_LINK: &str = "panda_link0";
pub const FLANGE_LINK: &str = "panda_link8";
pub const HAND_LINK: &str = "panda_hand";
pub const TCP_LINK: &str = "panda_tcp";
pub const LEFT_FINGER_LINK: &str = "panda_leftfinger";
pub const RIGHT_FINGER_LINK: &str = "panda_rightfinger";

/// Arm joint names, `panda_joint1` to `panda_joint7`.
pub fn joint_names() -> [String; DOF] {
    std::array::from_fn(|i| format!("panda_joint{}", i + 1))
}

/// A primitive shape with its pose in the link frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Along its local z.
    Cylinder {
        radius: f64,
        length: f64,
        xyz: [f64; 3],
        rpy: [f64; 3],
    },
    Sphere {
        radius: f64,
        xyz: [f64; 3],
    },
    Box {
        size: [f64; 3],
        xyz: [f64; 3],
        rpy: [f64; 3],
    },
}

const Z: [f64; 3] = [0.0; 3];
/// Turns a cylinder's z onto the link's -y (then symmetric, so along y).
const ALONG_Y: [f64; 3] = [FRAC_PI_2, 0.0, 0.0];
/// Turns a cylinder's z onto the link's x.
const ALONG_X: [f64; 3] = [0.0, FRAC_PI_2, 0.0];

fn cyl(radius: f64, length: f64, xyz: [f64; 3], rpy: [f64; 3]) -> Shape {
    Shape::Cylinder {
        radius,
        length,
        xyz,
        rpy,
    }
}
fn sph(radius: f64, xyz: [f64; 3]) -> Shape {
    Shape::Sphere { radius, xyz }
}

/// Collision (and visual) shapes of link `i` (0 to 7), in its DH frame. Rough envelopes of
/// the real links, a little generous so that the planner keeps clear.
pub fn link_shapes(i: usize) -> Vec<Shape> {
    match i {
        // Base: the column from the floor to the shoulder housing (link 1 starts at 0.333 m
        // but its body hangs down to about 0.14 m), plus the cable foot behind it.
        0 => vec![
            cyl(0.075, 0.14, [0.0, 0.0, 0.07], Z),
            Shape::Box {
                size: [0.1, 0.11, 0.06],
                xyz: [-0.1, 0.0, 0.03],
                rpy: Z,
            },
        ],
        // Shoulder column: hangs from the J2 axis (frame origin) down to the base.
        1 => vec![cyl(0.065, 0.19, [0.0, 0.0, -0.095], Z), sph(0.065, Z)],
        // Shoulder link: from J2 along -y (down the upper arm) to about 0.2 m.
        2 => vec![cyl(0.065, 0.2, [0.0, -0.1, 0.0], ALONG_Y), sph(0.065, Z)],
        // Upper arm: from the J3 housing along -z (towards the shoulder) and the elbow bulge
        // out to the J4 axis at x = 0.0825.
        3 => vec![
            cyl(0.06, 0.15, [0.0, 0.0, -0.075], Z),
            sph(0.06, [0.0825, 0.0, 0.0]),
        ],
        // Elbow: around the J4 axis (z) and the start of the forearm along +y.
        4 => vec![
            cyl(0.06, 0.12, Z, Z),
            cyl(0.055, 0.1, [-0.0825, 0.05, 0.0], ALONG_Y),
        ],
        // Forearm: along its own axis (z, up to J5's frame at the wrist) from the elbow.
        5 => vec![cyl(0.055, 0.26, [0.0, 0.0, -0.13], Z), sph(0.055, Z)],
        // Wrist: around the J6 axis (z) and out along x to the J7 axis.
        6 => vec![
            cyl(0.055, 0.12, Z, Z),
            cyl(0.045, 0.088, [0.044, 0.0, 0.0], ALONG_X),
        ],
        // Last link: along the J7 axis (z) from the wrist to the flange at 0.107 m.
        7 => vec![cyl(0.045, 0.12, [0.0, 0.0, 0.05], Z)],
        _ => Vec::new(),
    }
}

/// The hand's body: a box from the flange face up to the finger joints.
pub fn hand_shapes() -> Vec<Shape> {
    vec![Shape::Box {
        size: [0.063, 0.204, 0.058],
        xyz: [0.0, 0.0, 0.029],
        rpy: Z,
    }]
}

/// A finger pad; `side` is +1 for the left finger (moving along +y), -1 for the right.
pub fn finger_shapes(side: f64) -> Vec<Shape> {
    let [x, y, z] = FINGER_PAD;
    vec![Shape::Box {
        size: [x, y, z],
        xyz: [0.0, side * y / 2.0, z / 2.0],
        rpy: Z,
    }]
}

/// A number as the URDF gets it. Round-off below 1e-12 (for example `0.316 * cos(pi/2)`) is
/// written as 0 so that the file reads cleanly; the shortest round-trip form otherwise.
fn num(x: f64) -> String {
    if x.abs() < 1e-12 {
        "0".to_string()
    } else {
        format!("{x}")
    }
}

fn v3(v: [f64; 3]) -> String {
    format!("{} {} {}", num(v[0]), num(v[1]), num(v[2]))
}

fn write_inertial(out: &mut String, i: &Inertial) {
    let [ixx, ixy, ixz, iyy, iyz, izz] = i.inertia.map(num);
    // Writing to a String cannot fail.
    let _ = write!(
        out,
        "    <inertial>\n      <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n      <mass value=\"{}\"/>\n      \
         <inertia ixx=\"{ixx}\" ixy=\"{ixy}\" ixz=\"{ixz}\" iyy=\"{iyy}\" iyz=\"{iyz}\" izz=\"{izz}\"/>\n    </inertial>\n",
        v3(i.com),
        num(i.mass),
    );
}

fn write_shape(out: &mut String, kind: &str, s: &Shape, material: Option<&str>) {
    let (xyz, rpy, geom) = match *s {
        // A link's collision body is the capsule inscribed in its cylinder (same radius and
        // axial extent, rounded ends). Rapier has closed-form capsule contacts, while a
        // cylinder goes through GJK/EPA every step: with nine link shapes near blocks, that
        // was a tenth of the physics step (`tandem bench twin`).
        Shape::Cylinder {
            radius,
            length,
            xyz,
            rpy,
        } if kind == "collision" => (
            xyz,
            rpy,
            format!(
                "<capsule radius=\"{}\" length=\"{}\"/>",
                num(radius),
                num((length - 2.0 * radius).max(0.0))
            ),
        ),
        Shape::Cylinder {
            radius,
            length,
            xyz,
            rpy,
        } => (
            xyz,
            rpy,
            format!(
                "<cylinder radius=\"{}\" length=\"{}\"/>",
                num(radius),
                num(length)
            ),
        ),
        Shape::Sphere { radius, xyz } => (xyz, Z, format!("<sphere radius=\"{}\"/>", num(radius))),
        Shape::Box { size, xyz, rpy } => (xyz, rpy, format!("<box size=\"{}\"/>", v3(size))),
    };
    let _ = write!(
        out,
        "    <{kind}>\n      <origin xyz=\"{}\" rpy=\"{}\"/>\n      <geometry>\n        {geom}\n      </geometry>\n",
        v3(xyz),
        v3(rpy)
    );
    if let Some(m) = material {
        let _ = writeln!(out, "      <material name=\"{m}\"/>");
    }
    let _ = writeln!(out, "    </{kind}>");
}

fn write_link(
    out: &mut String,
    name: &str,
    inertial: Option<&Inertial>,
    shapes: &[Shape],
    material: &str,
) {
    let _ = writeln!(out, "  <link name=\"{name}\">");
    if let Some(i) = inertial {
        write_inertial(out, i);
    }
    for s in shapes {
        write_shape(out, "visual", s, Some(material));
    }
    for s in shapes {
        write_shape(out, "collision", s, None);
    }
    let _ = writeln!(out, "  </link>");
}

struct JointSpec<'a> {
    name: &'a str,
    kind: &'a str,
    parent: &'a str,
    child: &'a str,
    xyz: [f64; 3],
    rpy: [f64; 3],
    /// axis, lower, upper, effort, velocity
    motion: Option<([f64; 3], f64, f64, f64, f64)>,
    mimic: Option<&'a str>,
}

fn write_joint(out: &mut String, j: &JointSpec) {
    let _ = write!(
        out,
        "  <joint name=\"{}\" type=\"{}\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n    \
         <origin xyz=\"{}\" rpy=\"{}\"/>\n",
        j.name,
        j.kind,
        j.parent,
        j.child,
        v3(j.xyz),
        v3(j.rpy)
    );
    if let Some((axis, lower, upper, effort, velocity)) = j.motion {
        let _ = write!(
            out,
            "    <axis xyz=\"{}\"/>\n    <limit lower=\"{}\" upper=\"{}\" effort=\"{}\" velocity=\"{}\"/>\n",
            v3(axis),
            num(lower),
            num(upper),
            num(effort),
            num(velocity)
        );
    }
    if let Some(m) = j.mimic {
        let _ = writeln!(
            out,
            "    <mimic joint=\"{m}\" multiplier=\"1\" offset=\"0\"/>"
        );
    }
    let _ = writeln!(out, "  </joint>");
}

/// Our Panda URDF: links `panda_link0` to `panda_link8` (the flange), the hand, two fingers
/// and a `panda_tcp` frame; `assets/panda/panda.urdf` is exactly this text.
pub fn urdf() -> String {
    let mut out = String::new();
    out.push_str(
        "<?xml version=\"1.0\"?>\n\
         <!-- Generated by tandem::robot::panda::urdf() from the published Panda figures\n     \
         (modified DH, Franka limits, Gaz et al. 2019 inertials). Do not edit: regenerate it. -->\n\
         <robot name=\"panda\">\n  \
         <material name=\"panda_white\">\n    <color rgba=\"0.95 0.95 0.95 1\"/>\n  </material>\n  \
         <material name=\"panda_dark\">\n    <color rgba=\"0.2 0.2 0.22 1\"/>\n  </material>\n",
    );
    // Links alternate in colour so that the joints stand out in a viewer.
    let colour = |i: usize| {
        if i.is_multiple_of(2) {
            "panda_white"
        } else {
            "panda_dark"
        }
    };
    write_link(
        &mut out,
        BASE_LINK,
        Some(&LINK0_INERTIAL),
        &link_shapes(0),
        colour(0),
    );
    for (i, row) in DH.iter().take(DOF).enumerate() {
        let link = format!("panda_link{}", i + 1);
        write_link(
            &mut out,
            &link,
            Some(&LINK_INERTIALS[i]),
            &link_shapes(i + 1),
            colour(i + 1),
        );
        let (xyz, rpy) = row.origin();
        let l = &LIMITS[i];
        write_joint(
            &mut out,
            &JointSpec {
                name: &format!("panda_joint{}", i + 1),
                kind: "revolute",
                parent: &format!("panda_link{i}"),
                child: &link,
                xyz,
                rpy,
                motion: Some(([0.0, 0.0, 1.0], l.q_min, l.q_max, l.tau, l.qd)),
                mimic: None,
            },
        );
    }
    // The flange: a frame only, no body of its own (link 7's shape reaches it).
    write_link(&mut out, FLANGE_LINK, None, &[], "panda_white");
    let (xyz, rpy) = DH[DOF].origin();
    let fixed = |name, parent, child, xyz, rpy| JointSpec {
        name,
        kind: "fixed",
        parent,
        child,
        xyz,
        rpy,
        motion: None,
        mimic: None,
    };
    write_joint(
        &mut out,
        &fixed("panda_joint8", "panda_link7", FLANGE_LINK, xyz, rpy),
    );
    write_link(
        &mut out,
        HAND_LINK,
        Some(&HAND_INERTIAL),
        &hand_shapes(),
        "panda_white",
    );
    write_joint(
        &mut out,
        &fixed("panda_hand_joint", FLANGE_LINK, HAND_LINK, Z, HAND_RPY),
    );
    write_link(&mut out, TCP_LINK, None, &[], "panda_white");
    write_joint(
        &mut out,
        &fixed(
            "panda_hand_tcp_joint",
            HAND_LINK,
            TCP_LINK,
            [0.0, 0.0, TCP_OFFSET],
            Z,
        ),
    );
    for (name, link, side, axis, mimic) in [
        (
            "panda_finger_joint1",
            LEFT_FINGER_LINK,
            1.0,
            [0.0, 1.0, 0.0],
            None,
        ),
        (
            "panda_finger_joint2",
            RIGHT_FINGER_LINK,
            -1.0,
            [0.0, -1.0, 0.0],
            Some("panda_finger_joint1"),
        ),
    ] {
        write_link(
            &mut out,
            link,
            Some(&finger_inertial(side)),
            &finger_shapes(side),
            "panda_dark",
        );
        write_joint(
            &mut out,
            &JointSpec {
                name,
                kind: "prismatic",
                parent: HAND_LINK,
                child: link,
                xyz: FINGER_ORIGIN,
                rpy: Z,
                motion: Some((axis, 0.0, FINGER_TRAVEL, FINGER_FORCE, FINGER_SPEED)),
                mimic,
            },
        );
    }
    out.push_str("</robot>\n");
    out
}

/// Where the checked-in URDF lives, relative to the crate root.
pub const URDF_ASSET: &str = "assets/panda/panda.urdf";

/// Rewrites `assets/panda/panda.urdf` from [`urdf`] (run by the ignored test
/// `robot::panda::tests::regenerate_urdf_asset`).
pub fn write_urdf_asset(crate_root: &std::path::Path) -> std::io::Result<()> {
    std::fs::write(crate_root.join(URDF_ASSET), urdf())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn asset_is_generated() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let on_disk =
            std::fs::read_to_string(root.join(URDF_ASSET)).expect("assets/panda/panda.urdf exists");
        assert!(
            on_disk == urdf(),
            "assets/panda/panda.urdf differs from panda::urdf(); regenerate it with \
             `cargo test --lib regenerate_urdf_asset -- --ignored`"
        );
    }

    #[test]
    #[ignore = "writes assets/panda/panda.urdf; run it after changing the model"]
    fn regenerate_urdf_asset() {
        write_urdf_asset(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."))
            .expect("write the asset");
    }

    #[test]
    fn dh_origin_matches_the_formula() {
        let (xyz, rpy) = DH[4].origin();
        assert!((xyz[0] + 0.0825).abs() < 1e-15);
        assert!((xyz[1] - 0.384).abs() < 1e-15);
        assert!(xyz[2].abs() < 1e-15);
        assert_eq!(rpy, [-FRAC_PI_2, 0.0, 0.0]);
    }

    #[test]
    fn urdf_parses_and_has_every_link() {
        let robot = urdf_rs::read_from_string(&urdf()).expect("our URDF parses");
        let mut names: Vec<_> = robot.links.iter().map(|l| l.name.as_str()).collect();
        names.sort_unstable();
        let mut want: Vec<String> = (0..=8).map(|i| format!("panda_link{i}")).collect();
        want.extend([HAND_LINK, TCP_LINK, LEFT_FINGER_LINK, RIGHT_FINGER_LINK].map(String::from));
        want.sort_unstable();
        assert_eq!(names, want);
        let j4 = robot
            .joints
            .iter()
            .find(|j| j.name == "panda_joint4")
            .expect("joint 4");
        assert_eq!(
            (
                j4.limit.lower,
                j4.limit.upper,
                j4.limit.effort,
                j4.limit.velocity
            ),
            (-3.0718, -0.0698, 87.0, 2.175)
        );
    }
}
