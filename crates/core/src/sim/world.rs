//! The paper's abstract world as a discrete-event simulation: agents that prepare, wait for the
//! shared area and their predecessors, execute and complete, with durations drawn before the
//! episode, and a human who answers offers.
//!
//! Time is whole ticks; the world jumps from one change to the next. What it observes goes to
//! an outbox of timed events that the episode loop hands to the executive.

use crate::executive::{Command, Event, Timed};
use crate::scheduler::TaskTimes;
use crate::scheduler::problem::seconds_to_ticks;
use crate::task::{AgentIdx, Phase, TaskIdx, TaskSet};

use super::draws::{AgentDurations, Answers, Response};

/// How the shared execution area is granted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AreaRule {
    /// As the paper's code: when a task starts, its execution window is fixed against the
    /// coworkers' tasks under way. It goes first only if its whole execution fits before theirs
    /// and it does not depend on them; otherwise it waits for their execution to end.
    Reservation,
    /// First ready, first served: an agent whose preparation is done executes as soon as the
    /// area is free and its predecessors' executions have ended.
    FirstReady,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stage {
    Preparing,
    Waiting { since: i64 },
    Executing,
    Completing,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Activity {
    Idle,
    Answering {
        task: TaskIdx,
        until: i64,
    },
    Working {
        task: TaskIdx,
        stage: Stage,
        until: i64,
    },
}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WorldError {
    #[error("at tick {now}: {agent} is told to {what} but is busy")]
    AgentBusy {
        now: i64,
        agent: String,
        what: String,
    },
    #[error("at tick {now}: {task} cannot be {what}")]
    BadTask {
        now: i64,
        task: String,
        what: String,
    },
}

/// The simulated cell.
pub struct SimWorld {
    job: TaskSet,
    /// True ticks per task, agent and phase.
    truth: Vec<Vec<[i64; 3]>>,
    answers: Answers,
    response: Response,
    rule: AreaRule,
    tick: f64,
    /// Same-time changes are handled in this agent order (the paper: the human first).
    priority: Vec<AgentIdx>,
    now: i64,
    agents: Vec<Activity>,
    /// Actual (or, under `Reservation`, fixed at the start) execution window per task.
    window: Vec<Option<(i64, i64)>>,
    actual: Vec<Option<TaskTimes>>,
    outbox: Vec<Timed>,
}

impl SimWorld {
    pub fn new(
        job: TaskSet,
        truth: &AgentDurations,
        answers: Answers,
        response: Response,
        rule: AreaRule,
        tick: f64,
        priority: Vec<AgentIdx>,
    ) -> Self {
        let truth = truth
            .iter()
            .map(|per_agent| {
                per_agent
                    .iter()
                    .map(|p| p.map(|s| seconds_to_ticks(s, tick)))
                    .collect()
            })
            .collect();
        let n = job.tasks.len();
        let agents = vec![Activity::Idle; job.agents.len()];
        SimWorld {
            job,
            truth,
            answers,
            response,
            rule,
            tick,
            priority,
            now: 0,
            agents,
            window: vec![None; n],
            actual: vec![None; n],
            outbox: Vec::new(),
        }
    }

    pub fn now(&self) -> i64 {
        self.now
    }

    /// Seconds of tick `t`.
    pub fn seconds(&self, t: i64) -> f64 {
        t as f64 * self.tick
    }

    /// What each task actually did, in ticks (`None` until it started).
    pub fn actual(&self) -> &[Option<TaskTimes>] {
        &self.actual
    }

    /// Events observed since the last call.
    pub fn take_events(&mut self) -> Vec<Timed> {
        std::mem::take(&mut self.outbox)
    }

    pub fn has_events(&self) -> bool {
        !self.outbox.is_empty()
    }

    /// The next tick at which something changes by itself.
    pub fn next_change(&self) -> Option<i64> {
        self.agents
            .iter()
            .filter_map(|a| match *a {
                Activity::Idle => None,
                Activity::Working {
                    stage: Stage::Waiting { .. },
                    ..
                } => None,
                Activity::Answering { until, .. } | Activity::Working { until, .. } => Some(until),
            })
            .min()
    }

    fn emit(&mut self, t: i64, event: Event) {
        self.outbox.push(Timed {
            time: self.seconds(t),
            event,
        });
    }

    /// Carries out the executive's commands at the current tick, in order.
    pub fn apply(&mut self, commands: &[Command]) -> Result<(), WorldError> {
        for command in commands {
            match *command {
                Command::Assign { task, agent } => {
                    self.check_idle(agent, "start a task")?;
                    self.start(task, agent)?;
                }
                Command::Offer { task, agent } => {
                    self.check_idle(agent, "consider an offer")?;
                    match self.response {
                        Response::Paper => self.answer(task, agent),
                        Response::Uniform { .. } => {
                            let delay = seconds_to_ticks(self.answers.delay[task], self.tick);
                            self.agents[agent] = Activity::Answering {
                                task,
                                until: self.now + delay,
                            };
                            if delay == 0 {
                                self.settle();
                            }
                        }
                    }
                }
                Command::Withdraw { task, agent } => match self.agents[agent] {
                    Activity::Answering { task: t, .. } if t == task => {
                        self.agents[agent] = Activity::Idle;
                    }
                    _ => {
                        return Err(WorldError::BadTask {
                            now: self.now,
                            task: self.job.tasks[task].id.clone(),
                            what: "withdrawn once started".into(),
                        });
                    }
                },
            }
        }
        Ok(())
    }

    fn check_idle(&self, agent: AgentIdx, what: &str) -> Result<(), WorldError> {
        if self.agents[agent] == Activity::Idle {
            Ok(())
        } else {
            Err(WorldError::AgentBusy {
                now: self.now,
                agent: self.job.agents[agent].clone(),
                what: what.into(),
            })
        }
    }

    /// The agent answers an offer now, with the answer drawn before the episode.
    fn answer(&mut self, task: TaskIdx, agent: AgentIdx) {
        let now = self.now;
        if self.answers.rejects[task][agent] {
            self.agents[agent] = Activity::Idle;
            self.emit(now, Event::Rejected { task, agent });
        } else {
            self.emit(now, Event::Accepted { task, agent });
            // Its start cannot fail: the task was free when offered, and nobody else may take
            // a task that is on offer.
            let _ = self.start(task, agent);
        }
    }

    fn start(&mut self, task: TaskIdx, agent: AgentIdx) -> Result<(), WorldError> {
        if self.actual[task].is_some() {
            return Err(WorldError::BadTask {
                now: self.now,
                task: self.job.tasks[task].id.clone(),
                what: "started twice".into(),
            });
        }
        let now = self.now;
        let [p, e, _] = self.truth[task][agent];
        self.emit(
            now,
            Event::PhaseStarted {
                task,
                agent,
                phase: Phase::Preparation,
            },
        );
        self.actual[task] = Some(TaskTimes {
            agent,
            start: now,
            execution_start: now + p,
            completion_start: now + p + e,
            end: now + p + e + self.truth[task][agent][2],
        });
        let until = match self.rule {
            AreaRule::Reservation => {
                let x = self.reserve(task, agent, now + p, e);
                self.window[task] = Some((x, x + e));
                x
            }
            AreaRule::FirstReady => now + p,
        };
        self.agents[agent] = Activity::Working {
            task,
            stage: Stage::Preparing,
            until,
        };
        if until == now {
            self.settle();
        }
        Ok(())
    }

    /// The paper's rule ([`TaskSet::reserve_execution`]): the execution start of `task`
    /// against the windows of the coworkers' tasks under way.
    fn reserve(&self, task: TaskIdx, agent: AgentIdx, ready: i64, e: i64) -> i64 {
        let under_way = self
            .agents
            .iter()
            .enumerate()
            .filter(|&(other, _)| other != agent)
            .filter_map(|(_, act)| match *act {
                Activity::Working { task: ct, .. } => Some((ct, self.window[ct]?)),
                _ => None,
            });
        self.job.reserve_execution(task, ready, e, under_way)
    }

    /// Processes every change up to and including tick `until`.
    pub fn advance_to(&mut self, until: i64) {
        while let Some(t) = self.next_change().filter(|&t| t <= until) {
            self.now = t;
            self.settle();
        }
        self.now = self.now.max(until);
    }

    /// Handles everything due at the current tick, including zero-length phases.
    fn settle(&mut self) {
        let now = self.now;
        loop {
            let mut changed = false;
            for i in 0..self.priority.len() {
                let agent = self.priority[i];
                match self.agents[agent] {
                    Activity::Answering { task, until } if until <= now => {
                        self.agents[agent] = Activity::Idle;
                        self.answer(task, agent);
                        changed = true;
                    }
                    Activity::Working { task, stage, until } if until <= now => {
                        changed = true;
                        self.finish_stage(agent, task, stage);
                    }
                    _ => {}
                }
            }
            if self.rule == AreaRule::FirstReady {
                changed |= self.grant_area();
            }
            if !changed {
                break;
            }
        }
    }

    fn finish_stage(&mut self, agent: AgentIdx, task: TaskIdx, stage: Stage) {
        let now = self.now;
        let c = self.truth[task][agent][2];
        match stage {
            Stage::Preparing => match self.rule {
                AreaRule::Reservation => self.begin_execution(agent, task),
                AreaRule::FirstReady => {
                    self.agents[agent] = Activity::Working {
                        task,
                        stage: Stage::Waiting { since: now },
                        until: i64::MAX,
                    };
                }
            },
            Stage::Executing => {
                self.emit(
                    now,
                    Event::PhaseStarted {
                        task,
                        agent,
                        phase: Phase::Completion,
                    },
                );
                if let Some(a) = self.actual[task].as_mut() {
                    a.completion_start = now;
                    a.end = now + c;
                }
                self.agents[agent] = Activity::Working {
                    task,
                    stage: Stage::Completing,
                    until: now + c,
                };
            }
            Stage::Completing => {
                self.emit(now, Event::Completed { task, agent });
                self.agents[agent] = Activity::Idle;
            }
            Stage::Waiting { .. } => {}
        }
    }

    fn begin_execution(&mut self, agent: AgentIdx, task: TaskIdx) {
        let now = self.now;
        let e = self.truth[task][agent][1];
        self.emit(
            now,
            Event::PhaseStarted {
                task,
                agent,
                phase: Phase::Execution,
            },
        );
        self.window[task] = Some((now, now + e));
        if let Some(a) = self.actual[task].as_mut() {
            a.execution_start = now;
            a.completion_start = now + e;
            a.end = now + e + self.truth[task][agent][2];
        }
        self.agents[agent] = Activity::Working {
            task,
            stage: Stage::Executing,
            until: now + e,
        };
    }

    /// First ready, first served: starts the executions that may start now.
    fn grant_area(&mut self) -> bool {
        let now = self.now;
        let mut waiting: Vec<(i64, usize, AgentIdx, TaskIdx)> = self
            .priority
            .iter()
            .enumerate()
            .filter_map(|(rank, &agent)| match self.agents[agent] {
                Activity::Working {
                    task,
                    stage: Stage::Waiting { since },
                    ..
                } => Some((since, rank, agent, task)),
                _ => None,
            })
            .collect();
        waiting.sort();
        let mut granted = false;
        for (_, _, agent, task) in waiting {
            let preds_done = self.job.tasks[task]
                .after
                .iter()
                .all(|&p| self.window[p].is_some_and(|(_, end)| end <= now));
            let area_free = self.agents.iter().all(|a| match *a {
                Activity::Working {
                    task: other,
                    stage: Stage::Executing,
                    ..
                } => !self.job.executions_share(task, other),
                _ => true,
            });
            if preds_done && area_free {
                self.begin_execution(agent, task);
                granted = true;
            }
        }
        granted
    }
}
