//! Safety that does not rely on the worker's goodwill: scripted hands that drive straight at
//! the robot at ISO 13855's 1.6 m/s, from several directions and at several moments of its
//! motion, and do not yield. With speed and separation monitoring (`SafetyMode::Scale`) the
//! robot is at rest before any part of the hand comes within the 0.10 m clearance, whatever the
//! hand does; a hand that then touches the robot at rest has walked into it, and is counted
//! apart. Each hand starts about a metre away (outside the protective distance of the robot at
//! full speed, 0.91 m) and stops at its target, on the robot's path, for a second and a half
//! before it withdraws, so the robot must stop there and go on by itself afterwards.

use std::path::Path;

use k::nalgebra as na;
use tandem::human::recorded::{RecordedSource, Recording};
use tandem::human::wire::TrackerSample;
use tandem::human::{HandSource, TrackingConfig};
use tandem::twin::safety::{CLEARANCE, SafetyMode, SafetyParams};
use tandem::twin::{TwinConfig, TwinReport, run_robot_only_with};
use tandem::world::convert::Pose;

/// ISO 13855's approach speed of a hand (m/s).
const HAND_SPEED: f64 = 1.6;
/// How long the hand stays at its target (s), and how fast it withdraws (m/s).
const HOLD: f64 = 1.5;
const WITHDRAW_SPEED: f64 = 0.5;

/// Where a scripted hand goes: onto a point of the robot's path, from a direction.
struct Approach {
    name: &'static str,
    target: [f64; 3],
    from: [f64; 3],
}

/// Points the robot's gripper passes while it lays the wall's first two bricks (b00 from its
/// storage at (0.36, 0.30), b01 from the shared one at (0.29, -0.20), both onto the plate
/// around (0.5, -0.1)), each approached from a side a worker can reach from.
const APPROACHES: [Approach; 4] = [
    Approach {
        name: "across the table onto the plate",
        target: [0.50, -0.13, 0.08],
        from: [1.45, -0.25, 0.30],
    },
    Approach {
        name: "from the worker's right onto the shared storage",
        target: [0.29, -0.20, 0.10],
        from: [0.60, -1.10, 0.30],
    },
    Approach {
        name: "from above onto the robot's storage",
        target: [0.36, 0.30, 0.10],
        from: [0.55, 0.25, 1.05],
    },
    Approach {
        name: "diagonally onto the transit over the table",
        target: [0.43, 0.05, 0.25],
        from: [1.20, -0.55, 0.55],
    },
];

/// When each hand sets off (s): while the robot picks, carries and places.
const STARTS: [f64; 3] = [1.0, 3.0, 5.0];

/// The palm along the approach: at `from` until `start`, straight to `target` at
/// [`HAND_SPEED`], there for [`HOLD`], and back at [`WITHDRAW_SPEED`].
fn palm_at(a: &Approach, start: f64, t: f64) -> na::Vector3<f64> {
    let from = na::Vector3::from(a.from);
    let target = na::Vector3::from(a.target);
    let length = (target - from).norm();
    let arrive = start + length / HAND_SPEED;
    let leave = arrive + HOLD;
    let gone = leave + length / WITHDRAW_SPEED;
    let s = if t <= start {
        0.0
    } else if t <= arrive {
        (t - start) * HAND_SPEED / length
    } else if t <= leave {
        1.0
    } else if t <= gone {
        1.0 - (t - leave) * WITHDRAW_SPEED / length
    } else {
        0.0
    };
    from + (target - from) * s
}

/// The approach as a tracker would record it (90 Hz, for 60 s).
fn recording(a: &Approach, start: f64) -> Recording {
    let samples = (0..=90 * 60)
        .map(|i| {
            let t = i as f64 / 90.0;
            TrackerSample {
                t,
                pose: Ok(Pose::from_parts(
                    na::Translation3::from(palm_at(a, start, t)),
                    na::UnitQuaternion::identity(),
                )),
            }
        })
        .collect();
    Recording { samples }
}

fn two_bricks() -> tandem::task::TaskSet {
    let mut set =
        tandem::task::load(Path::new("tasks/wall-robot.toml")).expect("wall-robot.toml loads");
    set.tasks.retain(|t| t.id == "t00" || t.id == "t01");
    set
}

fn episode(a: &Approach, start: f64, mode: SafetyMode) -> TwinReport {
    let mut source = RecordedSource::new(recording(a, start), TrackingConfig::default());
    let config = TwinConfig {
        safety: SafetyParams {
            mode,
            ..SafetyParams::default()
        },
        max_time: 120.0,
        ..TwinConfig::default()
    };
    run_robot_only_with(
        &two_bricks(),
        &config,
        Some(&mut source as &mut dyn HandSource),
    )
    .expect("episode runs")
}

/// Every case, two at a time (the episodes are independent and deterministic).
fn all_cases(mode: SafetyMode) -> Vec<(&'static Approach, f64, TwinReport)> {
    let cases: Vec<(&Approach, f64)> = APPROACHES
        .iter()
        .flat_map(|a| STARTS.iter().map(move |&s| (a, s)))
        .collect();
    let half = cases.len().div_ceil(2);
    std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .chunks(half)
            .map(|chunk| {
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|&(a, s)| (a, s, episode(a, s, mode)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("an episode thread"))
            .collect()
    })
}

fn describe(a: &Approach, start: f64, r: &TwinReport) -> String {
    format!(
        "{} from {start} s: closest {:.3} m, closest while moving {}, walk-ins {} ({:.2} s), \
         stopped {:.1} s, slowed {:.1} s, evading {:.1} s, {} of {} done in {:?} s",
        a.name,
        r.min_separation_m.unwrap_or(f64::NAN),
        r.min_separation_moving_m
            .map_or("-".to_string(), |d| format!("{d:.3} m")),
        r.walk_ins,
        r.walk_in_s,
        r.robot_stopped_s,
        r.robot_slowed_s,
        r.robot_evading_s,
        r.tasks_done,
        r.tasks_total,
        r.makespan_s,
    )
}

#[test]
fn a_hand_driving_straight_at_the_robot_finds_it_at_rest_within_the_clearance() {
    let mut reached = 0;
    for (a, start, r) in all_cases(SafetyMode::Scale) {
        let line = describe(a, start, &r);
        eprintln!("{line}");
        // The hand came at the robot for real: within the protective distance of a robot at
        // rest (0.28 m), where the monitor must have stopped it.
        let closest = r.min_separation_m.expect("a hand in the cell");
        assert!(
            closest < 0.28,
            "the hand never challenged the robot: {line}"
        );
        if closest < CLEARANCE {
            reached += 1;
        }
        // Within the clearance the robot was at rest, every tick.
        assert!(
            r.min_separation_moving_m.is_none_or(|d| d >= CLEARANCE),
            "the robot moved with the hand within {CLEARANCE} m: {line}"
        );
        // The robot stopped and went on by itself: both bricks laid, no fault.
        assert!(r.faults.is_empty(), "{line}: {:?}", r.faults);
        assert!(!r.timed_out, "{line}");
        assert_eq!(r.tasks_done, r.tasks_total, "{line}");
        assert_eq!(r.blocks_at_goal, r.tasks_total, "{line}");
        assert!(r.robot_stopped_s > 0.0, "the robot never stopped: {line}");
    }
    // Most hands touch the robot at rest; those are walk-ins, not failures of the monitor.
    assert!(reached > 0, "no hand reached the robot's clearance");
}

/// The paper's evade branch against the same hands, for comparison (`--ignored`): it keeps
/// the robot at full speed and has it get out of the way, which a hand that follows it defeats.
#[test]
#[ignore = "a comparison, printed: cargo test --release --test approach -- --ignored --nocapture"]
fn the_evade_branch_against_the_same_hands() {
    let cases = all_cases(SafetyMode::Evade);
    let unsafe_cases = cases
        .iter()
        .filter(|(_, _, r)| r.min_separation_moving_m.is_some_and(|d| d < CLEARANCE))
        .count();
    for (a, start, r) in &cases {
        eprintln!("{}", describe(a, *start, r));
    }
    eprintln!(
        "evade: {unsafe_cases} of {} approaches met a moving robot within {CLEARANCE} m",
        cases.len()
    );
}
