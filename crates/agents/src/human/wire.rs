//! The two ways a tracker pose is written down, shared by recordings and the live stream.
//!
//! **JSON lines** (recordings and UDP), one object per line:
//!
//! ```text
//! {"t": 12.3456, "matrix": [[r00, r01, r02, x], [r10, r11, r12, y], [r20, r21, r22, z]]}
//! {"t": 12.3456, "position": [x, y, z], "quaternion": [qx, qy, qz, qw], "valid": true}
//! ```
//!
//! - `t`: seconds on the sender's clock, in [0, 1e10] (Unix time fits); it must increase from
//!   line to line.
//! - `matrix`: OpenVR's `HmdMatrix34_t` (`mDeviceToAbsoluteTracking`), row-major 3×4,
//!   rotation then translation in metres, tracking frame. Positions must lie within 100 m of
//!   the tracking frame's origin (`tandem_core::limits::TRACKER_POSITION_M`); a pose beyond is
//!   malformed.
//! - or `position` and `quaternion` (x, y, z, w), as ROS 2 and libsurvive give them.
//! - `valid` (optional, default true): OpenVR's `bPoseIsValid`.
//! - Other keys (a device serial, a frame name) are ignored.
//!
//! **CSV** (recordings): a header `t,x,y,z,qx,qy,qz,qw`, then one row per pose in those
//! units. Blank lines and lines starting with `#` are skipped.

use k::nalgebra as na;
use serde::Deserialize;

use crate::human::Unknown;
use crate::pose::Pose;
use tandem_core::limits;

/// One pose as the tracker gave it: its time on the sender's clock and the pose in the
/// tracking frame.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackerSample {
    pub t: f64,
    /// `Err` when the tracker flagged the pose invalid or it is not finite.
    pub pose: Result<Pose, Unknown>,
}

/// The CSV header, in order.
pub const CSV_HEADER: &str = "t,x,y,z,qx,qy,qz,qw";

#[derive(Deserialize)]
struct JsonPose {
    t: Option<f64>,
    matrix: Option<[[Option<f64>; 4]; 3]>,
    position: Option<[Option<f64>; 3]>,
    quaternion: Option<[Option<f64>; 4]>,
    valid: Option<bool>,
}

/// Parses one JSON line. `Err` is a line that carries no usable time (nothing can be done
/// with it but report it); a line with a time and a bad pose gives `Ok` with the pose's
/// reason, so that the state becomes unknown at that moment.
pub fn parse_json_line(line: &str) -> Result<TrackerSample, String> {
    let raw: JsonPose = match serde_json::from_str(line) {
        Ok(raw) => raw,
        Err(e) => {
            // JSON has no NaN; Python's json.dumps writes a bare `NaN` anyway. Say what it is.
            if line.contains("NaN") || line.contains("Infinity") {
                return Err("a NaN or infinite number (JSON cannot carry one)".into());
            }
            return Err(format!("not a pose object: {e}"));
        }
    };
    let t = raw.t.ok_or_else(|| "no time `t`".to_string())?;
    let t = check_time(t)?;
    let pose = if raw.valid == Some(false) {
        Err(Unknown::TrackerInvalid)
    } else {
        match (raw.matrix, raw.position, raw.quaternion) {
            (Some(m), None, None) => pose_from_matrix(&m),
            (None, Some(p), Some(q)) => pose_from_parts(&p, &q),
            (None, None, None) => Err(Unknown::Malformed(
                "neither `matrix` nor `position` with `quaternion`".into(),
            )),
            _ => Err(Unknown::Malformed(
                "give either `matrix`, or `position` with `quaternion`".into(),
            )),
        }
    };
    Ok(TrackerSample { t, pose })
}

/// Writes a sample as a JSON line with position and quaternion.
pub fn json_line(t: f64, pose: &Pose) -> String {
    let p = pose.translation.vector;
    let q = pose.rotation.quaternion().coords;
    format!(
        "{{\"t\":{t},\"position\":[{},{},{}],\"quaternion\":[{},{},{},{}]}}",
        p.x, p.y, p.z, q.x, q.y, q.z, q.w
    )
}

/// Parses one CSV row of eight numbers.
pub fn parse_csv_row(line: &str) -> Result<TrackerSample, String> {
    let fields: Vec<&str> = line.split(',').map(str::trim).collect();
    if fields.len() != 8 {
        return Err(format!("{} fields; a row is `{CSV_HEADER}`", fields.len()));
    }
    let mut v = [0.0; 8];
    for (i, (f, slot)) in fields.iter().zip(v.iter_mut()).enumerate() {
        *slot = f.parse::<f64>().map_err(|_| {
            let name = CSV_HEADER.split(',').nth(i).unwrap_or("?");
            format!("`{f}` is not a number (column {name})")
        })?;
    }
    check_time(v[0])?;
    let p = [Some(v[1]), Some(v[2]), Some(v[3])];
    let q = [Some(v[4]), Some(v[5]), Some(v[6]), Some(v[7])];
    Ok(TrackerSample {
        t: v[0],
        pose: pose_from_parts(&p, &q),
    })
}

/// Writes a sample as a CSV row.
pub fn csv_row(t: f64, pose: &Pose) -> String {
    let p = pose.translation.vector;
    let q = pose.rotation.quaternion().coords;
    format!(
        "{t},{},{},{},{},{},{},{}",
        p.x, p.y, p.z, q.x, q.y, q.z, q.w
    )
}

/// A sample's time within [`limits::TRACKER_TIME_S`]: later arithmetic (ages, gaps) needs
/// differences that a float this size still resolves to microseconds.
fn check_time(t: f64) -> Result<f64, String> {
    limits::TRACKER_TIME_S
        .check("time `t`", t)
        .map_err(|e| e.to_string())
}

/// A position within [`limits::TRACKER_POSITION_M`], or why it is not a pose.
fn check_position(p: &[f64; 3]) -> Result<(), Unknown> {
    for (x, axis) in p.iter().zip(["x", "y", "z"]) {
        limits::TRACKER_POSITION_M
            .check(&format!("position {axis}"), *x)
            .map_err(|e| Unknown::Malformed(e.to_string()))?;
    }
    Ok(())
}

fn finite<const N: usize>(v: &[Option<f64>; N]) -> Option<[f64; N]> {
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(v) {
        *o = (*x).filter(|x| x.is_finite())?;
    }
    Some(out)
}

fn pose_from_parts(p: &[Option<f64>; 3], q: &[Option<f64>; 4]) -> Result<Pose, Unknown> {
    let (Some(p), Some(q)) = (finite(p), finite(q)) else {
        return Err(Unknown::NonFinite);
    };
    check_position(&p)?;
    let quat = na::Quaternion::new(q[3], q[0], q[1], q[2]);
    let norm = quat.norm();
    // Trackers send unit quaternions; a norm far from 1 is a corrupt message, not rounding.
    if !(0.9..=1.1).contains(&norm) {
        return Err(Unknown::Malformed(format!(
            "the quaternion's norm is {norm:.3}, not 1"
        )));
    }
    Ok(Pose::from_parts(
        na::Translation3::new(p[0], p[1], p[2]),
        na::UnitQuaternion::from_quaternion(quat),
    ))
}

fn pose_from_matrix(m: &[[Option<f64>; 4]; 3]) -> Result<Pose, Unknown> {
    let mut rows = [[0.0; 4]; 3];
    for (row, raw) in rows.iter_mut().zip(m) {
        *row = finite(raw).ok_or(Unknown::NonFinite)?;
    }
    check_position(&[rows[0][3], rows[1][3], rows[2][3]])?;
    let r = na::Matrix3::from_fn(|i, j| rows[i][j]);
    // A rotation block that is not orthonormal is a corrupt message: say so rather than
    // silently projecting it.
    let err = (r.transpose() * r - na::Matrix3::identity()).abs().max();
    if err > 1e-3 || r.determinant() < 0.0 {
        return Err(Unknown::Malformed(format!(
            "the 3x3 rotation block is not a rotation (|R^T R - I| = {err:.2e})"
        )));
    }
    let rotation = na::UnitQuaternion::from_matrix(&r);
    Ok(Pose::from_parts(
        na::Translation3::new(rows[0][3], rows[1][3], rows[2][3]),
        rotation,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_matrix_and_a_quaternion_line_give_the_same_pose() {
        // 90° about z, at (0.1, 0.2, 0.3).
        let m = parse_json_line(
            r#"{"t": 1.5, "matrix": [[0,-1,0,0.1],[1,0,0,0.2],[0,0,1,0.3]], "device": "LHR-1"}"#,
        )
        .expect("parses");
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let q = parse_json_line(&format!(
            r#"{{"t": 1.5, "position": [0.1, 0.2, 0.3], "quaternion": [0, 0, {s}, {s}]}}"#
        ))
        .expect("parses");
        let (a, b) = (m.pose.expect("a pose"), q.pose.expect("a pose"));
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
        assert_eq!(m.t, 1.5);
    }

    #[test]
    fn bad_poses_are_named() {
        let pose = |line: &str| parse_json_line(line).map(|s| s.pose);
        assert_eq!(
            pose(r#"{"t":1,"position":[null,0,0],"quaternion":[0,0,0,1]}"#),
            Ok(Err(Unknown::NonFinite))
        );
        assert_eq!(
            pose(r#"{"t":1,"valid":false,"matrix":[[1,0,0,0],[0,1,0,0],[0,0,1,0]]}"#),
            Ok(Err(Unknown::TrackerInvalid))
        );
        assert!(matches!(
            pose(r#"{"t":1,"matrix":[[2,0,0,0],[0,1,0,0],[0,0,1,0]]}"#),
            Ok(Err(Unknown::Malformed(_)))
        ));
        let nan = parse_json_line(r#"{"t":1,"position":[NaN,0,0],"quaternion":[0,0,0,1]}"#);
        assert!(nan.unwrap_err().contains("NaN"));
        assert!(parse_json_line("hello").unwrap_err().contains("not a pose"));
        assert!(
            parse_json_line(r#"{"position":[0,0,0]}"#)
                .unwrap_err()
                .contains("`t`")
        );
    }

    #[test]
    fn times_and_positions_out_of_range_are_named() {
        assert_eq!(
            parse_json_line(r#"{"t":1e300,"position":[0,0,0],"quaternion":[0,0,0,1]}"#),
            Err("time `t` 1e300 is out of range [0, 1e10] s".to_string())
        );
        assert_eq!(
            parse_csv_row("-1,0,0,0,0,0,0,1").map(|s| s.t),
            Err("time `t` -1 is out of range [0, 1e10] s".to_string())
        );
        assert_eq!(
            parse_json_line(r#"{"t":1,"position":[0,1e300,0],"quaternion":[0,0,0,1]}"#)
                .map(|s| s.pose),
            Ok(Err(Unknown::Malformed(
                "position y 1e300 is out of range [-100, 100] m".into()
            )))
        );
        assert!(matches!(
            parse_json_line(r#"{"t":1,"matrix":[[1,0,0,101],[0,1,0,0],[0,0,1,0]]}"#)
                .map(|s| s.pose),
            Ok(Err(Unknown::Malformed(m))) if m.contains("position x 101")
        ));
        // The edges are poses.
        let edge = parse_csv_row("10000000000,100,-100,0,0,0,0,1").expect("parses");
        assert!(edge.pose.is_ok());
    }

    #[test]
    fn csv_rows_round_trip_and_name_the_bad_column() {
        let pose = Pose::from_parts(
            na::Translation3::new(0.5, -0.25, 0.125),
            na::UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
        );
        let back = parse_csv_row(&csv_row(2.25, &pose)).expect("parses");
        assert_eq!(back.t, 2.25);
        assert_eq!(back.pose, Ok(pose));
        let json = parse_json_line(&json_line(2.25, &pose)).expect("parses");
        assert_eq!(json.pose, Ok(pose));
        assert!(parse_csv_row("1,2,3").unwrap_err().contains("3 fields"));
        assert!(
            parse_csv_row("0,0,0,x,0,0,0,1")
                .unwrap_err()
                .contains("column z")
        );
        assert_eq!(
            parse_csv_row("0,nan,0,0,0,0,0,1").map(|s| s.pose),
            Ok(Err(Unknown::NonFinite))
        );
    }
}
