//! `FrankaArm` over the wire, against franka-sim: a server of the Franka Control Interface,
//! protocol version 10 (the FR3), over MuJoCo (`scripts/franka-sim.sh`).
//!
//! Every test here is ignored by default, since it needs the server, and they must run one at
//! a time (the server takes one client):
//!
//! ```sh
//! scripts/franka-sim.sh start
//! cargo test --release --features franka --test franka_sim -- --ignored --test-threads=1
//! scripts/franka-sim.sh stop
//! ```
//!
//! Without the server a test says so and passes, unless `TANDEM_REQUIRE_FRANKA_SIM=1` (as CI
//! sets it), which makes it fail. The tests that kill or restart the server start it again
//! before they end. The simulator runs slower than real time under load, so nothing here waits
//! on the wall clock except as a guard against a hang.
#![cfg(feature = "franka")]

use std::io::Read;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::thread::sleep;
use std::time::{Duration, Instant};

use tandem::robot::ArmModel;
use tandem::robot::driver::{
    ArmMonitor, ArmStatus, DriverError, Fault, JointStateSensor, JointTrajectory,
    JointTrajectoryClient, MotionStatus, SpeedScaling, Stop,
};
use tandem::robot::fr3;
use tandem::robot::franka::{FrankaArm, FrankaOptions, HandAddress};
use tandem::robot::panda::DOF;

const ADDRESS: &str = "127.0.0.1";
/// How far (rad) a joint may settle from the trajectory's end: the robot's joint impedance
/// controller tracks the command, and MuJoCo's joints carry friction.
const ARRIVAL_TOLERANCE: f64 = 0.005;
/// The longest any wait here may take before it is a hang.
const HANG: Duration = Duration::from_secs(120);

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/franka-sim.sh")
}

fn run_script(args: &[&str], env: &[(&str, &str)]) -> Output {
    Command::new("bash")
        .arg(script())
        .args(args)
        .envs(env.iter().copied())
        .output()
        .expect("run scripts/franka-sim.sh")
}

/// Whether the server runs; if not, says so, and fails under `TANDEM_REQUIRE_FRANKA_SIM=1`.
fn server_up(test: &str) -> bool {
    if run_script(&["status"], &[]).status.success() {
        return true;
    }
    let message = format!(
        "{test}: franka-sim is not running. Start it with `scripts/franka-sim.sh start`, then \
         run `cargo test --release --features franka --test franka_sim -- --ignored \
         --test-threads=1`"
    );
    assert!(
        std::env::var("TANDEM_REQUIRE_FRANKA_SIM").as_deref() != Ok("1"),
        "{message} (TANDEM_REQUIRE_FRANKA_SIM=1 requires it)"
    );
    eprintln!("skipped: {message}");
    false
}

/// Starts the server (again) with `env`; panics with the script's output if it does not come up.
fn start_server(env: &[(&str, &str)]) {
    let out = run_script(&["start"], env);
    assert!(
        out.status.success(),
        "scripts/franka-sim.sh start failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn stop_server(how: &str) {
    let out = run_script(&[how], &[]);
    assert!(out.status.success(), "scripts/franka-sim.sh {how} failed");
}

/// Brings the ordinary server back however the test that holds it ends.
struct Restart;

impl Drop for Restart {
    fn drop(&mut self) {
        let _ = run_script(&["stop"], &[]);
        let out = run_script(&["start"], &[]);
        if !out.status.success() {
            eprintln!(
                "could not restart franka-sim: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
}

fn options() -> FrankaOptions {
    FrankaOptions {
        // The simulator's clients need no realtime kernel (CI has none).
        require_realtime: false,
        connect_timeout: Duration::from_secs(10),
        hand: HandAddress::RobotHost,
    }
}

/// Connects, retrying for a few seconds: the server takes a moment to accept a new client
/// after the last one left.
fn connect() -> FrankaArm {
    let started = Instant::now();
    loop {
        match FrankaArm::connect_with(ADDRESS, options()) {
            Ok(arm) => return arm,
            Err(e) if started.elapsed() < Duration::from_secs(15) => {
                eprintln!("retrying the connection: {e}");
                sleep(Duration::from_millis(500));
            }
            Err(e) => panic!("cannot connect to franka-sim: {e}"),
        }
    }
}

/// A minimum-jerk move of `delta` on joint `j` over `seconds`, sampled at 1 kHz.
fn move_joint(from: [f64; DOF], j: usize, delta: f64, seconds: f64) -> JointTrajectory {
    move_joints(from, &[(j, delta)], seconds)
}

fn move_joints(from: [f64; DOF], deltas: &[(usize, f64)], seconds: f64) -> JointTrajectory {
    let dt = 0.001;
    let n = (seconds / dt).round() as usize;
    let (mut q, mut dq) = (Vec::with_capacity(n + 1), Vec::with_capacity(n + 1));
    for k in 0..=n {
        let s = k as f64 / n as f64;
        let (mut qk, mut dqk) = (from, [0.0; DOF]);
        let [blend, rate, _, _] = tandem::robot::motion::min_jerk(s);
        for &(j, delta) in deltas {
            qk[j] += delta * blend;
            dqk[j] = delta * rate / seconds;
        }
        q.push(qk);
        dq.push(dqk);
    }
    JointTrajectory { dt, q, dq }
}

/// Polls `arm.motion()` until it is no longer under way (a hang past [`HANG`] fails).
fn wait_for_motion_end(arm: &FrankaArm) -> MotionStatus {
    let started = Instant::now();
    loop {
        let motion = arm.motion();
        if !matches!(motion, MotionStatus::Moving { .. }) {
            return motion;
        }
        assert!(started.elapsed() < HANG, "the motion hung: {motion:?}");
        sleep(Duration::from_millis(5));
    }
}

/// Waits for the measured joints to come to rest (the controller's settling), then returns them.
fn settled(arm: &FrankaArm) -> [f64; DOF] {
    let started = Instant::now();
    loop {
        let state = arm.joint_state();
        if state.dq.iter().all(|v| v.abs() < 1e-3) {
            return state.q;
        }
        assert!(started.elapsed() < HANG, "never settled: {:?}", state.dq);
        sleep(Duration::from_millis(10));
    }
}

fn assert_near(q: &[f64; DOF], target: &[f64; DOF], tolerance: f64, what: &str) {
    for j in 0..DOF {
        assert!(
            (q[j] - target[j]).abs() < tolerance,
            "{what}: joint {} at {:.4}, expected {:.4} (within {tolerance})",
            j + 1,
            q[j],
            target[j]
        );
    }
}

/// Waits until the arm reports a fault, returning it and how long after `since` it came.
fn wait_for_fault(arm: &FrankaArm, since: Instant) -> (Fault, Duration) {
    loop {
        if let ArmStatus::Faulted(fault) = arm.status() {
            return (fault, since.elapsed());
        }
        assert!(since.elapsed() < HANG, "no fault reported");
        sleep(Duration::from_millis(1));
    }
}

#[test]
#[ignore = "needs franka-sim: scripts/franka-sim.sh start"]
fn connects_to_the_fr3_and_reads_its_state() {
    if !server_up("connects_to_the_fr3_and_reads_its_state") {
        return;
    }
    let arm = connect();
    assert_eq!(
        arm.model(),
        ArmModel::Fr3,
        "franka-sim speaks FCI version 10"
    );
    assert_eq!(arm.status(), ArmStatus::Ready);
    assert_eq!(arm.joint_names().len(), DOF);
    assert_eq!(arm.hand_error(), None, "franka-sim serves a hand on 1338");
    let state = arm.joint_state();
    for (j, limit) in fr3::LIMITS.iter().enumerate() {
        assert!(state.q[j].is_finite() && state.dq[j].is_finite() && state.tau[j].is_finite());
        assert!(
            (limit.q_min..=limit.q_max).contains(&state.q[j]),
            "joint {} at {} is outside the FR3's range",
            j + 1,
            state.q[j]
        );
        assert!(state.dq[j].abs() < 0.05, "joint {} moves at rest", j + 1);
    }
    eprintln!("franka-sim's arm at {:?}", state.q);
}

#[test]
#[ignore = "needs franka-sim: scripts/franka-sim.sh start"]
fn follows_a_trajectory_and_arrives_within_tolerance() {
    if !server_up("follows_a_trajectory_and_arrives_within_tolerance") {
        return;
    }
    let mut arm = connect();
    let start = settled(&arm);
    // Three joints at once, one of them a heavy shoulder joint, there and back.
    let there = move_joints(start, &[(0, 0.4), (3, -0.3), (6, 0.5)], 2.0);
    let end = *there.end().expect("samples");
    arm.follow(there).expect("a gentle move is accepted");
    assert_eq!(wait_for_motion_end(&arm), MotionStatus::Done);
    let q = settled(&arm);
    assert_near(&q, &end, ARRIVAL_TOLERANCE, "there");
    let back = move_joints(
        q,
        &[
            (0, start[0] - q[0]),
            (3, start[3] - q[3]),
            (6, start[6] - q[6]),
        ],
        2.0,
    );
    arm.follow(back).expect("and back");
    assert_eq!(wait_for_motion_end(&arm), MotionStatus::Done);
    assert_near(&settled(&arm), &start, ARRIVAL_TOLERANCE, "back");
    assert_eq!(arm.status(), ArmStatus::Ready);
}

#[test]
#[ignore = "needs franka-sim: scripts/franka-sim.sh start"]
fn a_speed_scale_of_zero_holds_the_arm_on_its_path_and_one_resumes() {
    if !server_up("a_speed_scale_of_zero_holds_the_arm_on_its_path_and_one_resumes") {
        return;
    }
    let mut arm = connect();
    let start = settled(&arm);
    let traj = move_joint(start, 0, 0.5, 2.0);
    let end = *traj.end().expect("samples");
    arm.follow(traj.clone()).expect("accepted");
    // A third of the way along the trajectory's own clock, hold.
    let started = Instant::now();
    while !matches!(arm.motion(), MotionStatus::Moving { elapsed, .. } if elapsed > 0.6) {
        assert!(started.elapsed() < HANG, "the motion never got going");
        sleep(Duration::from_millis(2));
    }
    arm.set_speed_scale(0.0);
    assert_eq!(arm.speed_scale(), 0.0);
    // The hold: the motion stays under way, its clock stops, and the arm comes to rest on the
    // trajectory's path (joint 1 only; the others where they started).
    let held_at = loop {
        let MotionStatus::Moving { elapsed, .. } = arm.motion() else {
            panic!("a held motion is still under way: {:?}", arm.motion());
        };
        sleep(Duration::from_millis(200));
        let MotionStatus::Moving { elapsed: later, .. } = arm.motion() else {
            panic!("a held motion is still under way: {:?}", arm.motion());
        };
        if later == elapsed {
            break elapsed;
        }
        assert!(started.elapsed() < HANG, "the clock never stopped");
    };
    let q = settled(&arm);
    let (on_path, _) = traj.sample(held_at).expect("a sample");
    assert_near(&q, &on_path, ARRIVAL_TOLERANCE, "held on the path");
    assert!(
        q[0] > start[0] + 0.05 && q[0] < end[0] - 0.05,
        "held part-way: {:?}",
        q
    );
    // Resumed: the motion finishes where it was planned to.
    arm.set_speed_scale(1.0);
    assert_eq!(wait_for_motion_end(&arm), MotionStatus::Done);
    assert_near(
        &settled(&arm),
        &end,
        ARRIVAL_TOLERANCE,
        "resumed to the end",
    );
    // And back, so that the next test finds the arm where this one did.
    let here = arm.joint_state().q;
    arm.follow(move_joint(here, 0, start[0] - here[0], 2.0))
        .expect("back");
    assert_eq!(wait_for_motion_end(&arm), MotionStatus::Done);
}

#[test]
#[ignore = "needs franka-sim: scripts/franka-sim.sh start"]
fn a_motion_the_robot_rejects_is_a_fault_that_recovery_clears() {
    if !server_up("a_motion_the_robot_rejects_is_a_fault_that_recovery_clears") {
        return;
    }
    let mut arm = connect();
    let start = settled(&arm);
    // Bang-bang on joint 1: +6 then -6 rad/s² for 0.1 s each. Its velocity and acceleration
    // are within the FR3's limits, which is all `follow` checks; the switch is a jerk of
    // 12000 rad/s³, over the robot's 5000, and the robot aborts the motion.
    let (a, half, dt) = (6.0, 100, 0.001);
    let mut q = vec![start];
    let mut v = 0.0f64;
    for k in 0..2 * half {
        v += if k < half { a } else { -a } * dt;
        let mut next = *q.last().expect("a sample");
        next[0] += v * dt;
        q.push(next);
    }
    let jerky = JointTrajectory {
        dt,
        dq: vec![[0.0; DOF]; q.len()],
        q,
    };
    arm.follow(jerky).expect("within the limits follow checks");
    let sent = Instant::now();
    let (fault, after) = wait_for_fault(&arm, sent);
    eprintln!(
        "the robot's rejection reported {:.3} s after the motion was sent: {fault}",
        after.as_secs_f64()
    );
    let Fault::Robot(why) = &fault else {
        panic!("a rejected motion is the robot's fault, not {fault:?}");
    };
    assert!(
        why.contains("acceleration_discontinuity"),
        "names the robot's reason: {why}"
    );
    assert!(
        matches!(arm.motion(), MotionStatus::Failed(_)),
        "{:?}",
        arm.motion()
    );
    assert!(matches!(
        arm.follow(move_joint(start, 0, 0.1, 1.0)),
        Err(DriverError::Faulted(_))
    ));
    arm.recover()
        .expect("the robot recovers from a rejected motion");
    assert_eq!(arm.status(), ArmStatus::Ready);
    let here = settled(&arm);
    arm.follow(move_joint(here, 0, start[0] - here[0], 1.5))
        .expect("a new motion after the recovery");
    assert_eq!(wait_for_motion_end(&arm), MotionStatus::Done);
    assert_near(
        &settled(&arm),
        &start,
        ARRIVAL_TOLERANCE,
        "back after the recovery",
    );
}

#[test]
#[ignore = "needs franka-sim: scripts/franka-sim.sh start"]
fn a_server_killed_mid_motion_is_a_lost_link_within_a_second_or_so() {
    if !server_up("a_server_killed_mid_motion_is_a_lost_link_within_a_second_or_so") {
        return;
    }
    let _restart = Restart;
    let mut arm = connect();
    let start = settled(&arm);
    arm.follow(move_joint(start, 0, 0.4, 3.0))
        .expect("accepted");
    let started = Instant::now();
    while !matches!(arm.motion(), MotionStatus::Moving { elapsed, .. } if elapsed > 0.5) {
        assert!(started.elapsed() < HANG, "the motion never got going");
        sleep(Duration::from_millis(2));
    }
    let killed = sigkill_server();
    let (fault, after) = wait_for_fault(&arm, killed);
    stop_server("kill");
    eprintln!(
        "killed mid-motion: the arm reported `{fault}` {:.3} s after the kill (the bound is 2 s)",
        after.as_secs_f64()
    );
    assert!(matches!(fault, Fault::CommunicationLost(_)), "{fault:?}");
    // libfranka notices a dead link after its 1 s UDP timeout.
    assert!(
        after.as_secs_f64() <= 2.0,
        "the fault came {after:?} after the kill"
    );
    assert!(matches!(arm.motion(), MotionStatus::Failed(_)));
    assert!(arm.recover().is_err(), "nothing to recover with");
    let dropped = Instant::now();
    drop(arm);
    eprintln!(
        "dropping the arm took {:.3} s",
        dropped.elapsed().as_secs_f64()
    );
}

/// Sends SIGKILL to the running franka-sim and returns when it was sent: the clock starts at
/// the kill, not after `scripts/franka-sim.sh stop` has waited for the process to go.
fn sigkill_server() -> Instant {
    let dir_of_server = std::env::var_os("FRANKA_SIM_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target/franka-sim"));
    let pid = std::fs::read_to_string(dir_of_server.join("server.pid")).expect("the server's PID");
    let sent = Command::new("kill")
        .args(["-KILL", pid.trim()])
        .status()
        .expect("run kill");
    assert!(sent.success(), "kill -KILL {pid}");
    Instant::now()
}

/// A port on which nothing listens: bound by us, then released.
fn closed_port() -> u16 {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind an ephemeral port");
    listener.local_addr().expect("its address").port()
}

fn tandem(args: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_tandem"));
    command
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("TANDEM_FRANKA_REALTIME", "ignore");
    command
}

fn out_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("franka-sim")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("an output directory");
    dir
}

#[test]
fn a_refused_connection_is_a_clear_error_and_exit_code_1() {
    // Needs no server: nothing listens on the port.
    let address = format!("127.0.0.1:{}", closed_port());
    let err = FrankaArm::connect_with(&address, options()).expect_err("nothing listens");
    let DriverError::Connection(message) = &err else {
        panic!("a connection error, not {err:?}");
    };
    assert!(
        message.contains("refused") && message.contains(&address),
        "{message}"
    );

    let out = tandem(&[
        "run",
        "tasks/wall-robot.toml",
        "--robot-only",
        "--arm",
        &format!("franka:{address}"),
        "--no-rrd",
        "--no-journal",
    ])
    .output()
    .expect("run tandem");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("refused") && stderr.contains(&address),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// The report `tandem run --json` printed on its last line of stdout.
fn report_of(stdout: &[u8]) -> serde_json::Value {
    let text = String::from_utf8_lossy(stdout);
    let line = text.lines().last().unwrap_or_default();
    serde_json::from_str(line).unwrap_or_else(|e| panic!("no JSON report ({e}): {text}"))
}

#[test]
#[ignore = "needs franka-sim: scripts/franka-sim.sh start"]
fn the_robot_only_wall_on_the_fr3() {
    if !server_up("the_robot_only_wall_on_the_fr3") {
        return;
    }
    let dir = out_dir("wall");
    let journal = dir.join("journal.jsonl");
    let started = Instant::now();
    let out = tandem(&[
        "run",
        "tasks/wall-robot.toml",
        "--robot-only",
        "--arm",
        &format!("franka:{ADDRESS}"),
        "--json",
        "--no-rrd",
        "--journal",
        journal.to_str().expect("a UTF-8 path"),
    ])
    .output()
    .expect("run tandem");
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("{stderr}");
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("a Franka FR3 (FCI version 10)"),
        "names the arm: {stderr}"
    );
    let report = report_of(&out.stdout);
    let number = |key: &str| report[key].as_f64().unwrap_or(f64::NAN);
    eprintln!(
        "the wall on franka-sim: {} of {} tasks in {:.1} s of wall time, worst brick {:.1} mm, \
         monitor lag {:.4} rad",
        report["tasks_done"],
        report["tasks_total"],
        started.elapsed().as_secs_f64(),
        number("worst_goal_distance_m") * 1000.0,
        number("monitor_lag_rad"),
    );
    assert_eq!(
        report["tasks_done"], report["tasks_total"],
        "every robot task done"
    );
    assert_eq!(report["blocks_at_goal"], report["tasks_total"]);
    assert!(
        number("worst_goal_distance_m") < 0.005,
        "bricks within 5 mm in the twin"
    );
    assert!(report["stopped"].is_null(), "{}", report["stopped"]);
    assert_eq!(
        report["faults"].as_array().map(Vec::len),
        Some(0),
        "{}",
        report["faults"]
    );
}

/// Waits until the journal shows the first task's execution under way: the robot is then
/// carrying its brick into the assembly area, so the arm moves.
fn wait_for_execution(child: &mut Child, journal: &Path) {
    let started = Instant::now();
    loop {
        let text = std::fs::read_to_string(journal).unwrap_or_default();
        // The header (line 1) holds the task set, whose durations name the phases too.
        if text.lines().skip(1).any(|l| l.contains("\"execution\"")) {
            return;
        }
        if let Ok(Some(status)) = child.try_wait() {
            let mut stderr = String::new();
            if let Some(mut s) = child.stderr.take() {
                let _ = s.read_to_string(&mut stderr);
            }
            panic!("tandem ended ({status}) before the robot moved: {stderr}");
        }
        assert!(
            started.elapsed() < HANG,
            "the robot never started executing"
        );
        sleep(Duration::from_millis(5));
    }
}

/// Waits for `child` to exit; a hang past [`HANG`] kills it and fails.
fn wait_exit(mut child: Child) -> (Option<i32>, String, String, Instant) {
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("poll tandem") {
            break status;
        }
        if started.elapsed() > HANG {
            let _ = child.kill();
            panic!("tandem hung after the fault");
        }
        sleep(Duration::from_millis(1));
    };
    let ended = Instant::now();
    let (mut stdout, mut stderr) = (String::new(), String::new());
    if let Some(mut s) = child.stdout.take() {
        let _ = s.read_to_string(&mut stdout);
    }
    if let Some(mut s) = child.stderr.take() {
        let _ = s.read_to_string(&mut stderr);
    }
    (status.code(), stdout, stderr, ended)
}

/// `tandem run` on the wall, its journal in `dir`.
fn spawn_wall(dir: &Path) -> Child {
    tandem(&[
        "run",
        "tasks/wall-robot.toml",
        "--robot-only",
        "--arm",
        &format!("franka:{ADDRESS}"),
        "--json",
        "--no-rrd",
        "--journal",
        dir.join("journal.jsonl").to_str().expect("a UTF-8 path"),
    ])
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .expect("start tandem")
}

/// What every fault must leave behind: a non-zero exit with a message naming it, no panic, a
/// report saying why the episode stopped, the robot's task under way reported failed, and the
/// journal up to the fault, its last update taking the failure.
fn check_stopped_run(code: Option<i32>, stdout: &str, stderr: &str, journal: &Path, named: &str) {
    assert_eq!(code, Some(1), "exit code: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        stderr.contains("the arm stopped") && stderr.contains(named),
        "a clear message naming `{named}`: {stderr}"
    );
    let report = report_of(stdout.as_bytes());
    let stopped = report["stopped"].as_str().unwrap_or_default();
    assert!(stopped.contains(named), "the report says why: {stopped}");
    let done = report["tasks_done"].as_u64().unwrap_or(0);
    let total = report["tasks_total"].as_u64().unwrap_or(0);
    assert!(done < total, "{done} of {total} done");
    // Both faults come while the robot works on its first task.
    assert!(stopped.contains("failed"), "{stopped}");
    assert_eq!(report["failures"].as_u64(), Some(1), "{stopped}");
    let text = std::fs::read_to_string(journal).expect("the journal");
    assert!(
        text.lines().count() > 1,
        "the journal holds the updates up to the fault"
    );
    let last = text.lines().last().unwrap_or_default();
    assert!(last.contains(r#""event":"failed""#), "{last}");
    tandem::executive::journal::read(journal).expect("a journal that reads back whole");
}

#[test]
#[ignore = "needs franka-sim: scripts/franka-sim.sh start"]
fn a_server_killed_mid_wall_ends_the_run_with_a_named_fault() {
    if !server_up("a_server_killed_mid_wall_ends_the_run_with_a_named_fault") {
        return;
    }
    let _restart = Restart;
    let dir = out_dir("killed");
    let journal = dir.join("journal.jsonl");
    let mut child = spawn_wall(&dir);
    wait_for_execution(&mut child, &journal);
    let killed = sigkill_server();
    let (code, stdout, stderr, ended) = wait_exit(child);
    let took = ended.duration_since(killed).as_secs_f64();
    stop_server("kill");
    eprintln!("{stderr}");
    eprintln!("killed mid-motion: tandem ended {took:.3} s after the kill (the bound is 2 s)");
    check_stopped_run(code, &stdout, &stderr, &journal, "communication lost");
    // libfranka notices a dead link after its 1 s UDP timeout; the run then ends at once.
    assert!(took <= 2.0, "the run ended {took:.3} s after the kill");
}

#[test]
#[ignore = "needs franka-sim: scripts/franka-sim.sh start"]
fn a_motion_the_robot_rejects_ends_the_run_with_its_reason() {
    if !server_up("a_motion_the_robot_rejects_ends_the_run_with_its_reason") {
        return;
    }
    let _restart = Restart;
    // A robot stricter than the FR3: it takes at most 0.8 rad/s² on any joint, and aborts a
    // motion that breaks that, as a real robot aborts one that breaks its limits. The wall's
    // motions on an FR3 plan with up to 1.25 rad/s² (what survives a missed cycle), so its
    // first transit is rejected, or already the move to the start pose (a quarter of the
    // limits, up to 2.5 rad/s²). Either way the run ends with the robot's reason.
    stop_server("stop");
    start_server(&[("FRANKA_SIM_MAX_JOINT_ACCELERATION", "0.8")]);
    let dir = out_dir("rejected");
    let journal = dir.join("journal.jsonl");
    let child = spawn_wall(&dir);
    let (code, stdout, stderr, _) = wait_exit(child);
    eprintln!("{stderr}");
    if stderr.contains("the move to the start pose failed") {
        assert_eq!(code, Some(1), "{stderr}");
        assert!(
            stderr.contains("discontinuity") && !stderr.contains("panicked"),
            "{stderr}"
        );
        eprintln!("the robot rejected the move to the start pose, before the episode");
        return;
    }
    check_stopped_run(code, &stdout, &stderr, &journal, "discontinuity");
}
