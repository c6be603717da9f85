//! The cell in 3D: every body's collider shapes once, in the body's frame, then the body's
//! pose per frame; the zones as wireframes; the TCP's path.

use rapier3d::prelude::{PhysicsWorld, RigidBodyHandle};

use super::Out;
use tandem_twin::telemetry::TickView;
use tandem_twin::world::Cell;

const ROBOT_COLOR: [u8; 4] = [235, 235, 240, 255];
const HAND_COLOR: [u8; 4] = [230, 170, 140, 255];
const TABLE_COLOR: [u8; 4] = [150, 120, 90, 255];
const BLOCK_COLORS: [[u8; 4]; 4] = [
    [220, 60, 50, 255],
    [60, 120, 220, 255],
    [240, 190, 40, 255],
    [70, 170, 90, 255],
];
/// The TCP path keeps this many samples (at the frame rate: the last 20 s).
const TCP_TRAIL: usize = 600;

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
}

impl CellLog {
    pub(crate) fn start(&mut self, out: &mut Out<'_>, cell: &Cell) {
        out.log_static("cell", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP());
        let physics = &cell.physics;
        for (name, body) in cell.robot.links() {
            let path = format!("cell/robot/{name}");
            self.skipped_shapes += log_shapes(out, &path, physics, body, ROBOT_COLOR);
            self.tracked.push(Tracked { path, body });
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
            out.log_static(
                &format!("cell/zones/{}", zone.name),
                &rerun::Boxes3D::from_centers_and_sizes([centre], [size])
                    .with_labels([zone.name.as_str()])
                    .with_colors([zone_color(&zone.name)])
                    .with_fill_mode(rerun::FillMode::MajorWireframe),
            );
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

fn zone_color(name: &str) -> [u8; 4] {
    match name {
        tandem_twin::world::cell::ASSEMBLY_AREA => [40, 200, 80, 255],
        tandem_twin::world::cell::SHARED_STORAGE => [230, 160, 20, 255],
        _ => [120, 120, 200, 255],
    }
}

fn transform(p: &rapier3d::math::Pose) -> rerun::Transform3D {
    let t = p.translation;
    let q = p.rotation;
    rerun::Transform3D::from_translation_rotation(
        [t.x, t.y, t.z],
        rerun::Quaternion::from_xyzw([q.x, q.y, q.z, q.w]),
    )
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
