//! The simulated worker: does the human's scheduled tasks for real in the physics.
//!
//! For each task it reaches into the storage, takes the block, carries it over the plate,
//! waits if the robot is in the assembly area, lowers it onto its goal, lets go and withdraws
//! to its rest pose. Every move is a minimum-jerk profile. Phase durations are drawn from the
//! task's human distributions: preparation is the time until the hand is over the area,
//! execution the time in it, completion the withdrawal. A hand cannot go faster than
//! `WorkerConfig::max_speed`, so a short draw is stretched to that.
//!
//! Offers are answered with the task's acceptance probability after a response delay, as
//! [`Answer`]s: the same feedback a real worker's buttons give.

use std::collections::VecDeque;

use k::nalgebra as na;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::human::{HandSource, HandState};
use crate::layout::{SHARED_STORAGE, Zone};
use crate::pose::Pose;
use crate::robot::motion::min_jerk;
use tandem_core::task::Block;
use tandem_core::task::{AgentIdx, Phase, TaskIdx, TaskSet};

/// What the simulated worker needs of the cell it works in. The twin implements it on the
/// physics cell; the worker itself knows no physics.
pub trait WorkerCell {
    /// The named zone of the cell's layout.
    fn zone(&self, name: &str) -> Option<&Zone>;
    /// A block's task-file description and the pose of its bottom face now.
    fn block(&self, block: usize) -> Option<(&Block, Pose)>;
    /// Moves the palm to `palm`.
    fn place_hand(&mut self, palm: &Pose);
    /// The hand takes `block` (it moves with the palm until released).
    fn grab(&mut self, block: usize);
    /// The hand lets go of what it holds.
    fn release(&mut self);
}

/// A worker's answer to an offer, as a button press gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Answer {
    pub time: f64,
    pub task: TaskIdx,
    pub accept: bool,
}

/// How far the worker is with its task.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Progress {
    pub task: TaskIdx,
    pub holding: bool,
    pub released: bool,
    /// Past its wait for the area: the worker is using it.
    pub waited: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct WorkerConfig {
    /// Where the palm waits between tasks (table frame): in front of the worker, off the table's
    /// working area.
    pub rest: [f64; 3],
    /// Height of the palm over a block's top when reaching down to it or lifting it (m).
    pub lift: f64,
    /// Gap between the palm and a block's top when it takes the block (m).
    pub clearance: f64,
    /// The fastest the palm moves on average over a segment (m/s); a minimum-jerk peak is
    /// 1.875 times that.
    pub max_speed: f64,
    /// Seconds from an offer to the answer, uniform in this range.
    pub response_delay: (f64, f64),
    /// Seconds the hand dwells to close on a block or to open.
    pub grip_time: f64,
    /// How often a worker at rest (idle, or waiting for the plate) reaches into the shared
    /// storage for no task (per minute,
    /// Poisson): the unscheduled intrusions the robot must evade. 0 means never.
    pub reaches_per_minute: f64,
    /// A person does not move their hand into a moving robot: the worker holds its hand still
    /// while the robot is nearer than this (m) and moving, and goes on once it has stood still
    /// for [`STILL_BEFORE_PASSING`]: a robot pausing between two moves is not taken for one
    /// that has stopped.
    /// `None` models a worker who never looks (the robot's evasion alone keeps the distance).
    pub keep_clear: Option<f64>,
}

impl Default for WorkerConfig {
    fn default() -> Self {
        WorkerConfig {
            rest: [0.95, -0.85, 0.25],
            lift: 0.08,
            clearance: 0.002,
            max_speed: 0.6,
            response_delay: (0.5, 2.0),
            grip_time: 0.3,
            reaches_per_minute: 0.0,
            keep_clear: Some(0.15),
        }
    }
}

/// What happens at the end of a segment.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Act {
    None,
    Grab,
    Release,
    /// Hold here until the assembly area is free of the robot.
    WaitForArea,
}

#[derive(Clone, Debug)]
struct Segment {
    to: Pose,
    duration: f64,
    then: Act,
}

#[derive(Clone, Debug)]
struct Job {
    task: TaskIdx,
    block: usize,
    /// The moves still to do; the first is under way since `started`.
    segments: VecDeque<Segment>,
    from: Pose,
    started: f64,
    /// Time allotted to each phase, drawn at the start.
    phases: [f64; 3],
    holding: bool,
    released: bool,
    /// Past the wait: the worker is using the area.
    waited: bool,
}

/// The simulated worker.
pub struct SyntheticWorker {
    set: TaskSet,
    agent: AgentIdx,
    config: WorkerConfig,
    area: Zone,
    rng: ChaCha8Rng,
    queue: VecDeque<TaskIdx>,
    offers: Vec<(f64, TaskIdx, bool)>,
    answers: Vec<Answer>,
    job: Option<Job>,
    palm: Pose,
    /// Tasks done, in order.
    pub done: Vec<TaskIdx>,
    /// An unscheduled reach into the shared storage under way.
    excursion: Option<Excursion>,
    /// Draws of the reaches, apart from the tasks' so that adding reaches leaves the task
    /// durations and answers of a seed as they were.
    reach_rng: ChaCha8Rng,
    /// Reaches started so far.
    pub reaches: u32,
    /// Ticks the worker held its hand still because the robot was close.
    pub held_ticks: u64,
    /// How long the robot has stood still, as the worker sees it (s).
    robot_still_for: f64,
    /// Offers wait for [`SyntheticWorker::answer`] (a person at the console) instead of
    /// being answered by a draw.
    answers_given: bool,
    /// Offers awaiting such an answer.
    open_offers: Vec<TaskIdx>,
}

/// What the worker sees of the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotSeen {
    /// From the hand to the nearest robot link (m).
    pub distance: f64,
    /// The fastest robot link (m/s).
    pub speed: f64,
}

/// Below this link speed (m/s) the worker takes the robot for standing still.
const ROBOT_STILL: f64 = 0.02;
/// How long (s) a robot near the hand must stand still before the worker passes it.
pub const STILL_BEFORE_PASSING: f64 = 0.5;

/// A reach into the shared storage and back, for no task.
#[derive(Clone, Debug)]
struct Excursion {
    segments: VecDeque<Segment>,
    from: Pose,
    started: f64,
}

fn interpolate(a: &Pose, b: &Pose, s: f64) -> Pose {
    let s = min_jerk(s.clamp(0.0, 1.0))[0];
    let p = a.translation.vector.lerp(&b.translation.vector, s);
    Pose::from_parts(na::Translation3::from(p), a.rotation.slerp(&b.rotation, s))
}

fn palm_at(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    Pose::from_parts(
        na::Translation3::new(x, y, z),
        na::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
    )
}

impl SyntheticWorker {
    pub fn new(
        set: &TaskSet,
        agent: AgentIdx,
        area: Zone,
        config: WorkerConfig,
        seed: u64,
    ) -> Self {
        let [x, y, z] = config.rest;
        SyntheticWorker {
            set: set.clone(),
            agent,
            area,
            rng: ChaCha8Rng::seed_from_u64(seed),
            queue: VecDeque::new(),
            offers: Vec::new(),
            answers: Vec::new(),
            job: None,
            palm: palm_at(x, y, z, std::f64::consts::FRAC_PI_2),
            config,
            done: Vec::new(),
            excursion: None,
            reach_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x07ea_c4e5),
            reaches: 0,
            held_ticks: 0,
            robot_still_for: 0.0,
            answers_given: false,
            open_offers: Vec::new(),
        }
    }

    /// A person answers the offers (through [`SyntheticWorker::answer`]); the hand still
    /// does the accepted tasks.
    pub fn with_answers_given(mut self) -> Self {
        self.answers_given = true;
        self
    }

    /// Whether `task` is offered and awaiting the person's answer.
    pub fn is_offered(&self, task: TaskIdx) -> bool {
        self.open_offers.contains(&task)
    }

    /// The person's answer to an offer, given at `now`.
    pub fn answer(&mut self, task: TaskIdx, accept: bool, now: f64) -> Result<(), String> {
        let Some(at) = self.open_offers.iter().position(|&t| t == task) else {
            return Err(format!(
                "{} is not offered to the worker now",
                self.set.tasks.get(task).map_or("?", |t| t.id.as_str())
            ));
        };
        self.open_offers.remove(at);
        self.answers.push(Answer {
            time: now,
            task,
            accept,
        });
        if accept {
            self.assign(task);
        }
        Ok(())
    }

    pub fn agent(&self) -> AgentIdx {
        self.agent
    }

    /// The executive assigns a task: it is done after those before it.
    pub fn assign(&mut self, task: TaskIdx) {
        if !self.queue.contains(&task) && self.job.as_ref().is_none_or(|j| j.task != task) {
            self.queue.push_back(task);
        }
    }

    /// The executive offers a task: the answer comes after the response delay.
    pub fn offer(&mut self, task: TaskIdx, now: f64) {
        if self.answers_given {
            if !self.open_offers.contains(&task) {
                self.open_offers.push(task);
            }
            return;
        }
        let reject = self.set.tasks[task]
            .option_for(self.agent)
            .map_or(1.0, |o| o.reject);
        let u: f64 = self.rng.random();
        let (lo, hi) = self.config.response_delay;
        let delay = if hi > lo {
            self.rng.random_range(lo..hi)
        } else {
            lo
        };
        self.offers.push((now + delay, task, u >= reject));
    }

    /// The executive takes a task back before it started.
    pub fn withdraw(&mut self, task: TaskIdx) {
        self.queue.retain(|t| *t != task);
        self.offers.retain(|(_, t, _)| *t != task);
        self.open_offers.retain(|t| *t != task);
    }

    /// Answers given since the last call.
    pub fn take_answers(&mut self) -> Vec<Answer> {
        std::mem::take(&mut self.answers)
    }

    /// The task under way: whether the block is in the hand, and whether it was let go.
    pub fn progress(&self) -> Option<Progress> {
        self.job.as_ref().map(|j| Progress {
            task: j.task,
            holding: j.holding,
            released: j.released,
            waited: j.waited,
        })
    }

    pub fn palm(&self) -> &Pose {
        &self.palm
    }

    pub fn busy(&self) -> bool {
        self.job.is_some() || !self.queue.is_empty()
    }

    /// One tick: answers due offers, starts the next task, moves the hand, takes and lets go
    /// of blocks in `cell`. `may_enter` says whether the worker may start on the area now: the
    /// robot is away from it and the blocks the task builds on are in place.
    ///
    /// `robot` is what the worker sees of the robot (last tick's); see
    /// [`WorkerConfig::keep_clear`].
    pub fn advance(
        &mut self,
        now: f64,
        dt: f64,
        cell: &mut impl WorkerCell,
        may_enter: bool,
        robot: Option<RobotSeen>,
    ) {
        let (due, later): (Vec<_>, Vec<_>) = self.offers.drain(..).partition(|(t, _, _)| *t <= now);
        self.offers = later;
        for (time, task, accept) in due {
            self.answers.push(Answer { time, task, accept });
            if accept {
                self.assign(task);
            }
        }
        // A robot that is moving near the hand is getting out of the way (it evades whenever
        // the hand is within its protective distance): wait for it. A robot standing still is
        // passed, as a person passes a machine that has stopped.
        match robot {
            Some(seen) if seen.speed <= ROBOT_STILL => self.robot_still_for += dt,
            _ => self.robot_still_for = 0.0,
        }
        let hold = robot.is_some_and(|seen| {
            (seen.speed > ROBOT_STILL || self.robot_still_for < STILL_BEFORE_PASSING)
                && self
                    .config
                    .keep_clear
                    .is_some_and(|clear| seen.distance < clear)
        });
        if hold {
            // Everything the hand does waits a tick: the moves are timed from their starts.
            self.held_ticks += 1;
            if let Some(job) = &mut self.job {
                job.started += dt;
            }
            if let Some(ex) = &mut self.excursion {
                ex.started += dt;
            }
            if self.job.is_some() || self.excursion.is_some() {
                return;
            }
        }
        // Idle, or at rest waiting for the plate, the worker may reach into the shared storage.
        let at_rest = self.job.as_ref().is_none_or(|j| {
            !j.waited
                && j.segments
                    .front()
                    .is_some_and(|s| s.then == Act::WaitForArea)
        });
        if at_rest && self.advance_excursion(now, dt, cell) {
            return;
        }
        if self.job.is_none()
            && let Some(task) = self.queue.pop_front()
        {
            // Start moving next tick: `may_enter` was judged before this task was taken up.
            self.job = self.plan(task, now, cell);
            return;
        }
        let Some(job) = &mut self.job else {
            return;
        };
        let Some(seg) = job.segments.front() else {
            self.done.push(job.task);
            self.job = None;
            return;
        };
        if seg.then == Act::WaitForArea {
            if !may_enter {
                job.started += dt;
                return;
            }
            job.segments.pop_front();
            job.started = now;
            job.waited = true;
            return;
        }
        let s = if seg.duration > 0.0 {
            (now - job.started) / seg.duration
        } else {
            1.0
        };
        self.palm = interpolate(&job.from, &seg.to, s);
        cell.place_hand(&self.palm);
        if s >= 1.0 {
            match seg.then {
                Act::Grab => {
                    cell.grab(job.block);
                    job.holding = true;
                }
                Act::Release => {
                    cell.release();
                    job.holding = false;
                    job.released = true;
                }
                Act::None | Act::WaitForArea => {}
            }
            job.from = seg.to;
            job.started = now;
            job.segments.pop_front();
        }
    }

    /// An idle worker's unscheduled reach into the shared storage: started at random (a
    /// Poisson process of `reaches_per_minute`), to a point above the bricks there, a dwell,
    /// and back to rest. Returns whether the hand is on such a reach (tasks wait for its end).
    fn advance_excursion(&mut self, now: f64, dt: f64, cell: &mut impl WorkerCell) -> bool {
        if self.excursion.is_none() {
            let rate = self.config.reaches_per_minute / 60.0;
            if rate.is_nan()
                || rate <= 0.0
                || (self.job.is_none() && !self.queue.is_empty())
                || self.reach_rng.random::<f64>() >= rate * dt
            {
                return false;
            }
            let Some(zone) = cell.zone(SHARED_STORAGE) else {
                return false;
            };
            let (lo, hi) = (zone.min, zone.max);
            // Over the bricks, not over the robot's base at the zone's inner edge.
            let x = self
                .reach_rng
                .random_range((lo[0] + 0.09).min(hi[0] - 0.03)..hi[0] - 0.02);
            let y = self.reach_rng.random_range(lo[1] + 0.02..hi[1] - 0.02);
            // Above the bricks that lie there (at most 0.05 m tall), as a careful hand would.
            let z = self.reach_rng.random_range(0.10..0.16);
            let target = palm_at(x, y, z, std::f64::consts::FRAC_PI_2);
            let [rx, ry, rz] = self.config.rest;
            let rest = palm_at(rx, ry, rz, std::f64::consts::FRAC_PI_2);
            let travel = (target.translation.vector - self.palm.translation.vector).norm()
                / self.config.max_speed
                * self.reach_rng.random_range(1.0..1.5);
            let dwell = self.reach_rng.random_range(0.5..1.5);
            let back = (rest.translation.vector - target.translation.vector).norm()
                / self.config.max_speed
                * self.reach_rng.random_range(1.0..1.5);
            let segment = |to: Pose, duration: f64| Segment {
                to,
                duration,
                then: Act::None,
            };
            self.excursion = Some(Excursion {
                segments: VecDeque::from([
                    segment(target, travel),
                    segment(target, dwell),
                    segment(rest, back),
                ]),
                from: self.palm,
                started: now,
            });
            self.reaches += 1;
        }
        let Some(ex) = &mut self.excursion else {
            return false;
        };
        let Some(seg) = ex.segments.front() else {
            self.excursion = None;
            return false;
        };
        let s = ((now - ex.started) / seg.duration.max(1e-9)).min(1.0);
        self.palm = interpolate(&ex.from, &seg.to, s);
        cell.place_hand(&self.palm);
        if s >= 1.0 {
            ex.from = seg.to;
            ex.started = now;
            ex.segments.pop_front();
        }
        true
    }

    /// The moves for `task`, timed from its drawn phase durations.
    fn plan(&mut self, task: TaskIdx, now: f64, cell: &impl WorkerCell) -> Option<Job> {
        let t = &self.set.tasks[task];
        let block = t.block?;
        let option = t.option_for(self.agent)?;
        let phases = [
            option.duration[Phase::Preparation.index()].sample(&mut self.rng),
            option.duration[Phase::Execution.index()].sample(&mut self.rng),
            option.duration[Phase::Completion.index()].sample(&mut self.rng),
        ];
        let (spec, bottom) = cell.block(block)?;
        let height = spec.size[2];
        let (_, _, yaw) = bottom.rotation.euler_angles();
        let b = bottom.translation.vector;
        let top = b.z + height;
        // The palm centre sits half its thickness above its underside.
        let palm_half = 0.015;
        let grasp_z = top + self.config.clearance + palm_half;
        let above = palm_at(b.x, b.y, grasp_z + self.config.lift, yaw);
        let grasp = palm_at(b.x, b.y, grasp_z, yaw);
        // The palm relative to the block stays as taken; put the block on its goal.
        let in_hand = bottom.inverse() * grasp;
        let [gx, gy, gz, gyaw] = spec.goal;
        let goal_bottom = palm_at(gx, gy, gz + 0.001, gyaw);
        let place = goal_bottom * in_hand;
        let area_top = self.area.max[2];
        let over = Pose::from_parts(
            na::Translation3::new(place.translation.x, place.translation.y, area_top + 0.05),
            place.rotation,
        );
        let [rx, ry, rz] = self.config.rest;
        let rest = palm_at(rx, ry, rz, std::f64::consts::FRAC_PI_2);
        let grip = self.config.grip_time;
        let dist = |a: &Pose, b: &Pose| (b.translation.vector - a.translation.vector).norm();
        // The legs of each phase, each at least as long as the hand's top speed allows; the
        // rest of the phase's draw is shared out by length.
        let legs = |poses: &[(Pose, Act)], from: Pose, budget: f64| -> Vec<Segment> {
            let mut prev = from;
            let lengths: Vec<f64> = poses
                .iter()
                .map(|(p, _)| {
                    let d = dist(&prev, p);
                    prev = *p;
                    d
                })
                .collect();
            let total: f64 = lengths.iter().sum::<f64>().max(1e-9);
            let dwell: f64 = poses
                .iter()
                .filter(|(_, a)| matches!(a, Act::Grab | Act::Release))
                .count() as f64
                * grip;
            let moving = (budget - dwell).max(0.0);
            let mut out = Vec::new();
            for ((p, act), len) in poses.iter().zip(lengths) {
                let fastest = len / self.config.max_speed;
                let duration = (moving * len / total).max(fastest).max(0.05);
                out.push(Segment {
                    to: *p,
                    duration,
                    then: Act::None,
                });
                if matches!(act, Act::Grab | Act::Release) {
                    out.push(Segment {
                        to: *p,
                        duration: grip,
                        then: *act,
                    });
                }
            }
            out
        };
        let mut segments = VecDeque::new();
        // Wait where the hand is until the wall is ready for the block and the robot is away
        // from the plate; then take the block, lift it and carry it over the plate. The worker
        // has the area from then until its hand leaves it: it does not wait with a block in
        // hand next to the robot.
        let prep = legs(
            &[
                (above, Act::None),
                (grasp, Act::Grab),
                (above, Act::None),
                (over, Act::None),
            ],
            self.palm,
            phases[0],
        );
        segments.push_back(Segment {
            to: self.palm,
            duration: 0.0,
            then: Act::WaitForArea,
        });
        segments.extend(prep);
        segments.extend(legs(
            &[(place, Act::Release), (over, Act::None)],
            over,
            phases[1],
        ));
        segments.extend(legs(&[(rest, Act::None)], over, phases[2]));
        Some(Job {
            task,
            block,
            segments,
            from: self.palm,
            started: now,
            phases,
            holding: false,
            released: false,
            waited: false,
        })
    }

    /// The phase durations drawn for the task under way.
    pub fn drawn_phases(&self) -> Option<[f64; 3]> {
        self.job.as_ref().map(|j| j.phases)
    }
}

impl HandSource for SyntheticWorker {
    /// The simulated hand is always known: it is the cell's own model.
    fn sample(&mut self, _t: f64) -> HandState {
        HandState::Known(self.palm)
    }
}
