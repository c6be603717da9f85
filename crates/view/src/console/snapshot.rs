//! What the console page shows, as one JSON document per executive change: built from the
//! same [`ExecutiveView`] the rerun recording gets, so the page and the recording cannot
//! disagree.

use serde::Serialize;

use crate::viz::schedule::status_name;
use tandem_core::executive::job::Status;
use tandem_core::task::{Phase, TaskSet};
use tandem_twin::telemetry::ExecutiveView;

/// Entries of the executive's log the page keeps.
const LOG_KEPT: usize = 60;

#[derive(Clone, Debug, Serialize)]
pub struct Snapshot {
    /// Counts every snapshot published; the page ignores an older one.
    pub seq: u64,
    /// Wall clock (ms since the Unix epoch) when the executive changed; the page measures its
    /// latency against it.
    pub changed_ms: f64,
    /// Whether the executive changed (events, commands, plan, a task awaiting "done"), as
    /// opposed to only time passing.
    pub change: bool,
    /// Simulated (or, in the live cell, real) seconds since the episode started.
    pub time: f64,
    pub job: String,
    /// `running`, `done` or `stopped`.
    pub state: &'static str,
    /// Why the episode stopped, or other news for the worker.
    pub message: Option<String>,
    /// The plan's end, or the job's end once done (seconds).
    pub predicted_finish_s: Option<f64>,
    pub makespan_s: Option<f64>,
    pub agents: Vec<String>,
    /// The agent the console's buttons speak for.
    pub worker: Option<String>,
    /// Whether the buttons are taken: a person plays the worker (otherwise the page watches a
    /// simulated one).
    pub buttons: bool,
    pub tasks: Vec<TaskView>,
    /// What each agent is doing, in words (`null` when idle).
    pub current: Vec<Option<Current>>,
    /// Tasks offered to the worker, awaiting an answer.
    pub offers: Vec<String>,
    /// The worker's tasks whose bricks the cell has seen placed, awaiting "done".
    pub awaiting_done: Vec<String>,
    /// The newest log entries, oldest first: seconds and text.
    pub log: Vec<(f64, String)>,
}

#[derive(Clone, Debug, Serialize)]
pub struct TaskView {
    pub id: String,
    /// "place b03 (red) in layer 1 at x 0.52, y 0.10".
    pub words: String,
    pub status: &'static str,
    /// The phase under way, when running.
    pub phase: Option<&'static str>,
    /// Who does it, has it, or was offered it.
    pub agent: Option<String>,
    /// Agents allowed to do it.
    pub allowed: Vec<String>,
    pub rejected_by: Vec<String>,
    /// Ids of the tasks it builds on.
    pub after: Vec<String>,
    /// Place in the dependency graph: longest chain of predecessors, and row within it.
    pub depth: usize,
    pub row: usize,
    pub plan: Option<PlanBar>,
    pub actual: Option<ActualBar>,
}

/// A task in the current plan, in seconds from the job's start.
#[derive(Clone, Debug, Serialize)]
pub struct PlanBar {
    pub agent: String,
    pub start: f64,
    pub execution: f64,
    pub completion: f64,
    pub end: f64,
}

/// A task as it happened; `end` is `null` while it runs.
#[derive(Clone, Debug, Serialize)]
pub struct ActualBar {
    pub agent: String,
    pub start: f64,
    pub end: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Current {
    pub task: String,
    pub words: String,
    pub status: &'static str,
    pub phase: Option<&'static str>,
}

/// The sentence for a task: which brick goes where, as a worker counts the wall: its layer
/// (from the goal's height) and its slot in that layer (counted along y).
pub fn task_words(set: &TaskSet, task: usize) -> String {
    let t = &set.tasks[task];
    let Some(b) = t.block.and_then(|b| set.blocks.get(b)) else {
        return format!("do {}", t.id);
    };
    let layer_of = |g: &[f64; 4], h: f64| {
        if h > 0.0 {
            (g[2] / h).round() as i64
        } else {
            0
        }
    };
    let layer = layer_of(&b.goal, b.size[2]);
    let slot = set
        .blocks
        .iter()
        .filter(|o| layer_of(&o.goal, o.size[2]) == layer && o.goal[1] < b.goal[1])
        .count()
        + 1;
    format!("place brick {} in layer {}, slot {slot}", b.id, layer + 1)
}

fn phase_name(status: &Status) -> Option<&'static str> {
    match status {
        Status::Running { phase, .. } => Some(match phase {
            Phase::Preparation => "preparation",
            Phase::Execution => "execution",
            Phase::Completion => "completion",
        }),
        _ => None,
    }
}

impl Snapshot {
    /// The page's view of the executive. `log` is the page's log so far; the view's new
    /// entries are appended to it.
    pub fn of(
        view: &ExecutiveView<'_>,
        worker: Option<usize>,
        log: &mut Vec<(f64, String)>,
    ) -> Snapshot {
        let set = view.set;
        let name = |a: usize| set.agents.get(a).cloned().unwrap_or_else(|| "?".into());
        log.extend(view.new_entries.iter().cloned());
        if log.len() > LOG_KEPT {
            log.drain(..log.len() - LOG_KEPT);
        }
        let layout = set.graph_layout();
        let tasks: Vec<TaskView> = set
            .tasks
            .iter()
            .zip(view.job.tasks())
            .enumerate()
            .map(|(i, (task, record))| TaskView {
                id: task.id.clone(),
                words: task_words(set, i),
                status: status_name(&record.status),
                phase: phase_name(&record.status),
                agent: record.agent().map(name),
                allowed: task.options.iter().map(|o| name(o.agent)).collect(),
                rejected_by: record.rejected_by.iter().map(|&a| name(a)).collect(),
                after: task
                    .after
                    .iter()
                    .map(|&p| set.tasks[p].id.clone())
                    .collect(),
                depth: layout[i].0,
                row: layout[i].1,
                plan: view.plan.and_then(|p| p.tasks.get(i)).map(|t| PlanBar {
                    agent: name(t.agent),
                    start: t.start as f64 * view.tick,
                    execution: t.execution_start as f64 * view.tick,
                    completion: t.completion_start as f64 * view.tick,
                    end: t.end as f64 * view.tick,
                }),
                actual: match (record.phase_start[0], record.agent()) {
                    (Some(start), Some(agent)) => Some(ActualBar {
                        agent: name(agent),
                        start,
                        end: record.end,
                    }),
                    _ => None,
                },
            })
            .collect();
        let current = (0..set.agents.len())
            .map(|a| {
                // What the agent is doing; failing that, what it is about to do.
                let pick = |running: bool| {
                    view.job.tasks().iter().enumerate().find(|(_, r)| {
                        r.agent() == Some(a)
                            && if running {
                                matches!(r.status, Status::Running { .. })
                            } else {
                                matches!(r.status, Status::Assigned { .. })
                            }
                    })
                };
                pick(true).or_else(|| pick(false)).map(|(i, r)| Current {
                    task: set.tasks[i].id.clone(),
                    words: task_words(set, i),
                    status: status_name(&r.status),
                    phase: phase_name(&r.status),
                })
            })
            .collect();
        let offers = view
            .job
            .tasks()
            .iter()
            .enumerate()
            .filter(|(_, r)| matches!(r.status, Status::Offered { agent } if Some(agent) == worker))
            .map(|(i, _)| set.tasks[i].id.clone())
            .collect();
        let done = view.job.all_done();
        Snapshot {
            seq: 0,
            changed_ms: 0.0,
            change: true,
            time: view.time,
            job: set.name.clone(),
            state: if done { "done" } else { "running" },
            message: None,
            predicted_finish_s: if done {
                view.job.makespan()
            } else {
                view.plan.map(|p| p.makespan() as f64 * view.tick)
            },
            makespan_s: view.job.makespan(),
            agents: set.agents.clone(),
            worker: worker.map(name),
            buttons: false,
            tasks,
            current,
            offers,
            awaiting_done: view
                .awaiting_done
                .iter()
                .filter_map(|&t| set.tasks.get(t).map(|t| t.id.clone()))
                .collect(),
            log: log.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wall_s_tasks_read_as_a_worker_counts_the_bricks() {
        let set = tandem_core::task::load(&tandem_twin::repo_root().join("tasks/wall.toml"))
            .expect("the wall");
        let words: Vec<String> = (0..set.tasks.len()).map(|t| task_words(&set, t)).collect();
        // Five bricks in the first course, four in the second, counted along y.
        assert_eq!(words[0], "place brick b00 in layer 1, slot 1");
        assert_eq!(
            words.iter().filter(|w| w.contains("layer 1,")).count(),
            5,
            "{words:?}"
        );
        assert_eq!(
            words.iter().filter(|w| w.contains("layer 2,")).count(),
            4,
            "{words:?}"
        );
        let mut slots: Vec<&str> = words.iter().map(|w| &w[w.len() - 6..]).collect();
        slots.sort();
        slots.dedup();
        assert_eq!(slots.len(), 5, "slots 1-5: {words:?}");
    }
}
