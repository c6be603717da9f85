//! Speed and separation monitoring as ISO/TS 15066 (clause 5.5.4) means it: the robot's speed
//! is scaled down continuously as the worker's hand approaches, so that its protective distance
//! shrinks with the separation; it is at rest when the hand reaches the protective distance of
//! a robot at rest, and it goes on by itself when the hand leaves.
//!
//! The protective separation distance for a robot moving at `v_r` is
//!
//! ```text
//! S_p(v_r) = v_h (T_r + T_s) + v_r T_r + B + C,   T_s = v_r / a,   B = v_r² / 2a
//! ```
//!
//! with `v_h` the hand's approach speed (ISO 13855's 1.6 m/s), `T_r` the time the cell needs to
//! notice (the tracker's allowed staleness plus one tick), `T_s` and `B` the robot's stopping
//! time and distance at its measured braking deceleration `a`, and `C` the clearance kept at
//! all times (0.10 m) plus the tracking uncertainty (0.02 m).
//!
//! The speed scale `s` plays the robot's motions at `s` times their planned speed. Every point
//! of the robot then moves at most at `s · v_plan`, where `v_plan` bounds the fastest point on
//! what is left of the motion at scale 1 ([`crate::speed_bound`]; `v_full`, the fastest point of
//! any motion, when the arm does not say what it will do). The scale for a separation `d` is
//!
//! ```text
//! s(d) = clamp(v_max(d) / v_plan, 0, 1),   S_p(v_max(d)) = d
//! ```
//!
//! so the robot's fastest point never exceeds the speed whose protective distance is the
//! separation: a slow motion near the hand keeps its planned speed, a fast one is slowed. When
//! the arm says what it will do, each part of the robot is judged by its own distance and its
//! own bound instead ([`SafetyParams::part_scale`]: the whole robot still stops together), and
//! the scale is the smallest that any part allows.
//!
//! The scale falls no faster than the braking allows (the speed at the current point of the
//! motion falls at `a`, so at once where the motion is at rest, as at its start) and rises at a
//! bounded rate, so a motion slows and resumes smoothly. Falling at `a` is fast enough: a hand
//! that closes in at `v_h` lowers `v_max` by at most `v_h / S_p'(0) < a` per second. A robot
//! that moves faster than its scale allows anyway (a servo overshoot) is judged by its measured
//! speed: when `S_p` of that speed exceeds `d`, the scale drops at the braking rate at once.
//!
//! Beside the speed, the verdict says when the robot should get out of the way: the paper's
//! evade branch, for a hand the cell cannot see, and for a hand in the shared storage while the
//! robot's task takes its brick from there.
//!
//! Two modes: [`SafetyMode::Scale`] (the default) is the speed scaling above, with a protective
//! stop instead of an evasion for a close hand; [`SafetyMode::Evade`] (the paper's rule) keeps
//! the robot at full speed and has it evade whenever the hand is within the protective distance
//! of its current speed, in the shared storage or unknown, holding until the hand is clear of
//! the protective distance at working speed. Evading is no guarantee against a hand that
//! follows the robot (`tests/approach.rs`: a third of the scripted hands that drive at the
//! robot meet it moving); the scale is. With the scale the robot stops wherever the hand
//! reaches it, and the simulated worker passes a robot at rest, so its hand can walk into it:
//! those walk-ins are counted apart (the report's `walk_ins`).

use tandem_agents::human::HandState;

use crate::speed_bound::{Part, PlannedSpeed};
use crate::world::Zone;

/// How the robot keeps clear of the hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SafetyMode {
    /// Full speed, and an evasion whenever the hand is within the protective distance.
    Evade,
    /// Speed scaled down continuously with the separation, a protective stop at the
    /// protective distance of a robot at rest.
    Scale,
}

#[derive(Clone, Debug, PartialEq)]
pub struct SafetyParams {
    pub mode: SafetyMode,
    /// ISO 13855's hand approach speed, 1.6 m/s.
    pub hand_speed: f64,
    /// Time to notice (s): tracker staleness limit and one control tick.
    pub reaction_time: f64,
    /// The robot's braking deceleration at its fastest point (m/s²), as measured on the
    /// simulated arm's protective stop (`tests/safety.rs`).
    pub braking: f64,
    /// The clearance kept at all times (0.10 m) and the tracking uncertainty (0.02 m).
    pub allowance: f64,
    /// The fastest any point of the robot moves at speed scale 1 (m/s), as measured over the
    /// skills' motions (`tests/safety.rs`), with a margin.
    pub full_speed: f64,
    /// How fast the speed scale may rise (per second): a resumed motion speeds up over this.
    pub scale_rise: f64,
    /// An evasion lasts at least this long (s) after its last cause.
    pub hold: f64,
    /// Below this speed (m/s) the robot counts as at rest: a hand that comes within the
    /// clearance of a robot at rest walked into it.
    pub rest_speed: f64,
    /// In [`SafetyMode::Evade`]: the robot resumes only when the hand is clear of the
    /// protective distance at this speed (m/s), the speed its links reach at work. Without it
    /// the robot stops, its protective distance shrinks, it starts, the distance grows, and it
    /// stops again.
    pub resume_speed: f64,
}

impl Default for SafetyParams {
    fn default() -> Self {
        SafetyParams {
            mode: SafetyMode::Scale,
            hand_speed: 1.6,
            reaction_time: 0.101,
            braking: 4.0,
            allowance: 0.12,
            full_speed: 1.0,
            scale_rise: 2.0,
            hold: 0.5,
            rest_speed: 0.01,
            resume_speed: 0.5,
        }
    }
}

/// The clearance every tick must keep between a moving robot and the hand (m).
pub const CLEARANCE: f64 = 0.10;

/// A planned speed below this (m/s) counts as this: it keeps the scale law's division finite
/// (the scale is 1 wherever this speed is allowed).
const MIN_PLANNED_SPEED: f64 = 1e-3;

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

    /// The fastest speed (m/s) whose protective distance is at most `d`: the inverse of
    /// [`SafetyParams::protective_distance`], zero inside the protective distance at rest.
    pub fn max_speed(&self, d: f64) -> f64 {
        // S_p(v) = v²/2a + (v_h/a + T_r) v + v_h T_r + allowance, a quadratic in v.
        let a = 1.0 / (2.0 * self.braking);
        let b = self.hand_speed / self.braking + self.reaction_time;
        let c = self.protective_distance(0.0) - d;
        if c >= 0.0 {
            return 0.0;
        }
        // The root in the stable form for c < 0: 2c / (-b - sqrt(b² - 4ac)).
        (2.0 * c) / (-b - (b * b - 4.0 * a * c).sqrt())
    }

    /// The speed scale the separation `d` allows a motion whose fastest point moves at
    /// `planned` m/s at scale 1 (the law of the module docs).
    pub fn allowed_scale(&self, d: f64, planned: f64) -> f64 {
        // The robot as one part, the fastest: `S_p(s · planned) ≤ d`.
        self.part_scale(d, planned, planned)
    }

    /// The speed scale one part of the robot allows: the part at `d` from the hand, its
    /// points moving at most at `part` m/s at scale 1 while the robot's fastest moves at
    /// `fastest`. The whole robot stops together, over the fastest point's braking time, so
    /// the hand closes in over that time whatever the part's own speed; the part itself only
    /// travels its own reaction and braking distance:
    ///
    /// ```text
    /// v_h (T_r + s·v_f/a) + s·v_p T_r + (s·v_p)(s·v_f)/2a + C ≤ d
    /// ```
    ///
    /// which is [`SafetyParams::protective_distance`] of `s·v_f` when the part is the fastest.
    pub fn part_scale(&self, d: f64, part: f64, fastest: f64) -> f64 {
        let vf = fastest.max(part).max(MIN_PLANNED_SPEED);
        let vp = part.max(0.0);
        let a = vp * vf / (2.0 * self.braking);
        let b = self.hand_speed * vf / self.braking + vp * self.reaction_time;
        let c = self.protective_distance(0.0) - d;
        if c >= 0.0 {
            return 0.0;
        }
        // The positive root of a s² + b s + c, in the form that holds for a = 0 too.
        ((2.0 * -c) / (b + (b * b - 4.0 * a * c).sqrt())).clamp(0.0, 1.0)
    }

    /// How fast the scale may fall (per second) where the motion's fastest point moves at
    /// `now` m/s at scale 1: that point's speed then falls at the braking deceleration.
    pub fn scale_fall(&self, now: f64) -> f64 {
        self.braking / now.max(MIN_PLANNED_SPEED)
    }
}

/// Why the robot gets out of the way this tick.
#[derive(Clone, Debug, PartialEq)]
pub enum EvadeReason {
    HandUnknown(String),
    /// In [`SafetyMode::Evade`]: the hand is within the protective distance.
    TooClose {
        distance: f64,
        protective: f64,
    },
    /// The hand is in the shared storage, where the robot's task takes its brick.
    InSharedArea,
    /// The cause has gone, but the hold has not run out.
    Holding,
}

/// The monitor's verdict for one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    /// The speed scale for the next control cycle, in [0, 1].
    pub scale: f64,
    /// The protective distance for the robot's measured speed (m).
    pub protective: f64,
    /// Why the robot must get out of the way, if it must (the tree's evade branch).
    pub evade: Option<EvadeReason>,
}

/// What the monitor sees of the cell this tick.
pub struct Sensed<'a> {
    pub hand: &'a HandState,
    /// Hand to robot distance (m), when the hand is known and in the cell.
    pub separation: Option<f64>,
    /// The fastest point of the robot (m/s), measured.
    pub robot_speed: f64,
    /// The fastest point at scale 1, now and on the rest of the motion, when the arm says
    /// what it will do ([`crate::speed_bound`]); `None` assumes `full_speed` for both.
    pub planned: Option<PlannedSpeed>,
    /// Each part of the robot with its own distance to the hand and speed bound (empty: the
    /// whole robot is judged at `separation` by its fastest point).
    pub parts: &'a [Part],
    /// The fastest link body's centre of mass (m/s): the speed [`SafetyMode::Evade`] was
    /// tuned on, kept so that its episodes stay as they were.
    pub link_speed: f64,
    pub shared: &'a Zone,
    /// Whether the robot's current task takes its brick from the shared storage and has not
    /// yet taken it.
    pub needs_shared: bool,
}

/// The verdict over time: the scale's rate limits and the evasion's hold.
#[derive(Clone, Debug)]
pub struct Monitor {
    pub params: SafetyParams,
    scale: f64,
    last_cause: Option<f64>,
}

impl Monitor {
    pub fn new(params: SafetyParams) -> Self {
        Monitor {
            params,
            scale: 1.0,
            last_cause: None,
        }
    }

    /// The scale last commanded.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    pub fn update(&mut self, now: f64, dt: f64, seen: &Sensed<'_>) -> Verdict {
        match self.params.mode {
            SafetyMode::Evade => self.update_evade(now, seen),
            SafetyMode::Scale => self.update_scale(now, dt, seen),
        }
    }

    fn update_scale(&mut self, now: f64, dt: f64, seen: &Sensed<'_>) -> Verdict {
        let p = &self.params;
        let protective = p.protective_distance(seen.robot_speed);
        let (speed_now, ahead) = seen
            .planned
            .as_ref()
            .map_or((p.full_speed, p.full_speed), |s| (s.now, s.ahead));
        // An unknown hand may be anywhere: a protective stop until it is seen again.
        let target = match (seen.hand, seen.separation) {
            (HandState::Unknown(_), _) => 0.0,
            (HandState::Known(_), Some(d)) if d < protective => 0.0,
            (HandState::Known(_), Some(d)) if seen.parts.is_empty() => p.allowed_scale(d, ahead),
            (HandState::Known(_), Some(_)) => seen
                .parts
                .iter()
                .map(|part| p.part_scale(part.distance, part.speed, ahead))
                .fold(1.0, f64::min),
            (HandState::Known(_), None) | (HandState::Gone, _) => 1.0,
        };
        self.scale = if target < self.scale {
            (self.scale - p.scale_fall(speed_now) * dt).max(target)
        } else {
            (self.scale + p.scale_rise * dt).min(target)
        };
        let evade = self.held(now, judge(seen), |_| true);
        Verdict {
            scale: self.scale,
            protective,
            evade,
        }
    }

    fn update_evade(&mut self, now: f64, seen: &Sensed<'_>) -> Verdict {
        let p = &self.params;
        let protective = p.protective_distance(seen.link_speed);
        let cause = judge(seen).or(match (seen.hand, seen.separation) {
            (HandState::Known(_), Some(d)) if d < protective => Some(EvadeReason::TooClose {
                distance: d,
                protective,
            }),
            _ => None,
        });
        let resume_at = p.protective_distance(p.resume_speed);
        let clear = |seen: &Sensed<'_>| seen.separation.is_none_or(|d| d >= resume_at);
        let evade = self.held(now, cause, |_| clear(seen));
        Verdict {
            scale: 1.0,
            protective,
            evade,
        }
    }

    /// An evasion's cause, or its hold after the cause: at least `hold` seconds, and until
    /// `clear` says the hand is clear enough to resume.
    fn held(
        &mut self,
        now: f64,
        cause: Option<EvadeReason>,
        clear: impl Fn(f64) -> bool,
    ) -> Option<EvadeReason> {
        if cause.is_some() {
            self.last_cause = Some(now);
            return cause;
        }
        let since = self.last_cause?;
        if now - since < self.params.hold || !clear(since) {
            return Some(EvadeReason::Holding);
        }
        self.last_cause = None;
        None
    }
}

/// Whether the hand is in the robot's way this tick, and why.
pub fn judge(seen: &Sensed<'_>) -> Option<EvadeReason> {
    let pose = match seen.hand {
        HandState::Unknown(why) => return Some(EvadeReason::HandUnknown(why.to_string())),
        HandState::Gone => return None,
        HandState::Known(p) => p,
    };
    let p = pose.translation.vector;
    (seen.needs_shared && seen.shared.contains([p.x, p.y, p.z]))
        .then_some(EvadeReason::InSharedArea)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::convert::Pose;
    use tandem_agents::human::Unknown;

    fn shared() -> Zone {
        Zone::new("shared_storage", [0.18, -0.235, 0.0], [0.32, 0.0, 0.2])
    }

    fn seen<'a>(hand: &'a HandState, shared: &'a Zone, d: Option<f64>, v: f64) -> Sensed<'a> {
        Sensed {
            hand,
            separation: d,
            robot_speed: v,
            planned: None,
            parts: &[],
            link_speed: v,
            shared,
            needs_shared: true,
        }
    }

    fn scaled() -> SafetyParams {
        SafetyParams {
            mode: SafetyMode::Scale,
            ..SafetyParams::default()
        }
    }

    #[test]
    fn an_evasion_holds_until_the_hand_is_clear_for_working_speed() {
        let p = SafetyParams {
            mode: SafetyMode::Evade,
            ..SafetyParams::default()
        };
        let zone = shared();
        let resume = p.protective_distance(p.resume_speed);
        let hand = HandState::Known(Pose::translation(0.9, -0.6, 0.3));
        let mut m = Monitor::new(p.clone());
        let at =
            |m: &mut Monitor, t: f64, d: f64| m.update(t, 0.001, &seen(&hand, &zone, Some(d), 0.0));
        assert_eq!(at(&mut m, 0.0, 1.0).evade, None);
        assert!(matches!(
            at(&mut m, 1.0, 0.2).evade,
            Some(EvadeReason::TooClose { .. })
        ));
        // Out of the stopped robot's protective distance, but not of the working one.
        let between = (p.protective_distance(0.0) + resume) / 2.0;
        assert_eq!(at(&mut m, 2.0, between).evade, Some(EvadeReason::Holding));
        let mut m = Monitor::new(p.clone());
        at(&mut m, 1.0, 0.2);
        assert_eq!(at(&mut m, 1.2, resume).evade, Some(EvadeReason::Holding));
        assert_eq!(at(&mut m, 1.6, resume).evade, None);
        assert_eq!(
            at(&mut m, 1.7, resume).scale,
            1.0,
            "the evade mode never slows"
        );
    }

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
    fn the_scale_law_keeps_every_allowed_speed_inside_its_protective_distance() {
        let p = scaled();
        for planned in [0.01, 0.05, 0.2, 0.5, 1.0, 1.5] {
            for i in 0..=1000 {
                let d = i as f64 * 0.002;
                let v = p.allowed_scale(d, planned) * planned;
                assert!(
                    p.protective_distance(v) <= d + 1e-12 || v == 0.0,
                    "at {d} m the law allows {v} m/s, whose S_p is {}",
                    p.protective_distance(v)
                );
            }
        }
        let stop = p.protective_distance(0.0);
        assert_eq!(p.allowed_scale(stop, 1.0), 0.0);
        assert_eq!(
            p.allowed_scale(stop, 0.01),
            0.0,
            "no speed at all at rest's distance"
        );
        assert!(
            (p.allowed_scale(p.protective_distance(p.full_speed), p.full_speed) - 1.0).abs() < 1e-9
        );
        for v in [0.0, 0.1, 0.5, 1.0, 2.0] {
            assert!(
                (p.max_speed(p.protective_distance(v)) - v).abs() < 1e-9,
                "{v}"
            );
        }
    }

    #[test]
    fn each_part_is_judged_by_its_own_distance_and_speed_and_the_robots_stopping_time() {
        let p = scaled();
        for (d, v) in [(0.3, 0.05), (0.5, 0.4), (0.9, 1.0), (1.2, 1.5)] {
            let whole = p.allowed_scale(d, v);
            assert!((p.part_scale(d, v, v) - whole).abs() < 1e-9, "{d} {v}");
        }
        // A part at rest (the base) near the hand still limits the robot: the hand closes in
        // while the rest of the robot brakes.
        let stop = p.protective_distance(0.0);
        let base = p.part_scale(stop + 0.05, 0.0, 1.0);
        assert!(
            (base - 0.05 * p.braking / p.hand_speed).abs() < 1e-9,
            "{base}"
        );
        assert_eq!(p.part_scale(stop, 0.0, 1.0), 0.0);
        // Every allowed scale keeps the part's inequality.
        for i in 0..=500 {
            let d = i as f64 * 0.004;
            for (vp, vf) in [(0.0, 0.5), (0.1, 1.0), (0.7, 0.7), (0.3, 1.5)] {
                let s = p.part_scale(d, vp, vf);
                let need = p.hand_speed * (p.reaction_time + s * vf / p.braking)
                    + s * vp * p.reaction_time
                    + s * vp * s * vf / (2.0 * p.braking)
                    + p.allowance;
                assert!(need <= d + 1e-9 || s == 0.0, "d {d} vp {vp} vf {vf} s {s}");
            }
        }
    }

    #[test]
    fn a_slow_motion_near_the_hand_keeps_its_speed_and_a_fast_one_is_slowed() {
        let p = scaled();
        // 5 mm beyond the protective distance at 5 cm/s.
        let d = p.protective_distance(0.05) + 0.005;
        assert_eq!(p.allowed_scale(d, 0.05), 1.0);
        let fast = p.allowed_scale(d, 1.0);
        assert!(fast > 0.0 && fast < 0.1, "{fast}");
        // The monitor: the arm says its motion goes no faster than 5 cm/s.
        let zone = shared();
        let hand = HandState::Known(Pose::translation(0.9, -0.6, 0.3));
        let mut m = Monitor::new(p.clone());
        let slow = Sensed {
            planned: Some(PlannedSpeed {
                now: 0.05,
                ahead: 0.05,
                parts: Vec::new(),
            }),
            ..seen(&hand, &zone, Some(d), 0.05)
        };
        for k in 0..100 {
            assert_eq!(m.update(k as f64 * 0.001, 0.001, &slow).scale, 1.0);
        }
        // The same separation for a motion that will reach 1 m/s: the scale falls to its law.
        let quick = Sensed {
            planned: Some(PlannedSpeed {
                now: 0.0,
                ahead: 1.0,
                parts: Vec::new(),
            }),
            ..seen(&hand, &zone, Some(d), 0.0)
        };
        let v = m.update(0.1, 0.001, &quick);
        assert!(
            (v.scale - fast).abs() < 1e-12,
            "at rest on its path the scale drops at once: {}",
            v.scale
        );
    }

    #[test]
    fn the_scale_falls_at_the_braking_rate_and_rises_by_itself_when_the_hand_leaves() {
        let p = scaled();
        let zone = shared();
        let far = HandState::Known(Pose::translation(0.9, -0.6, 0.3));
        let mut m = Monitor::new(p.clone());
        let dt = 0.001;
        // The hand at the stopped robot's protective distance: the scale falls, one braking
        // step a tick, to zero.
        let stop = p.protective_distance(0.0);
        let first = m.update(0.0, dt, &seen(&far, &zone, Some(stop), 0.0));
        assert!((first.scale - (1.0 - p.scale_fall(p.full_speed) * dt)).abs() < 1e-12);
        let mut t = dt;
        while m.scale() > 0.0 {
            m.update(t, dt, &seen(&far, &zone, Some(stop), 0.0));
            t += dt;
            assert!(t < 1.0, "the scale never reached zero");
        }
        assert!(
            (t - p.full_speed / p.braking).abs() < 2.0 * dt,
            "stopped after {t} s"
        );
        // The hand leaves: the scale rises at its rate, up to 1.
        let clear = m.update(t, dt, &seen(&far, &zone, Some(2.0), 0.0));
        assert!((clear.scale - p.scale_rise * dt).abs() < 1e-12);
        for k in 0..1000 {
            m.update(t + k as f64 * dt, dt, &seen(&far, &zone, Some(2.0), 0.0));
        }
        assert_eq!(m.scale(), 1.0);
        assert_eq!(
            clear.evade, None,
            "a hand that only came close is no evasion"
        );
    }

    #[test]
    fn a_robot_faster_than_its_scale_brakes_at_once() {
        let p = scaled();
        let zone = shared();
        let hand = HandState::Known(Pose::translation(0.9, -0.6, 0.3));
        let mut m = Monitor::new(p.clone());
        // At 0.5 m the law allows some speed, but not the measured 1.5 m/s.
        assert!(p.allowed_scale(0.5, p.full_speed) > 0.0);
        assert!(p.protective_distance(1.5) > 0.5);
        let v = m.update(0.0, 0.001, &seen(&hand, &zone, Some(0.5), 1.5));
        assert!(v.scale < 1.0);
        assert_eq!(v.protective, p.protective_distance(1.5));
    }

    #[test]
    fn unknown_hands_stop_the_robot_and_a_hand_in_the_shared_storage_it_needs_makes_it_evade() {
        let p = scaled();
        let zone = shared();
        let unknown = HandState::Unknown(Unknown::Stale { age_s: 0.2 });
        let mut m = Monitor::new(p.clone());
        let v = m.update(0.0, 0.001, &seen(&unknown, &zone, None, 0.0));
        assert!(matches!(v.evade, Some(EvadeReason::HandUnknown(_))));
        assert!(v.scale < 1.0, "an unknown hand brakes the robot");
        let inside = HandState::Known(Pose::translation(0.25, -0.1, 0.05));
        assert_eq!(
            judge(&seen(&inside, &zone, Some(0.5), 0.0)),
            Some(EvadeReason::InSharedArea)
        );
        let elsewhere = Sensed {
            needs_shared: false,
            ..seen(&inside, &zone, Some(0.5), 0.0)
        };
        assert_eq!(
            judge(&elsewhere),
            None,
            "a hand working where the robot is not going"
        );
        // The evasion holds for its hold after the cause, then ends.
        let mut m = Monitor::new(p.clone());
        m.update(1.0, 0.001, &seen(&inside, &zone, Some(0.5), 0.0));
        let far = HandState::Known(Pose::translation(0.9, -0.6, 0.3));
        let held = m.update(1.2, 0.001, &seen(&far, &zone, Some(2.0), 0.0));
        assert_eq!(held.evade, Some(EvadeReason::Holding));
        let over = m.update(
            1.0 + p.hold + 0.01,
            0.001,
            &seen(&far, &zone, Some(2.0), 0.0),
        );
        assert_eq!(over.evade, None);
    }
}
