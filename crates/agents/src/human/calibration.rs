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
use tandem_core::limits::{self, Range};
use tandem_core::task::file::Position;
use toml::Spanned;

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

/// The shipped cell config's text, built in so that `tandem run` works from any directory; a
/// `--cell FILE` replaces it.
pub const CELL_CONFIG_TEXT: &str = include_str!("../../../../assets/cell.toml");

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
    guard: RawGuard,
}

/// `[tracking.guard]`, every key optional (the default fills it), with positions for messages.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawGuard {
    max_age_s: Option<Spanned<f64>>,
    max_speed_m_s: Option<Spanned<f64>>,
    workspace_min: Option<Spanned<[f64; 3]>>,
    workspace_max: Option<Spanned<[f64; 3]>>,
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
    xyz: Option<Spanned<[f64; 3]>>,
    rpy: Option<Spanned<[f64; 3]>>,
}

/// Checks a config's numbers against their ranges, naming the line of a bad one.
struct Numbers<'a> {
    text: &'a str,
    origin: &'a str,
}

impl Numbers<'_> {
    fn line<T>(&self, value: &Spanned<T>) -> usize {
        Position::of_offset(self.text, value.span().start).line
    }

    /// The numbers of a three-vector, each within `range`.
    fn vector(
        &self,
        field: &str,
        value: &Spanned<[f64; 3]>,
        range: &Range,
    ) -> Result<[f64; 3], SourceError> {
        for (x, axis) in value.get_ref().iter().zip(["x", "y", "z"]) {
            range.check(&format!("{field} {axis}"), *x).map_err(|e| {
                SourceError::new(self.origin, Some(self.line(value)), e.to_string())
            })?;
        }
        Ok(*value.get_ref())
    }

    fn number(&self, field: &str, value: &Spanned<f64>, range: &Range) -> Result<f64, SourceError> {
        range
            .check(field, *value.get_ref())
            .map_err(|e| SourceError::new(self.origin, Some(self.line(value)), e.to_string()))
    }

    fn pose(&self, field: &str, raw: &Option<RawPose>) -> Result<Pose, SourceError> {
        let Some(raw) = raw else {
            return Ok(Pose::identity());
        };
        let xyz = match &raw.xyz {
            Some(v) => self.vector(&format!("{field} xyz"), v, &limits::TRACKER_POSITION_M)?,
            None => [0.0; 3],
        };
        let rpy = match &raw.rpy {
            Some(v) => self.vector(&format!("{field} rpy"), v, &limits::ANGLE_RAD)?,
            None => [0.0; 3],
        };
        Ok(Pose::from_parts(
            na::Translation3::new(xyz[0], xyz[1], xyz[2]),
            na::UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        ))
    }

    fn guard(&self, raw: &RawGuard) -> Result<GuardLimits, SourceError> {
        let mut g = GuardLimits::default();
        let section = "[tracking.guard]";
        if let Some(v) = &raw.max_age_s {
            g.max_age_s =
                self.number(&format!("{section} max_age_s"), v, &limits::GUARD_MAX_AGE_S)?;
        }
        if let Some(v) = &raw.max_speed_m_s {
            g.max_speed_m_s = self.number(
                &format!("{section} max_speed_m_s"),
                v,
                &limits::GUARD_MAX_SPEED_M_S,
            )?;
        }
        if let Some(v) = &raw.workspace_min {
            g.workspace_min =
                self.vector(&format!("{section} workspace_min"), v, &limits::WORKSPACE_M)?;
        }
        if let Some(v) = &raw.workspace_max {
            g.workspace_max =
                self.vector(&format!("{section} workspace_max"), v, &limits::WORKSPACE_M)?;
        }
        if let Some(axis) = (0..3).find(|&i| g.workspace_min[i] >= g.workspace_max[i]) {
            let line = raw
                .workspace_min
                .as_ref()
                .or(raw.workspace_max.as_ref())
                .map(|v| self.line(v));
            return Err(SourceError::new(
                self.origin,
                line,
                format!(
                    "{section} workspace_min {} must be below workspace_max {} (axis {})",
                    limits::number(g.workspace_min[axis]),
                    limits::number(g.workspace_max[axis]),
                    ["x", "y", "z"][axis]
                ),
            ));
        }
        Ok(g)
    }
}

impl TrackingConfig {
    pub fn load(path: &Path) -> Result<Self, SourceError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| SourceError::new(&origin, None, format!("cannot read file: {e}")))?;
        Self::parse(&text, &origin)
    }

    /// The built-in `assets/cell.toml` ([`CELL_CONFIG_TEXT`]).
    pub fn builtin() -> Result<Self, SourceError> {
        Self::parse(CELL_CONFIG_TEXT, &format!("{CELL_CONFIG} (built in)"))
    }

    /// Parses a cell config's text; `origin` names it in errors. Every number is checked
    /// against its range ([`tandem_core::limits`]), with the line it is on.
    pub fn parse(text: &str, origin: &str) -> Result<Self, SourceError> {
        let raw: RawCell = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| Position::of_offset(text, s.start).line);
            SourceError::new(origin, line, e.message().trim().replace('\n', "; "))
        })?;
        let numbers = Numbers { text, origin };
        let calibration = Calibration {
            table_from_tracking: numbers
                .pose("table_from_tracking", &raw.tracking.table_from_tracking)?,
            palm_from_tracker: numbers
                .pose("palm_from_tracker", &raw.tracking.palm_from_tracker)?,
        };
        Ok(TrackingConfig {
            calibration,
            guard: numbers.guard(&raw.tracking.guard)?,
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
    fn the_shipped_config_loads_and_is_the_built_in_one() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let config = TrackingConfig::load(&root.join(CELL_CONFIG)).expect("assets/cell.toml loads");
        assert_eq!(config.guard.max_age_s, 0.1);
        assert_eq!(TrackingConfig::builtin(), Ok(config));
    }

    #[test]
    fn numbers_out_of_range_name_the_field_the_value_the_range_and_the_line() {
        let err = |text: &str| {
            TrackingConfig::parse(text, "cell.toml")
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            err("[tracking.guard]\nmax_age_s = -1\n"),
            "cell.toml:2: [tracking.guard] max_age_s -1 is out of range [0.001, 10] s"
        );
        assert_eq!(
            err("[tracking.guard]\n\nworkspace_min = [-inf, 0, 0]\n"),
            "cell.toml:3: [tracking.guard] workspace_min x -inf is out of range [-100, 100] m"
        );
        assert_eq!(
            err("[tracking.guard]\nworkspace_max = [1, inf, 1]\n"),
            "cell.toml:2: [tracking.guard] workspace_max y inf is out of range [-100, 100] m"
        );
        assert_eq!(
            err("[tracking.guard]\nmax_speed_m_s = nan\n"),
            "cell.toml:2: [tracking.guard] max_speed_m_s NaN is out of range [0.1, 100] m/s"
        );
        assert_eq!(
            err("[tracking]\npalm_from_tracker = { xyz = [0, 0, 1e300] }\n"),
            "cell.toml:2: palm_from_tracker xyz z 1e300 is out of range [-100, 100] m"
        );
        assert_eq!(
            err("[tracking]\ntable_from_tracking = { rpy = [0, 7, 0] }\n"),
            "cell.toml:2: table_from_tracking rpy y 7 is out of range [-6.283185307179586, 6.283185307179586] rad"
        );
        assert!(
            err("[tracking.guard]\nworkspace_min = [0, 0, 0]\nworkspace_max = [1, 0, 1]\n")
                .contains("workspace_min 0 must be below workspace_max 0 (axis y)")
        );
        // The edges are accepted.
        let edges = TrackingConfig::parse(
            "[tracking.guard]\nmax_age_s = 10\nmax_speed_m_s = 0.1\nworkspace_min = [-100, -100, -100]\nworkspace_max = [100, 100, 100]\n",
            "cell.toml",
        )
        .expect("edges load");
        assert_eq!(edges.guard.workspace_max, [100.0; 3]);
        assert_eq!(edges.guard.max_age_s, 10.0);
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
