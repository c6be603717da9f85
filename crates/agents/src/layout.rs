//! The cell's layout as both agents know it, without physics: the table, the plate and the
//! named zones (axis-aligned boxes of the table frame). The physics cell is built from it; the
//! simulated worker and the safety rules read it.

/// An axis-aligned box of the table frame with a name.
#[derive(Clone, Debug, PartialEq)]
pub struct Zone {
    pub name: String,
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Zone {
    pub fn new(name: &str, min: [f64; 3], max: [f64; 3]) -> Self {
        Zone {
            name: name.to_string(),
            min,
            max,
        }
    }

    pub fn contains(&self, p: [f64; 3]) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }

    pub fn center(&self) -> [f64; 3] {
        std::array::from_fn(|i| 0.5 * (self.min[i] + self.max[i]))
    }

    pub fn size(&self) -> [f64; 3] {
        std::array::from_fn(|i| self.max[i] - self.min[i])
    }
}

/// Layout of the cell, in the table frame (metres).
#[derive(Clone, Debug, PartialEq)]
pub struct CellLayout {
    /// Table top extent in x and y.
    pub table_min: [f64; 2],
    pub table_max: [f64; 2],
    /// The assembly plate (inset flush with the table top).
    pub plate_min: [f64; 2],
    pub plate_max: [f64; 2],
    /// Named volumes. The assembly area and the shared storage carry the task file's
    /// resource names; the other two storages are named for display.
    pub zones: Vec<Zone>,
}

pub const ASSEMBLY_AREA: &str = "assembly_area";
pub const SHARED_STORAGE: &str = "shared_storage";
pub const ROBOT_STORAGE: &str = "robot_storage";
pub const WORKER_STORAGE: &str = "worker_storage";

impl Default for CellLayout {
    /// The wall cell of `tasks/wall.toml`: the plate straight ahead of the robot at x = 0.5,
    /// the robot's storage on its left (+y), the worker's on its right (-y), the shared one
    /// next to the robot base.
    fn default() -> Self {
        CellLayout {
            table_min: [-0.35, -0.8],
            table_max: [1.1, 0.8],
            plate_min: [0.40, -0.20],
            plate_max: [0.60, 0.20],
            zones: vec![
                // Up to 0.12 m: the wall's height (at most 0.08 m) and a hand's reach above it.
                Zone::new(ASSEMBLY_AREA, [0.40, -0.21, 0.0], [0.60, 0.21, 0.12]),
                Zone::new(SHARED_STORAGE, [0.18, -0.235, 0.0], [0.32, 0.0, 0.20]),
                Zone::new(ROBOT_STORAGE, [0.32, 0.22, 0.0], [0.56, 0.46, 0.20]),
                Zone::new(WORKER_STORAGE, [0.32, -0.38, 0.0], [0.56, -0.24, 0.20]),
            ],
        }
    }
}

impl CellLayout {
    pub fn zone(&self, name: &str) -> Option<&Zone> {
        self.zones.iter().find(|z| z.name == name)
    }
}
