//! What an episode did: the figures `tandem run` prints and the tests check, filled in once
//! from the parts of the cell when the episode ends.

use tandem_agents::robot::driver::{ArmMonitor, ArmStatus};
use tandem_core::executive::Executive;
use tandem_core::executive::job::Status;
use tandem_core::task::TaskSet;

use crate::arm::CellArm;
use crate::observer::Observer;
use crate::skills::RobotSkills;
use crate::world::Cell;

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
    /// Tasks an agent could not go on with (the robot's task under way when its arm faulted).
    pub failures: u32,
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
    /// Time the evade branch had the robot (s).
    pub robot_evading_s: f64,
    /// Time a motion was under way at a commanded speed of zero: held by speed and separation
    /// monitoring (s).
    pub robot_stopped_s: f64,
    /// Time a motion was under way at a speed scale between 0 and 1 (s).
    pub robot_slowed_s: f64,
    /// The closest the hand came to the robot while the robot moved (m): the monitor's
    /// guarantee is that this never falls below the 0.10 m clearance.
    pub min_separation_moving_m: Option<f64>,
    /// Times the hand came within the clearance of a robot at rest (the hand's doing), and
    /// for how long in all (s).
    pub walk_ins: u32,
    pub walk_in_s: f64,
    /// Seconds the monitor held the robot while something pushed it (measured faster than at
    /// rest) with the hand within the clearance: the worker's brick against the gripper.
    pub pushed_while_held_s: f64,
    /// Objective fluency over the makespan (robot and human idle time, concurrent activity,
    /// functional delay), when the job finished.
    pub fluency: Option<tandem_core::fluency::Fluency>,
    /// The makespan over the first plan's.
    pub plan_ratio: Option<f64>,
    /// Control ticks in which the hand was unknown.
    pub hand_unknown_ticks: u64,
    /// When the worker left the cell (a recorded hand whose recording ended).
    pub worker_left_at: Option<f64>,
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
    /// Every finished task's phases as the executive observed them: who did it and how long
    /// its preparation, execution and completion took (s). `tandem calibrate` reads the
    /// robot's.
    pub phases: Vec<TaskPhases>,
}

/// How long one finished task's phases took.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TaskPhases {
    pub task: String,
    pub agent: String,
    /// Preparation, execution, completion (s).
    pub seconds: [f64; 3],
}

impl TwinReport {
    /// The job's outcome as the executive knows it: makespan, tasks done and by whom, plans,
    /// rejections and the log.
    pub(super) fn note_job(&mut self, set: &TaskSet, executive: &Executive) {
        self.makespan_s = executive.job().makespan();
        self.tasks_done = executive
            .job()
            .tasks()
            .iter()
            .filter(|t| t.is_done())
            .count();
        for (i, task) in executive.job().tasks().iter().enumerate() {
            if let Status::Done { agent } = task.status {
                *self
                    .tasks_by_agent
                    .entry(set.agents[agent].clone())
                    .or_default() += 1;
                if let ([Some(p), Some(e), Some(c)], Some(end)) = (task.phase_start, task.end) {
                    self.phases.push(TaskPhases {
                        task: set.tasks[i].id.clone(),
                        agent: set.agents[agent].clone(),
                        seconds: [e - p, c - e, end - c],
                    });
                }
            }
        }
        self.replans = executive.policy().stats().solve_ms.len();
        if let Some(makespan) = self.makespan_s {
            let robot = set.agent_index("robot");
            let human = set.agent_index("human");
            if let Some(robot) = robot {
                self.fluency = Some(tandem_core::fluency::measure(
                    executive.job(),
                    robot,
                    human,
                    makespan,
                ));
            }
            self.plan_ratio = self
                .planned_makespan_s
                .filter(|p| *p > 0.0)
                .map(|p| makespan / p);
        }
        self.rejections = executive.job().rejections();
        self.undos = executive.job().undos();
        self.failures = executive.job().failures();
        self.log = executive
            .log()
            .iter()
            .map(|l| tandem_core::executive::Describe(set, l).to_string())
            .collect();
    }

    /// Where the blocks ended up, as the physics has them.
    pub(super) fn note_blocks(&mut self, cell: &Cell, observer: &Observer) {
        for b in 0..cell.blocks.len() {
            if observer.block_at_goal(cell, b) {
                self.blocks_at_goal += 1;
            }
            if cell.block_off_table(b) {
                self.blocks_off_table += 1;
            }
            if let Some((pose, _)) = cell.block_pose(b) {
                let (d, a) = crate::world::goal_error(&cell.blocks[b].spec, &pose);
                self.worst_goal_distance_m = self.worst_goal_distance_m.max(d);
                self.worst_goal_angle_deg = self.worst_goal_angle_deg.max(a.to_degrees());
            }
        }
    }

    /// The arm's retries, limit use, saturation, mirror lag and faults.
    pub(super) fn note_arm<A: CellArm>(&mut self, skills: &RobotSkills<A>) {
        let stats = &skills.stats;
        self.grasp_retries = stats.grasp_retries;
        self.place_retries = stats.place_retries;
        self.planning_failures = stats.planning_failures;
        let used = skills.arm.limit_use();
        self.joint_position_use = used.max_position();
        self.joint_velocity_use = used.max_velocity();
        self.joint_torque_use = used.max_torque();
        // The arm measures no acceleration or jerk (0), so this is the largest of the three.
        self.max_joint_limit_use = used.max();
        self.servo_saturated_cycles = skills.arm.saturated_cycles();
        self.monitor_lag_rad = skills.arm.monitor_lag();
        if let Some(f) = arm_fault(&skills.arm) {
            self.faults.push(f);
        }
    }
}

/// Why the arm can no longer go on, if it cannot: its own fault, a lost connection, or a twin
/// that no longer stands for it.
pub(super) fn arm_fault<A: CellArm>(arm: &A) -> Option<String> {
    match ArmMonitor::status(arm) {
        ArmStatus::Faulted(f) => Some(f.to_string()),
        _ => arm.monitor_fault(),
    }
}
