//! Robot-only episodes in the physics twin: the executive, the behavior tree and the simulated
//! Panda pick and place in the Rapier cell, and the physics says where the blocks ended.

use std::path::Path;

use tandem::task::TaskSet;
use tandem::twin::{TwinConfig, TwinReport, run_robot_only};

fn wall_robot() -> TaskSet {
    tandem::task::load(Path::new("tasks/wall-robot.toml")).expect("wall-robot.toml loads")
}

/// The paper's safety rule: full speed, and an evasion for a close hand.
fn evade_mode() -> TwinConfig {
    TwinConfig {
        safety: tandem::twin::safety::SafetyParams {
            mode: tandem::twin::safety::SafetyMode::Evade,
            ..Default::default()
        },
        ..TwinConfig::default()
    }
}

fn episode(set: &TaskSet, seed: u64) -> TwinReport {
    run_robot_only(
        set,
        &TwinConfig {
            seed,
            ..TwinConfig::default()
        },
    )
    .expect("episode runs")
}

/// What every robot-only episode must show.
fn assert_built(r: &TwinReport, seed: u64) {
    assert!(!r.timed_out, "seed {seed}: timed out: {r:#?}");
    assert_eq!(r.tasks_done, r.tasks_total, "seed {seed}: {r:#?}");
    assert_eq!(r.blocks_off_table, 0, "seed {seed}");
    assert!(r.faults.is_empty(), "seed {seed}: {:?}", r.faults);
    // Joint position, velocity and torque stay within the Panda's limits.
    assert!(
        r.joint_position_use < 1.0 && r.joint_velocity_use < 1.0 && r.joint_torque_use <= 1.0,
        "seed {seed}: {r:#?}"
    );
    assert!(r.makespan_s.is_some_and(|m| m > 0.0));
}

/// One task of the wall: the robot takes brick b00 from its storage and lays it on its goal;
/// the observer sees the phases from the TCP's zone and the block at rest on its goal.
#[test]
fn the_robot_lays_one_brick_on_its_goal() {
    let mut set = wall_robot();
    set.tasks.retain(|t| t.id == "t00");
    let r = episode(&set, 0);
    assert_built(&r, 0);
    let at_goal = r.blocks_at_goal;
    assert!(at_goal >= 1, "{r:#?}");
    let phases: Vec<&String> = r.log.iter().filter(|l| l.contains("starts")).collect();
    assert_eq!(
        phases.len(),
        3,
        "preparation, execution, completion: {:?}",
        r.log
    );
    assert!(
        r.log.iter().any(|l| l.contains("robot completes t00")),
        "{:?}",
        r.log
    );
}

#[test]
fn a_collaborative_file_is_refused_for_a_robot_only_run() {
    let set = tandem::task::load(Path::new("tasks/wall.toml")).unwrap();
    let err = run_robot_only(&set, &TwinConfig::default()).expect_err("refused");
    assert!(err.to_string().contains("t02"), "{err}");
}

/// The whole robot-only wall in 20 seeds (start poses jittered by up to 4 mm
/// and 4°), every block at rest within 5 mm and 5° of its goal, none off the table, and no
/// joint past its position, velocity or torque limit. About 2 minutes in release, so it is
/// ignored by `cargo test`; `.ci/run` runs it with
/// `cargo test --release --test twin -- --include-ignored`.
#[test]
#[ignore]
fn twenty_seeds_of_the_robot_only_wall() {
    let set = wall_robot();
    for seed in 0..20 {
        let r = episode(&set, seed);
        eprintln!(
            "seed {seed}: makespan {:?} s, grasp retries {}, place retries {}, limit use q {:.3} \
             dq {:.3} tau {:.3}, worst {:.1} mm {:.2} deg, {:.1}x real time",
            r.makespan_s,
            r.grasp_retries,
            r.place_retries,
            r.joint_position_use,
            r.joint_velocity_use,
            r.joint_torque_use,
            r.worst_goal_distance_m * 1e3,
            r.worst_goal_angle_deg,
            r.real_time_factor
        );
        assert_built(&r, seed);
        assert_eq!(r.blocks_at_goal, r.tasks_total, "seed {seed}: {r:#?}");
        assert!(r.worst_goal_distance_m <= 0.005 && r.worst_goal_angle_deg <= 5.0);
    }
}

/// A recorded hand that reaches into the shared storage from 2 s to 5 s while the robot lays
/// two bricks: the robot evades from the first tick the palm is inside, for as long as it
/// stays, and finishes once it has gone.
#[test]
fn the_robot_evades_a_recorded_hand_in_the_shared_area_from_the_first_tick() {
    use k::nalgebra as na;
    use tandem::human::recorded::RecordedSource;
    use tandem::human::{HandSource, TrackingConfig};
    use tandem::world::{CellLayout, cell::SHARED_STORAGE};

    let far = na::Vector3::new(0.9, -0.6, 0.3);
    let inside = na::Vector3::new(0.26, -0.15, 0.10);
    let at = |t: f64| -> na::Vector3<f64> {
        let s = |a: f64, b: f64| ((t - a) / (b - a)).clamp(0.0, 1.0);
        far + (inside - far) * s(2.0, 2.5) - (inside - far) * s(5.0, 5.5)
    };
    let mut source = RecordedSource::new(recording_of(&at), TrackingConfig::default());
    let layout = CellLayout::default();
    let shared = layout
        .zone(SHARED_STORAGE)
        .expect("a shared storage")
        .clone();
    // When the palm is inside, by the same interpolation the episode sees.
    let mut probe = RecordedSource::new(recording_of(&at), TrackingConfig::default());
    let ticks: Vec<f64> = (0..10_000).map(|i| i as f64 * 0.001).collect();
    let inside_ticks: Vec<f64> = ticks
        .iter()
        .copied()
        .filter(|&t| {
            probe
                .sample(t)
                .pose()
                .is_some_and(|p| shared.contains(p.translation.vector.into()))
        })
        .collect();
    let (enter, leave) = (inside_ticks[0], *inside_ticks.last().expect("inside"));

    let mut set = wall_robot();
    set.tasks.retain(|t| t.id == "t00" || t.id == "t01");
    // The evade branch for a hand in the shared area is the paper's rule (`--safety evade`).
    let report = tandem::twin::run_robot_only_with(
        &set,
        &evade_mode(),
        Some(&mut source as &mut dyn HandSource),
    )
    .expect("episode runs");
    assert_built(&report, 0);
    let first = report.evasions.first().expect("the robot evaded");
    assert!(
        first.0 <= enter + 1e-9,
        "evasion starts at {} s, the palm is inside from {enter} s: {:?}",
        first.0,
        report.evasions
    );
    let covered = |t: f64| {
        report
            .evasions
            .iter()
            .any(|(a, b, _)| *a <= t + 1e-9 && t <= *b + 1e-9)
    };
    assert!(
        inside_ticks.iter().all(|&t| covered(t)),
        "every tick with the palm inside ({enter}-{leave} s) is evaded: {:?}",
        report.evasions
    );
    let sep = report.min_separation_m.expect("a hand was in the cell");
    eprintln!(
        "min separation {sep:.3} m, evasions {:?}, makespan {:?}",
        report.evasions, report.makespan_s
    );
    // The hand stays in the storage, away from the robot's path: evading keeps it clear.
    assert!(sep >= 0.10, "the hand came within {sep:.3} m");
}

/// A 90 s recording at 90 Hz (a Vive tracker's rate) of the palm at `at(t)`, upright. It must
/// outlast the episode: past its end the hand is unknown, and the robot evades for good.
fn recording_of(
    at: &dyn Fn(f64) -> k::nalgebra::Vector3<f64>,
) -> tandem::human::recorded::Recording {
    use k::nalgebra as na;
    let samples = (0..=90 * 90)
        .map(|i| {
            let t = i as f64 / 90.0;
            tandem::human::wire::TrackerSample {
                t,
                pose: Ok(tandem::world::convert::Pose::from_parts(
                    na::Translation3::from(at(t)),
                    na::UnitQuaternion::identity(),
                )),
            }
        })
        .collect();
    tandem::human::recorded::Recording { samples }
}

/// The live source, in an episode: a tracker streams good poses over loopback UDP
/// (the palm well away from the robot), then stops, then sends NaN, then good poses again. On
/// every tick that the live source reports the hand unknown, the robot is evading in that same
/// tick; once good poses are back it resumes and lays its brick.
///
/// The sender is driven by the episode's clock (it sends each tick's datagram just before the
/// source reads), so the test does not depend on the machine's speed.
#[test]
fn the_robot_evades_in_the_tick_live_poses_stop_or_turn_nan_and_resumes_after() {
    use std::net::UdpSocket;
    use tandem::human::live::LiveSource;
    use tandem::human::{HandSource, HandState, TrackingConfig, Unknown};
    use tandem::twin::telemetry::{ExecutiveView, Telemetry, TickView};

    /// Good poses until 1.0 s, silence until 2.0 s, NaN until 3.0 s, good poses after, at
    /// 100 Hz of the episode's clock.
    struct ScriptedTracker {
        live: LiveSource,
        sender: UdpSocket,
        next_send: f64,
    }
    impl HandSource for ScriptedTracker {
        fn sample(&mut self, t: f64) -> HandState {
            if t + 1e-9 >= self.next_send {
                self.next_send += 0.01;
                let x = if (2.0..3.0).contains(&t) {
                    "NaN"
                } else {
                    "0.9"
                };
                if !(1.0..2.0).contains(&t) {
                    let line = format!(
                        "{{\"t\":{t},\"position\":[{x},-0.6,0.3],\"quaternion\":[0,0,0,1]}}\n"
                    );
                    let to = self.live.local_addr().expect("an address");
                    self.sender.send_to(line.as_bytes(), to).expect("sends");
                    // Loopback delivery is fast but not instantaneous.
                    std::thread::sleep(std::time::Duration::from_micros(200));
                }
            }
            self.live.sample(t)
        }
        fn take_notes(&mut self) -> Vec<String> {
            self.live.take_notes()
        }
    }

    #[derive(Default)]
    struct Ticks(Vec<(f64, Option<HandState>, bool)>);
    impl Telemetry for Ticks {
        fn start(&mut self, _: &tandem::task::TaskSet, _: &tandem::world::Cell) {}
        fn executive(&mut self, _: &ExecutiveView<'_>) {}
        fn tick(&mut self, v: &TickView<'_>) {
            self.0.push((v.time, v.hand.cloned(), v.evading));
        }
    }

    let live = LiveSource::bind("127.0.0.1:0", TrackingConfig::default()).expect("binds");
    let mut tracker = ScriptedTracker {
        live,
        sender: UdpSocket::bind("127.0.0.1:0").expect("binds"),
        next_send: 0.0,
    };
    let mut set = wall_robot();
    set.tasks.retain(|t| t.id == "t00");
    let mut ticks = Ticks::default();
    let report = tandem::twin::run_episode_with(
        &set,
        &evade_mode(),
        tandem::twin::Human::Hand(&mut tracker as &mut dyn HandSource),
        &mut ticks,
    )
    .expect("episode runs");
    assert_built(&report, 0);

    let unknown = |reason: fn(&Unknown) -> bool| -> Vec<f64> {
        ticks
            .0
            .iter()
            .filter(|(_, h, _)| matches!(h, Some(HandState::Unknown(u)) if reason(u)))
            .map(|(t, _, _)| *t)
            .collect()
    };
    let stale = unknown(|u| matches!(u, Unknown::Stale { .. }));
    let nan = unknown(|u| matches!(u, Unknown::NonFinite));
    assert!(
        stale.first().is_some_and(|&t| (1.09..1.12).contains(&t)),
        "stale from about 1.1 s: {:?}",
        stale.first()
    );
    assert!(
        nan.first().is_some_and(|&t| (2.0..2.02).contains(&t)),
        "NaN from about 2.0 s: {:?}",
        nan.first()
    );
    // Every unknown tick is an evading tick: the verdict reaches the tree in the same tick.
    let missed: Vec<f64> = ticks
        .0
        .iter()
        .filter(|(_, h, evading)| h.as_ref().is_some_and(|h| !h.is_known()) && !evading)
        .map(|(t, _, _)| *t)
        .collect();
    assert!(missed.is_empty(), "unknown but not evading at {missed:?}");
    // Good poses are back from 3.0 s: the hold ends and the robot works again.
    let last_unknown = ticks
        .0
        .iter()
        .filter(|(_, h, _)| h.as_ref().is_some_and(|h| !h.is_known()))
        .map(|(t, _, _)| *t)
        .fold(0.0, f64::max);
    assert!(last_unknown < 3.05, "unknown until {last_unknown} s");
    let resumed = ticks
        .0
        .iter()
        .find(|(t, _, evading)| *t > last_unknown && !evading)
        .map(|(t, _, _)| *t)
        .expect("the robot resumes");
    assert!(resumed < last_unknown + 1.0, "resumed at {resumed} s");
    assert!(
        report.makespan_s.is_some_and(|m| m > resumed),
        "{:?}",
        report.makespan_s
    );
}

/// `assets/recordings/` ships a recording made from the simulated worker
/// (`tandem run --seed 0 --record-hand ...`): it loads, lasts the episode, and replays through
/// the cell's calibration and guard as a known hand from start to end.
#[test]
fn the_shipped_worker_recording_replays_as_a_known_hand() {
    use tandem::human::recorded::{RecordedSource, Recording};
    use tandem::human::{HandSource, TrackingConfig};
    let recording = Recording::load(Path::new("assets/recordings/worker-wall-seed0.csv"))
        .expect("the recording loads");
    let duration = recording.duration();
    assert!(duration > 60.0, "{duration} s");
    let config = TrackingConfig::load(Path::new("assets/cell.toml")).expect("cell.toml loads");
    let mut source = RecordedSource::new(recording, config);
    let ticks = (duration * 1000.0) as usize;
    let unknown = (0..ticks)
        .filter(|&i| !source.sample(i as f64 * 0.001).is_known())
        .count();
    assert_eq!(unknown, 0, "{unknown} of {ticks} ticks unknown");
}

/// Calibration measures the robot's phases in the physics and writes them back; with them the
/// plan of a robot-only job matches what the physics then takes, on a seed it was not
/// calibrated on (guesses of 6, 5 and 3 s planned it at nearly twice the time).
#[test]
fn calibrated_durations_make_the_robot_only_plan_match_the_physics() {
    use tandem::twin::calibrate::calibrate;
    // The robot's durations as a task file guesses them before calibration.
    let guess = |d: f64| tandem::task::Duration::fixed(d);
    let mut set = wall_robot();
    set.tasks
        .retain(|t| ["t00", "t01", "t02"].contains(&t.id.as_str()));
    for t in &mut set.tasks {
        t.options[0].duration = [guess(6.0), guess(5.0), guess(3.0)];
    }
    let text = std::fs::read_to_string("tasks/wall-robot.toml").expect("the file");
    let calibration = calibrate(&set, 0..3, &TwinConfig::default()).expect("episodes run");
    assert!(calibration.failed.is_empty(), "{:?}", calibration.failed);
    for t in &calibration.tasks {
        assert_eq!(t.samples.len(), 3, "{}: one sample a seed", t.task);
        let total: f64 = t.samples[0].iter().sum();
        assert!(total > 1.0 && total < 30.0, "{}: {:?}", t.task, t.samples);
    }
    let (_, edited) = tandem::task::edit::set_durations(
        &text,
        "tasks/wall-robot.toml",
        "robot",
        &calibration.robot_durations(),
    )
    .expect("the durations go back into the file");
    let mut calibrated = edited;
    calibrated
        .tasks
        .retain(|t| ["t00", "t01", "t02"].contains(&t.id.as_str()));
    let before = episode(&set, 7);
    let after = episode(&calibrated, 7);
    assert_built(&after, 7);
    let ratio = |r: &TwinReport| r.plan_ratio.expect("a ratio");
    eprintln!(
        "robot-only, three bricks, seed 7: plan {:?} s -> {:?} s, makespan {:?} s (ratio {:.2} -> {:.2})",
        before.planned_makespan_s,
        after.planned_makespan_s,
        after.makespan_s,
        ratio(&before),
        ratio(&after)
    );
    assert!(
        (0.85..=1.15).contains(&ratio(&after)),
        "the calibrated plan is off: {:.2}",
        ratio(&after)
    );
    assert!(ratio(&before) < 0.8, "the guesses were pessimistic");
}
