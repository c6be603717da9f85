//! A plan executed as it stands: no re-planning. Each agent does the tasks the plan gives it
//! in the plan's order, each one as soon as it is available, and waits when its next task is
//! not. This is what a hand-made schedule does on the shop floor, and what
//! `tandem schedule --robustness` measures.
//!
//! The one decision a fixed plan cannot make is what happens to a task its agent rejects. Here
//! it goes to the first other agent still allowed to do it, at the place its planned start
//! gives it in that agent's order (so it comes before that agent's later tasks).
//!
//! Why this does not stall on a valid plan: an agent waits only for its next task's
//! predecessors to start, and in the plan each of those ends before that task runs. A ring of
//! agents each waiting on the next would be a ring of tasks each planned after the one before
//! it, which a valid plan with durations above zero cannot hold. A rejected task was available
//! when it was offered, so its new agent never waits for it.

use crate::scheduler::Schedule;
use crate::task::{AgentIdx, TaskIdx};

use super::{Decision, Event, JobState, Policy};

pub struct FixedPlan {
    plan: Schedule,
    tick: f64,
    /// Task indices by planned start (then by index).
    order: Vec<TaskIdx>,
}

impl FixedPlan {
    /// `plan` must cover every task of the job the executive runs, in the job's task order;
    /// `tick` is its seconds per tick.
    pub fn new(plan: Schedule, tick: f64) -> Self {
        let mut order: Vec<TaskIdx> = (0..plan.tasks.len()).collect();
        order.sort_by_key(|&t| (plan.tasks[t].start, t));
        FixedPlan { plan, tick, order }
    }

    /// Who does `task` now: its planned agent, or the first agent still allowed to once that
    /// one has rejected it.
    fn owner(&self, job: &JobState, task: TaskIdx) -> Option<AgentIdx> {
        let planned = self.plan.tasks[task].agent;
        if job.may_do(task, planned) {
            Some(planned)
        } else {
            job.allowed(task).next()
        }
    }
}

impl Policy for FixedPlan {
    fn name(&self) -> &str {
        "fixed-plan"
    }

    fn decide(&mut self, job: &JobState, _events: &[Event]) -> Decision {
        let mut commands = Vec::new();
        for &agent in job.priority() {
            if !job.is_idle(agent) {
                continue;
            }
            let next = self.order.iter().copied().find(|&t| {
                job.task(t).status == super::Status::Waiting && self.owner(job, t) == Some(agent)
            });
            if let Some(task) = next
                && job.is_available(task)
            {
                commands.push(job.hand_over(task, agent));
            }
        }
        Decision {
            commands,
            ..Decision::default()
        }
    }

    fn plan(&self) -> Option<&Schedule> {
        Some(&self.plan)
    }

    fn tick(&self) -> f64 {
        self.tick
    }

    fn stats(&self) -> super::PlanStats {
        super::PlanStats {
            first_makespan: Some(self.plan.makespan() as f64 * self.tick),
            ..super::PlanStats::default()
        }
    }
}
