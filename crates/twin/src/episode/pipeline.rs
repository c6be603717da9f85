//! The episode as a pipeline: one [`Episode`] holds every part of the cell, and each control
//! tick runs the same stages in the same order, each a method of its own that takes what it
//! needs:
//!
//! 1. [`observe`](Episode::observe): the scene for the skills, and the task state the physics
//!    shows (the robot's and the worker's phases, presses and answers) as events;
//! 2. [`decide`](Episode::decide): the executive takes the events and gives commands, which
//!    reach the robot's blackboard and the worker;
//! 3. [`pace`](Episode::pace): hold simulated time to wall time, when asked;
//! 4. [`move_worker`](Episode::move_worker): the simulated worker's hand;
//! 5. [`sense_hand`](Episode::sense_hand): the hand's pose into the cell, and its distance to
//!    the robot;
//! 6. [`judge_safety`](Episode::judge_safety): speed and separation, and the evade flag on
//!    the blackboard;
//! 7. [`tick_tree`](Episode::tick_tree): the behavior tree runs the skills on the arm;
//! 8. [`step_physics`](Episode::step_physics): the arm drives the cell, rapier steps, the arm
//!    senses the cell;
//! 9. [`check_arm`](Episode::check_arm): a faulted arm ends the episode;
//! 10. [`record`](Episode::record): the tick to the telemetry.
//!
//! The simulated arm and a mirrored external arm run through this same loop: `A` is either.

use std::time::Instant;

use rand::{RngExt as _, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tandem_agents::bt::{Blackboard, RobotTree};
use tandem_agents::human::HandState;
use tandem_agents::human::synthetic::{RobotSeen, SyntheticWorker};
use tandem_agents::robot::driver::{DriverError, GripperStatus, MotionStatus};
use tandem_agents::robot::kinematics::{self, RobotModel};
use tandem_agents::robot::panda;
use tandem_core::executive::job::Status;
use tandem_core::executive::{Cobos, CobosConfig, Event, Executive, Timed, journal};
use tandem_core::task::{AgentIdx, TaskSet};

use super::people::{self, People, predecessors_placed};
use super::report::{TwinReport, arm_fault};
use super::{Human, TwinConfig, TwinError};
use crate::arm::CellArm;
use crate::live_worker::LiveWorker;
use crate::observer::Observer;
use crate::safety;
use crate::skills::{OutOfReach, RobotSkills, Scene};
use crate::speed_bound::{Part, PlannedSpeed, SpeedBound};
use crate::telemetry::{ExecutiveView, Telemetry, TickView};
use crate::world::cell::{ASSEMBLY_AREA, SHARED_STORAGE};
use crate::world::{Cell, CellLayout, Zone, convert};

/// Whether the loop goes on after a tick.
enum Flow {
    Continue,
    Stop,
}

/// What the hand stages found this tick, for the record.
#[derive(Default)]
struct HandTick {
    state: Option<HandState>,
    separation: Option<f64>,
    /// The speed scale commanded, and the protective distance at the robot's speed (m).
    scale: Option<f64>,
    protective: Option<f64>,
}

/// Every part of one episode in the physics cell, and what carries from tick to tick.
struct Episode<'a, A: CellArm> {
    config: TwinConfig,
    /// The job as this episode plans it (a robot-only job sees only the robot).
    set: TaskSet,
    robot: AgentIdx,
    cell: Cell,
    skills: RobotSkills<A>,
    observer: Observer,
    tree: RobotTree,
    bb: Blackboard,
    executive: Executive,
    journal: Option<journal::JournalWriter>,
    monitor: safety::Monitor,
    /// The robot's speed on what is left of its motion, for the monitor (`None`: unknown).
    speed_bound: Option<SpeedBound>,
    people: People<'a>,
    /// The assembly area and the shared storage, as the layout names them.
    area: Zone,
    shared: Zone,
    /// Over the plate, up to where a hand or the robot's TCP reaches before it comes down:
    /// one agent keeps out of it while the other is in it.
    approach: Zone,
    /// Events for the executive's next update.
    pending: Vec<Timed>,
    next_update: f64,
    done_at: Option<f64>,
    steps: u64,
    report: TwinReport,
    wall: Instant,
    /// The hand was within the clearance of the robot at rest last tick.
    walked_in: bool,
    /// Since when the monitor has held the robot (speed scale zero, no evasion).
    held_since: Option<f64>,
}

/// Runs one episode on the arm that `make_arm` puts into the cell.
pub(super) fn run<A: CellArm>(
    set: &TaskSet,
    config: &TwinConfig,
    human: Human<'_>,
    telemetry: &mut dyn Telemetry,
    make_arm: impl FnOnce(&mut Cell, [f64; panda::DOF]) -> Result<A, DriverError>,
) -> Result<TwinReport, TwinError> {
    let mut episode = Episode::new(set, config, human, make_arm)?;
    telemetry.start(&episode.set, &episode.cell);
    while let Flow::Continue = episode.tick(telemetry)? {}
    Ok(episode.finish(telemetry))
}

/// The blocks of `set` that the robot cannot lay from where the file puts them, each with the
/// end out of its reach: the check an episode makes before any physics, for every block.
pub fn out_of_reach(
    set: &TaskSet,
    config: &TwinConfig,
) -> Result<Vec<(usize, OutOfReach)>, TwinError> {
    let mut cell = Cell::new(&RobotModel::panda(), set, CellLayout::default(), config.dt)?;
    let arm = crate::sim_arm::SimArm::new(&mut cell, config.skills.home)?;
    let mut skills = skills_for(arm, set, config);
    Ok((0..set.blocks.len())
        .filter_map(|b| skills.check_reach(b).err().map(|e| (b, e)))
        .collect())
}

/// The robot's skills on `arm` for the blocks of `set`, their random state seeded by the
/// episode's seed.
fn skills_for<A: CellArm>(arm: A, set: &TaskSet, config: &TwinConfig) -> RobotSkills<A> {
    RobotSkills::new(
        arm,
        set.blocks.clone(),
        config.skills.clone(),
        config.dt,
        config.seed ^ 0x005e_ed1c,
    )
}

/// The job as the episode plans it, and its agents: a robot-only episode plans a one-agent
/// job, and every task must allow the robot. Block starts are jittered by the seed.
fn job_for(
    set: &TaskSet,
    config: &TwinConfig,
    has_human: bool,
) -> Result<(TaskSet, AgentIdx, Option<AgentIdx>), TwinError> {
    let robot = set.agent_index("robot").ok_or(TwinError::NoRobot)?;
    if let Some(t) = set.tasks.iter().find(|t| t.block.is_none()) {
        return Err(TwinError::NoBlock { task: t.id.clone() });
    }
    let mut set = set.clone();
    let human_agent = match has_human {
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
    Ok((set, robot, human_agent))
}

/// The executive's journal, when the config asks for one.
fn open_journal(
    config: &TwinConfig,
    set: &TaskSet,
    policy: &CobosConfig,
) -> Result<Option<journal::JournalWriter>, TwinError> {
    let Some(path) = &config.journal else {
        return Ok(None);
    };
    let header = journal::Header {
        format: journal::FORMAT.into(),
        world: "twin".into(),
        seed: config.seed,
        // Invariant: the default estimate is the mean, which a journal carries.
        policy: journal::PolicySpec::of(policy).expect("a mean estimate"),
        task_set: tandem_core::task::to_toml(set),
    };
    Ok(Some(journal::JournalWriter::create(path, header, set)?))
}

impl<'a, A: CellArm> Episode<'a, A> {
    fn new(
        set: &TaskSet,
        config: &TwinConfig,
        human: Human<'a>,
        make_arm: impl FnOnce(&mut Cell, [f64; panda::DOF]) -> Result<A, DriverError>,
    ) -> Result<Self, TwinError> {
        let live_human = matches!(human, Human::Live(..));
        let (hand, worker_config, buttons) = match human {
            Human::Absent => (None, None, None),
            Human::Hand(h) => (Some(h), None, None),
            Human::Worker(w) => (None, Some(w), None),
            Human::Played(w, b) => (None, Some(w), Some(b)),
            Human::Live(h, b) => (Some(h), None, Some(b)),
        };
        let file = set;
        let (set, robot, human_agent) =
            job_for(file, config, worker_config.is_some() || live_human)?;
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
        let worker = match (worker_config, human_agent) {
            (Some(w), Some(agent)) => {
                let w =
                    SyntheticWorker::new(&set, agent, area.clone(), w, config.seed ^ 0x0077_0e4e);
                Some(if buttons.is_some() {
                    w.with_answers_given()
                } else {
                    w
                })
            }
            _ => None,
        };
        let live = human_agent.filter(|_| live_human).map(LiveWorker::new);
        let arm = make_arm(&mut cell, config.skills.home)?;
        // Built with the hand open, so the fingers' reach is their largest.
        let speed_bound = SpeedBound::new(&cell, kinematics::Arm::panda());
        let mut skills = skills_for(arm, &set, config);
        for task in set.tasks.iter().filter(|t| t.option_for(robot).is_some()) {
            if let Some(block) = task.block {
                // Said with the file's position, not the episode's jittered one.
                skills
                    .check_reach(block)
                    .map_err(|e| OutOfReach::at(&file.blocks[block], e.end))?;
            }
        }
        // Each re-plan ends on its node limit, so plans do not depend on the machine; the wall
        // budget is only a safety cap (the journal says which of the two ended each solve).
        let policy_config = CobosConfig {
            node_limit: Some(tandem_core::executive::cobos::NODE_LIMIT),
            budget: tandem_core::executive::cobos::WALL_CAP,
            ..CobosConfig::default()
        };
        let journal = open_journal(config, &set, &policy_config)?;
        let executive = Executive::new(set.clone(), Box::new(Cobos::new(policy_config)));
        let approach = Zone::new(
            "assembly_approach",
            [area.min[0] - 0.05, area.min[1] - 0.05, area.min[2]],
            [area.max[0] + 0.05, area.max[1] + 0.05, 0.35],
        );
        Ok(Episode {
            config: config.clone(),
            report: TwinReport {
                tasks_total: set.tasks.len(),
                ..TwinReport::default()
            },
            observer: Observer::new(&set, area.clone()),
            set,
            robot,
            cell,
            skills,
            tree: RobotTree::default_robot(),
            bb: Blackboard::new(),
            executive,
            journal,
            monitor: safety::Monitor::new(config.safety.clone()),
            speed_bound,
            people: People {
                hand,
                worker,
                live,
                buttons,
                awaiting_done: Vec::new(),
                seen: None,
            },
            area,
            shared,
            approach,
            pending: Vec::new(),
            next_update: 0.0,
            done_at: None,
            steps: 0,
            wall,
            walked_in: false,
            held_since: None,
        })
    }

    fn now(&self) -> f64 {
        self.steps as f64 * self.config.dt
    }

    /// One control tick: the stages in order.
    fn tick(&mut self, telemetry: &mut dyn Telemetry) -> Result<Flow, TwinError> {
        let now = self.now();
        let tcp = self.observe(now);
        self.decide(now, telemetry)?;
        if let Flow::Stop = self.check_end(now) {
            return Ok(Flow::Stop);
        }
        self.pace(now);
        self.move_worker(now, tcp);
        let mut hand = self.sense_hand(now);
        self.judge_safety(now, &mut hand);
        self.tick_tree();
        self.step_physics(now);
        if let Flow::Stop = self.check_arm(now, telemetry)? {
            return Ok(Flow::Stop);
        }
        self.record(telemetry, tcp, &hand);
        Ok(Flow::Continue)
    }

    /// Perception for the skills, and the task state the physics shows, as events. Returns the
    /// TCP as the physics has it (the observer watches the cell, not the plan).
    fn observe(&mut self, now: f64) -> [f64; 3] {
        self.skills.scene = Scene {
            blocks: (0..self.cell.blocks.len())
                .filter_map(|b| self.cell.block_pose(b))
                .collect(),
            // The robot does not enter while the worker's hand is in the assembly area, nor
            // before the blocks its task builds on are placed.
            area_free: self.people.leave_area(&self.approach)
                && self
                    .bb
                    .current()
                    .is_none_or(|d| predecessors_placed(&self.set, self.executive.job(), d.task)),
            area_claimed: self.people.claim_area(&self.approach),
        };
        let tcp = self
            .cell
            .robot
            .link_pose(panda::TCP_LINK, &self.cell.physics)
            .map(|p| convert::vec_from_physics(p.translation))
            .unwrap_or([0.0; 3]);
        let work = self.skills.work();
        self.pending.extend(
            self.observer
                .observe(now, &self.cell, self.robot, work, tcp),
        );
        let ask_now = self.people.listen(
            now,
            &self.set,
            self.executive.job(),
            &mut self.cell,
            &mut self.observer,
            &self.area,
            &mut self.pending,
        );
        if ask_now {
            self.next_update = now;
        }
        tcp
    }

    /// The executive's update, when events wait or its period is up; its commands go to the
    /// robot's blackboard and the worker, and its state to the telemetry.
    fn decide(&mut self, now: f64, telemetry: &mut dyn Telemetry) -> Result<(), TwinError> {
        if self.pending.is_empty() && now < self.next_update {
            return Ok(());
        }
        let events = std::mem::take(&mut self.pending);
        let logged_before = self.executive.log().len();
        let decision = self.executive.update(now, &events)?;
        if let Some(j) = &mut self.journal {
            j.update(now, &events, &decision)?;
        }
        for c in &decision.commands {
            people::dispatch(
                c,
                self.robot,
                &self.set,
                &mut self.bb,
                &mut self.observer,
                self.people.worker.as_mut(),
                self.people.live.as_mut(),
                &mut self.pending,
                now,
            );
        }
        let wake = decision.wake_at.unwrap_or(f64::INFINITY);
        self.next_update = (now + self.config.executive_period).min(wake.max(now + self.config.dt));
        let stats = self.executive.policy().stats();
        if self.report.planned_makespan_s.is_none() {
            self.report.planned_makespan_s = stats.first_makespan;
        }
        let new_entries: Vec<(f64, String)> = self.executive.log()[logged_before..]
            .iter()
            .map(|l| {
                (
                    l.time,
                    tandem_core::executive::Describe(&self.set, l).to_string(),
                )
            })
            .collect();
        telemetry.executive(&ExecutiveView {
            time: now,
            step: self.steps,
            set: &self.set,
            job: self.executive.job(),
            plan: self.executive.policy().plan(),
            tick: self.executive.policy().tick(),
            stats: &stats,
            new_entries: &new_entries,
            awaiting_done: &self.people.awaiting_done,
        });
        Ok(())
    }

    /// The episode ends a linger after the job is done, or at the time limit.
    fn check_end(&mut self, now: f64) -> Flow {
        if self.executive.job().all_done() && self.done_at.is_none() {
            self.done_at = Some(now);
        }
        if self.done_at.is_some_and(|t| now >= t + self.config.linger) {
            return Flow::Stop;
        }
        if now >= self.config.max_time {
            self.report.timed_out = true;
            self.skills.arm.stop();
            return Flow::Stop;
        }
        Flow::Continue
    }

    /// Keeps simulated time from running ahead of wall time times the pace, when one is set.
    fn pace(&self, now: f64) {
        if let Some(speed) = self.config.pace
            && self.steps.is_multiple_of(10)
        {
            let ahead = now / speed - self.wall.elapsed().as_secs_f64();
            if ahead > 0.0 {
                std::thread::sleep(std::time::Duration::from_secs_f64(ahead));
            }
        }
    }

    /// The simulated worker's move: it may start on the area when the TCP is out of the
    /// approach and the bricks its task builds on are placed.
    fn move_worker(&mut self, now: f64, tcp: [f64; 3]) {
        let (set, job, approach) = (&self.set, self.executive.job(), &self.approach);
        let may_enter = |task: Option<usize>| {
            !approach.contains(tcp) && task.is_none_or(|t| predecessors_placed(set, job, t))
        };
        self.people
            .move_worker(now, self.config.dt, &mut self.cell, may_enter);
    }

    /// The hand's pose this tick, into the cell, and its distance to the robot; what the worker
    /// will see of the robot next tick; the closest approach so far.
    fn sense_hand(&mut self, now: f64) -> HandTick {
        let Some(source) = self.people.hand_source() else {
            return HandTick::default();
        };
        let state = source.sample(now);
        match &state {
            HandState::Known(p) => self.cell.place_hand(p),
            HandState::Unknown(_) => self.report.hand_unknown_ticks += 1,
            HandState::Gone => {
                self.cell.remove_hand();
                self.report.worker_left_at.get_or_insert(now);
            }
        }
        if let Some(l) = self.people.live.as_mut() {
            l.palm = state.pose().map(|p| p.translation.vector.into());
        }
        let closest = self.cell.hand_separation();
        let separation = closest.as_ref().map(|s| s.distance);
        self.people.seen = separation.map(|distance| RobotSeen {
            distance,
            speed: self.cell.link_speed(),
        });
        if let Some(sep) = &closest
            && self
                .report
                .min_separation_m
                .is_none_or(|m| sep.distance < m)
        {
            self.report.min_separation_m = Some(sep.distance);
            self.report.min_separation_at = Some((now, sep.link.clone()));
        }
        HandTick {
            state: Some(state),
            separation,
            ..HandTick::default()
        }
    }

    /// Speed and separation: the speed scale for the arm, the evade flag on the blackboard
    /// for the tree's evade branch, and the robot's time evading, stopped and slowed.
    fn judge_safety(&mut self, now: f64, hand: &mut HandTick) {
        let Some(state) = &hand.state else {
            return;
        };
        let dt = self.config.dt;
        let robot_speed = self.cell.robot_speed();
        let gripper_moving = self.skills.arm.gripper().status == GripperStatus::Moving;
        let planned = self
            .speed_bound
            .as_mut()
            .and_then(|b| b.planned(self.skills.arm.motion_ahead(), gripper_moving));
        let parts = match (&self.speed_bound, &planned) {
            (Some(bound), Some(planned)) => self.judged_parts(bound, planned),
            _ => Vec::new(),
        };
        // The evade mode evades for a hand anywhere in the shared storage, as it always has.
        let needs_shared =
            self.monitor.params.mode == safety::SafetyMode::Evade || self.needs_shared();
        let verdict = self.monitor.update(
            now,
            dt,
            &safety::Sensed {
                hand: state,
                separation: hand.separation,
                robot_speed,
                planned,
                parts: &parts,
                link_speed: self.cell.link_speed(),
                shared: &self.shared,
                needs_shared,
            },
        );
        hand.scale = Some(verdict.scale);
        hand.protective = Some(verdict.protective);
        self.skills.arm.set_speed_scale(verdict.scale);
        self.bb.human_near = verdict.evade.is_some();
        let r = &mut self.report;
        if self.bb.human_near {
            r.robot_evading_s += dt;
        }
        // Stopped and slowed count while a motion is under way: a robot at rest with nothing to
        // do is idle, not held.
        if matches!(self.skills.arm.motion(), MotionStatus::Moving { .. }) {
            if verdict.scale <= 0.0 {
                r.robot_stopped_s += dt;
            } else if verdict.scale < 1.0 {
                r.robot_slowed_s += dt;
            }
        }
        match (verdict.evade, r.evasions.last_mut()) {
            (Some(_), Some(last)) if last.1 >= now - 1.5 * dt => last.1 = now,
            (Some(why), _) => r.evasions.push((now, now, format!("{why:?}"))),
            (None, _) => {}
        }
        // Within the clearance, a moving robot is a failure of the monitor; a robot at rest
        // was walked into, which is the hand's doing, and is counted apart. A robot the
        // monitor holds (its speed scale at zero since the last tick, so the arm's target
        // stands still and nothing of the evade branch runs) is at rest as a protective stop
        // means it: what moves it then is a push from outside (the brick the worker holds),
        // and that is counted too (`pushed_while_held_s`).
        let stopped = verdict.scale <= 0.0 && !self.bb.human_near;
        let held = stopped && self.held_since.is_some_and(|t| t < now);
        self.held_since = match stopped {
            true => self.held_since.or(Some(now)),
            false => None,
        };
        if let Some(d) = hand.separation {
            let still = robot_speed <= self.monitor.params.rest_speed;
            let at_rest = still || held;
            if held && !still && d < safety::CLEARANCE {
                r.pushed_while_held_s += dt;
            }
            if !at_rest && r.min_separation_moving_m.is_none_or(|m| d < m) {
                r.min_separation_moving_m = Some(d);
            }
            let inside = d < safety::CLEARANCE && at_rest;
            if inside {
                if !self.walked_in {
                    r.walk_ins += 1;
                }
                r.walk_in_s += dt;
            }
            self.walked_in = inside;
        }
    }

    /// Each part of the robot with its distance to the hand and its speed bound, for the
    /// monitor. Distances start as the boxes' gaps (lower bounds, so the scale they allow is
    /// never too high); the parts are then made exact in the order of the scale they allow,
    /// until no part left could allow less than the exact ones: those set the scale.
    fn judged_parts(&self, bound: &SpeedBound, planned: &PlannedSpeed) -> Vec<Part> {
        let Some(gaps) = self.cell.collider_gaps() else {
            return Vec::new();
        };
        let mut parts = bound.parts(planned, &gaps);
        let params = &self.monitor.params;
        let law = |p: &Part| params.part_scale(p.distance, p.speed, planned.ahead);
        let mut order: Vec<(f64, usize)> = parts.iter().map(law).zip(0..).collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut exact = f64::INFINITY;
        for (lower, i) in order {
            if lower >= exact || lower >= 1.0 {
                break;
            }
            let d = bound
                .colliders_of(i)
                .map(|c| self.cell.collider_distance(c))
                .fold(f64::INFINITY, f64::min);
            parts[i].distance = d;
            exact = exact.min(law(&parts[i]));
        }
        parts
    }

    /// Whether the robot's current task takes its brick from the shared storage and has not
    /// taken it yet: a hand there is then in the robot's way.
    fn needs_shared(&self) -> bool {
        let Some(due) = self.bb.current() else {
            return false;
        };
        let start = self.set.tasks[due.task]
            .block
            .and_then(|b| self.set.blocks.get(b))
            .map(|b| [b.start[0], b.start[1], b.start[2]]);
        let loaded = self
            .skills
            .work()
            .is_some_and(|w| w.task == due.task && (w.loaded || w.released));
        !loaded && start.is_some_and(|p| self.shared.contains(p))
    }

    /// The behavior tree runs the skills on the arm for one period.
    fn tick_tree(&mut self) {
        self.skills.advance_clock(self.config.dt);
        self.tree
            .tick(&mut self.skills, &mut self.bb, self.config.dt);
    }

    /// The arm drives the cell's robot, rapier steps, and the arm senses the result.
    fn step_physics(&mut self, now: f64) {
        self.skills.arm.drive(&mut self.cell, now);
        self.cell.step();
        self.skills.arm.sense_cell(&self.cell);
        self.steps += 1;
    }

    /// A fault, a lost connection, or a twin that lost the arm: stop, and say why. The task
    /// the robot was doing is reported failed first, so the executive re-plans it as it would
    /// any failure, and the journal and the recording have that update.
    fn check_arm(&mut self, now: f64, telemetry: &mut dyn Telemetry) -> Result<Flow, TwinError> {
        let Some(why) = arm_fault(&self.skills.arm) else {
            return Ok(Flow::Continue);
        };
        self.skills.arm.stop();
        let mut why = format!("at {now:.3} s the arm stopped: {why}");
        let job = self.executive.job();
        let running = (0..self.set.tasks.len()).find(
            |&t| matches!(job.task(t).status, Status::Running { agent, .. } if agent == self.robot),
        );
        if let Some(task) = running {
            self.pending.push(Timed {
                time: now,
                event: Event::Failed {
                    task,
                    agent: self.robot,
                },
            });
            self.next_update = now;
            self.decide(now, telemetry)?;
            why.push_str(&format!("; its task {} failed", self.set.tasks[task].id));
        }
        telemetry.stopped(now, &why);
        self.report.stopped = Some(why);
        Ok(Flow::Stop)
    }

    /// The tick, after the physics step, to the telemetry.
    fn record(&self, telemetry: &mut dyn Telemetry, tcp: [f64; 3], hand: &HandTick) {
        telemetry.tick(&TickView {
            time: self.now(),
            step: self.steps,
            cell: &self.cell,
            tcp,
            separation: hand.separation,
            speed_scale: hand.scale.unwrap_or(1.0),
            protective_distance: hand.protective,
            hand: hand.state.as_ref(),
            evading: self.bb.human_near,
            joint_limit_use: self.skills.arm.limit_use().max(),
        });
    }

    /// The report, once the loop has ended.
    fn finish(mut self, telemetry: &mut dyn Telemetry) -> TwinReport {
        let sim_time = self.now();
        telemetry.finish(sim_time);
        let mut report = std::mem::take(&mut self.report);
        report.wall_s = self.wall.elapsed().as_secs_f64();
        report.sim_time_s = sim_time;
        report.real_time_factor = report.sim_time_s / report.wall_s.max(1e-9);
        report.note_job(&self.set, &self.executive);
        report.note_blocks(&self.cell, &self.observer);
        report.note_arm(&self.skills);
        if let Some(source) = self.people.hand.as_deref_mut() {
            report.hand_notes = source.take_notes();
        }
        if let Some(w) = &self.people.worker {
            report.worker_reaches = w.reaches;
            report.worker_held_ticks = w.held_ticks;
        }
        report
    }
}
