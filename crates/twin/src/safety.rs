//! Speed and separation monitoring, in the style of ISO/TS 15066: whether the robot must
//! evade the worker's hand this tick.
//!
//! The protective separation distance is
//!
//! ```text
//! S_p = v_h (T_r + T_s) + v_r T_r + B + C
//! ```
//!
//! with `v_h` the hand's approach speed, `v_r` the robot's speed, `T_r` the time the cell
//! needs to notice (the tracker's allowed staleness plus one tick), `T_s` the robot's stopping
//! time from `v_r`, `B = v_r² / 2a` its braking distance and `C` the intrusion and measurement
//! allowance. The robot evades when the hand is closer than `S_p`, inside the shared area, or
//! unknown.

use crate::world::Zone;
use tandem_agents::human::HandState;

#[derive(Clone, Debug, PartialEq)]
pub struct SafetyParams {
    /// ISO 13855's hand approach speed, 1.6 m/s.
    pub hand_speed: f64,
    /// Time to notice (s): tracker staleness limit and one control tick.
    pub reaction_time: f64,
    /// The robot's braking deceleration at its fastest link (m/s²).
    pub braking: f64,
    /// The clearance kept at all times (0.10 m) and the tracking uncertainty (0.02 m).
    pub allowance: f64,
    /// An evasion lasts at least this long (s) after its last cause.
    pub hold: f64,
    /// The robot resumes only when the hand is clear of the protective distance at this speed
    /// (m/s), the speed its links reach at work. Without it the robot stops, its protective
    /// distance shrinks, it starts, the distance grows, and it stops again.
    pub resume_speed: f64,
}

impl Default for SafetyParams {
    fn default() -> Self {
        SafetyParams {
            hand_speed: 1.6,
            reaction_time: 0.101,
            braking: 4.0,
            allowance: 0.12,
            hold: 0.5,
            resume_speed: 0.5,
        }
    }
}

impl SafetyParams {
    /// `S_p` for a robot moving at `robot_speed` m/s.
    pub fn protective_distance(&self, robot_speed: f64) -> f64 {
        let v = robot_speed.max(0.0);
        let stop_time = v / self.braking;
        let braking_distance = v * v / (2.0 * self.braking);
        self.hand_speed * (self.reaction_time + stop_time)
            + v * self.reaction_time
            + braking_distance
            + self.allowance
    }
}

/// Why the robot evades this tick, or `None` if it may work.
#[derive(Clone, Debug, PartialEq)]
pub enum EvadeReason {
    HandUnknown(String),
    InSharedArea,
    TooClose {
        distance: f64,
        protective: f64,
    },
    /// The cause has gone, but the hand is not yet clear enough to resume.
    Holding,
}

/// The verdict over time: [`judge`] each tick, with the hold and the resume distance.
#[derive(Clone, Debug)]
pub struct Monitor {
    pub params: SafetyParams,
    last_cause: Option<f64>,
}

impl Monitor {
    pub fn new(params: SafetyParams) -> Self {
        Monitor {
            params,
            last_cause: None,
        }
    }

    pub fn update(
        &mut self,
        now: f64,
        hand: &HandState,
        shared: &Zone,
        separation: Option<f64>,
        robot_speed: f64,
    ) -> Option<EvadeReason> {
        if let Some(why) = judge(&self.params, hand, shared, separation, robot_speed) {
            self.last_cause = Some(now);
            return Some(why);
        }
        let since = self.last_cause?;
        let resume_at = self.params.protective_distance(self.params.resume_speed);
        let clear = separation.is_none_or(|d| d >= resume_at);
        if now - since < self.params.hold || !clear {
            return Some(EvadeReason::Holding);
        }
        self.last_cause = None;
        None
    }
}

/// The verdict for one tick.
pub fn judge(
    params: &SafetyParams,
    hand: &HandState,
    shared: &Zone,
    separation: Option<f64>,
    robot_speed: f64,
) -> Option<EvadeReason> {
    let pose = match hand {
        HandState::Unknown(why) => return Some(EvadeReason::HandUnknown(why.to_string())),
        HandState::Known(p) => p,
    };
    let p = pose.translation.vector;
    if shared.contains([p.x, p.y, p.z]) {
        return Some(EvadeReason::InSharedArea);
    }
    let protective = params.protective_distance(robot_speed);
    match separation {
        Some(d) if d < protective => Some(EvadeReason::TooClose {
            distance: d,
            protective,
        }),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::convert::Pose;
    use tandem_agents::human::Unknown;

    #[test]
    fn the_protective_distance_grows_with_the_robots_speed() {
        let p = SafetyParams::default();
        let still = p.protective_distance(0.0);
        assert!((still - (1.6 * 0.101 + 0.12)).abs() < 1e-12);
        let fast = p.protective_distance(1.0);
        // 1.6 * (0.101 + 0.25) + 0.101 + 0.125 + 0.12
        assert!((fast - 0.9076).abs() < 1e-9, "{fast}");
        assert!(p.protective_distance(0.5) > still && p.protective_distance(0.5) < fast);
    }

    #[test]
    fn an_evasion_holds_until_the_hand_is_clear_for_working_speed() {
        let p = SafetyParams::default();
        let resume = p.protective_distance(p.resume_speed);
        let shared = Zone::new("shared_storage", [0.18, -0.235, 0.0], [0.32, 0.0, 0.2]);
        let hand = HandState::Known(Pose::translation(0.9, -0.6, 0.3));
        let mut m = Monitor::new(p.clone());
        assert_eq!(m.update(0.0, &hand, &shared, Some(1.0), 0.0), None);
        assert!(matches!(
            m.update(1.0, &hand, &shared, Some(0.2), 0.0),
            Some(EvadeReason::TooClose { .. })
        ));
        // Out of the stopped robot's protective distance, but not of the working one.
        let between = (p.protective_distance(0.0) + resume) / 2.0;
        assert_eq!(
            m.update(2.0, &hand, &shared, Some(between), 0.0),
            Some(EvadeReason::Holding)
        );
        let mut m = Monitor::new(p.clone());
        m.update(1.0, &hand, &shared, Some(0.2), 0.0);
        assert_eq!(
            m.update(1.2, &hand, &shared, Some(resume), 0.0),
            Some(EvadeReason::Holding)
        );
        assert_eq!(m.update(1.6, &hand, &shared, Some(resume), 0.0), None);
    }

    #[test]
    fn unknown_shared_area_and_close_hands_make_the_robot_evade() {
        let p = SafetyParams::default();
        let shared = Zone::new("shared_storage", [0.18, -0.235, 0.0], [0.32, 0.0, 0.2]);
        let far = HandState::Known(Pose::translation(0.9, -0.6, 0.3));
        assert_eq!(judge(&p, &far, &shared, Some(0.5), 0.2), None);
        assert!(matches!(
            judge(&p, &far, &shared, Some(0.2), 0.2),
            Some(EvadeReason::TooClose { .. })
        ));
        let inside = HandState::Known(Pose::translation(0.25, -0.1, 0.05));
        assert_eq!(
            judge(&p, &inside, &shared, Some(0.5), 0.0),
            Some(EvadeReason::InSharedArea)
        );
        let unknown = HandState::Unknown(Unknown::Stale { age_s: 0.2 });
        assert!(matches!(
            judge(&p, &unknown, &shared, None, 0.0),
            Some(EvadeReason::HandUnknown(_))
        ));
    }
}
