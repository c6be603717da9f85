//! The real-Panda driver (cargo feature `franka`): connection failures without a robot, and
//! a small motion on one when `TANDEM_FRANKA_IP` names it (`cargo test --features franka
//! --test franka -- --ignored`).
#![cfg(feature = "franka")]

use std::net::TcpListener;
use std::time::{Duration, Instant};

use tandem::robot::driver::{
    ArmMonitor, ArmStatus, DriverError, JointStateSensor, JointTrajectory, JointTrajectoryClient,
    MotionStatus,
};
use tandem::robot::franka::{FrankaArm, FrankaOptions};
use tandem::robot::panda::{DOF, LIMITS};

/// A port on which nothing listens: bound by us, then released.
fn closed_port() -> u16 {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind an ephemeral port");
    listener.local_addr().expect("its address").port()
}

fn connection_message(result: Result<FrankaArm, DriverError>) -> String {
    match result {
        Err(DriverError::Connection(message)) => message,
        Err(other) => panic!("expected a connection error, got {other}"),
        Ok(arm) => panic!("connected to {arm:?}, where nothing listens"),
    }
}

#[test]
fn a_closed_port_is_a_connection_error_naming_the_address() {
    let address = format!("127.0.0.1:{}", closed_port());
    let started = Instant::now();
    let message = connection_message(FrankaArm::connect(&address));
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "took {:?}",
        started.elapsed()
    );
    assert!(message.contains(&address), "{message}");
    assert!(message.contains("refused"), "{message}");
    assert!(message.contains("Desk"), "says what to check: {message}");
}

#[test]
fn an_unroutable_address_fails_within_the_timeout() {
    // TEST-NET-1 (RFC 5737): never routed, so the connection times out, or fails at once
    // where there is no route at all.
    let address = "192.0.2.1";
    let options = FrankaOptions {
        connect_timeout: Duration::from_secs(3),
        ..FrankaOptions::default()
    };
    let started = Instant::now();
    let message = connection_message(FrankaArm::connect_with(address, options));
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "took {:?}",
        started.elapsed()
    );
    assert!(message.contains(address), "{message}");
}

#[test]
fn a_robot_that_never_answers_times_out() {
    // Takes the TCP connection (the kernel accepts it into the backlog) but never answers
    // FCI's handshake.
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind an ephemeral port");
    let address = listener.local_addr().expect("its address").to_string();
    let options = FrankaOptions {
        connect_timeout: Duration::from_secs(1),
        ..FrankaOptions::default()
    };
    let started = Instant::now();
    let message = connection_message(FrankaArm::connect_with(&address, options));
    let took = started.elapsed();
    // Closing the listener resets the connection, which ends the connecting thread.
    drop(listener);
    assert!(
        took >= Duration::from_millis(900) && took < Duration::from_secs(3),
        "took {took:?}"
    );
    assert!(message.contains(&address), "{message}");
    assert!(message.contains("within 1.0 s"), "{message}");
}

/// A minimum-jerk move of `delta` on joint `j` over `seconds`, sampled at 1 kHz.
fn move_joint(from: [f64; DOF], j: usize, delta: f64, seconds: f64) -> JointTrajectory {
    let dt = 0.001;
    let n = (seconds / dt).round() as usize;
    let (mut q, mut dq) = (Vec::with_capacity(n + 1), Vec::with_capacity(n + 1));
    for k in 0..=n {
        let s = k as f64 / n as f64;
        let (mut qk, mut dqk) = (from, [0.0; DOF]);
        let [blend, rate, _, _] = tandem::robot::motion::min_jerk(s);
        qk[j] += delta * blend;
        dqk[j] = delta * rate / seconds;
        q.push(qk);
        dq.push(dqk);
    }
    JointTrajectory { dt, q, dq }
}

fn follow_to_the_end(arm: &mut FrankaArm, trajectory: JointTrajectory) {
    let end = *trajectory.end().expect("a trajectory with samples");
    let timeout = Duration::from_secs_f64(trajectory.duration() + 5.0);
    arm.follow(trajectory).expect("the trajectory is accepted");
    let started = Instant::now();
    loop {
        match arm.motion() {
            MotionStatus::Done => break,
            MotionStatus::Moving { .. } => {}
            other => panic!("motion ended as {other:?}; arm status {:?}", arm.status()),
        }
        assert!(started.elapsed() < timeout, "not done after {timeout:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(300));
    let q = arm.joint_state().q;
    for j in 0..DOF {
        assert!(
            (q[j] - end[j]).abs() < 0.005,
            "joint {} settled at {:.4}, commanded {:.4}",
            j + 1,
            q[j],
            end[j]
        );
    }
}

/// On a real Panda: `TANDEM_FRANKA_IP=172.16.0.2 cargo test --features franka --test franka
/// -- --ignored`. Moves joint 7 by 0.05 rad and back, slowly. Keep the emergency stop at
/// hand. `TANDEM_FRANKA_REALTIME=ignore` runs without a realtime kernel.
#[test]
#[ignore = "needs a Franka Panda: set TANDEM_FRANKA_IP"]
fn hardware_reads_the_state_and_moves_joint_7_and_back() {
    let Ok(address) = std::env::var("TANDEM_FRANKA_IP") else {
        eprintln!("skipped: set TANDEM_FRANKA_IP to the Panda's address to run this test");
        return;
    };
    let options = FrankaOptions {
        require_realtime: std::env::var("TANDEM_FRANKA_REALTIME").as_deref() != Ok("ignore"),
        ..FrankaOptions::default()
    };
    let mut arm = match FrankaArm::connect_with(&address, options) {
        Ok(arm) => arm,
        Err(e) => panic!("{e}"),
    };
    assert_eq!(arm.status(), ArmStatus::Ready, "a fault at start?");
    assert_eq!(arm.joint_names().len(), DOF);

    let state = arm.joint_state();
    for (j, limit) in LIMITS.iter().enumerate() {
        assert!(state.q[j].is_finite() && state.dq[j].is_finite() && state.tau[j].is_finite());
        assert!(
            (limit.q_min..=limit.q_max).contains(&state.q[j]),
            "joint {} at {}",
            j + 1,
            state.q[j]
        );
        assert!(state.dq[j].abs() < 0.05, "the arm should be at rest");
    }

    // Away from joint 7's nearer limit.
    let j = 6;
    let delta = if state.q[j] + 0.05 < LIMITS[j].q_max - 0.1 {
        0.05
    } else {
        -0.05
    };
    follow_to_the_end(&mut arm, move_joint(state.q, j, delta, 2.0));
    let there = arm.joint_state().q;
    follow_to_the_end(&mut arm, move_joint(there, j, -delta, 2.0));
    let back = arm.joint_state().q;
    assert!(
        (back[j] - state.q[j]).abs() < 0.005,
        "joint 7 back at {:.4}, started at {:.4}",
        back[j],
        state.q[j]
    );
    assert_eq!(arm.status(), ArmStatus::Ready);
}
