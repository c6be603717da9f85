//! The real arm, a Franka Emika Panda or a Franka Research 3, through the franka-rs FCI
//! client (cargo feature `franka`).
//!
//! [`FrankaArm`] implements the [driver traits](crate::robot::driver) on either arm. It tells
//! them apart by the version of the Franka Control Interface the robot speaks when it connects
//! (5: the Panda, 10: the FR3; see [`ArmModel`]) and checks every trajectory against that
//! arm's limits. One background thread owns the connection. It runs a joint position motion
//! for as long as the arm is healthy, with the robot's own joint impedance controller tracking,
//! and answers every 1 kHz robot state with the next position:
//!
//! * following a trajectory, the trajectory's sample for the current time, plus a blend that
//!   takes up the small difference between the trajectory's start and the last command (see
//!   [`FRANKA_START_TOLERANCE`]) so that position, velocity and acceleration stay continuous.
//!   The trajectory's clock advances by `s` cycles a cycle, `s` the [speed
//!   scale](SpeedScaling) (1 unless speed and separation monitoring slows the arm), which
//!   ramps to each new value at a bounded rate ([`SCALE_RATE`], [`SCALE_ACCELERATION`]);
//! * after [`Stop::stop`], a jerk-limited brake (franka-rs's online trajectory generator) from
//!   the last command to rest, then a hold there;
//! * otherwise the last commanded position, held.
//!
//! Each cycle advances the trajectory by one nominal millisecond rather than by the measured
//! period: the robot checks every command against a 1 ms step, so a lost packet delays the
//! motion by a millisecond instead of doubling one step (franka-rs's `otg` documents the same
//! rule). The commanded signal is not rate-limited; [`JointTrajectoryClient::follow`] rejects a
//! trajectory that leaves the arm's position ranges or exceeds libfranka's velocity or
//! acceleration limits for that arm (on the FR3, the velocity limit near each end of a joint's
//! range too, as the robot serves it), and the robot itself aborts on anything else (jerk,
//! collisions), which comes back as a [`Fault`].
//!
//! A robot error or a lost link ends the motion: [`ArmMonitor::status`] reports the
//! [`Fault`], [`JointTrajectoryClient::motion`] returns [`MotionStatus::Failed`], and the thread
//! keeps reading the robot's state until [`Stop::recover`] runs the robot's automatic error
//! recovery and starts a new motion.
//!
//! The Franka Hand is a separate FCI session, connected by [`FrankaArm::connect`] when present.
//! Its commands block until the fingers stop, so they run on a worker thread of their own and
//! [`Gripper::gripper`] polls the result.

use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError, TryLockError};
use std::thread;
use std::time::Duration;

use franka::otg::{MultiOtg, OtgLimits};
use franka::rate_limiting::{self, fer};
use franka::realtime::{has_realtime_kernel, set_current_thread_to_highest_scheduler_priority};
use franka::{
    FciVersion, FrankaError, JointPositions, JointVelocityLimitsConfig, MoveControllerMode,
    RealtimeConfig, Robot, RobotOptions, RobotState, VersionPolicy,
};

use crate::robot::ArmModel;
use crate::robot::driver::{
    ArmMonitor, ArmStatus, DriverError, Fault, Gripper, GripperCommand, GripperState,
    GripperStatus, JointSample, JointStateSensor, JointTrajectory, JointTrajectoryClient,
    MotionStatus, SpeedScaling, Stop,
};
use crate::robot::fr3::{self, VelocityEnvelope};
use crate::robot::limits::FRANKA_START_TOLERANCE;
use crate::robot::panda::{self, DOF};

/// The shortest blend from the last command onto a new trajectory, seconds.
pub const BLEND_MIN: f64 = 0.1;

/// The acceleration budget (rad/s²) a blend may add on top of the trajectory; it sets how long
/// the blend takes. Well below every joint's limit (7.5 rad/s² on joint 2).
const BLEND_ACCELERATION: f64 = 2.0;

/// One control cycle, seconds.
const CYCLE: f64 = 0.001;

/// The share of libfranka's jerk limit the brake after [`Stop::stop`] uses. Its velocity and
/// acceleration limits are libfranka's in full, so that any command the loop can be in is
/// inside them (the generator clamps its starting state into its limits).
const BRAKE_JERK_SHARE: f64 = 0.5;

/// How long [`Stop::recover`] waits for the robot to recover and a new motion to start.
const RECOVERY_TIMEOUT: Duration = Duration::from_secs(15);

/// How long dropping a [`FrankaArm`] waits for its control thread to finish the motion.
const SHUTDOWN_TIMEOUT: Duration = Duration::from_secs(3);

/// The fastest the speed scale changes, per second: from full speed to a hold in 1 s (plus the
/// ramps of [`SCALE_ACCELERATION`]). Scaling the clock by `s(t)` adds `ṡ · q̇` to each joint's
/// acceleration, `q̇` its planned velocity: at most 1.3 rad/s² on a motion planned at the
/// skills' default half speed, and at most the joint's velocity limit in rad/s² at full speed.
pub const SCALE_RATE: f64 = 1.0;

/// The fastest `ṡ` changes, per second squared. It keeps the jerk that the change of rate adds
/// (`s̈ · q̇`, at most 26 rad/s³ on the fastest FR3 joint) far below the limits.
pub const SCALE_ACCELERATION: f64 = 5.0;

/// How [`FrankaArm::connect_with`] connects.
#[derive(Clone, Debug, PartialEq)]
pub struct FrankaOptions {
    /// How long to wait for the robot (and, separately, the hand) to answer.
    pub connect_timeout: Duration,
    /// Insist on a `PREEMPT_RT` kernel and `SCHED_FIFO` priority for the 1 kHz thread, as
    /// libfranka does by default. Without them the loop misses cycles under load and the robot
    /// eventually stops with a communication constraints violation; turn this off only to try
    /// things out.
    pub require_realtime: bool,
    /// Where the Franka Hand is.
    pub hand: HandAddress,
}

impl Default for FrankaOptions {
    fn default() -> Self {
        FrankaOptions {
            connect_timeout: Duration::from_secs(5),
            require_realtime: true,
            hand: HandAddress::RobotHost,
        }
    }
}

/// Where [`FrankaArm::connect_with`] looks for the Franka Hand.
#[derive(Clone, Debug, PartialEq)]
pub enum HandAddress {
    /// The robot's host, on the hand's own FCI port (1338). A `:port` given with the robot's
    /// address is dropped: it is the arm's port, not the hand's.
    RobotHost,
    /// This `host` or `host:port`.
    At(String),
    /// No hand: gripper commands fail with [`DriverError::Connection`].
    None,
}

/// A Franka arm (Panda or FR3), driven over FCI. See the [module documentation](self).
pub struct FrankaArm {
    address: String,
    names: Vec<String>,
    limits: RobotLimits,
    shared: Arc<Mutex<Shared>>,
    commands: Sender<Command>,
    /// Signalled by the control thread when it ends.
    ended: Receiver<()>,
    hand: Hand,
}

impl fmt::Debug for FrankaArm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FrankaArm")
            .field("address", &self.address)
            .field("model", &self.limits.model)
            .field("status", &self.status())
            .field("motion", &self.motion())
            .field("hand", &self.hand.link.as_ref().map(|_| "connected"))
            .finish()
    }
}

impl FrankaArm {
    /// Connects to the arm at `address` (`host` or `host:port`, FCI's port 1337 by default)
    /// with [`FrankaOptions::default`]: a 5 s timeout, realtime required, the hand on the
    /// robot's host.
    pub fn connect(address: &str) -> Result<FrankaArm, DriverError> {
        FrankaArm::connect_with(address, FrankaOptions::default())
    }

    /// Connects to the arm at `address`, learns which arm it is from the FCI version it speaks
    /// (trying version 10 first, then 5, as libfranka does), starts the 1 kHz loop holding the
    /// current position, and connects the hand if there is one.
    ///
    /// Returns once the loop runs or the robot refused to start a motion; in the second case
    /// [`ArmMonitor::status`] reports the fault (a pressed user stop, say) and
    /// [`Stop::recover`] retries.
    ///
    /// # Errors
    /// [`DriverError::Connection`], naming `address`, when the robot does not answer within
    /// the timeout, refuses the connection, speaks an FCI version other than 5 and 10, or
    /// this machine cannot run the loop in real time and `require_realtime` is set. A hand that
    /// cannot be reached is not an error here: see [`FrankaArm::hand_error`].
    pub fn connect_with(address: &str, options: FrankaOptions) -> Result<FrankaArm, DriverError> {
        let shared = Arc::new(Mutex::new(Shared::default()));
        let (commands, command_rx) = mpsc::channel();
        let (ready_tx, ready) = mpsc::channel();
        let (ended_tx, ended) = mpsc::channel();
        let thread_shared = Arc::clone(&shared);
        let thread_address = address.to_string();
        let require_realtime = options.require_realtime;
        thread::Builder::new()
            .name("franka-1khz".into())
            .spawn(move || {
                control_thread(
                    &thread_address,
                    require_realtime,
                    &thread_shared,
                    &command_rx,
                    ready_tx,
                );
                let _ = ended_tx.send(());
            })
            .map_err(|e| {
                DriverError::Connection(format!(
                    "cannot start the control thread for {address}: {e}"
                ))
            })?;
        let limits = match ready.recv_timeout(options.connect_timeout) {
            Ok(Ok(limits)) => limits,
            Ok(Err(e)) => return Err(e),
            // The thread goes on until its own connection attempt ends; it then finds nobody
            // waiting and drops the connection.
            Err(RecvTimeoutError::Timeout) => {
                return Err(DriverError::Connection(format!(
                    "no answer from a Franka arm at {address} within {:.1} s: check that the \
                     control box is on, that this machine reaches {address} (ping it) and that \
                     the address is right",
                    options.connect_timeout.as_secs_f64()
                )));
            }
            Err(RecvTimeoutError::Disconnected) => {
                return Err(DriverError::Connection(format!(
                    "the control thread for the arm at {address} ended while connecting"
                )));
            }
        };
        let hand = match &options.hand {
            HandAddress::None => Hand::absent("no hand was asked for (HandAddress::None)".into()),
            HandAddress::RobotHost => Hand::connect(host_of(address), options.connect_timeout),
            HandAddress::At(hand) => Hand::connect(hand, options.connect_timeout),
        };
        Ok(FrankaArm {
            address: address.to_string(),
            names: panda::joint_names().to_vec(),
            limits,
            shared,
            commands,
            ended,
            hand,
        })
    }

    /// The address this arm was connected with.
    pub fn address(&self) -> &str {
        &self.address
    }

    /// Which arm this is, by the FCI version it speaks.
    pub fn model(&self) -> ArmModel {
        self.limits.model
    }

    /// Why the last gripper command failed, or why there is no hand; `None` after a command
    /// that succeeded.
    pub fn hand_error(&self) -> Option<String> {
        match &self.hand.link {
            Err(why) => Some(why.clone()),
            Ok(_) => lock(&self.hand.state).error.clone(),
        }
    }

    fn send(&self, command: Command) -> Result<(), DriverError> {
        self.commands.send(command).map_err(|_| {
            DriverError::Connection(format!(
                "the control thread for the {} at {} has ended",
                self.limits.model, self.address
            ))
        })
    }
}

impl Drop for FrankaArm {
    /// Brakes to rest, finishes the motion and waits a little for the thread to end. With the
    /// link lost there is no motion to finish: the thread ends by itself once its last read
    /// times out, and dropping does not wait for that.
    fn drop(&mut self) {
        self.hand.run.store(false, Ordering::Relaxed);
        let lost = matches!(lock(&self.shared).fault, Some(Fault::CommunicationLost(_)));
        if self.commands.send(Command::Shutdown).is_ok() && !lost {
            let _ = self.ended.recv_timeout(SHUTDOWN_TIMEOUT);
        }
    }
}

impl JointStateSensor for FrankaArm {
    fn joint_names(&self) -> &[String] {
        &self.names
    }

    fn joint_state(&self) -> JointSample {
        lock(&self.shared).sample
    }
}

impl JointTrajectoryClient for FrankaArm {
    /// Follows `trajectory` from the next cycle on, replacing any motion under way.
    ///
    /// # Errors
    /// [`DriverError::BadTrajectory`] if it fails [`JointTrajectory::check`], if its first
    /// sample is more than [`FRANKA_START_TOLERANCE`] from the measured position, or if it
    /// leaves the arm's joint position limits or exceeds libfranka's velocity or acceleration
    /// limits for the arm (on the FR3, the velocity envelope near the ends of the ranges too);
    /// [`DriverError::Faulted`] while a fault stands.
    fn follow(&mut self, trajectory: JointTrajectory) -> Result<(), DriverError> {
        trajectory.check()?;
        check_limits(&trajectory, &self.limits)?;
        let mut shared = lock(&self.shared);
        if let Some(fault) = &shared.fault {
            return Err(DriverError::Faulted(fault.clone()));
        }
        check_start(&trajectory, &shared.sample.q)?;
        shared.motion_id += 1;
        shared.motion = MotionStatus::Moving {
            elapsed: 0.0,
            duration: trajectory.duration(),
        };
        shared.braking = false;
        let id = shared.motion_id;
        // Sent under the lock, so that the thread sees motions in the order of their ids.
        self.send(Command::Follow { id, trajectory })
    }

    fn motion(&self) -> MotionStatus {
        lock(&self.shared).motion.clone()
    }
}

impl Stop for FrankaArm {
    /// Abandons the trajectory under way and brakes to rest along a jerk-limited profile
    /// (about 0.3 s from full speed on joint 2), then holds there. The hand is left
    /// alone: it keeps holding what it holds.
    fn stop(&mut self) {
        let mut shared = lock(&self.shared);
        if matches!(shared.motion, MotionStatus::Moving { .. }) && shared.fault.is_none() {
            shared.motion_id += 1;
            shared.motion = MotionStatus::Stopped;
            shared.braking = true;
            let id = shared.motion_id;
            // Without a thread there is no motion to stop.
            let _ = self.send(Command::Stop { id });
        }
    }

    /// Runs the robot's automatic error recovery and starts a new motion holding the
    /// position; a no-op without a fault. Blocks until the robot has answered (a few seconds
    /// at most).
    ///
    /// # Errors
    /// [`DriverError::Faulted`] if the robot refused to recover (an emergency stop still
    /// pressed, a fault that needs manual recovery in Desk) or to start a motion;
    /// [`DriverError::Connection`] if the control thread has ended or did not answer.
    fn recover(&mut self) -> Result<(), DriverError> {
        if lock(&self.shared).fault.is_none() {
            return Ok(());
        }
        let (reply, answer) = mpsc::channel();
        self.send(Command::Recover { reply })?;
        match answer.recv_timeout(RECOVERY_TIMEOUT) {
            Ok(result) => result,
            Err(_) => Err(DriverError::Connection(format!(
                "the {} at {} did not finish recovering within {} s",
                self.limits.model,
                self.address,
                RECOVERY_TIMEOUT.as_secs()
            ))),
        }
    }
}

impl SpeedScaling for FrankaArm {
    /// Plays the current and later trajectories at `scale` (clamped into [0, 1]) of their
    /// planned speed from now on. The control thread ramps the scale there at most
    /// [`SCALE_RATE`] per second, so the arm reaches a hold (`scale` 0) about a second after
    /// the call from full speed, on its planned path. A stop, a fault or a recovery leaves the
    /// scale as it is.
    fn set_speed_scale(&mut self, scale: f64) {
        // A scale that is not a number cannot be played; holding is the safe reading of it.
        let scale = if scale.is_nan() {
            0.0
        } else {
            scale.clamp(0.0, 1.0)
        };
        let mut shared = lock(&self.shared);
        if shared.scale != scale {
            shared.scale = scale;
            let _ = self.send(Command::Scale(scale));
        }
    }

    /// The scale last asked for (the arm may still be ramping towards it).
    fn speed_scale(&self) -> f64 {
        lock(&self.shared).scale
    }
}

/// The twin mirrors the real arm; its state arrives on the control thread.
impl crate::robot::driver::ExternalArm for FrankaArm {
    fn wire_model(&self) -> Option<ArmModel> {
        Some(self.limits.model)
    }
}

impl ArmMonitor for FrankaArm {
    fn status(&self) -> ArmStatus {
        let shared = lock(&self.shared);
        if let Some(fault) = &shared.fault {
            return ArmStatus::Faulted(fault.clone());
        }
        match shared.motion {
            MotionStatus::Moving { .. } => ArmStatus::Moving,
            MotionStatus::Stopped if shared.braking => ArmStatus::Moving,
            MotionStatus::Stopped => ArmStatus::Stopped,
            _ => ArmStatus::Ready,
        }
    }
}

impl Gripper for FrankaArm {
    /// Moves the fingers to `width` apart through franka-rs's `Gripper::move_gripper`.
    ///
    /// # Errors
    /// [`DriverError::BadGripperCommand`] for a width outside 0 to 8 cm, a speed outside
    /// (0, 0.2] m/s, or while the last command still runs (the hand executes one at a time);
    /// [`DriverError::Connection`] without a hand.
    fn move_gripper(&mut self, width: f64, speed: f64) -> Result<(), DriverError> {
        self.hand
            .command(GripperCommand::Move { width, speed }.validate()?)
    }

    /// Grasps through franka-rs's `Gripper::grasp`, with `tolerance` as both its inner and
    /// outer epsilon.
    ///
    /// # Errors
    /// As [`Gripper::move_gripper`], and for a tolerance that is negative or not finite or a
    /// force outside (0, 70] N.
    fn grasp(
        &mut self,
        width: f64,
        tolerance: f64,
        speed: f64,
        force: f64,
    ) -> Result<(), DriverError> {
        let command = GripperCommand::Grasp {
            width,
            tolerance,
            speed,
            force,
        };
        self.hand.command(command.validate()?)
    }

    /// The measured width and the state of the last command. Without a hand: width 0, idle.
    fn gripper(&self) -> GripperState {
        let state = lock(&self.hand.state);
        GripperState {
            width: state.width,
            status: state.status.clone(),
        }
    }
}

// -- What the thread and the callers share ------------------------------------------------------

#[derive(Debug)]
struct Shared {
    sample: JointSample,
    /// Incremented by every `follow` and `stop`; the thread reports only on the current one.
    motion_id: u64,
    motion: MotionStatus,
    fault: Option<Fault>,
    /// A stop is still braking.
    braking: bool,
    /// The speed scale last asked for.
    scale: f64,
}

impl Default for Shared {
    fn default() -> Self {
        Shared {
            sample: JointSample::default(),
            motion_id: 0,
            motion: MotionStatus::Idle,
            fault: None,
            braking: false,
            scale: 1.0,
        }
    }
}

enum Command {
    Follow {
        id: u64,
        trajectory: JointTrajectory,
    },
    Stop {
        id: u64,
    },
    Scale(f64),
    Recover {
        reply: Sender<Result<(), DriverError>>,
    },
    Shutdown,
}

/// A poisoned lock only means a panic elsewhere; the data (plain state) is still usable.
fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(PoisonError::into_inner)
}

fn publish(shared: &Mutex<Shared>, state: &RobotState) {
    let sample = JointSample {
        q: state.q,
        dq: state.dq,
        tau: state.tau_J,
    };
    // The 1 kHz thread never waits on a caller: a busy lock skips one sample.
    match shared.try_lock() {
        Ok(mut s) => s.sample = sample,
        Err(TryLockError::Poisoned(p)) => p.into_inner().sample = sample,
        Err(TryLockError::WouldBlock) => {}
    }
}

fn report(shared: &Mutex<Shared>, event: Event) {
    match event {
        Event::Progress {
            id,
            elapsed,
            duration,
        } => {
            if let Ok(mut s) = shared.try_lock()
                && s.motion_id == id
                && s.fault.is_none()
            {
                s.motion = MotionStatus::Moving { elapsed, duration };
            }
        }
        Event::Done { id } => {
            let mut s = lock(shared);
            if s.motion_id == id && s.fault.is_none() {
                s.motion = MotionStatus::Done;
            }
        }
        Event::Braked { id } => {
            let mut s = lock(shared);
            if s.motion_id == id {
                s.braking = false;
            }
        }
    }
}

fn set_fault(shared: &Mutex<Shared>, fault: Fault) {
    let mut s = lock(shared);
    s.motion = MotionStatus::Failed(fault.clone());
    s.fault = Some(fault);
    s.braking = false;
}

fn fault_of(error: FrankaError) -> Fault {
    match error {
        FrankaError::Network(why) => Fault::CommunicationLost(why),
        FrankaError::Control(exception) => Fault::Robot(exception.message),
        other => Fault::Robot(other.to_string()),
    }
}

/// `host` of `host:port`; IPv6 addresses in brackets keep their brackets off.
fn host_of(address: &str) -> &str {
    if let Some(rest) = address.strip_prefix('[') {
        return rest.split(']').next().unwrap_or(rest);
    }
    match address.rsplit_once(':') {
        Some((host, port)) if !host.contains(':') && port.parse::<u16>().is_ok() => host,
        _ => address,
    }
}

fn connection_error(address: &str, error: &FrankaError) -> DriverError {
    let hint = match error {
        FrankaError::IncompatibleVersion { server_version, .. } => format!(
            "the robot there speaks FCI version {server_version}; FrankaArm drives the Panda \
             (FCI version 5) and the FR3 (FCI version 10): check the address, or update the \
             robot's system image to one that speaks either"
        ),
        FrankaError::Realtime(_) => "run on a PREEMPT_RT kernel with realtime privileges, or set \
                                     FrankaOptions::require_realtime to false"
            .to_string(),
        _ => format!(
            "check that the control box is on and reachable from here (ping {}), that FCI is \
             activated in Desk, and that no other program is connected to the robot",
            host_of(address)
        ),
    };
    DriverError::Connection(format!(
        "cannot use the Franka arm at {address}: {error} ({hint})"
    ))
}

// -- The 1 kHz thread ---------------------------------------------------------------------------

fn control_thread(
    address: &str,
    require_realtime: bool,
    shared: &Mutex<Shared>,
    commands: &Receiver<Command>,
    ready: Sender<Result<RobotLimits, DriverError>>,
) {
    // franka-rs checks the realtime requirements before it connects; asking it to ignore them
    // and checking them ourselves afterwards makes a wrong address the first thing reported.
    // (Its constructor still raises this thread's priority when it can.) `Auto` tries FCI
    // version 10 (the FR3) and then 5 (the Panda), so the version tells the arm.
    let options = RobotOptions::new(RealtimeConfig::Ignore).with_version(VersionPolicy::Auto);
    let robot = match Robot::with_options(address, options) {
        Ok(robot) => robot,
        Err(e) => {
            let _ = ready.send(Err(connection_error(address, &e)));
            return;
        }
    };
    let limits = match RobotLimits::of(&robot) {
        Ok(limits) => limits,
        Err(e) => {
            let _ = ready.send(Err(connection_error(address, &e)));
            return;
        }
    };
    if require_realtime {
        let problem = if has_realtime_kernel() {
            set_current_thread_to_highest_scheduler_priority().err()
        } else {
            Some("this machine's kernel is not a PREEMPT_RT kernel".to_string())
        };
        if let Some(why) = problem {
            let _ = ready.send(Err(connection_error(address, &FrankaError::Realtime(why))));
            return;
        }
    }
    match robot.read_once() {
        Ok(state) => publish(shared, &state),
        Err(e) => {
            let _ = ready.send(Err(connection_error(address, &e)));
            return;
        }
    }
    let mut ready = Some(ready);
    let mut reply = None;
    // The speed scale outlives a motion: a recovery resumes at the scale last asked for.
    let mut scale = 1.0;
    loop {
        let session = Session {
            robot: &robot,
            limits: &limits,
            shared,
            commands,
        };
        match session.run_motion(&mut ready, reply.take(), &mut scale) {
            SessionEnd::Shutdown => return,
            SessionEnd::Fault(fault) => set_fault(shared, fault),
        }
        // `connect` returns once the first motion runs or has failed to start.
        if let Some(ready) = ready.take()
            && ready.send(Ok(limits)).is_err()
        {
            return;
        }
        match session.wait_for_recovery(&mut scale) {
            Some(next) => reply = Some(next),
            None => return,
        }
    }
}

enum SessionEnd {
    Shutdown,
    Fault(Fault),
}

/// What the 1 kHz thread works with between motions.
struct Session<'a> {
    robot: &'a Robot,
    limits: &'a RobotLimits,
    shared: &'a Mutex<Shared>,
    commands: &'a Receiver<Command>,
}

impl Session<'_> {
    /// One joint position motion, from its start to a fault or a shutdown. `ready` and `reply`
    /// are answered once it runs (or failed to start).
    fn run_motion(
        &self,
        ready: &mut Option<Sender<Result<RobotLimits, DriverError>>>,
        reply: Option<Sender<Result<(), DriverError>>>,
        scale: &mut f64,
    ) -> SessionEnd {
        let Session {
            robot,
            limits,
            shared,
            commands,
        } = *self;
        // The fault is published here, before the motion's handle is dropped: dropping it ends
        // the motion over TCP, which on a dead link waits for its own timeout.
        let fail = |reply: Option<Sender<Result<(), DriverError>>>, fault: Fault| {
            set_fault(shared, fault.clone());
            if let Some(reply) = reply {
                let _ = reply.send(Err(DriverError::Faulted(fault.clone())));
            }
            SessionEnd::Fault(fault)
        };
        let mut control =
            match robot.start_joint_position_control(MoveControllerMode::JointImpedance) {
                Ok(control) => control,
                Err(e) => return fail(reply, fault_of(e)),
            };
        let first = match control.read_once() {
            Ok((state, _period)) => state,
            Err(e) => return fail(reply, fault_of(e)),
        };
        publish(shared, &first);
        // Hold the position the motion started from.
        let mut generator = Generator::new(first.q_d, limits);
        generator.set_scale(*scale);
        if let Err(e) = control.write_once(&JointPositions::new(generator.q), None) {
            return fail(reply, fault_of(e));
        }
        if let Some(reply) = reply {
            {
                let mut s = lock(shared);
                s.fault = None;
                s.motion = MotionStatus::Idle;
                s.braking = false;
            }
            let _ = reply.send(Ok(()));
        }
        if let Some(ready) = ready.take()
            && ready.send(Ok(*limits)).is_err()
        {
            // `connect` gave up waiting: end the motion just started.
            generator.shut_down();
        }
        loop {
            let (state, period) = match control.read_once() {
                Ok(read) => read,
                Err(e) => return fail(None, fault_of(e)),
            };
            publish(shared, &state);
            loop {
                match commands.try_recv() {
                    Ok(Command::Follow { id, trajectory }) => generator.follow(id, trajectory),
                    Ok(Command::Stop { id }) => generator.brake(Some(id)),
                    Ok(Command::Scale(s)) => {
                        *scale = s;
                        generator.set_scale(s);
                    }
                    Ok(Command::Recover { reply }) => {
                        let _ = reply.send(Ok(()));
                    }
                    Ok(Command::Shutdown) | Err(TryRecvError::Disconnected) => {
                        generator.shut_down()
                    }
                    Err(TryRecvError::Empty) => break,
                }
            }
            let (q, event) = generator.step_by(cycles(period.into()));
            if let Some(event) = event {
                report(shared, event);
            }
            let mut command = JointPositions::new(q);
            command.motion_finished = generator.finished();
            if let Err(e) = control.write_once(&command, None) {
                return fail(None, fault_of(e));
            }
            if command.motion_finished {
                return SessionEnd::Shutdown;
            }
        }
    }

    /// Reads the robot's state while faulted, until a recovery succeeds (returning the caller to
    /// answer once the new motion runs) or the arm is dropped (`None`).
    fn wait_for_recovery(&self, scale: &mut f64) -> Option<Sender<Result<(), DriverError>>> {
        let Session {
            robot,
            shared,
            commands,
            ..
        } = *self;
        loop {
            match robot.read_once() {
                Ok(state) => publish(shared, &state),
                // The state stream times out after a second; the fault already stands.
                Err(_) => thread::sleep(Duration::from_millis(10)),
            }
            loop {
                match commands.try_recv() {
                    Ok(Command::Recover { reply }) => match robot.automatic_error_recovery() {
                        Ok(()) => return Some(reply),
                        Err(e) => {
                            let fault = fault_of(e);
                            set_fault(shared, fault.clone());
                            let _ = reply.send(Err(DriverError::Faulted(fault)));
                        }
                    },
                    // `follow` and `stop` refuse while faulted; one sent just before the fault is
                    // moot.
                    Ok(Command::Follow { .. } | Command::Stop { .. }) => {}
                    Ok(Command::Scale(s)) => *scale = s,
                    Ok(Command::Shutdown) | Err(TryRecvError::Disconnected) => return None,
                    Err(TryRecvError::Empty) => break,
                }
            }
        }
    }
}

// -- The command generator (no I/O) -------------------------------------------------------------

#[derive(Debug, PartialEq)]
enum Event {
    Progress {
        id: u64,
        elapsed: f64,
        duration: f64,
    },
    Done {
        id: u64,
    },
    Braked {
        id: u64,
    },
}

/// Turns trajectories and stops into one position command per cycle, and keeps the command's
/// velocity and acceleration (finite differences over the nominal cycle) for blends and brakes.
#[derive(Debug)]
struct Generator {
    q: [f64; DOF],
    dq: [f64; DOF],
    ddq: [f64; DOF],
    mode: Mode,
    shutting_down: bool,
    limits: RobotLimits,
    /// The speed scale now, the one it ramps to, and its rate of change (1/s).
    scale: f64,
    scale_target: f64,
    scale_rate: f64,
}

#[derive(Debug)]
enum Mode {
    Hold,
    Follow {
        id: u64,
        trajectory: JointTrajectory,
        /// How far along the trajectory the command is, in the trajectory's own time (s).
        t: f64,
        blend: Blend,
    },
    Brake {
        id: Option<u64>,
        otg: MultiOtg<DOF>,
        /// A trajectory to follow from the rest the brake reaches.
        pending: Option<(u64, JointTrajectory)>,
    },
}

impl Generator {
    fn new(q: [f64; DOF], limits: &RobotLimits) -> Self {
        Generator {
            q,
            dq: [0.0; DOF],
            ddq: [0.0; DOF],
            mode: Mode::Hold,
            shutting_down: false,
            limits: *limits,
            scale: 1.0,
            scale_target: 1.0,
            scale_rate: 0.0,
        }
    }

    /// Ramps the speed scale to `scale` ∈ [0, 1] from the next cycle on.
    fn set_scale(&mut self, scale: f64) {
        self.scale_target = scale.clamp(0.0, 1.0);
    }

    /// `dt` seconds of the scale's ramp: its rate moves towards the rate that still arrives on
    /// the target without overshoot, by at most [`SCALE_ACCELERATION`] · dt, and stays
    /// within ±[`SCALE_RATE`].
    fn advance_scale(&mut self, dt: f64) {
        let gap = self.scale_target - self.scale;
        let step = SCALE_ACCELERATION * dt;
        if gap.abs() <= step * dt && self.scale_rate.abs() <= step {
            self.scale = self.scale_target;
            self.scale_rate = 0.0;
            return;
        }
        let wanted = (2.0 * SCALE_ACCELERATION * gap.abs())
            .sqrt()
            .min(SCALE_RATE)
            * gap.signum();
        self.scale_rate += (wanted - self.scale_rate).clamp(-step, step);
        self.scale = (self.scale + self.scale_rate * dt).clamp(0.0, 1.0);
    }

    fn follow(&mut self, id: u64, trajectory: JointTrajectory) {
        if self.shutting_down {
            return;
        }
        // A brake runs in real time, and the blend on the trajectory's clock, which runs
        // slower: below full speed a new trajectory starts from the brake's rest instead.
        if self.scale < 1.0
            && let Mode::Brake { pending, .. } = &mut self.mode
        {
            *pending = Some((id, trajectory));
            return;
        }
        let (dq, ddq) = self.clock_rates();
        let blend = Blend::onto(&trajectory, self.q, dq, ddq);
        self.mode = Mode::Follow {
            id,
            trajectory,
            t: 0.0,
            blend,
        };
    }

    /// The command's velocity and acceleration on the trajectory's clock, which the blend onto
    /// a new trajectory takes up. At full speed that clock is real time and they are the
    /// command's finite differences; below it, those of the motion under way sampled a cycle of
    /// its own time apart (the finite differences in real time would carry the scale's changes,
    /// which the new motion does not continue).
    fn clock_rates(&self) -> ([f64; DOF], [f64; DOF]) {
        match &self.mode {
            Mode::Follow {
                trajectory,
                t,
                blend,
                ..
            } if self.scale < 1.0 => {
                let at = |t: f64| {
                    let t = t.max(0.0);
                    let mut q = sample(trajectory, t);
                    let offset = blend.at(t);
                    for j in 0..DOF {
                        q[j] += offset[j];
                    }
                    q
                };
                let (q0, q1, q2) = (at(*t), at(*t - CYCLE), at(*t - 2.0 * CYCLE));
                let dq = std::array::from_fn(|j| (q0[j] - q1[j]) / CYCLE);
                let ddq = std::array::from_fn(|j| (q0[j] - 2.0 * q1[j] + q2[j]) / (CYCLE * CYCLE));
                (dq, ddq)
            }
            _ => (self.dq, self.ddq),
        }
    }

    fn brake(&mut self, id: Option<u64>) {
        if let Mode::Hold = self.mode {
            return;
        }
        let limits: [OtgLimits; DOF] = std::array::from_fn(|j| OtgLimits {
            max_velocity: self.limits.velocity[j],
            max_acceleration: self.limits.acceleration[j],
            max_jerk: self.limits.jerk[j] * BRAKE_JERK_SHARE,
        });
        // Where a constant braking acceleration would stop; the generator plans a smooth path
        // to rest there (and back, if it overshoots).
        let target: [f64; DOF] = std::array::from_fn(|j| {
            self.q[j] + self.dq[j] * self.dq[j].abs() / (2.0 * limits[j].max_acceleration)
        });
        let otg = MultiOtg::with_limits(self.q, limits, false).and_then(|mut otg| {
            otg.set_state(self.q, self.dq, self.ddq)?;
            otg.set_target(target)?;
            Ok(otg)
        });
        match otg {
            Ok(otg) => {
                self.mode = Mode::Brake {
                    id,
                    otg,
                    pending: None,
                }
            }
            // Only non-finite numbers are refused, and the command is always finite (it was
            // written to the robot, which checks that); hold as the last resort.
            Err(_) => self.mode = Mode::Hold,
        }
    }

    fn shut_down(&mut self) {
        self.shutting_down = true;
        if let Mode::Follow { .. } = self.mode {
            self.brake(None);
        }
    }

    /// The motion can end: shutting down and at rest.
    fn finished(&self) -> bool {
        self.shutting_down && matches!(self.mode, Mode::Hold)
    }

    /// The next command, one cycle on.
    #[cfg(test)]
    fn step(&mut self) -> ([f64; DOF], Option<Event>) {
        self.step_by(CYCLE)
    }

    /// The next command, `dt` seconds of the robot's time on (a whole number of cycles). A
    /// state the robot sent but the client never read (a late cycle on a loaded machine)
    /// makes `dt` two cycles or more: the robot differentiates the commands over the time
    /// that passed, so the trajectory must advance by that time too, or its velocity dips and
    /// the robot sees a discontinuity.
    fn step_by(&mut self, dt: f64) -> ([f64; DOF], Option<Event>) {
        let mut event = None;
        let mut next = None;
        self.advance_scale(dt);
        let scale = self.scale;
        let q = match &mut self.mode {
            Mode::Hold => self.q,
            Mode::Follow {
                id,
                trajectory,
                t: clock,
                blend,
            } => {
                *clock += scale * dt;
                let t = *clock;
                let end = trajectory.duration().max(blend.duration);
                if t >= end - CYCLE / 2.0 {
                    // The blend is over by now, so this is the trajectory's end exactly.
                    let q = trajectory.end().copied().unwrap_or(self.q);
                    event = Some(Event::Done { id: *id });
                    self.mode = Mode::Hold;
                    q
                } else {
                    let mut q = sample(trajectory, t);
                    let offset = blend.at(t);
                    for j in 0..DOF {
                        q[j] += offset[j];
                    }
                    event = Some(Event::Progress {
                        id: *id,
                        elapsed: t,
                        duration: end,
                    });
                    q
                }
            }
            Mode::Brake { id, otg, pending } => {
                let q = otg.step(dt);
                let at_rest = otg
                    .axes()
                    .iter()
                    .all(|axis| axis.position() == axis.target() && axis.velocity() == 0.0);
                if at_rest {
                    event = id.map(|id| Event::Braked { id });
                    next = pending.take();
                    self.mode = Mode::Hold;
                }
                q
            }
        };
        for j in 0..DOF {
            let dq = (q[j] - self.q[j]) / dt;
            self.ddq[j] = (dq - self.dq[j]) / dt;
            self.dq[j] = dq;
        }
        self.q = q;
        if let Some((id, trajectory)) = next {
            self.follow(id, trajectory);
        }
        (q, event)
    }
}

/// The robot's time since the last state read, in seconds: a whole number of cycles, at least
/// one (the first read of a motion reports zero) and at most [`MAX_LATE_CYCLES`] (the robot
/// stops a motion long before that many states go unanswered).
fn cycles(period: Duration) -> f64 {
    let n = (period.as_secs_f64() / CYCLE).round();
    n.clamp(1.0, MAX_LATE_CYCLES) * CYCLE
}

/// The most cycles one step of the generator covers.
const MAX_LATE_CYCLES: f64 = 20.0;

/// The trajectory's position at `t`.
fn sample(trajectory: &JointTrajectory, t: f64) -> [f64; DOF] {
    // `follow` has checked the trajectory, so it has a sample; the fallback is never taken.
    trajectory.sample(t).map_or([0.0; DOF], |(q, _)| q)
}

/// The velocity of a trajectory's position samples between samples `k` and `k + 1`.
fn segment_velocity(trajectory: &JointTrajectory, k: usize, j: usize) -> f64 {
    match (trajectory.q.get(k), trajectory.q.get(k + 1)) {
        (Some(a), Some(b)) => (b[j] - a[j]) / trajectory.dt,
        _ => 0.0,
    }
}

/// A quintic per joint that starts at the difference between the last command and the new
/// trajectory (position, velocity, acceleration) and ends at zero, all three, after
/// `duration`. Added to the trajectory it makes the switch continuous up to the acceleration.
#[derive(Debug)]
struct Blend {
    duration: f64,
    coefficients: [[f64; 6]; DOF],
}

impl Blend {
    fn onto(trajectory: &JointTrajectory, q: [f64; DOF], dq: [f64; DOF], ddq: [f64; DOF]) -> Blend {
        let mut e = [[0.0; 3]; DOF];
        let mut duration = BLEND_MIN;
        for j in 0..DOF {
            // The robot sees the positions only, so the trajectory's velocity and acceleration
            // at its start are those of its position samples.
            let v0 = segment_velocity(trajectory, 0, j);
            let a0 = (segment_velocity(trajectory, 1, j) - v0) / trajectory.dt;
            let a0 = if trajectory.q.len() > 2 { a0 } else { 0.0 };
            let start = trajectory.q.first().map_or(q[j], |s| s[j]);
            e[j] = [q[j] - start, dq[j] - v0, ddq[j] - a0];
            let [p, v, _] = e[j].map(f64::abs);
            // Long enough that the position and velocity terms add at most about
            // BLEND_ACCELERATION; the acceleration term starts at `a` and decays, and its jerk
            // (9 a / T) stays far below the limits at T >= BLEND_MIN.
            duration = duration
                .max((6.0 * p / BLEND_ACCELERATION).sqrt())
                .max(4.0 * v / BLEND_ACCELERATION);
        }
        // Whole cycles, so that the blend ends exactly on a command.
        let duration = (duration / CYCLE).ceil() * CYCLE;
        let t = duration;
        let coefficients = e.map(|[p, v, a]| {
            [
                p,
                v,
                a / 2.0,
                (-20.0 * p - 12.0 * v * t - 3.0 * a * t * t) / (2.0 * t.powi(3)),
                (30.0 * p + 16.0 * v * t + 3.0 * a * t * t) / (2.0 * t.powi(4)),
                (-12.0 * p - 6.0 * v * t - a * t * t) / (2.0 * t.powi(5)),
            ]
        });
        Blend {
            duration,
            coefficients,
        }
    }

    fn at(&self, t: f64) -> [f64; DOF] {
        if t >= self.duration {
            return [0.0; DOF];
        }
        self.coefficients
            .map(|c| c.iter().rev().fold(0.0, |acc, &k| acc * t + k))
    }
}

// -- Checks on the caller's side ----------------------------------------------------------------

fn check_start(trajectory: &JointTrajectory, measured: &[f64; DOF]) -> Result<(), DriverError> {
    let Some(start) = trajectory.start() else {
        return Err(DriverError::BadTrajectory("no samples".into()));
    };
    for j in 0..DOF {
        let off = (start[j] - measured[j]).abs();
        if off > FRANKA_START_TOLERANCE {
            return Err(DriverError::BadTrajectory(format!(
                "it starts {off:.4} rad from the measured position of joint {} (at most \
                 {FRANKA_START_TOLERANCE} rad)",
                j + 1
            )));
        }
    }
    Ok(())
}

/// The limits of the connected arm, as `follow` checks trajectories against them and the brake
/// plans within them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct RobotLimits {
    model: ArmModel,
    /// libfranka's velocity, acceleration and jerk limits for the arm: the published figures
    /// less its margins (on the Panda, for three lost packets; on both, 0.001).
    velocity: [f64; DOF],
    acceleration: [f64; DOF],
    jerk: [f64; DOF],
    /// The FR3's velocity limits near the ends of its ranges; `None` on the Panda.
    envelope: Option<[VelocityEnvelope; DOF]>,
}

impl RobotLimits {
    fn of_model(model: ArmModel, envelope: Option<[VelocityEnvelope; DOF]>) -> RobotLimits {
        match model {
            ArmModel::Panda => RobotLimits {
                model,
                velocity: fer::MAX_JOINT_VELOCITY,
                acceleration: fer::MAX_JOINT_ACCELERATION,
                jerk: fer::MAX_JOINT_JERK,
                envelope: None,
            },
            ArmModel::Fr3 => RobotLimits {
                model,
                velocity: fr3::LIMITS.map(|l| l.qd - rate_limiting::LIMIT_EPS),
                acceleration: rate_limiting::MAX_JOINT_ACCELERATION,
                jerk: rate_limiting::MAX_JOINT_JERK,
                envelope: Some(envelope.unwrap_or(fr3::VELOCITY_ENVELOPE)),
            },
        }
    }

    /// The connected robot's: the model by the FCI version it speaks and, on an FR3, the
    /// velocity envelope from the URDF it serves.
    fn of(robot: &Robot) -> Result<RobotLimits, FrankaError> {
        match robot.fci_version() {
            FciVersion::V5 => Ok(RobotLimits::of_model(ArmModel::Panda, None)),
            FciVersion::V10 => {
                let config = JointVelocityLimitsConfig::from_urdf(&robot.robot_model()?)?;
                let envelope = config.joint_params().map(|p| VelocityEnvelope {
                    max_velocity: p.max_velocity,
                    offset: p.velocity_offset,
                    deceleration: p.deceleration_limit,
                    lower: p.lower_position_limit,
                    upper: p.upper_position_limit,
                });
                Ok(RobotLimits::of_model(ArmModel::Fr3, Some(envelope)))
            }
        }
    }

    /// The (lower, upper) velocity bound of joint `j` at `q` (rad/s).
    fn velocity_bounds(&self, j: usize, q: f64) -> (f64, f64) {
        let flat = self.velocity[j];
        match &self.envelope {
            None => (-flat, flat),
            Some(envelope) => {
                let (lower, upper) = envelope[j].bounds(q);
                let eps = rate_limiting::LIMIT_EPS;
                ((lower + eps).max(-flat), (upper - eps).min(flat))
            }
        }
    }
}

/// Positions within the arm's joint limits, and the velocity and acceleration of the position
/// samples, as the robot will see them at 1 kHz, within libfranka's limits for the arm (which
/// keep a margin below the datasheet's) and, on the FR3, within its velocity envelope at both
/// ends of every segment (the envelope is monotonic, so the ends bound the segment). The end is
/// checked as followed by a hold.
fn check_limits(trajectory: &JointTrajectory, limits: &RobotLimits) -> Result<(), DriverError> {
    // A sample period longer than the cycle puts a whole change of velocity into one cycle.
    let dt_acc = trajectory.dt.min(CYCLE);
    let n = trajectory.q.len();
    let ranges = limits.model.limits();
    for (k, q) in trajectory.q.iter().enumerate() {
        for j in 0..DOF {
            let range = &ranges[j];
            if !(range.q_min..=range.q_max).contains(&q[j]) {
                return Err(DriverError::BadTrajectory(format!(
                    "sample {k}: joint {} at {:.4} rad is outside the {}'s [{}, {}]",
                    j + 1,
                    q[j],
                    limits.model,
                    range.q_min,
                    range.q_max
                )));
            }
            // Towards the next sample; after the last one the arm holds (velocity 0).
            let v = segment_velocity(trajectory, k, j);
            let next = trajectory.q.get(k + 1).map_or(q[j], |s| s[j]);
            let (low_here, high_here) = limits.velocity_bounds(j, q[j]);
            let (low_next, high_next) = limits.velocity_bounds(j, next);
            let (low, high) = (low_here.max(low_next), high_here.min(high_next));
            if v < low || v > high {
                let bound = if v > high { high } else { low };
                return Err(DriverError::BadTrajectory(format!(
                    "sample {k}: joint {} moves at {v:.3} rad/s at {:.4} rad, past the {}'s \
                     {bound:.3}",
                    j + 1,
                    q[j],
                    limits.model
                )));
            }
            // Not at the start, which the blend makes continuous.
            if k == 0 {
                continue;
            }
            let a = (v - segment_velocity(trajectory, k - 1, j)) / dt_acc;
            let a_max = limits.acceleration[j];
            if a.abs() > a_max {
                let at = if k + 1 == n {
                    "at its end (a trajectory must end at rest)".to_string()
                } else {
                    format!("at sample {k}")
                };
                return Err(DriverError::BadTrajectory(format!(
                    "joint {} accelerates at {a:.2} rad/s² {at}, over the {}'s {a_max:.2}",
                    j + 1,
                    limits.model
                )));
            }
        }
    }
    Ok(())
}

// -- The Franka Hand ----------------------------------------------------------------------------

#[derive(Debug)]
struct HandState {
    width: f64,
    status: GripperStatus,
    error: Option<String>,
}

struct Hand {
    /// The command channel to the worker, or why there is no hand.
    link: Result<Sender<GripperCommand>, String>,
    state: Arc<Mutex<HandState>>,
    /// Cleared to end the state reader.
    run: Arc<AtomicBool>,
}

impl Hand {
    fn absent(why: String) -> Hand {
        Hand {
            link: Err(why),
            state: Arc::new(Mutex::new(HandState {
                width: 0.0,
                status: GripperStatus::Idle,
                error: None,
            })),
            run: Arc::new(AtomicBool::new(false)),
        }
    }

    /// Connects on a thread of its own, so that `timeout` holds whatever the network does.
    fn connect(address: &str, timeout: Duration) -> Hand {
        let (tx, rx) = mpsc::channel();
        let owned = address.to_string();
        let spawned = thread::Builder::new()
            .name("franka-hand-connect".into())
            .spawn(move || {
                let _ = tx.send(franka::Gripper::new(&owned));
            });
        if let Err(e) = spawned {
            return Hand::absent(format!("cannot start a thread for the hand: {e}"));
        }
        let gripper = match rx.recv_timeout(timeout) {
            Ok(Ok(gripper)) => Arc::new(gripper),
            Ok(Err(e)) => {
                return Hand::absent(format!(
                    "no Franka Hand at {address}: {e} (is a hand mounted and its FCI port 1338 \
                     reachable?)"
                ));
            }
            Err(_) => {
                return Hand::absent(format!(
                    "no answer from a Franka Hand at {address} within {:.1} s",
                    timeout.as_secs_f64()
                ));
            }
        };
        let hand = Hand::absent(String::new());
        if let Ok(state) = gripper.read_once() {
            lock(&hand.state).width = state.width;
        }
        hand.run.store(true, Ordering::Relaxed);
        let (commands, command_rx) = mpsc::channel();
        let worker = {
            let (gripper, state) = (Arc::clone(&gripper), Arc::clone(&hand.state));
            thread::Builder::new()
                .name("franka-hand".into())
                .spawn(move || hand_worker(&gripper, &state, &command_rx))
        };
        let reader = {
            let (gripper, state, run) = (gripper, Arc::clone(&hand.state), Arc::clone(&hand.run));
            thread::Builder::new()
                .name("franka-hand-state".into())
                .spawn(move || hand_reader(&gripper, &state, &run))
        };
        match (worker, reader) {
            (Ok(_), Ok(_)) => Hand {
                link: Ok(commands),
                ..hand
            },
            (Err(e), _) | (_, Err(e)) => {
                hand.run.store(false, Ordering::Relaxed);
                Hand::absent(format!("cannot start the hand's threads: {e}"))
            }
        }
    }

    fn command(&self, command: GripperCommand) -> Result<(), DriverError> {
        let link = self
            .link
            .as_ref()
            .map_err(|why| DriverError::Connection(why.clone()))?;
        let mut state = lock(&self.state);
        if state.status == GripperStatus::Moving {
            return Err(DriverError::BadGripperCommand(
                "the hand is still executing its last command".into(),
            ));
        }
        state.status = GripperStatus::Moving;
        state.error = None;
        link.send(command).map_err(|_| {
            state.status = GripperStatus::Idle;
            DriverError::Connection("the hand's worker thread has ended".into())
        })
    }
}

/// Runs the hand's blocking commands one at a time.
fn hand_worker(
    gripper: &franka::Gripper,
    state: &Mutex<HandState>,
    commands: &Receiver<GripperCommand>,
) {
    for command in commands {
        let (result, reached) = match command {
            GripperCommand::Move { width, speed } => {
                (gripper.move_gripper(width, speed), GripperStatus::Reached)
            }
            GripperCommand::Grasp {
                width,
                tolerance,
                speed,
                force,
            } => (
                gripper.grasp(width, speed, force, tolerance, tolerance),
                GripperStatus::Holding,
            ),
        };
        let mut s = lock(state);
        (s.status, s.error) = match (result, reached) {
            (Ok(true), reached) => (reached, None),
            (Ok(false), GripperStatus::Holding) => (
                GripperStatus::Missed,
                Some("the grasp closed without meeting an object of that width".into()),
            ),
            (Ok(false), _) => (
                GripperStatus::Idle,
                Some("the fingers stopped before reaching the width".into()),
            ),
            (Err(e), _) => (GripperStatus::Idle, Some(e.to_string())),
        };
    }
}

/// Keeps the width current, and notices an object slipping out of a grasp.
fn hand_reader(gripper: &franka::Gripper, state: &Mutex<HandState>, run: &AtomicBool) {
    while run.load(Ordering::Relaxed) {
        match gripper.read_once() {
            Ok(reading) => {
                let mut s = lock(state);
                s.width = reading.width;
                if s.status == GripperStatus::Holding && !reading.is_grasped {
                    s.status = GripperStatus::Missed;
                    s.error = Some("the object slipped out of the grasp".into());
                }
            }
            Err(e) => {
                lock(state).error = Some(e.to_string());
                thread::sleep(Duration::from_millis(100));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::panda::Q_READY;

    fn panda() -> RobotLimits {
        RobotLimits::of_model(ArmModel::Panda, None)
    }

    fn fr3() -> RobotLimits {
        RobotLimits::of_model(ArmModel::Fr3, None)
    }

    /// A smooth (minimum-jerk) move of `delta` on joint `j` over `seconds`, at 1 kHz.
    fn move_joint(from: [f64; DOF], j: usize, delta: f64, seconds: f64) -> JointTrajectory {
        let n = (seconds / CYCLE).round() as usize;
        let mut q = Vec::with_capacity(n + 1);
        let mut dq = Vec::with_capacity(n + 1);
        for k in 0..=n {
            let s = k as f64 / n as f64;
            let mut qk = from;
            let mut dqk = [0.0; DOF];
            let [blend, rate, _, _] = crate::robot::motion::min_jerk(s);
            qk[j] += delta * blend;
            dqk[j] = delta * rate / seconds;
            q.push(qk);
            dq.push(dqk);
        }
        JointTrajectory { dt: CYCLE, q, dq }
    }

    /// Runs the generator until it holds, returning every command.
    fn run(generator: &mut Generator, max_cycles: usize) -> (Vec<[f64; DOF]>, Vec<Event>) {
        let mut out = vec![generator.q];
        let mut events = Vec::new();
        for _ in 0..max_cycles {
            let (q, event) = generator.step();
            out.push(q);
            if let Some(e) = event
                && !matches!(e, Event::Progress { .. })
            {
                events.push(e);
            }
            if matches!(generator.mode, Mode::Hold) {
                break;
            }
        }
        (out, events)
    }

    /// The largest |velocity|, |acceleration| and |jerk| per joint of 1 kHz commands, as
    /// the robot computes them, with the arm at rest before and after.
    fn rates(commands: &[[f64; DOF]]) -> [[f64; 3]; DOF] {
        let mut padded = vec![commands[0]; 3];
        padded.extend_from_slice(commands);
        padded.extend(std::iter::repeat_n(commands[commands.len() - 1], 3));
        let mut out = [[0.0; 3]; DOF];
        for j in 0..DOF {
            let v: Vec<f64> = padded
                .windows(2)
                .map(|w| (w[1][j] - w[0][j]) / CYCLE)
                .collect();
            let a: Vec<f64> = v.windows(2).map(|w| (w[1] - w[0]) / CYCLE).collect();
            let jk: Vec<f64> = a.windows(2).map(|w| (w[1] - w[0]) / CYCLE).collect();
            let max = |x: &[f64]| x.iter().fold(0.0f64, |m, y| m.max(y.abs()));
            out[j] = [max(&v), max(&a), max(&jk)];
        }
        out
    }

    /// Within libfranka's Panda limits, up to the rounding of finite differences (the brake
    /// runs at its acceleration limit, which libfranka's own margin keeps 0.001 below the
    /// robot's).
    fn within_limits(commands: &[[f64; DOF]]) {
        within(commands, &panda());
    }

    fn within(commands: &[[f64; DOF]], limits: &RobotLimits) {
        let slack = 1.0 + 1e-9;
        for (j, [v, a, jerk]) in rates(commands).into_iter().enumerate() {
            assert!(v <= limits.velocity[j] * slack, "joint {j}: velocity {v}");
            assert!(
                a <= limits.acceleration[j] * slack,
                "joint {j}: acceleration {a}"
            );
            assert!(jerk <= limits.jerk[j] * slack, "joint {j}: jerk {jerk}");
        }
    }

    #[test]
    fn follows_a_trajectory_exactly_and_reports_done() {
        let traj = move_joint(Q_READY, 6, 0.05, 1.0);
        let mut g = Generator::new(Q_READY, &panda());
        g.follow(7, traj.clone());
        let (commands, events) = run(&mut g, 5000);
        assert_eq!(events, vec![Event::Done { id: 7 }]);
        // No offset to blend: command k is sample k.
        for (k, q) in commands.iter().enumerate().skip(1) {
            for j in 0..DOF {
                // The blend takes up the trajectory's tiny starting velocity.
                assert!((q[j] - traj.q[k][j]).abs() < 1e-6, "cycle {k} joint {j}");
            }
        }
        assert_eq!(commands.len(), traj.q.len());
        within_limits(&commands);
    }

    #[test]
    fn blends_out_a_start_offset_within_the_limits() {
        let mut start = Q_READY;
        start[1] += FRANKA_START_TOLERANCE;
        start[6] -= FRANKA_START_TOLERANCE;
        let traj = move_joint(start, 3, -0.2, 1.5);
        let mut g = Generator::new(Q_READY, &panda());
        g.follow(1, traj.clone());
        let (commands, events) = run(&mut g, 5000);
        assert_eq!(events, vec![Event::Done { id: 1 }]);
        assert_eq!(commands.last(), traj.end());
        within_limits(&commands);
        // The blend is over once the trajectory ends: the last half second is the trajectory.
        for k in traj.q.len() - 500..traj.q.len() {
            for j in 0..DOF {
                assert!((commands[k][j] - traj.q[k][j]).abs() < 1e-9, "cycle {k}");
            }
        }
    }

    #[test]
    fn replacing_a_motion_midway_stays_continuous() {
        let mut g = Generator::new(Q_READY, &panda());
        g.follow(1, move_joint(Q_READY, 0, 0.5, 2.0));
        let mut commands = vec![g.q];
        for _ in 0..1000 {
            commands.push(g.step().0);
        }
        // A new plan from where the arm is (the planner's view), back to the start.
        let here = g.q;
        let back = move_joint(here, 0, Q_READY[0] - here[0], 2.0);
        g.follow(2, back);
        let (rest, events) = run(&mut g, 10_000);
        commands.extend_from_slice(&rest[1..]);
        assert_eq!(events, vec![Event::Done { id: 2 }]);
        within_limits(&commands);
        assert!((g.q[0] - Q_READY[0]).abs() < 1e-12);
    }

    #[test]
    fn a_late_cycle_advances_the_motion_by_the_time_that_passed() {
        // The robot differentiates the commands over the cycles that passed: after a state
        // the client missed, the command it gets must be two cycles further on, so that the
        // velocity it sees is the trajectory's, not half of it.
        let trajectory = move_joint(Q_READY, 0, 0.5, 1.0);
        let mut g = Generator::new(Q_READY, &panda());
        g.follow(1, trajectory.clone());
        for _ in 0..499 {
            g.step();
        }
        let before = g.dq[0];
        let (q, _) = g.step_by(cycles(Duration::from_millis(2)));
        let after = g.dq[0];
        assert!(before > 0.9, "mid-motion at {before} rad/s");
        assert!(
            (after - before).abs() < 0.01,
            "velocity {before} rad/s before the late cycle, {after} after"
        );
        assert!((q[0] - sample(&trajectory, 0.501)[0]).abs() < 1e-9);
        // A read that reports no time (a motion's first) is still one cycle.
        assert_eq!(cycles(Duration::ZERO), CYCLE);
    }

    #[test]
    fn a_stop_brakes_to_rest_within_the_limits() {
        let mut g = Generator::new(Q_READY, &panda());
        // Fast: joint 1 peaks at 1.875 rad/s.
        g.follow(1, move_joint(Q_READY, 0, 1.0, 1.0));
        let mut commands = vec![g.q];
        for _ in 0..500 {
            commands.push(g.step().0);
        }
        assert!(g.dq[0] > 1.8, "mid-motion at {} rad/s", g.dq[0]);
        g.brake(Some(2));
        let (rest, events) = run(&mut g, 5000);
        assert_eq!(events, vec![Event::Braked { id: 2 }]);
        assert!(rest.len() < 1000, "braking took {} ms", rest.len());
        commands.extend_from_slice(&rest[1..]);
        within_limits(&commands);
        let (q, _) = g.step();
        assert_eq!(q, *commands.last().unwrap_or(&q), "holds where it stopped");
    }

    #[test]
    fn shutting_down_brakes_first_then_finishes() {
        let mut g = Generator::new(Q_READY, &panda());
        g.follow(1, move_joint(Q_READY, 2, 0.3, 1.0));
        for _ in 0..300 {
            g.step();
        }
        g.shut_down();
        assert!(!g.finished());
        let (_, events) = run(&mut g, 5000);
        assert!(events.is_empty(), "{events:?}");
        assert!(g.finished());
        g.follow(3, move_joint(g.q, 0, 0.1, 1.0));
        assert!(
            matches!(g.mode, Mode::Hold),
            "no new motion while shutting down"
        );
    }

    #[test]
    fn checks_reject_what_the_robot_would() {
        let ok = move_joint(Q_READY, 6, 0.05, 1.0);
        check_limits(&ok, &panda()).expect("a gentle move passes");
        check_start(&ok, &Q_READY).expect("it starts where the arm is");

        let mut off = Q_READY;
        off[4] += 0.02;
        let err = check_start(&ok, &off).expect_err("too far").to_string();
        assert!(err.contains("joint 5"), "{err}");

        let err = check_limits(&move_joint(Q_READY, 1, 1.0, 0.3), &panda()).expect_err("too fast");
        assert!(err.to_string().contains("joint 2"), "{err}");

        let mut abrupt = move_joint(Q_READY, 6, 0.05, 1.0);
        abrupt.q.truncate(500);
        abrupt.dq.truncate(500);
        let err = check_limits(&abrupt, &panda())
            .expect_err("ends moving")
            .to_string();
        assert!(err.contains("end"), "{err}");

        let outside = move_joint(Q_READY, 3, 2.4, 6.0);
        let err = check_limits(&outside, &panda())
            .expect_err("past joint 4's limit")
            .to_string();
        assert!(err.contains("joint 4"), "{err}");

        // A one-sample hold passes.
        check_limits(&JointTrajectory::hold(Q_READY, CYCLE), &panda()).expect("hold");
    }

    #[test]
    fn the_fr3_is_checked_against_its_own_limits() {
        // Joint 6 at 0.3 rad: inside the Panda's range, below the FR3's 0.5445.
        let mut low_wrist = Q_READY;
        low_wrist[5] = 0.3;
        let hold = JointTrajectory::hold(low_wrist, CYCLE);
        check_limits(&hold, &panda()).expect("the Panda's joint 6 goes there");
        let err = check_limits(&hold, &fr3()).expect_err("the FR3's does not");
        assert!(err.to_string().contains("joint 6"), "{err}");
        assert!(err.to_string().contains("FR3"), "{err}");

        // Joint 1 at 0.52 rad over 0.5 s peaks at 12 rad/s² (and 1.95 rad/s): within the
        // Panda's 15, over the FR3's 10.
        let quick = move_joint(Q_READY, 0, 0.52, 0.5);
        check_limits(&quick, &panda()).expect("the Panda's joint 1 accelerates at 15");
        let err = check_limits(&quick, &fr3()).expect_err("the FR3's at 10");
        assert!(err.to_string().contains("accelerates"), "{err}");
        // Joint 2 the other way round, 9 rad/s²: over the Panda's 7.5, within the FR3's 10.
        let quick = move_joint(Q_READY, 1, 0.39, 0.5);
        assert!(check_limits(&quick, &panda()).is_err());
        check_limits(&quick, &fr3()).expect("the FR3's joint 2 accelerates at 10");

        // Towards joint 1's stop, slowly enough for the flat limit, too fast for the envelope:
        // 0.7 rad in 0.7 s ending at 2.7 rad, 0.05 rad short of the stop. At 70 % of the way,
        // 2.586 rad, it moves at 1.32 rad/s where it may move at √(12 · 0.164) − 0.3 = 1.10.
        let mut start = Q_READY;
        start[0] = 2.0;
        let near_stop = move_joint(start, 0, 0.7, 0.7);
        check_limits(&near_stop, &panda()).expect("the Panda has no envelope");
        let err = check_limits(&near_stop, &fr3()).expect_err("the FR3's envelope");
        assert!(err.to_string().contains("moves at"), "{err}");
        // The same move ending further from the stop passes.
        start[0] = 1.0;
        check_limits(&move_joint(start, 0, 0.7, 0.7), &fr3()).expect("mid-range");
    }

    /// Commands as the generator gives them, scaled to `scale` after `switch` cycles.
    fn scaled_run(
        g: &mut Generator,
        switch: usize,
        scale: f64,
        cycles: usize,
    ) -> (Vec<[f64; DOF]>, Vec<Event>) {
        let mut commands = vec![g.q];
        let mut events = Vec::new();
        for k in 0..cycles {
            if k == switch {
                g.set_scale(scale);
            }
            let (q, e) = g.step();
            commands.push(q);
            if let Some(e) = e
                && !matches!(e, Event::Progress { .. })
            {
                events.push(e);
            }
        }
        (commands, events)
    }

    #[test]
    fn a_speed_scale_slows_the_motion_along_its_path_within_the_limits() {
        // Joint 1 peaks at 1.875 rad/s, the largest velocity the ramp multiplies.
        let traj = move_joint(Q_READY, 0, 1.0, 1.0);
        for limits in [panda(), fr3()] {
            let mut g = Generator::new(Q_READY, &limits);
            g.follow(1, traj.clone());
            let (mut commands, events) = scaled_run(&mut g, 300, 0.3, 1500);
            assert!(events.is_empty(), "still under way at 0.3: {events:?}");
            // The ramp is over, so the command moves at 0.3 of the planned speed.
            let Mode::Follow { t, .. } = g.mode else {
                panic!("following")
            };
            let (_, dq) = traj.sample(t).expect("a sample");
            assert!(
                (g.dq[0] - 0.3 * dq[0]).abs() < 1e-3,
                "{} vs {}",
                g.dq[0],
                dq[0]
            );
            // Back to full speed; the motion ends exactly at the trajectory's end.
            let (rest, events) = scaled_run(&mut g, 0, 1.0, 3000);
            assert_eq!(events, vec![Event::Done { id: 1 }]);
            commands.extend_from_slice(&rest[1..]);
            assert_eq!(commands.last(), traj.end());
            within(&commands, &limits);
            // On the path: joint 1 only ever moves forward (up to the start's blend, which
            // takes up the first sample's velocity of 1e-5 rad/s) and the other joints stay
            // where they were.
            for w in commands.windows(2) {
                assert!(w[1][0] >= w[0][0] - 1e-7, "{} after {}", w[1][0], w[0][0]);
                assert_eq!(w[1][1..], Q_READY[1..]);
            }
        }
    }

    #[test]
    fn a_scale_of_zero_holds_the_arm_on_its_path_and_resumes() {
        let traj = move_joint(Q_READY, 2, 0.6, 1.0);
        let mut g = Generator::new(Q_READY, &fr3());
        g.follow(4, traj.clone());
        let (mut commands, _) = scaled_run(&mut g, usize::MAX, 1.0, 400);
        g.set_scale(0.0);
        // The ramp down: about 1.2 s from full speed (1 s at the full rate, plus its ramps).
        let mut ramp = 0;
        while g.scale > 0.0 {
            commands.push(g.step().0);
            ramp += 1;
            assert!(ramp < 1500, "still at {} after {ramp} cycles", g.scale);
        }
        assert!(ramp > 1000, "down in {ramp} cycles");
        // Held: a second of commands at one position, part-way along.
        let (hold, _) = scaled_run(&mut g, usize::MAX, 0.0, 1000);
        let held = *commands.last().expect("commands");
        assert!(hold.iter().all(|q| *q == held));
        commands.extend_from_slice(&hold[1..]);
        assert!(
            held[2] > Q_READY[2] + 0.1 && held[2] < Q_READY[2] + 0.6,
            "{held:?}"
        );
        assert!(
            matches!(g.mode, Mode::Follow { .. }),
            "still the same motion"
        );
        let (rest, events) = scaled_run(&mut g, 0, 1.0, 3000);
        assert_eq!(events, vec![Event::Done { id: 4 }]);
        commands.extend_from_slice(&rest[1..]);
        assert_eq!(commands.last(), traj.end());
        within(&commands, &fr3());
    }

    #[test]
    fn a_new_motion_at_reduced_speed_blends_on_the_slower_clock() {
        let mut g = Generator::new(Q_READY, &fr3());
        g.set_scale(0.5);
        g.follow(1, move_joint(Q_READY, 0, 0.5, 2.0));
        let (mut commands, _) = scaled_run(&mut g, usize::MAX, 0.5, 1500);
        // Replanned from where the arm is, back to the start, still at half speed.
        let here = g.q;
        g.follow(2, move_joint(here, 0, Q_READY[0] - here[0], 2.0));
        let (rest, events) = scaled_run(&mut g, usize::MAX, 0.5, 6000);
        assert_eq!(events, vec![Event::Done { id: 2 }]);
        commands.extend_from_slice(&rest[1..]);
        within(&commands, &fr3());
        assert!((g.q[0] - Q_READY[0]).abs() < 1e-12);
        // Continuous: at half speed, no cycle jumps more than the planned peak would at full.
        let peak = commands
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).abs() / CYCLE)
            .fold(0.0, f64::max);
        assert!(peak < 0.5 * 0.47, "{peak} rad/s");
    }

    #[test]
    fn below_full_speed_a_motion_sent_while_braking_starts_from_rest() {
        let mut g = Generator::new(Q_READY, &fr3());
        g.follow(1, move_joint(Q_READY, 0, 1.0, 1.0));
        let (mut commands, _) = scaled_run(&mut g, 200, 0.6, 500);
        g.brake(Some(2));
        g.follow(3, move_joint(g.q, 0, -0.2, 1.0));
        assert!(matches!(g.mode, Mode::Brake { .. }), "braking first");
        let (rest, events) = scaled_run(&mut g, usize::MAX, 0.6, 5000);
        assert_eq!(events, vec![Event::Braked { id: 2 }, Event::Done { id: 3 }]);
        commands.extend_from_slice(&rest[1..]);
        within(&commands, &fr3());
    }

    #[test]
    fn hosts_of_addresses() {
        assert_eq!(host_of("172.16.0.2"), "172.16.0.2");
        assert_eq!(host_of("172.16.0.2:1337"), "172.16.0.2");
        assert_eq!(host_of("panda.local:7"), "panda.local");
        assert_eq!(host_of("[fe80::1]:1337"), "fe80::1");
        assert_eq!(host_of("fe80::1"), "fe80::1");
    }
}
