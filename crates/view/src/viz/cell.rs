//! The cell in 3D: every body's shapes once, in the body's frame, then the body's pose per
//! frame; the zones as faint wireframes with their names beside them; the TCP's path.
//!
//! The Panda is drawn from our own primitives ([`panda::link_shapes`]), each link in its own
//! shade, or from the real visual meshes when the user has them on disk ([`super::meshes`]).
//! Its collision capsules are what the physics uses, not what a person expects to see.

use rapier3d::prelude::{PhysicsWorld, Pose, RigidBodyHandle};

use super::Out;
use super::meshes::PandaMeshes;
use tandem_agents::robot::panda::{self, Shape};
use tandem_twin::telemetry::TickView;
use tandem_twin::world::Cell;

const HAND_COLOR: [u8; 4] = [230, 170, 140, 255];
const TABLE_COLOR: [u8; 4] = [150, 120, 90, 255];
const BLOCK_COLORS: [[u8; 4]; 4] = [
    [220, 60, 50, 255],
    [60, 120, 220, 255],
    [240, 190, 40, 255],
    [70, 170, 90, 255],
];
/// A robot link of a third-party model, drawn from its collision shapes.
const ROBOT_COLOR: [u8; 4] = [235, 235, 240, 255];
/// The TCP path keeps this many samples (at the frame rate: the last 20 s).
const TCP_TRAIL: usize = 600;

/// The Panda's links as it looks: white housings, light-grey joint links, a dark base, wrist
/// and fingers, so that each link reads on its own against its neighbours.
const WHITE: [u8; 4] = [240, 240, 243, 255];
const GREY: [u8; 4] = [178, 186, 198, 255];
const DARK: [u8; 4] = [72, 74, 82, 255];
const BLACK: [u8; 4] = [38, 38, 42, 255];

/// Every visual link of the Panda, with its colour for the primitives and its shapes.
fn panda_links() -> Vec<(String, [u8; 4], Vec<Shape>)> {
    let colors = [DARK, WHITE, GREY, WHITE, GREY, WHITE, DARK, GREY];
    let mut links: Vec<_> = (0..8)
        .map(|i| (format!("panda_link{i}"), colors[i], panda::link_shapes(i)))
        .collect();
    links.push((panda::HAND_LINK.to_string(), WHITE, panda::hand_shapes()));
    links.push((
        panda::LEFT_FINGER_LINK.to_string(),
        BLACK,
        panda::finger_shapes(1.0),
    ));
    links.push((
        panda::RIGHT_FINGER_LINK.to_string(),
        BLACK,
        panda::finger_shapes(-1.0),
    ));
    links
}

/// A body in the recording: its entity path and its handle in the physics.
struct Tracked {
    path: String,
    body: RigidBodyHandle,
}

#[derive(Default)]
pub(crate) struct CellLog {
    tracked: Vec<Tracked>,
    hand: Option<Tracked>,
    tcp: Vec<[f32; 3]>,
    /// Shapes the 3D view cannot draw (meshes of third-party robots), counted.
    pub(crate) skipped_shapes: usize,
    /// The Panda's visual meshes, when the user has them.
    pub(crate) meshes: Option<PandaMeshes>,
}

impl CellLog {
    pub(crate) fn start(&mut self, out: &mut Out<'_>, cell: &Cell) {
        out.log_static("cell", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP());
        let physics = &cell.physics;
        let mut bodies: Vec<(&str, RigidBodyHandle)> = cell.robot.links().collect();
        // The robot's bodies come from a hash map: sort them so the file does not vary.
        bodies.sort_by_key(|(name, _)| *name);
        let is_panda = panda_links()
            .iter()
            .all(|(link, ..)| cell.robot.body_of(link).is_some());
        for &(name, body) in &bodies {
            let path = format!("cell/robot/{name}");
            if !is_panda {
                self.skipped_shapes += log_shapes(out, &path, physics, body, ROBOT_COLOR);
            }
            self.tracked.push(Tracked { path, body });
        }
        if is_panda {
            self.log_panda(out, cell);
        }
        for (i, block) in cell.blocks.iter().enumerate() {
            let path = format!("cell/blocks/{}", block.spec.id);
            let color = BLOCK_COLORS[i % BLOCK_COLORS.len()];
            self.skipped_shapes += log_shapes(out, &path, physics, block.body, color);
            self.tracked.push(Tracked {
                path,
                body: block.body,
            });
        }
        // The table is fixed: its pose once, for all time.
        let table = "cell/table";
        self.skipped_shapes += log_shapes(out, table, physics, cell.table, TABLE_COLOR);
        if let Some(rb) = physics.bodies.get(cell.table) {
            out.log_static(table, &transform(rb.position()));
        }
        for zone in &cell.layout.zones {
            let size = zone.size().map(|v| v as f32);
            let centre = zone.center().map(|v| v as f32);
            let [r, g, b, _] = zone_color(&zone.name);
            // Thin and half transparent: the zones say where, the blocks and the arm are the
            // work, and must stay visible through them.
            out.log_static(
                &format!("cell/zones/{}", zone.name),
                &rerun::Boxes3D::from_centers_and_sizes([centre], [size])
                    .with_colors([[r, g, b, 150]])
                    .with_radii([-0.75])
                    .with_fill_mode(rerun::FillMode::MajorWireframe),
            );
            // The name on the table just outside the zone, on the side away from the plate,
            // so it never covers a block or the wall.
            out.log_static(
                &format!("cell/zones/{}/label", zone.name),
                &rerun::Points3D::new([zone_label_at(zone.center(), zone.size())])
                    .with_labels([zone.name.replace('_', " ")])
                    .with_colors([[r, g, b, 255]])
                    .with_radii([-1.0])
                    .with_show_labels(true),
            );
        }
    }

    /// The Panda's links: meshes where the user has them, our primitives otherwise, each in
    /// its URDF link frame, which sits on the rigid body that carries it (lumped or not).
    fn log_panda(&mut self, out: &mut Out<'_>, cell: &Cell) {
        let physics = &cell.physics;
        for (link, color, shapes) in panda_links() {
            let Some(body) = cell.robot.body_of(&link) else {
                continue;
            };
            let (Some(rb), Ok(frame)) = (
                physics.bodies.get(body),
                cell.robot.link_pose(&link, physics),
            ) else {
                continue;
            };
            let Some(name) = cell
                .robot
                .links()
                .find(|&(_, h)| h == body)
                .map(|(n, _)| n.to_string())
            else {
                continue;
            };
            let on_body = rb.position().inverse() * frame;
            let path = format!("cell/robot/{name}/visual/{link}");
            out.log_static(&path, &transform(&on_body));
            let drawn = match &self.meshes {
                Some(meshes) => meshes.log(out, &path, &link),
                None => false,
            };
            if !drawn {
                for (i, shape) in shapes.iter().enumerate() {
                    log_primitive(out, &format!("{path}/shape{i}"), shape, color);
                }
            }
        }
    }

    pub(crate) fn frame(&mut self, out: &mut Out<'_>, view: &TickView<'_>) {
        let physics = &view.cell.physics;
        if self.hand.is_none()
            && let Some(hand) = view.cell.hand()
        {
            let path = "cell/hand".to_string();
            self.skipped_shapes += log_shapes(out, &path, physics, hand.body, HAND_COLOR);
            self.hand = Some(Tracked {
                path,
                body: hand.body,
            });
        }
        for t in self.tracked.iter().chain(&self.hand) {
            if let Some(rb) = physics.bodies.get(t.body) {
                out.log(&t.path, &transform(rb.position()));
            }
        }
        self.tcp.push(view.tcp.map(|v| v as f32));
        if self.tcp.len() > TCP_TRAIL {
            self.tcp.remove(0);
        }
        out.log(
            "cell/tcp_path",
            &rerun::LineStrips3D::new([self.tcp.clone()])
                .with_colors([[255, 120, 0, 255]])
                .with_radii([0.002]),
        );
    }
}

/// Where a zone's name goes: on the table at the zone's outer side (away from the robot's
/// centre line for the storages, in front of the plate for the assembly area).
fn zone_label_at(center: [f64; 3], size: [f64; 3]) -> [f32; 3] {
    let [x, y, _] = center;
    let [sx, sy, _] = size;
    let at = if y.abs() < 0.05 {
        // The assembly area straddles y = 0: its name goes past its far edge in x.
        [x + 0.5 * sx + 0.06, y, 0.0]
    } else {
        [x, y + y.signum() * (0.5 * sy + 0.05), 0.0]
    };
    at.map(|v| v as f32)
}

fn zone_color(name: &str) -> [u8; 4] {
    match name {
        tandem_twin::world::cell::ASSEMBLY_AREA => [40, 200, 80, 255],
        tandem_twin::world::cell::SHARED_STORAGE => [230, 160, 20, 255],
        _ => [120, 120, 200, 255],
    }
}

fn transform(p: &Pose) -> rerun::Transform3D {
    let t = p.translation;
    let q = p.rotation;
    rerun::Transform3D::from_translation_rotation(
        [t.x, t.y, t.z],
        rerun::Quaternion::from_xyzw([q.x, q.y, q.z, q.w]),
    )
}

/// A Panda primitive in its link frame.
fn log_primitive(out: &mut Out<'_>, entity: &str, shape: &Shape, color: [u8; 4]) {
    let quat = |rpy: [f64; 3]| {
        let [r, p, y] = rpy.map(|v| v as f32);
        // URDF's rpy: roll about x, then pitch about y, then yaw about z, in the fixed frame.
        let q = rapier3d::glamx::Quat::from_euler(rapier3d::glamx::EulerRot::ZYX, y, p, r);
        rerun::Quaternion::from_xyzw([q.x, q.y, q.z, q.w])
    };
    let f = |v: [f64; 3]| v.map(|x| x as f32);
    match *shape {
        Shape::Cylinder {
            radius,
            length,
            xyz,
            rpy,
        } => out.log_static(
            entity,
            &rerun::Cylinders3D::from_lengths_and_radii([length as f32], [radius as f32])
                .with_centers([f(xyz)])
                .with_quaternions([quat(rpy)])
                .with_colors([color])
                .with_fill_mode(rerun::FillMode::Solid),
        ),
        Shape::Sphere { radius, xyz } => out.log_static(
            entity,
            &rerun::Ellipsoids3D::from_centers_and_radii([f(xyz)], [radius as f32])
                .with_colors([color])
                .with_fill_mode(rerun::FillMode::Solid),
        ),
        Shape::Box { size, xyz, rpy } => out.log_static(
            entity,
            &rerun::Boxes3D::from_centers_and_sizes([f(xyz)], [f(size)])
                .with_quaternions([quat(rpy)])
                .with_colors([color])
                .with_fill_mode(rerun::FillMode::Solid),
        ),
    }
}

/// Logs the shapes of `body`'s colliders at `path`/shape<i>, in the body's frame. Returns how
/// many shapes had no rerun primitive.
fn log_shapes(
    out: &mut Out<'_>,
    path: &str,
    physics: &PhysicsWorld,
    body: RigidBodyHandle,
    color: [u8; 4],
) -> usize {
    let Some(rb) = physics.bodies.get(body) else {
        return 0;
    };
    let mut skipped = 0;
    for (i, &handle) in rb.colliders().iter().enumerate() {
        let Some(collider) = physics.colliders.get(handle) else {
            continue;
        };
        let at = collider.position_wrt_parent().copied().unwrap_or_default();
        let entity = format!("{path}/shape{i}");
        let shape = collider.shape();
        let (tr, q) = (at.translation, at.rotation);
        let quat = rerun::Quaternion::from_xyzw([q.x, q.y, q.z, q.w]);
        if let Some(c) = shape.as_cuboid() {
            let h = c.half_extents;
            out.log_static(
                &entity,
                &rerun::Boxes3D::from_centers_and_half_sizes(
                    [[tr.x, tr.y, tr.z]],
                    [[h.x, h.y, h.z]],
                )
                .with_quaternions([quat])
                .with_colors([color])
                .with_fill_mode(rerun::FillMode::Solid),
            );
        } else if let Some(c) = shape.as_capsule() {
            // rerun's capsule starts at its translation and runs along its +z for its length.
            let a = at.transform_point(c.segment.a);
            let b = at.transform_point(c.segment.b);
            let axis = b - a;
            let length = axis.length();
            let turn = match axis.try_normalize() {
                Some(dir) => {
                    rapier3d::glamx::Quat::from_rotation_arc(rapier3d::glamx::Vec3::Z, dir)
                }
                None => rapier3d::glamx::Quat::IDENTITY,
            };
            out.log_static(
                &entity,
                &rerun::Capsules3D::from_lengths_and_radii([length], [c.radius])
                    .with_translations([[a.x, a.y, a.z]])
                    .with_quaternions([rerun::Quaternion::from_xyzw([
                        turn.x, turn.y, turn.z, turn.w,
                    ])])
                    .with_colors([color]),
            );
        } else if let Some(c) = shape.as_cylinder() {
            // rapier's cylinder runs along y, rerun's along z: turn z onto y.
            let z_to_y = q * rapier3d::glamx::Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2);
            out.log_static(
                &entity,
                &rerun::Cylinders3D::from_lengths_and_radii([2.0 * c.half_height], [c.radius])
                    .with_centers([[tr.x, tr.y, tr.z]])
                    .with_quaternions([rerun::Quaternion::from_xyzw([
                        z_to_y.x, z_to_y.y, z_to_y.z, z_to_y.w,
                    ])])
                    .with_colors([color]),
            );
        } else if let Some(c) = shape.as_ball() {
            out.log_static(
                &entity,
                &rerun::Ellipsoids3D::from_centers_and_radii([[tr.x, tr.y, tr.z]], [c.radius])
                    .with_colors([color])
                    .with_fill_mode(rerun::FillMode::Solid),
            );
        } else {
            skipped += 1;
        }
    }
    skipped
}
