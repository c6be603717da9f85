//! One episode in the physics cell: the executive, unchanged, plans the job; its commands go
//! onto the robot's blackboard; the behavior tree runs the skills on the simulated arm at
//! 1 kHz; the observer turns what the physics shows into the executive's events.
//!
//! ```text
//! executive ──assign──▶ blackboard ──▶ tree ──▶ skills ──▶ SimArm ──▶ Cell (rapier)
//!     ▲                                                                  │
//!     └──────────────────────── events ◀── observer ◀────────────────────┘
//! ```

use std::time::Instant;

use rand::{RngExt as _, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::observer::{Observer, Work};
use super::skills::{RobotSkills, Scene, SkillConfig};
use super::telemetry::{ExecutiveView, NoTelemetry, Telemetry, TickView};
use crate::bt::{Blackboard, DueTask, RobotTree};
use crate::executive::{Cobos, CobosConfig, Command, Event, ExecError, Executive, Timed, journal};
use crate::human::HandSource;
use crate::human::buttons::{Press, Refusal, WorkerButtons};
use crate::human::synthetic::{RobotSeen, SyntheticWorker, WorkerConfig};
use crate::robot::driver::{DriverError, ExternalArm};
use crate::robot::kinematics::RobotModel;
use crate::robot::sim_arm::{LimitUse, SimArm};
use crate::task::{AgentIdx, TaskSet};
use crate::twin::arm::{CellArm, Mirrored};
use crate::twin::safety::{self, SafetyParams};
use crate::world::Zone;
use crate::world::{
    Cell, CellError, CellLayout,
    cell::{ASSEMBLY_AREA, SHARED_STORAGE},
    convert,
};

/// Settings of a twin episode.
#[derive(Clone, Debug)]
pub struct TwinConfig {
    /// Physics and control period (the arm's 1 kHz).
    pub dt: f64,
    /// The executive is called at least this often (seconds), and at once on any event.
    pub executive_period: f64,
    /// Give up after this much simulated time.
    pub max_time: f64,
    /// Seeds the block start jitter and the skills' IK restarts.
    pub seed: u64,
    /// Jitter of the block start poses: up to this many metres and radians.
    pub start_jitter: (f64, f64),
    pub skills: SkillConfig,
    /// Simulated time after the job is done, to let the robot go home and blocks settle.
    pub linger: f64,
    /// When the robot evades the worker's hand.
    pub safety: SafetyParams,
    /// Keep simulated time from running ahead of wall time times this factor (1 for live hand
    /// poses; a console may run the twin faster). `None` runs as fast as the machine can.
    pub pace: Option<f64>,
    /// Write the executive's journal here (JSON lines; `tandem replay` reads it).
    pub journal: Option<std::path::PathBuf>,
}

impl Default for TwinConfig {
    fn default() -> Self {
        TwinConfig {
            dt: 0.001,
            executive_period: 0.1,
            max_time: 900.0,
            seed: 0,
            start_jitter: (0.004, 4f64.to_radians()),
            skills: SkillConfig::default(),
            linger: 1.0,
            safety: SafetyParams::default(),
            pace: None,
            journal: None,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum TwinError {
    #[error(transparent)]
    Cell(#[from] CellError),
    #[error("the arm: {0}")]
    Arm(#[from] crate::robot::driver::DriverError),
    #[error("the executive refused an event: {0}")]
    Executive(#[from] ExecError),
    #[error("the task file has no agent named `robot`")]
    NoRobot,
    #[error("the task file has no agent named `human` for the simulated worker")]
    NoHuman,
    #[error(
        "a robot-only episode needs every task to allow the robot; {0} does not (use a robot-only variant such as tasks/wall-robot.toml)"
    )]
    NotRobotOnly(String),
    #[error("task {task} names no block, and the twin needs one for every task")]
    NoBlock { task: String },
    #[error("the journal: {0}")]
    Journal(#[from] crate::executive::journal::JournalError),
}

/// What an episode did, for `tandem run` and the tests.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct TwinReport {
    pub makespan_s: Option<f64>,
    pub planned_makespan_s: Option<f64>,
    pub tasks_done: usize,
    pub tasks_total: usize,
    pub blocks_at_goal: usize,
    pub blocks_off_table: usize,
    pub grasp_retries: u32,
    pub place_retries: u32,
    pub planning_failures: u32,
    /// The largest of |q|, |dq| and |tau| over their limits (q measured from the middle of its
    /// range: 1 is at a limit).
    pub max_joint_limit_use: f64,
    pub joint_position_use: f64,
    pub joint_velocity_use: f64,
    pub joint_torque_use: f64,
    pub servo_saturated_cycles: u64,
    pub faults: Vec<String>,
    pub sim_time_s: f64,
    pub wall_s: f64,
    pub real_time_factor: f64,
    pub replans: usize,
    pub rejections: u32,
    pub undos: u32,
    /// Worst final block error, metres and degrees.
    pub worst_goal_distance_m: f64,
    pub worst_goal_angle_deg: f64,
    /// Every event into and command out of the executive, as text.
    #[serde(skip)]
    pub log: Vec<String>,
    pub timed_out: bool,
    /// The closest the hand came to the robot (m), when a hand source is in the episode.
    pub min_separation_m: Option<f64>,
    /// When the closest approach happened, and to which robot link.
    pub min_separation_at: Option<(f64, String)>,
    /// Spans of simulated time in which the robot evaded the hand: start, end, first reason.
    pub evasions: Vec<(f64, f64, String)>,
    /// Control ticks in which the hand was unknown.
    pub hand_unknown_ticks: u64,
    /// What the hand source reported about its stream (malformed lines and the like).
    #[serde(skip)]
    pub hand_notes: Vec<String>,
    /// Tasks completed by each agent.
    pub tasks_by_agent: std::collections::BTreeMap<String, usize>,
    /// Unscheduled reaches of the simulated worker into the shared storage.
    pub worker_reaches: u32,
    /// Ticks the simulated worker held its hand still because the robot was close.
    pub worker_held_ticks: u64,
    /// Why the episode stopped before its end (an arm fault, a lost connection).
    pub stopped: Option<String>,
    /// With an external arm: the largest gap between the twin's joints and the measured ones
    /// (rad).
    pub monitor_lag_rad: Option<f64>,
}

/// A robot-only episode: the robot builds the whole job alone in the physics cell.
pub fn run_robot_only(set: &TaskSet, config: &TwinConfig) -> Result<TwinReport, TwinError> {
    run_robot_only_with(set, config, None)
}

/// A robot-only episode with a worker's hand in the cell that does no tasks but moves as
/// `hand` says (a recording, or live poses): the robot builds the job and evades the hand.
pub fn run_robot_only_with(
    set: &TaskSet,
    config: &TwinConfig,
    hand: Option<&mut dyn HandSource>,
) -> Result<TwinReport, TwinError> {
    match hand {
        Some(h) => run_episode(set, config, Human::Hand(h)),
        None => run_episode(set, config, Human::Absent),
    }
}

/// The collaborative episode: the robot and the simulated worker share the job as the
/// executive allocates it.
pub fn run_collaborative(
    set: &TaskSet,
    config: &TwinConfig,
    worker: WorkerConfig,
) -> Result<TwinReport, TwinError> {
    run_episode(set, config, Human::Worker(worker))
}

/// Who else is in the cell.
pub enum Human<'a> {
    /// Nobody: the robot works alone.
    Absent,
    /// A hand that moves (recorded or live) but does no tasks; the robot works alone around it.
    Hand(&'a mut dyn HandSource),
    /// The simulated worker, who does the human's tasks.
    Worker(WorkerConfig),
    /// The simulated worker's hand, played by a person through `buttons`: the person accepts
    /// or rejects each offer, and confirms each task done once the hand has placed its brick.
    Played(WorkerConfig, &'a mut dyn WorkerButtons),
    /// A real worker: the hand from the tracker, answers and "done" from `buttons` (see
    /// [`super::live_worker`]).
    Live(&'a mut dyn HandSource, &'a mut dyn WorkerButtons),
}

/// One episode in the physics cell.
pub fn run_episode(
    set: &TaskSet,
    config: &TwinConfig,
    human: Human<'_>,
) -> Result<TwinReport, TwinError> {
    run_episode_with(set, config, human, &mut NoTelemetry)
}

/// One episode in the physics cell, shown to `telemetry` as it runs (the rerun recording).
pub fn run_episode_with(
    set: &TaskSet,
    config: &TwinConfig,
    human: Human<'_>,
    telemetry: &mut dyn Telemetry,
) -> Result<TwinReport, TwinError> {
    run_episode_on(set, config, human, ArmChoice::Sim, telemetry)
}

/// Which arm an episode drives.
pub enum ArmChoice<'a> {
    /// The simulated Panda: the twin.
    Sim,
    /// An arm outside the twin (the real Panda, or a stand-in), which the twin mirrors as the
    /// monitor. The caller paces the episode (a real arm runs in real time).
    External(&'a mut dyn ExternalArm),
}

/// One episode on `arm`: the same executive, tree and skills whichever arm it is.
pub fn run_episode_on(
    set: &TaskSet,
    config: &TwinConfig,
    human: Human<'_>,
    arm: ArmChoice<'_>,
    telemetry: &mut dyn Telemetry,
) -> Result<TwinReport, TwinError> {
    match arm {
        ArmChoice::Sim => episode(set, config, human, telemetry, |cell, home| {
            SimArm::new(cell, home)
        }),
        ArmChoice::External(real) => episode(set, config, human, telemetry, |cell, _| {
            // The twin starts where the real arm is.
            let q = real.joint_state().q;
            let twin = SimArm::new(cell, q)?;
            Ok(Mirrored::new(real, twin))
        }),
    }
}

fn episode<A: CellArm>(
    set: &TaskSet,
    config: &TwinConfig,
    human: Human<'_>,
    telemetry: &mut dyn Telemetry,
    make_arm: impl FnOnce(&mut Cell, [f64; crate::robot::panda::DOF]) -> Result<A, DriverError>,
) -> Result<TwinReport, TwinError> {
    let robot = set.agent_index("robot").ok_or(TwinError::NoRobot)?;
    if let Some(t) = set.tasks.iter().find(|t| t.block.is_none()) {
        return Err(TwinError::NoBlock { task: t.id.clone() });
    }
    let live_human = matches!(human, Human::Live(..));
    let (mut hand, worker_config, mut buttons) = match human {
        Human::Absent => (None, None, None),
        Human::Hand(h) => (Some(h), None, None),
        Human::Worker(w) => (None, Some(w), None),
        Human::Played(w, b) => (None, Some(w), Some(b)),
        Human::Live(h, b) => (Some(h), None, Some(b)),
    };
    let mut set = set.clone();
    let human_agent = match worker_config.is_some() || live_human {
        true => Some(set.agent_index("human").ok_or(TwinError::NoHuman)?),
        false => {
            if let Some(t) = set.tasks.iter().find(|t| t.option_for(robot).is_none()) {
                return Err(TwinError::NotRobotOnly(t.id.clone()));
            }
            // Planning sees only the robot: a robot-only job is a one-agent job.
            for t in &mut set.tasks {
                t.options.retain(|o| o.agent == robot);
            }
            None
        }
    };
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let (dx, dyaw) = config.start_jitter;
    for b in &mut set.blocks {
        b.start[0] += rng.random_range(-dx..=dx);
        b.start[1] += rng.random_range(-dx..=dx);
        b.start[3] += rng.random_range(-dyaw..=dyaw);
    }
    let wall = Instant::now();
    let layout = CellLayout::default();
    let area = layout
        .zone(ASSEMBLY_AREA)
        .cloned()
        .ok_or(TwinError::NoRobot)?;
    let shared = layout
        .zone(SHARED_STORAGE)
        .cloned()
        .ok_or(TwinError::NoRobot)?;
    let mut cell = Cell::new(&RobotModel::panda(), &set, layout, config.dt)?;
    let mut worker = match (worker_config, human_agent) {
        (Some(w), Some(agent)) => Some(SyntheticWorker::new(
            &set,
            agent,
            area.clone(),
            w,
            config.seed ^ 0x0077_0e4e,
        ))
        .map(|w| {
            if buttons.is_some() {
                w.with_answers_given()
            } else {
                w
            }
        }),
        _ => None,
    };
    let mut live = human_agent
        .filter(|_| live_human)
        .map(super::live_worker::LiveWorker::new);
    // The worker's completions the cell has seen, awaiting the person's "done".
    let mut awaiting_done: Vec<usize> = Vec::new();
    let arm = make_arm(&mut cell, config.skills.home)?;
    let mut skills = RobotSkills::new(
        arm,
        set.blocks.clone(),
        config.skills.clone(),
        config.dt,
        config.seed ^ 0x005e_ed1c,
    );
    let mut observer = Observer::new(&set, area.clone());
    let mut tree = RobotTree::default_robot();
    let mut bb = Blackboard::new();
    let policy_config = CobosConfig {
        node_limit: Some(10_000),
        ..CobosConfig::default()
    };
    let mut journal = match &config.journal {
        Some(path) => {
            let header = journal::Header {
                format: journal::FORMAT.into(),
                world: "twin".into(),
                seed: config.seed,
                // Invariant: the default estimate is the mean, which a journal carries.
                policy: journal::PolicySpec::of(&policy_config).expect("a mean estimate"),
                task_set: crate::task::to_toml(&set),
            };
            Some(journal::JournalWriter::create(path, header, &set)?)
        }
        None => None,
    };
    let mut executive = Executive::new(set.clone(), Box::new(Cobos::new(policy_config)));

    let mut report = TwinReport {
        tasks_total: set.tasks.len(),
        ..TwinReport::default()
    };
    let mut pending: Vec<Timed> = Vec::new();
    let mut monitor = safety::Monitor::new(config.safety.clone());
    // Over the plate, up to where a hand or the robot's TCP reaches before it comes down:
    // one agent keeps out of it while the other is in it.
    let approach = Zone::new(
        "assembly_approach",
        [area.min[0] - 0.05, area.min[1] - 0.05, area.min[2]],
        [area.max[0] + 0.05, area.max[1] + 0.05, 0.35],
    );
    telemetry.start(&set, &cell);
    // The worker sees the robot with a tick's delay.
    let mut seen: Option<RobotSeen> = None;
    let mut next_update = 0.0;
    let mut done_at: Option<f64> = None;
    let mut steps: u64 = 0;
    loop {
        let now = steps as f64 * config.dt;
        // Perception for the skills, then the executive, then the tree.
        skills.scene = Scene {
            blocks: (0..cell.blocks.len())
                .filter_map(|b| cell.block_pose(b))
                .collect(),
            // The robot does not enter while the worker's hand is in the assembly area, nor
            // before the blocks its task builds on are placed.
            area_free: worker.as_ref().is_none_or(|w| {
                let palm = w.palm().translation.vector.into();
                // The worker has the area from the end of its wait until its hand is out of
                // the approach after letting go.
                !w.progress()
                    .is_some_and(|p| p.waited && (!p.released || approach.contains(palm)))
            }) && live.as_ref().is_none_or(|l| {
                // A real worker has the area while their hand is over the plate.
                !l.palm.is_some_and(|p| approach.contains(p))
            }) && bb
                .current()
                .is_none_or(|d| predecessors_placed(&set, executive.job(), d.task)),
        };
        // The TCP as the physics has it (the observer watches the cell, not the plan).
        let tcp = cell
            .robot
            .link_pose(crate::robot::panda::TCP_LINK, &cell.physics)
            .map(|p| convert::vec_from_physics(p.translation))
            .unwrap_or([0.0; 3]);
        pending.extend(observer.observe(now, &cell, robot, skills.work(), tcp));
        if let Some(w) = &mut worker {
            let work = w.progress().map(|p| Work {
                task: p.task,
                loaded: p.holding,
                released: p.released,
            });
            let palm = w.palm().translation.vector.into();
            if let Some(b) = buttons.as_deref_mut() {
                while let Some(pressed) = b.next_press(now) {
                    let verdict = take_press(
                        pressed.press,
                        now,
                        w,
                        &set,
                        executive.job(),
                        &mut awaiting_done,
                        &mut pending,
                    );
                    pressed.answer(verdict);
                }
            }
            // Answers first: an accepted task starts in the same tick as its answer.
            for a in w.take_answers() {
                let (task, agent) = (a.task, w.agent());
                pending.push(Timed {
                    time: a.time,
                    event: if a.accept {
                        Event::Accepted { task, agent }
                    } else {
                        Event::Rejected { task, agent }
                    },
                });
            }
            let seen = observer.observe(now, &cell, w.agent(), work, palm);
            for timed in seen {
                match timed.event {
                    // A played worker's task ends when the person says so, not when the cell
                    // sees the brick down: as in the real cell, where only the button tells.
                    Event::Completed { task, .. } if buttons.is_some() => {
                        awaiting_done.push(task);
                        next_update = now;
                    }
                    _ => pending.push(timed),
                }
            }
        }
        if let Some(l) = live.as_mut() {
            if let Some(b) = buttons.as_deref_mut() {
                while let Some(pressed) = b.next_press(now) {
                    let verdict = l.press(
                        pressed.press,
                        now,
                        &set,
                        executive.job(),
                        &mut cell,
                        &mut observer,
                        &mut pending,
                    );
                    pressed.answer(verdict);
                }
            }
            pending.extend(l.observe(now, &cell, &mut observer, &area));
        }
        if !pending.is_empty() || now >= next_update {
            let events = std::mem::take(&mut pending);
            let logged_before = executive.log().len();
            let decision = executive.update(now, &events)?;
            if let Some(j) = &mut journal {
                j.update(now, &events, &decision)?;
            }
            for c in &decision.commands {
                dispatch(
                    c,
                    robot,
                    &set,
                    &mut bb,
                    &mut observer,
                    worker.as_mut(),
                    live.as_mut(),
                    &mut pending,
                    now,
                );
            }
            let wake = decision.wake_at.unwrap_or(f64::INFINITY);
            next_update = (now + config.executive_period).min(wake.max(now + config.dt));
            let stats = executive.policy().stats();
            if report.planned_makespan_s.is_none() {
                report.planned_makespan_s = stats.first_makespan;
            }
            let new_entries: Vec<(f64, String)> = executive.log()[logged_before..]
                .iter()
                .map(|l| {
                    let text = crate::executive::Describe(&set, l).to_string();
                    (l.time, text)
                })
                .collect();
            telemetry.executive(&ExecutiveView {
                time: now,
                step: steps,
                set: &set,
                job: executive.job(),
                plan: executive.policy().plan(),
                tick: executive.policy().tick(),
                stats: &stats,
                new_entries: &new_entries,
                awaiting_done: &awaiting_done,
            });
        }
        if executive.job().all_done() && done_at.is_none() {
            done_at = Some(now);
        }
        if done_at.is_some_and(|t| now >= t + config.linger) {
            break;
        }
        if now >= config.max_time {
            report.timed_out = true;
            skills.arm.stop();
            break;
        }
        if let Some(speed) = config.pace
            && steps.is_multiple_of(10)
        {
            let ahead = now / speed - wall.elapsed().as_secs_f64();
            if ahead > 0.0 {
                std::thread::sleep(std::time::Duration::from_secs_f64(ahead));
            }
        }
        if let Some(w) = &mut worker {
            let may_enter = !approach.contains(tcp)
                && w.progress()
                    .is_none_or(|p| predecessors_placed(&set, executive.job(), p.task));
            w.advance(now, config.dt, &mut cell, may_enter, seen);
        }
        let source: Option<&mut dyn HandSource> = match (&mut worker, hand.as_deref_mut()) {
            (Some(w), _) => Some(w),
            (None, h) => h,
        };
        let mut separation = None;
        let mut hand_state = None;
        if let Some(source) = source {
            let state = hand_state.insert(source.sample(now));
            if let Some(p) = state.pose() {
                cell.place_hand(p);
            } else {
                report.hand_unknown_ticks += 1;
            }
            if let Some(l) = live.as_mut() {
                l.palm = state.pose().map(|p| p.translation.vector.into());
            }
            let closest = cell.hand_separation();
            separation = closest.as_ref().map(|s| s.distance);
            seen = separation.map(|distance| RobotSeen {
                distance,
                speed: cell.robot_speed(),
            });
            if let Some(sep) = &closest
                && report.min_separation_m.is_none_or(|m| sep.distance < m)
            {
                report.min_separation_m = Some(sep.distance);
                report.min_separation_at = Some((now, sep.link.clone()));
            }
            let verdict = monitor.update(now, state, &shared, separation, cell.robot_speed());
            bb.human_near = verdict.is_some();
            match (verdict, report.evasions.last_mut()) {
                (Some(_), Some(last)) if last.1 >= now - 1.5 * config.dt => last.1 = now,
                (Some(why), _) => report.evasions.push((now, now, format!("{why:?}"))),
                (None, _) => {}
            }
        }
        skills.advance_clock(config.dt);
        tree.tick(&mut skills, &mut bb, config.dt);
        skills.arm.drive(&mut cell, now);
        cell.step();
        skills.arm.sense_cell(&cell);
        steps += 1;
        // A fault, a lost connection, or a twin that lost the arm: stop, and say why.
        let fault = match crate::robot::driver::ArmMonitor::status(&skills.arm) {
            crate::robot::driver::ArmStatus::Faulted(f) => Some(f.to_string()),
            _ => skills.arm.monitor_fault(),
        };
        if let Some(why) = fault {
            skills.arm.stop();
            let why = format!("at {now:.3} s the arm stopped: {why}");
            telemetry.stopped(now, &why);
            report.stopped = Some(why);
            break;
        }
        telemetry.tick(&TickView {
            time: steps as f64 * config.dt,
            step: steps,
            cell: &cell,
            tcp,
            separation,
            hand: hand_state.as_ref(),
            evading: bb.human_near,
            joint_limit_use: skills.arm.limit_use().max(),
        });
    }
    telemetry.finish(steps as f64 * config.dt);
    report.wall_s = wall.elapsed().as_secs_f64();
    report.sim_time_s = steps as f64 * config.dt;
    report.real_time_factor = report.sim_time_s / report.wall_s.max(1e-9);
    report.makespan_s = executive.job().makespan();
    report.tasks_done = executive
        .job()
        .tasks()
        .iter()
        .filter(|t| t.is_done())
        .count();
    for b in 0..cell.blocks.len() {
        if observer.block_at_goal(&cell, b) {
            report.blocks_at_goal += 1;
        }
        if cell.block_off_table(b) {
            report.blocks_off_table += 1;
        }
        if let Some((pose, _)) = cell.block_pose(b) {
            let (d, a) = crate::world::goal_error(&cell.blocks[b].spec, &pose);
            report.worst_goal_distance_m = report.worst_goal_distance_m.max(d);
            report.worst_goal_angle_deg = report.worst_goal_angle_deg.max(a.to_degrees());
        }
    }
    let stats = &skills.stats;
    report.grasp_retries = stats.grasp_retries;
    report.place_retries = stats.place_retries;
    report.planning_failures = stats.planning_failures;
    let LimitUse { q, dq, tau, .. } = skills.arm.limit_use();
    report.joint_position_use = q;
    report.joint_velocity_use = dq;
    report.joint_torque_use = tau;
    report.max_joint_limit_use = q.max(dq).max(tau);
    report.servo_saturated_cycles = skills.arm.saturated_cycles();
    report.monitor_lag_rad = skills.arm.monitor_lag();
    if let crate::robot::driver::ArmStatus::Faulted(f) =
        crate::robot::driver::ArmMonitor::status(&skills.arm)
    {
        report.faults.push(f.to_string());
    } else if let Some(f) = skills.arm.monitor_fault() {
        report.faults.push(f);
    }
    if let Some(source) = hand {
        report.hand_notes = source.take_notes();
    }
    if let Some(w) = &worker {
        report.worker_reaches = w.reaches;
        report.worker_held_ticks = w.held_ticks;
    }
    for task in executive.job().tasks() {
        if let crate::executive::job::Status::Done { agent } = task.status {
            *report
                .tasks_by_agent
                .entry(set.agents[agent].clone())
                .or_default() += 1;
        }
    }
    report.replans = executive.policy().stats().solve_ms.len();
    report.rejections = executive.job().rejections();
    report.undos = executive.job().undos();
    report.log = executive
        .log()
        .iter()
        .map(|l| crate::executive::Describe(&set, l).to_string())
        .collect();
    Ok(report)
}

/// Carries out one press of the played worker's buttons, or says why not.
fn take_press(
    press: Press,
    now: f64,
    worker: &mut SyntheticWorker,
    set: &TaskSet,
    job: &crate::executive::job::JobState,
    awaiting_done: &mut Vec<usize>,
    pending: &mut Vec<Timed>,
) -> Result<String, Refusal> {
    let id = |task: usize| set.tasks.get(task).map_or("?", |t| t.id.as_str());
    match press {
        Press::Answer { task, accept } => {
            worker
                .answer(task, accept, now)
                .map_err(Refusal::Conflict)?;
            Ok(format!(
                "{} {}",
                if accept { "accepted" } else { "rejected" },
                id(task)
            ))
        }
        Press::Done { task } => {
            if let Some(at) = awaiting_done.iter().position(|&t| t == task) {
                awaiting_done.remove(at);
                pending.push(Timed {
                    time: now,
                    event: Event::Completed {
                        task,
                        agent: worker.agent(),
                    },
                });
                return Ok(format!("{} done", id(task)));
            }
            let status = job.tasks().get(task).map(|r| r.status);
            let mine = |agent: usize| agent == worker.agent();
            use crate::executive::job::Status;
            Err(Refusal::Conflict(match status {
                Some(Status::Running { agent, .. }) if mine(agent) => format!(
                    "{} is not finished: the cell has not yet seen its brick placed and the hand withdrawn",
                    id(task)
                ),
                Some(Status::Assigned { agent } | Status::Offered { agent }) if mine(agent) => {
                    format!("{} has not started", id(task))
                }
                Some(Status::Done { .. }) => format!("{} is already done", id(task)),
                _ => format!("{} is not the worker's task", id(task)),
            }))
        }
    }
}

/// Whether every task that `task` builds on has finished its execution (its block is placed):
/// an agent waits for that before it enters the area, as it would see the wall.
fn predecessors_placed(set: &TaskSet, job: &crate::executive::job::JobState, task: usize) -> bool {
    set.tasks[task].after.iter().all(|&p| {
        let r = &job.tasks()[p];
        r.is_done() || r.phase_start[crate::task::Phase::Completion.index()].is_some()
    })
}

/// Carries out one executive command: the robot's through the blackboard, the worker's by
/// telling the worker.
#[allow(clippy::too_many_arguments)]
fn dispatch(
    command: &Command,
    robot: AgentIdx,
    set: &TaskSet,
    bb: &mut Blackboard,
    observer: &mut Observer,
    worker: Option<&mut SyntheticWorker>,
    live: Option<&mut super::live_worker::LiveWorker>,
    pending: &mut Vec<Timed>,
    now: f64,
) {
    let block_of = |task: usize| {
        set.tasks[task]
            .block
            .and_then(|b| set.blocks.get(b))
            .map(|b| b.id.as_str())
    };
    match *command {
        Command::Assign { task, agent } if agent == robot => {
            bb.push_due(DueTask::new(task, block_of(task)));
        }
        Command::Offer { task, agent } if agent == robot => {
            // The robot takes every task it is offered.
            pending.push(Timed {
                time: now,
                event: Event::Accepted { task, agent },
            });
            bb.push_due(DueTask::new(task, block_of(task)));
        }
        Command::Withdraw { task, agent } if agent == robot => {
            bb.withdraw(task);
            observer.reset(task);
        }
        _ => {}
    }
    if let Some(l) = live.filter(|l| l.agent() == command.agent()) {
        match *command {
            Command::Assign { task, .. } => l.assign(task),
            Command::Offer { task, .. } => l.offer(task),
            Command::Withdraw { task, .. } => {
                l.withdraw(task);
                observer.reset(task);
            }
        }
        return;
    }
    let Some(w) = worker.filter(|w| w.agent() == command.agent()) else {
        return;
    };
    match *command {
        Command::Assign { task, .. } => w.assign(task),
        Command::Offer { task, .. } => w.offer(task, now),
        Command::Withdraw { task, .. } => {
            w.withdraw(task);
            observer.reset(task);
        }
    }
}
