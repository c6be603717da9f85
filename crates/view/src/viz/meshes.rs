//! The Panda's real visual meshes, when the user has them: franka_description's or
//! example-robot-data's `meshes/visual/*.dae` (Collada, with the housing's materials), found
//! through `$TANDEM_PANDA_MESHES` or [`super::Recorder::with_panda_meshes`]. They are read at
//! recording start and logged once, statically; nothing of them is kept in the repository.
//!
//! `scripts/fetch-example-robot-data.sh` fetches example-robot-data into `target/erd/`; point
//! the variable at that tree (or at a franka_description checkout):
//!
//! ```sh
//! TANDEM_PANDA_MESHES=target/erd cargo run --release -- run
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{Out, VizError};

/// The environment variable naming a folder that holds the Panda's visual meshes.
pub const MESHES_ENV: &str = "TANDEM_PANDA_MESHES";

/// The mesh file of each URDF link, as both franka_description and example-robot-data name
/// them, and the visual origin's yaw (the right finger is the left one turned half a turn).
const FILES: [(&str, &str, f32); 11] = [
    ("panda_link0", "link0", 0.0),
    ("panda_link1", "link1", 0.0),
    ("panda_link2", "link2", 0.0),
    ("panda_link3", "link3", 0.0),
    ("panda_link4", "link4", 0.0),
    ("panda_link5", "link5", 0.0),
    ("panda_link6", "link6", 0.0),
    ("panda_link7", "link7", 0.0),
    ("panda_hand", "hand", 0.0),
    ("panda_leftfinger", "finger", 0.0),
    ("panda_rightfinger", "finger", std::f32::consts::PI),
];

/// How deep and how wide the search for the mesh folder may go (a user may point at a whole
/// ROS workspace; this bounds the walk, it does not follow symbolic links).
const MAX_DEPTH: usize = 8;
const MAX_ENTRIES: usize = 50_000;

/// One part of a link's mesh with its material's colour.
struct Part {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    color: [u8; 4],
}

/// The Panda's visual meshes, by URDF link.
pub struct PandaMeshes {
    /// Where they were found (for messages).
    pub folder: PathBuf,
    parts: BTreeMap<&'static str, Vec<Part>>,
}

impl std::fmt::Debug for PandaMeshes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PandaMeshes")
            .field("folder", &self.folder)
            .field("links", &self.parts.keys().collect::<Vec<_>>())
            .finish()
    }
}

impl PandaMeshes {
    /// The meshes under `root`: the first folder at or below it that holds `link0.dae` to
    /// `link7.dae`, `hand.dae` and `finger.dae` (a `visual` folder, preferring a Panda's over
    /// an FR3's).
    pub fn find(root: &Path) -> Result<PandaMeshes, VizError> {
        let error = |why: String| VizError::Meshes {
            path: root.to_path_buf(),
            why,
        };
        if !root.is_dir() {
            return Err(error("not a folder".to_string()));
        }
        let folder = find_folder(root).ok_or_else(|| {
            error(
                "no folder in it holds the Panda's visual meshes (link0.dae to link7.dae, \
                 hand.dae, finger.dae); point it at franka_description or example-robot-data \
                 (scripts/fetch-example-robot-data.sh puts it in target/erd)"
                    .to_string(),
            )
        })?;
        let mut parts = BTreeMap::new();
        for (link, stem, yaw) in FILES {
            let file = folder.join(format!("{stem}.dae"));
            let scene =
                mesh_loader::Loader::default()
                    .load(&file)
                    .map_err(|e| VizError::Meshes {
                        path: file.clone(),
                        why: e.to_string(),
                    })?;
            let turn = rapier3d::glamx::Quat::from_rotation_z(yaw);
            let mut link_parts = Vec::new();
            for (k, mesh) in scene.meshes.iter().enumerate() {
                if mesh.faces.is_empty() {
                    continue;
                }
                let n = mesh.vertices.len() as u32;
                if mesh.faces.iter().flatten().any(|&i| i >= n) {
                    return Err(VizError::Meshes {
                        path: file.clone(),
                        why: format!("mesh {k} indexes a vertex it does not have"),
                    });
                }
                let rotate = |v: &[f32; 3]| {
                    let r = turn * rapier3d::glamx::Vec3::from_array(*v);
                    [r.x, r.y, r.z]
                };
                let normals = if mesh.normals.len() == mesh.vertices.len() {
                    mesh.normals.iter().map(rotate).collect()
                } else {
                    Vec::new()
                };
                let color = scene
                    .materials
                    .get(k)
                    .and_then(|m| m.color.diffuse)
                    .map(|c| c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
                    .map(|[r, g, b, _]| [r, g, b, 255])
                    .unwrap_or([220, 220, 225, 255]);
                link_parts.push(Part {
                    positions: mesh.vertices.iter().map(rotate).collect(),
                    normals,
                    triangles: mesh.faces.clone(),
                    color,
                });
            }
            if link_parts.is_empty() {
                return Err(VizError::Meshes {
                    path: file,
                    why: "it holds no triangles".to_string(),
                });
            }
            parts.insert(link, link_parts);
        }
        Ok(PandaMeshes { folder, parts })
    }

    /// `$TANDEM_PANDA_MESHES`, if it is set (and not empty).
    pub fn from_env() -> Result<Option<PandaMeshes>, VizError> {
        match std::env::var_os(MESHES_ENV) {
            Some(dir) if !dir.is_empty() => Self::find(Path::new(&dir)).map(Some),
            _ => Ok(None),
        }
    }

    /// Logs `link`'s mesh under `path` (its link frame); false when there is none for it.
    pub(crate) fn log(&self, out: &mut Out<'_>, path: &str, link: &str) -> bool {
        let Some(parts) = self.parts.get(link) else {
            return false;
        };
        for (k, part) in parts.iter().enumerate() {
            let mut mesh = rerun::Mesh3D::new(part.positions.iter().copied())
                .with_triangle_indices(part.triangles.iter().copied())
                .with_albedo_factor(part.color);
            if !part.normals.is_empty() {
                mesh = mesh.with_vertex_normals(part.normals.iter().copied());
            }
            out.log_static(&format!("{path}/mesh{k}"), &mesh);
        }
        true
    }
}

/// Breadth-first, so the shallowest match wins; a folder under a `panda` path beats others.
fn find_folder(root: &Path) -> Option<PathBuf> {
    let complete = |dir: &Path| {
        FILES
            .iter()
            .all(|(_, stem, _)| dir.join(format!("{stem}.dae")).is_file())
    };
    let mut found = Vec::new();
    let mut level = vec![root.to_path_buf()];
    let mut seen = 0;
    for _ in 0..=MAX_DEPTH {
        let mut next = Vec::new();
        for dir in &level {
            if complete(dir) {
                found.push(dir.clone());
            }
            let Ok(entries) = std::fs::read_dir(dir) else {
                continue;
            };
            for entry in entries.flatten() {
                seen += 1;
                if seen > MAX_ENTRIES {
                    break;
                }
                // `file_type` does not follow symbolic links, so a link loop cannot trap us.
                if entry.file_type().is_ok_and(|t| t.is_dir()) {
                    next.push(entry.path());
                }
            }
        }
        if !found.is_empty() || next.is_empty() {
            break;
        }
        next.sort();
        level = next;
    }
    found.sort_by_key(|p| {
        let s = p.to_string_lossy().to_lowercase();
        (!s.contains("panda"), !s.contains("visual"), s)
    });
    found.into_iter().next()
}
