//! The checks every hand pose passes before the cell trusts it.

use crate::human::{HandState, Unknown};
use crate::pose::Pose;

/// When a pose stops being believable. The cell config (`[tracking.guard]`, read by
/// [`TrackingConfig::parse`](crate::human::TrackingConfig::parse)) is where limits come from,
/// and it checks each against its range in `tandem_core::limits`: an infinite workspace or a
/// zero age would let every pose through, or none.
#[derive(Clone, Debug, PartialEq)]
pub struct GuardLimits {
    /// A pose older than this (s) is stale. 100 ms: at 1.6 m/s (ISO/TS 15066's
    /// hand approach speed) a hand covers 16 cm in that time.
    pub max_age_s: f64,
    /// Faster than this (m/s) is a tracker glitch, not a hand. Fast reaches peak near 2-3 m/s.
    pub max_speed_m_s: f64,
    /// The palm must be inside this box (table frame, m).
    pub workspace_min: [f64; 3],
    pub workspace_max: [f64; 3],
}

impl Default for GuardLimits {
    fn default() -> Self {
        GuardLimits {
            max_age_s: 0.1,
            max_speed_m_s: 5.0,
            // The table (1.45 m by 1.6 m) with a person's reach around and above it.
            workspace_min: [-1.0, -2.0, -0.3],
            workspace_max: [2.5, 2.0, 2.2],
        }
    }
}

impl GuardLimits {
    /// `Err` if the palm is outside the workspace.
    pub fn check_position(&self, pose: &Pose) -> Result<(), Unknown> {
        let p = pose.translation.vector;
        let inside =
            (0..3).all(|i| (self.workspace_min[i]..=self.workspace_max[i]).contains(&p[i]));
        if inside {
            Ok(())
        } else {
            Err(Unknown::OutOfRange {
                position: [p.x, p.y, p.z],
            })
        }
    }

    /// `Err` if going from `a` to `b` in `dt` seconds is faster than a hand.
    pub fn check_speed(&self, a: &Pose, b: &Pose, dt: f64) -> Result<(), Unknown> {
        let distance = (b.translation.vector - a.translation.vector).norm();
        let speed = distance / dt;
        if dt > 0.0 && speed <= self.max_speed_m_s {
            Ok(())
        } else if dt > 0.0 {
            Err(Unknown::Jump { speed_m_s: speed })
        } else {
            Err(Unknown::Malformed(format!("time ran back by {:.4} s", -dt)))
        }
    }
}

/// The newest pose of a stream and what it was judged to be.
#[derive(Clone, Debug)]
pub struct PoseGuard {
    limits: GuardLimits,
    /// The newest offer: when it arrived (episode time) and its verdict.
    latest: Option<(f64, HandState)>,
    /// The previous finite pose and its sender time, for the speed check.
    previous: Option<(f64, Pose)>,
}

impl PoseGuard {
    pub fn new(limits: GuardLimits) -> Self {
        PoseGuard {
            limits,
            latest: None,
            previous: None,
        }
    }

    pub fn limits(&self) -> &GuardLimits {
        &self.limits
    }

    /// Takes one pose (table frame), received at episode time `received_at` and stamped
    /// `sender_t` by its sender.
    ///
    /// The speed check compares with the previous finite pose, not the previous accepted one,
    /// so that one glitch costs two samples rather than locking the hand out for good.
    pub fn offer(&mut self, received_at: f64, sender_t: f64, pose: Result<Pose, Unknown>) {
        let verdict = match pose {
            Err(why) => HandState::Unknown(why),
            Ok(pose) => {
                let speed = match &self.previous {
                    Some((t0, p0)) => self.limits.check_speed(p0, &pose, sender_t - *t0),
                    None => Ok(()),
                };
                let time_ran_back = matches!(speed, Err(Unknown::Malformed(_)));
                let verdict = match speed.and_then(|()| self.limits.check_position(&pose)) {
                    Ok(()) => HandState::Known(pose),
                    Err(why) => HandState::Unknown(why),
                };
                if !time_ran_back {
                    self.previous = Some((sender_t, pose));
                }
                verdict
            }
        };
        self.latest = Some((received_at, verdict));
    }

    /// The hand at episode time `now`.
    pub fn state(&self, now: f64) -> HandState {
        match &self.latest {
            None => HandState::Unknown(Unknown::NoData),
            Some((at, _)) if now - at > self.limits.max_age_s => {
                HandState::Unknown(Unknown::Stale { age_s: now - at })
            }
            Some((_, verdict)) => verdict.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use k::nalgebra as na;

    fn at(x: f64) -> Pose {
        Pose::from_parts(
            na::Translation3::new(x, 0.0, 0.5),
            na::UnitQuaternion::identity(),
        )
    }

    #[test]
    fn stale_nan_range_and_jumps_make_the_hand_unknown_and_good_poses_bring_it_back() {
        let mut g = PoseGuard::new(GuardLimits::default());
        assert_eq!(g.state(0.0), HandState::Unknown(Unknown::NoData));
        g.offer(0.0, 10.0, Ok(at(0.5)));
        assert_eq!(g.state(0.05), HandState::Known(at(0.5)));
        assert!(matches!(
            g.state(0.101),
            HandState::Unknown(Unknown::Stale { .. })
        ));
        g.offer(0.2, 10.2, Err(Unknown::NonFinite));
        assert_eq!(g.state(0.2), HandState::Unknown(Unknown::NonFinite));
        // 1.5 m in 0.21 s (since the last finite pose) is 7 m/s: a glitch, and the sample
        // after it is judged against it.
        g.offer(0.21, 10.21, Ok(at(2.0)));
        assert!(matches!(
            g.state(0.21),
            HandState::Unknown(Unknown::Jump { .. })
        ));
        g.offer(0.22, 10.22, Ok(at(0.52)));
        assert!(matches!(
            g.state(0.22),
            HandState::Unknown(Unknown::Jump { .. })
        ));
        g.offer(0.23, 10.23, Ok(at(0.53)));
        assert_eq!(g.state(0.23), HandState::Known(at(0.53)));
        g.offer(
            0.24,
            10.24,
            Ok(at(0.53) * na::Translation3::new(0.0, 0.0, 9.0)),
        );
        assert!(matches!(
            g.state(0.24),
            HandState::Unknown(Unknown::Jump { .. } | Unknown::OutOfRange { .. })
        ));
        g.offer(0.25, 10.1, Ok(at(0.53)));
        assert!(matches!(
            g.state(0.25),
            HandState::Unknown(Unknown::Malformed(_))
        ));
    }

    #[test]
    fn a_pose_outside_the_workspace_is_out_of_range() {
        let limits = GuardLimits::default();
        assert!(limits.check_position(&at(0.5)).is_ok());
        assert!(matches!(
            limits.check_position(&at(3.0)),
            Err(Unknown::OutOfRange { .. })
        ));
    }
}
