//! From the tracker's frame to the table's: the cell config's `[tracking]` section.
//!
//! `assets/cell.toml` holds the defaults. A real cell measures `table_from_tracking` once (for
//! example by touching three table corners with the tracker) and writes it there.

use std::path::Path;

use k::nalgebra as na;
use serde::Deserialize;

use crate::human::SourceError;
use crate::human::guard::GuardLimits;
use crate::pose::Pose;
use tandem_core::task::file::Position;

/// Where the tracking frame and the tracker sit.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// The tracking frame (SteamVR's standing universe, libsurvive's world) in the table frame.
    pub table_from_tracking: Pose,
    /// The palm's centre in the tracker's frame (the puck rides on the back of the hand).
    pub palm_from_tracker: Pose,
}

impl Default for Calibration {
    fn default() -> Self {
        Calibration {
            table_from_tracking: Pose::identity(),
            palm_from_tracker: Pose::identity(),
        }
    }
}

impl Calibration {
    /// The palm in the table frame, from a tracker pose in the tracking frame.
    pub fn palm(&self, tracker: &Pose) -> Pose {
        self.table_from_tracking * tracker * self.palm_from_tracker
    }

    /// The tracker pose (tracking frame) that puts the palm at `palm` (table frame); what a
    /// recording of the simulated worker stores.
    pub fn tracker(&self, palm: &Pose) -> Pose {
        self.table_from_tracking.inverse() * palm * self.palm_from_tracker.inverse()
    }
}

/// Everything about the hand's sources that the cell config sets.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackingConfig {
    pub calibration: Calibration,
    pub guard: GuardLimits,
    /// Where the live source listens for pose datagrams.
    pub live_address: String,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        TrackingConfig {
            calibration: Calibration::default(),
            guard: GuardLimits::default(),
            live_address: DEFAULT_LIVE_ADDRESS.to_string(),
        }
    }
}

pub const DEFAULT_LIVE_ADDRESS: &str = "127.0.0.1:9870";

/// The shipped cell config.
pub const CELL_CONFIG: &str = "assets/cell.toml";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCell {
    #[serde(default)]
    tracking: RawTracking,
    #[serde(default)]
    live: RawLive,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawTracking {
    table_from_tracking: Option<RawPose>,
    palm_from_tracker: Option<RawPose>,
    #[serde(default)]
    guard: GuardLimits,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawLive {
    address: Option<String>,
}

/// `{ xyz = [m, m, m], rpy = [rad, rad, rad] }`, rpy as URDF's fixed-axis roll, pitch, yaw.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPose {
    #[serde(default)]
    xyz: [f64; 3],
    #[serde(default)]
    rpy: [f64; 3],
}

impl RawPose {
    fn pose(&self) -> Pose {
        Pose::from_parts(
            na::Translation3::new(self.xyz[0], self.xyz[1], self.xyz[2]),
            na::UnitQuaternion::from_euler_angles(self.rpy[0], self.rpy[1], self.rpy[2]),
        )
    }
}

impl TrackingConfig {
    pub fn load(path: &Path) -> Result<Self, SourceError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| SourceError::new(&origin, None, format!("cannot read file: {e}")))?;
        Self::parse(&text, &origin)
    }

    /// Parses a cell config's text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, SourceError> {
        let raw: RawCell = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| Position::of_offset(text, s.start).line);
            SourceError::new(origin, line, e.message().trim().replace('\n', "; "))
        })?;
        let numbers = [
            raw.tracking.table_from_tracking.as_ref(),
            raw.tracking.palm_from_tracker.as_ref(),
        ];
        if numbers
            .iter()
            .flatten()
            .flat_map(|p| p.xyz.iter().chain(&p.rpy))
            .any(|x| !x.is_finite())
        {
            return Err(SourceError::new(
                origin,
                None,
                "a calibration number is not finite",
            ));
        }
        let g = &raw.tracking.guard;
        let box_ok = (0..3).all(|i| g.workspace_min[i] < g.workspace_max[i]);
        if !(g.max_age_s > 0.0 && g.max_speed_m_s > 0.0 && box_ok) {
            return Err(SourceError::new(
                origin,
                None,
                "[tracking.guard]: max_age_s and max_speed_m_s must be positive and workspace_min below workspace_max",
            ));
        }
        let calibration = Calibration {
            table_from_tracking: raw
                .tracking
                .table_from_tracking
                .map_or_else(Pose::identity, |p| p.pose()),
            palm_from_tracker: raw
                .tracking
                .palm_from_tracker
                .map_or_else(Pose::identity, |p| p.pose()),
        };
        Ok(TrackingConfig {
            calibration,
            guard: raw.tracking.guard,
            live_address: raw
                .live
                .address
                .unwrap_or_else(|| DEFAULT_LIVE_ADDRESS.to_string()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_config_loads() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let config = TrackingConfig::load(&root.join(CELL_CONFIG)).expect("assets/cell.toml loads");
        assert_eq!(config.guard.max_age_s, 0.1);
    }

    #[test]
    fn a_y_up_tracking_frame_maps_onto_the_table() {
        let config = TrackingConfig::parse(
            "[tracking]\ntable_from_tracking = { xyz = [0.1, 0, 0], rpy = [1.5707963267948966, 0, 0] }\n",
            "cell.toml",
        )
        .expect("parses");
        // SteamVR is y-up: a tracker 1 m up (y = 1) is 1 m above the table (z = 1).
        let tracker = Pose::translation(0.0, 1.0, 0.0);
        let palm = config.calibration.palm(&tracker);
        let p = palm.translation.vector;
        assert!((p - na::Vector3::new(0.1, 0.0, 1.0)).norm() < 1e-12, "{p}");
        let back = config.calibration.tracker(&palm);
        assert!((back.translation.vector - tracker.translation.vector).norm() < 1e-12);
    }

    #[test]
    fn mistakes_name_the_line() {
        let e = TrackingConfig::parse("[tracking]\n\ntable_from_trackin = {}\n", "cell.toml")
            .unwrap_err();
        assert_eq!(e.line, Some(3), "{e}");
        assert!(e.to_string().starts_with("cell.toml:3:"), "{e}");
        let e =
            TrackingConfig::parse("[tracking.guard]\nmax_age_s = -1\n", "cell.toml").unwrap_err();
        assert!(e.message.contains("max_age_s"), "{e}");
    }
}
