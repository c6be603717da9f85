//! CoBOS: dispatch from an exact schedule that is re-planned online (paper, section III).
//!
//! The plan is re-solved, warm-started from the last one, whenever it may have become wrong:
//! there is no plan yet, an agent is idle while a task is available, a task was rejected or
//! undone, an agent started a task the plan gave someone else, or (optionally) a phase ran past
//! its planned end. Each solve has a latency budget; when it yields no schedule, the last plan
//! is kept if it is still valid, and otherwise a greedy plan in the last plan's order is used.
//! An idle agent takes the first available task of its own plan, early if it can.

use std::collections::VecDeque;
use std::time::Duration;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::scheduler::exact::ExactSearch;
use crate::scheduler::{
    AutoSolver, Ended, Estimate, OBJECTIVE_SCALE, Observed, PlanParams, Problem, Schedule,
    SolveSettings, Solver, repair, validate,
};
use crate::task::{AgentIdx, Duration as PhaseDuration, TaskIdx, TaskOption, TaskSet};

use super::future::{self, Choice};
use super::{Decision, Event, JobState, PlanStats, Policy, Status};

/// How an idle agent picks from its plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Dispatch {
    /// The first task of its own plan that is available, started as early as it can (the
    /// paper's rule).
    FirstAvailable,
    /// Among the first `candidates` available tasks of its own plan, the one whose sampled
    /// futures finish soonest on average: each candidate is started now in `samples` duration
    /// draws (the same draws for every candidate), and the rest of the job is played out as
    /// [`CobosConfig::future`] says. Ties keep the plan's choice.
    Rollout {
        samples: usize,
        candidates: usize,
        /// Leave the plan's choice only for a mean gain of more than this many ticks.
        margin: f64,
    },
}

/// The most combinations of alternatives that agents choosing together score
/// ([`CobosConfig::joint`]): two agents with six candidates and waiting each make 49. Beyond
/// it (three or more agents idle at once), they choose in turn.
pub const MAX_JOINT: usize = 64;

/// The default node limit of a re-plan: what ends a solve, so that plans do not depend on the
/// machine (the paper's cases need at most a few thousand nodes to prove a plan).
pub const NODE_LIMIT: u64 = 10_000;
/// The default wall-clock cap of a re-plan: only a safety net behind [`NODE_LIMIT`]; a solve it
/// stops is counted ([`super::PlanStats::wall_capped`]) and journalled.
pub const WALL_CAP: Duration = Duration::from_secs(10);
/// The wall-clock cap of a replayed solve: a replay ends each solve where the journal says it
/// ended (its node limit, or the node the clock stopped it at), so the clock must not stop it
/// first, on however slow or loaded a machine.
pub const REPLAY_WALL_CAP: Duration = Duration::from_secs(3600);

/// How one solve ended: the solver that ran, what stopped it and at which node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SolveEnd {
    pub solver: &'static str,
    pub ended: Ended,
    /// The node the search stopped at (its last node when it ran to its end).
    pub nodes: u64,
}

#[derive(Clone, Debug)]
pub struct CobosConfig {
    /// The policy's name in logs and tables.
    pub name: String,
    /// Objective weight, tick and duration estimate of every solve.
    pub params: PlanParams,
    /// Wall-clock budget of one re-plan: a safety cap behind `node_limit`.
    pub budget: Duration,
    /// Deterministic work budget of one re-plan (search nodes): what ends a solve, so that
    /// results are the same on every machine.
    pub node_limit: Option<u64>,
    /// Re-plan when a phase runs past its planned end.
    pub replan_on_overrun: bool,
    pub dispatch: Dispatch,
    /// Seeds the duration draws of [`Dispatch::Rollout`].
    pub rollout_seed: u64,
    /// Plan as the CoBOS authors' planner does (`cobos-paper` only; see [`AuthorsModel`]).
    pub authors: Option<AuthorsModel>,
    /// Whether an agent may start a task before the plan's start for it ([`Hold`]).
    pub hold: Hold,
    /// With the mean estimate: plan a phase under way at its mean given how long it has lasted
    /// ([`Duration::mean_beyond`](crate::task::Duration::mean_beyond)), not at its plain
    /// mean. A phase that has run long is likely in its mixture's long mode, and the plan
    /// says so before the phase overruns.
    pub elapsed: bool,
    /// How the rollout plays a sampled future out ([`Future`]).
    pub future: Future,
    /// In the cell's futures (`future=world`): the agents idle at a decision choose together,
    /// every combination of their alternatives scored in the same futures. Otherwise they
    /// choose in the executive's priority order, each supposing that the coworkers after it
    /// follow their plans.
    pub joint: bool,
    /// In the cell's futures: each sample also draws the answers of an agent that may
    /// decline a task, so that a start that may be declined is charged what a rejection
    /// costs. Otherwise every offer is accepted in the futures.
    pub answers: bool,
}

/// How [`Dispatch::Rollout`] plays out the rest of the job in each sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Future {
    /// Laid out greedily in the plan's order, each task as early as the plan's resources
    /// allow (a task no earlier than its predecessors start).
    #[default]
    Plan,
    /// As the cell runs it ([`super::future`]): each agent starts the first available task of
    /// its own plan when it is free, and each start takes its turn in the area by the
    /// reservation rule, by the sampled durations. The cell fixes a task's turn in the area
    /// when the task starts, which a layout in the plan's order does not know; played out by
    /// the cell's rules, a future charges an early start the turns it really takes (`cobos`'s
    /// default; docs/study.md measures both).
    World,
}

/// When an agent holds back a task that the plan starts later.
///
/// A plan's starts are just in time for its estimates, and starting as early as possible wins
/// when durations are uncertain. But the world fixes a task's turn in the area when the task
/// starts (the authors' rule), so an early start can take the area ahead of a coworker's task
/// that the plan runs first. With the true durations, [`Hold::Area`] removes that loss
/// (`cobos:estimate=truth:hold=area` gives the perfect-knowledge optimum in case 1, where
/// only the area is shared); docs/study.md measures both with and without the truth.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Hold {
    /// Start every task as early as it can (the paper's rule and our default).
    #[default]
    Never,
    /// Start no task before its planned start: the plan carried out to the letter.
    Plan,
    /// Hold a task back only while, by the estimates, starting it now would put its execution
    /// over that of a coworker's task that the plan runs first and that has not started.
    Area,
    /// With [`Dispatch::Rollout`] (otherwise the same as `Never`): waiting for the plan's
    /// start of the agent's next task is one more candidate, scored in the same sampled
    /// futures as starting a task now. Waiting is laid out in the plan's order, so the
    /// coworker's earlier turns are kept; a start now is laid out as the world runs it, the
    /// started task taking its turn first. It holds back only where the samples, not one
    /// guess of the durations, say that the turn is worth more than the early start.
    Rollout,
}

/// What an idle agent does now.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Pick {
    Start(TaskIdx),
    /// Nothing yet: decide again at this time (seconds), the plan's start of its next task.
    Wait(f64),
}

/// Where the CoBOS authors' planner (their overlap_method.py) departs from our spec's model.
/// Their method, kept behind the `cobos-paper` name; `cobos` and the spec do not use it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AuthorsModel {
    /// A dependent task starts no earlier than each predecessor starts
    /// ([`Problem::start_after_predecessors`]).
    pub start_after_predecessors: bool,
    /// A task under way only holds its agent, until the later of now and its start plus its
    /// planned length: their model frees its phases once it has started, so its execution
    /// neither holds the area nor delays its dependents in the plan.
    pub running_holds_agent_only: bool,
}

impl AuthorsModel {
    pub const FULL: AuthorsModel = AuthorsModel {
        start_after_predecessors: true,
        running_holds_agent_only: true,
    };
}

impl Default for CobosConfig {
    fn default() -> Self {
        CobosConfig {
            name: "cobos".into(),
            params: PlanParams::default(),
            budget: WALL_CAP,
            node_limit: Some(NODE_LIMIT),
            replan_on_overrun: true,
            dispatch: Dispatch::FirstAvailable,
            rollout_seed: 0,
            authors: None,
            hold: Hold::Never,
            elapsed: false,
            future: Future::Plan,
            joint: false,
            answers: false,
        }
    }
}

pub struct Cobos {
    config: CobosConfig,
    solver: Box<dyn Solver>,
    schedule: Option<Schedule>,
    /// (task, phase) overruns already re-planned for.
    overruns_seen: Vec<(TaskIdx, usize)>,
    stats: PlanStats,
    rng: ChaCha8Rng,
    /// How the solves since the last decision ended.
    solves: Vec<SolveEnd>,
    /// In a replay: how each solve ended when it was recorded, in order.
    script: Option<VecDeque<SolveEnd>>,
}

impl Cobos {
    pub fn new(config: CobosConfig) -> Self {
        Cobos::with_solver(config, Box::new(AutoSolver))
    }

    /// With another solver, such as a deliberately slow one in tests.
    pub fn with_solver(config: CobosConfig, solver: Box<dyn Solver>) -> Self {
        Cobos {
            solver,
            schedule: None,
            overruns_seen: Vec::new(),
            stats: PlanStats::default(),
            rng: ChaCha8Rng::seed_from_u64(config.rollout_seed),
            solves: Vec::new(),
            script: None,
            config,
        }
    }

    /// A replay of a run whose solves ended as `recorded` says, in order: each solve is given
    /// the node limit it ended on, and the clock only [`REPLAY_WALL_CAP`], so that it stops
    /// where the recorded one stopped whatever the machine's speed or load. (The CP model
    /// counts no nodes: a CP solve gets the recorded budget, as it did when recorded.)
    pub fn replaying(config: CobosConfig, recorded: Vec<SolveEnd>) -> Self {
        let mut cobos = Cobos::new(config);
        cobos.script = Some(recorded.into());
        cobos
    }

    /// The wall budget and node limit of the next solve, of `problem`.
    fn next_budget(&mut self, problem: &Problem) -> (Duration, Option<u64>) {
        let config = (self.config.budget, self.config.node_limit);
        let Some(script) = self.script.as_mut() else {
            return config;
        };
        let recorded = script.pop_front();
        // Only the exact search counts nodes; a CP solve is replayed under the recorded
        // budget, and may then end differently.
        if !ExactSearch::default().supports(problem) {
            return config;
        }
        match recorded {
            // A solve stops before its node limit, so `at` is within it: the minimum only
            // keeps a hand-made journal from asking for more.
            Some(SolveEnd {
                ended: Ended::WallCap { at },
                ..
            }) => (
                REPLAY_WALL_CAP,
                Some(self.config.node_limit.map_or(at, |n| n.min(at))),
            ),
            // The limit it ended on, or a search that ran to its end, which it does again.
            Some(_) => (REPLAY_WALL_CAP, self.config.node_limit),
            // More solves than recorded: the replay has diverged, which it reports.
            None => config,
        }
    }

    pub fn config(&self) -> &CobosConfig {
        &self.config
    }

    /// Why the plan must be re-solved now, if it must.
    pub fn replan_reason(&self, job: &JobState, events: &[Event]) -> Option<&'static str> {
        let Some(plan) = &self.schedule else {
            return Some("no plan");
        };
        for e in events {
            match *e {
                Event::Rejected { .. } => return Some("rejection"),
                Event::Undone { .. } => return Some("progress undone"),
                Event::Failed { .. } => return Some("task failed"),
                Event::PhaseStarted { task, agent, .. } if plan.tasks[task].agent != agent => {
                    return Some("plan obsolete");
                }
                _ => {}
            }
        }
        if (0..job.set().agents.len())
            .any(|a| job.is_idle(a) && job.available_for(a).next().is_some())
        {
            return Some("idle agent");
        }
        if self.config.replan_on_overrun && !self.new_overruns(job, plan).is_empty() {
            return Some("overrun");
        }
        None
    }

    /// Phases under way that have not been re-planned for yet, with their planned end tick.
    fn watched_phases<'a>(
        &'a self,
        job: &'a JobState,
        plan: &'a Schedule,
    ) -> impl Iterator<Item = (TaskIdx, usize, i64)> + 'a {
        job.tasks()
            .iter()
            .enumerate()
            .filter_map(move |(t, rec)| match rec.status {
                Status::Running { phase, .. } => {
                    let k = phase.index();
                    (!self.overruns_seen.contains(&(t, k)))
                        .then(|| (t, k, plan.tasks[t].phase(k).1))
                }
                _ => None,
            })
    }

    /// Running phases past their planned end that have not been re-planned for yet.
    fn new_overruns(&self, job: &JobState, plan: &Schedule) -> Vec<(TaskIdx, usize)> {
        let tick = self.config.params.tick;
        self.watched_phases(job, plan)
            .filter(|&(_, _, end)| job.now() > end as f64 * tick + 1e-9)
            .map(|(t, k, _)| (t, k))
            .collect()
    }

    /// The first moment a running phase would overrun the current plan.
    fn next_overrun_check(&self, job: &JobState) -> Option<f64> {
        let plan = self.schedule.as_ref()?;
        let tick = self.config.params.tick;
        self.watched_phases(job, plan)
            .map(|(_, _, end)| (end + 1) as f64 * tick)
            .filter(|&check| check > job.now())
            .min_by(f64::total_cmp)
    }

    /// The planning estimate for `planning` (options may have been removed from `full`).
    fn estimate_for(&self, full: &TaskSet, planning: &TaskSet) -> Estimate {
        match &self.config.params.estimate {
            Estimate::Mean => Estimate::Mean,
            Estimate::Seconds(table) => Estimate::Seconds(
                planning
                    .tasks
                    .iter()
                    .enumerate()
                    .map(|(t, task)| {
                        task.options
                            .iter()
                            .map(|o| {
                                let orig = full.tasks[t]
                                    .options
                                    .iter()
                                    .position(|f| f.agent == o.agent)
                                    .expect("planning options are a subset of the task's");
                                table[t][orig]
                            })
                            .collect()
                    })
                    .collect(),
            ),
        }
    }

    /// The task set the planner sees: the job's, with a task promised to an agent kept with it.
    fn planning_set(job: &JobState) -> TaskSet {
        let mut planning = job.planning_set();
        for (t, rec) in job.tasks().iter().enumerate() {
            if let Status::Offered { agent } | Status::Assigned { agent } = rec.status {
                planning.tasks[t].options.retain(|o| o.agent == agent);
            }
        }
        planning
    }

    /// The mixture means of `planning`, with each phase under way at its mean given how
    /// long it has lasted ([`CobosConfig::elapsed`]).
    fn means_given_elapsed(job: &JobState, planning: &TaskSet) -> Vec<Vec<[f64; 3]>> {
        let mut table = per_phase(planning, |d| d.mean());
        for (t, o, k, elapsed) in phases_under_way(job, planning) {
            table[t][o][k] = planning.tasks[t].options[o].duration[k].mean_beyond(elapsed);
        }
        table
    }

    /// The problem the next solve works on.
    pub fn problem(&self, job: &JobState) -> Option<Problem> {
        let planning = Cobos::planning_set(job);
        let mut estimate = self.estimate_for(job.set(), &planning);
        if self.config.elapsed && estimate == Estimate::Mean {
            estimate = Estimate::Seconds(Cobos::means_given_elapsed(job, &planning));
        }
        let params = PlanParams {
            estimate,
            ..self.config.params.clone()
        };
        let mut problem =
            Problem::with_frozen(&planning, &params, &job.frozen(params.tick)).ok()?;
        if let Some(model) = self.config.authors {
            authors_view(&mut problem, model);
        }
        Some(problem)
    }

    fn replan(&mut self, job: &JobState) {
        let Some(problem) = self.problem(job) else {
            self.stats.failed_solves += 1;
            self.schedule = None;
            return;
        };
        let warm = repair::serial(&problem, self.schedule.as_ref());
        let (time_limit, node_limit) = self.next_budget(&problem);
        let settings = SolveSettings {
            time_limit,
            incumbent: warm.clone(),
            node_limit,
        };
        let solution = self.solver.solve(&problem, &settings);
        self.stats.solve_ms.push(solution.solve_ms());
        if matches!(solution.ended, Ended::WallCap { .. }) {
            self.stats.wall_capped += 1;
        }
        self.solves.push(SolveEnd {
            solver: solution.solver,
            ended: solution.ended,
            nodes: match solution.ended {
                Ended::Complete => solution.stats.nodes,
                Ended::NodeLimit { at } | Ended::WallCap { at } => at,
            },
        });
        // The solver stops at the budget with its best schedule, which is used; only a solve
        // that yields none (or an invalid one, which would be a solver bug) falls back.
        let solved = solution.schedule.filter(|s| validate(&problem, s).is_ok());
        self.schedule = match solved {
            Some(s) => Some(s),
            None => {
                self.stats.failed_solves += 1;
                match self.schedule.take() {
                    Some(last) if validate(&problem, &last).is_ok() => Some(last),
                    _ => {
                        self.stats.greedy_fallbacks += 1;
                        warm
                    }
                }
            }
        };
        if self.stats.first_makespan.is_none() {
            self.stats.first_makespan = self
                .schedule
                .as_ref()
                .map(|s| s.makespan() as f64 * self.config.params.tick);
        }
    }

    /// [`Hold::Area`]: whether starting `task` now would, by the plan's durations, put its
    /// execution over that of a coworker's task that the plan executes no later, that needs a
    /// common resource, and that has not started (nor been handed over in this decision).
    fn takes_turn(&self, job: &JobState, task: TaskIdx, taken: &[TaskIdx]) -> bool {
        let Some(plan) = self.schedule.as_ref() else {
            return false;
        };
        let set = job.set();
        let now = (job.now() / self.config.params.tick).round() as i64;
        let c = plan.tasks[task];
        let from = now + (c.execution_start - c.start);
        let to = from + (c.completion_start - c.execution_start);
        (0..plan.tasks.len()).any(|j| {
            let o = plan.tasks[j];
            j != task
                && o.agent != c.agent
                && set.executions_share(task, j)
                && !job.tasks()[j].is_started()
                && !taken.contains(&j)
                && o.execution_start <= c.execution_start
                && o.execution_start < to
                && from < o.completion_start
        })
    }

    /// The next task of `agent` in the plan that it can take now.
    fn next_in_plan(&self, job: &JobState, agent: AgentIdx, taken: &[TaskIdx]) -> Option<TaskIdx> {
        self.plan_candidates(job, agent, taken, 1)
            .map(|(candidates, _)| candidates[0])
    }

    /// The first available tasks of `agent`'s own plan, at most `max_candidates`, in the
    /// plan's order (the plan's own choice first), and the plan's start of the first.
    fn plan_candidates(
        &self,
        job: &JobState,
        agent: AgentIdx,
        taken: &[TaskIdx],
        max_candidates: usize,
    ) -> Option<(Vec<TaskIdx>, f64)> {
        let plan = self.schedule.as_ref()?;
        let mut candidates: Vec<TaskIdx> = (0..plan.tasks.len())
            .filter(|&t| plan.tasks[t].agent == agent && !taken.contains(&t))
            .filter(|&t| job.is_available(t) && job.may_do(t, agent))
            .collect();
        candidates.sort_by_key(|&t| (plan.tasks[t].start, plan.tasks[t].execution_start, t));
        candidates.truncate(max_candidates.max(1));
        let first = *candidates.first()?;
        Some((
            candidates,
            plan.tasks[first].start as f64 * self.config.params.tick,
        ))
    }

    /// One duration draw per task, option and phase of `planning`, with each phase under way
    /// drawn given that it has lasted so far.
    fn sample_durations(&mut self, job: &JobState, planning: &TaskSet) -> Vec<Vec<[f64; 3]>> {
        let tick = self.config.params.tick;
        let mut table = per_phase(planning, |d| d.sample(&mut self.rng));
        for (t, o, k, elapsed) in phases_under_way(job, planning) {
            let d = &planning.tasks[t].options[o].duration[k];
            let mut draw = table[t][o][k];
            for _ in 0..16 {
                if draw > elapsed {
                    break;
                }
                draw = d.sample(&mut self.rng);
            }
            table[t][o][k] = draw.max(elapsed + tick);
        }
        table
    }

    /// With [`CobosConfig::answers`], one answer per task and option of `planning` that may
    /// be declined: whether its agent would reject the task if asked. Drawn only where it may,
    /// so that the duration draws of a job without rejections do not move; without the
    /// setting, every answer is an acceptance.
    fn sample_answers(&mut self, planning: &TaskSet) -> Vec<Vec<bool>> {
        let drawn = self.config.answers;
        per_option(planning, |o| {
            drawn && o.reject > 0.0 && self.rng.random::<f64>() < o.reject
        })
    }

    /// [`Dispatch::Rollout`] in the plan's layout (`future=plan`): the candidate with the
    /// best mean sampled objective, or, with [`Hold::Rollout`], waiting for the plan's start
    /// of the first one when that is better.
    fn rollout_pick(
        &mut self,
        job: &JobState,
        agent: AgentIdx,
        taken: &[TaskIdx],
        samples: usize,
        max_candidates: usize,
        margin: f64,
    ) -> Option<Pick> {
        let (candidates, planned_start) =
            self.plan_candidates(job, agent, taken, max_candidates)?;
        let first = candidates[0];
        let tick = self.config.params.tick;
        let may_wait = self.config.hold == Hold::Rollout && planned_start > job.now() + 1e-9;
        if candidates.len() <= 1 && !may_wait {
            return Some(Pick::Start(first));
        }
        let planning = Cobos::planning_set(job);
        let frozen = job.frozen(tick);
        // Each alternative's summed objective: the candidates, then waiting.
        let alternatives = candidates.len() + usize::from(may_wait);
        let mut score = vec![0i64; alternatives];
        let objective = |p: &Problem, s: Option<Schedule>| match s {
            Some(s) => validate(p, &s).map_or(i64::MAX / 1024, |e| e.objective),
            None => i64::MAX / 1024,
        };
        for _ in 0..samples {
            let table = self.sample_durations(job, &planning);
            let plan = self.schedule.as_ref()?;
            let params = PlanParams {
                estimate: Estimate::Seconds(table),
                ..self.config.params.clone()
            };
            let mut base = Problem::with_frozen(&planning, &params, &frozen).ok()?;
            // The futures are laid out as the world runs them: a task is handed over only once
            // its predecessors have started.
            base.start_after_predecessors = true;
            if may_wait {
                score[candidates.len()] += objective(&base, repair::serial(&base, Some(plan)));
            }
            for (i, &c) in candidates.iter().enumerate() {
                let mut p = base.clone();
                p.tasks[c].observed = Some(Observed {
                    agent,
                    start: frozen.now,
                    execution_start: None,
                    completion_start: None,
                    end: None,
                });
                score[i] += objective(&p, repair::serial(&p, Some(plan)));
            }
        }
        // Candidate 0 is the plan's own choice: another, or waiting, must beat it by more than
        // the margin (mean ticks over the same samples).
        let best = (1..alternatives)
            .min_by_key(|&i| (score[i], i))
            .filter(|&i| {
                (score[0] - score[i]) as f64 / (samples as f64 * OBJECTIVE_SCALE as f64) > margin
            })
            .unwrap_or(0);
        Some(if best == candidates.len() {
            Pick::Wait(planned_start)
        } else {
            Pick::Start(candidates[best])
        })
    }

    /// [`Dispatch::Rollout`] in the cell's futures (`future=world`), for the idle `agents` at
    /// once: each agent's alternatives are its plan's first available tasks started now
    /// and, with [`Hold::Rollout`], waiting for the plan's start of the first. Every
    /// combination of the agents' alternatives is played out in the same sampled futures,
    /// after the choices `earlier` made in this decision, and the one with the smallest mean
    /// makespan wins. So an agent's start is scored knowing what a coworker choosing with it
    /// does in the same tick (waiting, or taking the area first), not supposing that the
    /// coworker follows its plan. The plans' own choices are overruled only for a mean gain
    /// of more than `margin` ticks. `None` when there are more than [`MAX_JOINT`]
    /// combinations.
    #[allow(clippy::too_many_arguments)]
    fn rollout_together(
        &mut self,
        job: &JobState,
        agents: &[AgentIdx],
        taken: &[TaskIdx],
        earlier: &[(AgentIdx, Choice)],
        samples: usize,
        max_candidates: usize,
        margin: f64,
    ) -> Option<Vec<(AgentIdx, Pick)>> {
        let tick = self.config.params.tick;
        let now = job.now();
        // Each agent's alternatives, its plan's own choice first, with the pick each means.
        let mut options: Vec<(AgentIdx, Vec<(Choice, Pick)>)> = Vec::new();
        for &agent in agents {
            let Some((candidates, planned_start)) =
                self.plan_candidates(job, agent, taken, max_candidates)
            else {
                continue;
            };
            let mut alts: Vec<(Choice, Pick)> = candidates
                .iter()
                .map(|&t| (Choice::Start(t), Pick::Start(t)))
                .collect();
            if self.config.hold == Hold::Rollout && planned_start > now + 1e-9 {
                let until = (planned_start / tick).round() as i64;
                alts.push((Choice::WaitUntil(until), Pick::Wait(planned_start)));
            }
            options.push((agent, alts));
        }
        let combinations = options
            .iter()
            .try_fold(1usize, |n, (_, alts)| n.checked_mul(alts.len()))
            .filter(|&n| n <= MAX_JOINT)?;
        // Combination `i` gives each agent the alternative of its digit of `i`, the first
        // agent's digit varying fastest; combination 0 is the plans' own choices.
        let combination = |mut i: usize| -> Vec<(AgentIdx, (Choice, Pick))> {
            options
                .iter()
                .map(|(a, alts)| {
                    let alt = alts[i % alts.len()];
                    i /= alts.len();
                    (*a, alt)
                })
                .collect()
        };
        let picks = |i: usize| {
            Some(
                combination(i)
                    .into_iter()
                    .map(|(a, (_, p))| (a, p))
                    .collect(),
            )
        };
        if combinations <= 1 {
            return picks(0);
        }
        // What each combination has the agents do now, after the choices made earlier.
        let decided: Vec<Vec<(AgentIdx, Choice)>> = (0..combinations)
            .map(|i| {
                let chosen = combination(i).into_iter().map(|(a, (c, _))| (a, c));
                earlier.iter().copied().chain(chosen).collect()
            })
            .collect();
        let planning = Cobos::planning_set(job);
        // Each task's option index per agent, looked up once instead of in every future.
        let option_of: Vec<Vec<Option<usize>>> = planning
            .tasks
            .iter()
            .map(|task| {
                (0..planning.agents.len())
                    .map(|a| task.options.iter().position(|o| o.agent == a))
                    .collect()
            })
            .collect();
        let tables: Vec<_> = (0..samples)
            .map(|_| {
                let durations = self.sample_durations(job, &planning);
                (durations, self.sample_answers(&planning))
            })
            .collect();
        let plan = self.schedule.as_ref()?;
        // Every future starts from the same observed cell.
        let cell = future::Cell::new(job, plan, tick);
        let mut score = vec![0i64; combinations];
        for (table, answers) in &tables {
            // In whole ticks, at least one, as the world draws its durations. Every agent the
            // future asks about is one the planning set allows (the plan's or the one a task
            // is under way with), so the option is always there.
            let ticks = |t: TaskIdx, a: AgentIdx| -> [i64; 3] {
                let o = option_of[t][a].unwrap_or(0);
                table[t][o].map(|x| ((x / tick).round() as i64).max(1))
            };
            let declines = |t: TaskIdx, a: AgentIdx| option_of[t][a].is_some_and(|o| answers[t][o]);
            // Scored by the makespan: a rejection's cost is the tick it takes and the task's
            // turn with the coworker.
            for (s, decided) in score.iter_mut().zip(&decided) {
                *s += cell
                    .makespan(ticks, declines, decided)
                    .map_or(i64::MAX / 1024, |m| m * OBJECTIVE_SCALE);
            }
        }
        let best = (1..combinations)
            .min_by_key(|&i| (score[i], i))
            .filter(|&i| {
                (score[0] - score[i]) as f64 / (samples as f64 * OBJECTIVE_SCALE as f64) > margin
            })
            .unwrap_or(0);
        picks(best)
    }

    /// Without a plan: the shortest available task (the fallback of last resort).
    fn greedy_pick(job: &JobState, agent: AgentIdx, taken: &[TaskIdx]) -> Option<TaskIdx> {
        let set = job.set();
        job.available_for(agent)
            .filter(|t| !taken.contains(t))
            .min_by(|&a, &b| {
                let d = |t: TaskIdx| {
                    set.tasks[t]
                        .option_for(agent)
                        .map_or(f64::INFINITY, |o| o.duration.iter().map(|d| d.mean()).sum())
                };
                d(a).total_cmp(&d(b)).then(a.cmp(&b))
            })
    }
}

/// A value per task and option of `planning`, in that order (the order of any draws).
fn per_option<T>(planning: &TaskSet, mut value: impl FnMut(&TaskOption) -> T) -> Vec<Vec<T>> {
    planning
        .tasks
        .iter()
        .map(|task| task.options.iter().map(&mut value).collect())
        .collect()
}

/// A value per task, option and phase of `planning`, in that order (the order of any draws).
fn per_phase(
    planning: &TaskSet,
    mut value: impl FnMut(&PhaseDuration) -> f64,
) -> Vec<Vec<[f64; 3]>> {
    per_option(planning, |o| std::array::from_fn(|k| value(&o.duration[k])))
}

/// Each phase under way: its task, the option of `planning` that its agent runs, the phase's
/// index and the seconds it has lasted.
fn phases_under_way<'a>(
    job: &'a JobState,
    planning: &'a TaskSet,
) -> impl Iterator<Item = (TaskIdx, usize, usize, f64)> + 'a {
    job.tasks().iter().enumerate().filter_map(move |(t, rec)| {
        let Status::Running { agent, phase } = rec.status else {
            return None;
        };
        let o = planning.tasks[t]
            .options
            .iter()
            .position(|o| o.agent == agent)?;
        let started = rec.phase_start[phase.index()]?;
        Some((t, o, phase.index(), job.now() - started))
    })
}

/// The problem as the authors' planner sees it (see [`AuthorsModel`]).
fn authors_view(problem: &mut Problem, model: AuthorsModel) {
    problem.start_after_predecessors = model.start_after_predecessors;
    if !model.running_holds_agent_only {
        return;
    }
    for task in &mut problem.tasks {
        let Some(obs) = task.observed.as_mut() else {
            continue;
        };
        if obs.end.is_some() {
            continue;
        }
        // Preparation and execution become zero-length facts at the start, and the
        // completion carries the whole planned length: the agent is busy until
        // max(now, start + planned), and nothing else is held.
        obs.execution_start = Some(obs.start);
        obs.completion_start = Some(obs.start);
        let agent = obs.agent;
        if let Some(ta) = task.agents.iter_mut().find(|a| a.agent == agent) {
            ta.dur = [0, 0, ta.total()];
        }
    }
}

impl Policy for Cobos {
    fn name(&self) -> &str {
        &self.config.name
    }

    fn decide(&mut self, job: &JobState, events: &[Event]) -> Decision {
        if job.all_done() {
            return Decision::default();
        }
        if self.replan_reason(job, events).is_some() {
            if let Some(plan) = &self.schedule {
                let seen = self.new_overruns(job, plan);
                self.overruns_seen.extend(seen);
            }
            self.replan(job);
        }
        let mut commands = Vec::new();
        let mut taken = Vec::new();
        let mut holds: Vec<f64> = Vec::new();
        let tick = self.config.params.tick;
        let idle: Vec<AgentIdx> = job
            .priority()
            .iter()
            .copied()
            .filter(|&a| job.is_idle(a))
            .collect();
        // In the cell's futures with `joint`, the idle agents choose together (in turn when
        // there are too many combinations).
        let world = self.config.future == Future::World && self.schedule.is_some();
        let together = match self.config.dispatch {
            Dispatch::Rollout {
                samples,
                candidates,
                margin,
            } if world && self.config.joint => {
                self.rollout_together(job, &idle, &[], &[], samples, candidates, margin)
            }
            _ => None,
        };
        // This decision's choices so far, which the cell's futures of the agents after keep.
        let mut decided: Vec<(AgentIdx, Choice)> = Vec::new();
        for &agent in &idle {
            let pick = match (&together, &self.schedule) {
                (Some(picks), _) => picks.iter().find(|(a, _)| *a == agent).map(|&(_, p)| p),
                (None, Some(_)) => match self.config.dispatch {
                    Dispatch::FirstAvailable => {
                        self.next_in_plan(job, agent, &taken).map(Pick::Start)
                    }
                    Dispatch::Rollout {
                        samples,
                        candidates,
                        margin,
                    } if world => self
                        .rollout_together(
                            job,
                            &[agent],
                            &taken,
                            &decided,
                            samples,
                            candidates,
                            margin,
                        )
                        .and_then(|picks| picks.first().map(|&(_, p)| p)),
                    Dispatch::Rollout {
                        samples,
                        candidates,
                        margin,
                    } => self.rollout_pick(job, agent, &taken, samples, candidates, margin),
                },
                (None, None) => Cobos::greedy_pick(job, agent, &taken).map(Pick::Start),
            };
            if let Some(Pick::Wait(until)) = pick {
                holds.push(until);
                decided.push((agent, Choice::WaitUntil((until / tick).round() as i64)));
                continue;
            }
            if let Some(Pick::Start(task)) = pick {
                if matches!(self.config.hold, Hold::Plan | Hold::Area)
                    && let Some(plan) = &self.schedule
                {
                    let start = plan.tasks[task].start as f64 * self.config.params.tick;
                    // The plan starts it later: wait, and decide again then.
                    if start > job.now() + 1e-9
                        && (self.config.hold == Hold::Plan || self.takes_turn(job, task, &taken))
                    {
                        holds.push(start);
                        decided.push((agent, Choice::WaitUntil((start / tick).round() as i64)));
                        continue;
                    }
                }
                taken.push(task);
                decided.push((agent, Choice::Start(task)));
                commands.push(job.hand_over(task, agent));
            }
        }
        // An agent left idle while a task it could do is available asks again next tick: the
        // plan may give it that task once time has moved on (the paper re-solves every tick).
        let waiting = job.priority().iter().any(|&a| {
            job.is_idle(a)
                && !commands.iter().any(|c| c.agent() == a)
                && job.available_for(a).any(|t| !taken.contains(&t))
        });
        let poll = waiting.then_some(job.now() + tick);
        let overrun = if self.config.replan_on_overrun {
            self.next_overrun_check(job)
        } else {
            None
        };
        let held = holds.into_iter().min_by(f64::total_cmp);
        let wake_at = [poll, overrun, held]
            .into_iter()
            .flatten()
            .min_by(f64::total_cmp);
        Decision {
            commands,
            wake_at,
            solves: std::mem::take(&mut self.solves),
        }
    }

    fn plan(&self) -> Option<&Schedule> {
        self.schedule.as_ref()
    }

    fn tick(&self) -> f64 {
        self.config.params.tick
    }

    fn stats(&self) -> PlanStats {
        self.stats.clone()
    }
}
