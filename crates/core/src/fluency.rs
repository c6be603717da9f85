//! Objective fluency of a finished job, as human–robot collaboration research measures it
//! (G. Hoffman, "Evaluating Fluency in Human–Robot Collaboration", IEEE THMS 49(3), 2019).
//!
//! Everything is computed from the phase times the executive observed, so the abstract
//! simulation, the physics twin and the live cell measure alike. An agent is *acting* while
//! one of its tasks is in preparation, execution or completion (from the first phase start
//! to the task's end). Over the makespan:
//!
//! - **idle** (R-IDLE, H-IDLE): the time an agent is not acting;
//! - **concurrent activity** (C-ACT): the time both agents act at once;
//! - **functional delay** (F-DEL): at each hand-over of the assembly area from one agent to
//!   the other, the time from the first agent's execution ending to the second's starting,
//!   counted when the second was already on its task (its preparation had begun) before the
//!   first left the area: time the second spent on the first.
//!
//! The physics twin reports the robot's time evading, stopped and slowed beside these: a
//! robot slowed for the worker is acting in Hoffman's terms, so those are a breakdown of the
//! robot's time, not a part of its idle time.

use crate::executive::job::JobState;
use crate::task::{AgentIdx, Phase};

/// The four figures, in seconds (shares of the makespan are these over `makespan`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Fluency {
    pub makespan: f64,
    pub robot_idle: f64,
    pub human_idle: f64,
    pub concurrent: f64,
    pub functional_delay: f64,
}

/// Disjoint, sorted intervals covering `spans`.
fn union(mut spans: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    spans.retain(|(a, b)| b > a);
    spans.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (a, b) in spans {
        match out.last_mut() {
            Some(last) if a <= last.1 => last.1 = last.1.max(b),
            _ => out.push((a, b)),
        }
    }
    out
}

fn length(spans: &[(f64, f64)]) -> f64 {
    spans.iter().map(|(a, b)| b - a).sum()
}

/// The length of the intersection of two disjoint sorted interval lists.
fn overlap(a: &[(f64, f64)], b: &[(f64, f64)]) -> f64 {
    let (mut i, mut j, mut total) = (0, 0, 0.0);
    while i < a.len() && j < b.len() {
        let lo = a[i].0.max(b[j].0);
        let hi = a[i].1.min(b[j].1);
        if hi > lo {
            total += hi - lo;
        }
        if a[i].1 < b[j].1 {
            i += 1;
        } else {
            j += 1;
        }
    }
    total
}

/// When `agent` was acting, up to `until` (a task under way at `until` counts up to it).
pub fn acting(job: &JobState, agent: AgentIdx, until: f64) -> Vec<(f64, f64)> {
    let spans = job
        .tasks()
        .iter()
        .filter(|t| t.agent() == Some(agent))
        .filter_map(|t| {
            let start = t.phase_start.iter().flatten().copied().reduce(f64::min)?;
            Some((start.min(until), t.end.unwrap_or(until).min(until)))
        })
        .collect();
    union(spans)
}

/// One agent's use of the assembly area: when its preparation ended (execution began) and
/// when its execution ended.
struct AreaUse {
    agent: AgentIdx,
    prep_start: f64,
    exec_start: f64,
    exec_end: f64,
}

fn area_uses(job: &JobState) -> Vec<AreaUse> {
    let exec = Phase::Execution.index();
    let compl = Phase::Completion.index();
    let mut uses: Vec<AreaUse> = job
        .tasks()
        .iter()
        .filter_map(|t| {
            Some(AreaUse {
                agent: t.agent()?,
                prep_start: t.phase_start[Phase::Preparation.index()]?,
                exec_start: t.phase_start[exec]?,
                exec_end: t.phase_start[compl]?,
            })
        })
        .collect();
    uses.sort_by(|a, b| a.exec_start.total_cmp(&b.exec_start));
    uses
}

/// The figures for `job` between 0 and `makespan`, for the agents `robot` and `human` (a job
/// without a human has no human idle time, no concurrency and no hand-overs).
pub fn measure(job: &JobState, robot: AgentIdx, human: Option<AgentIdx>, makespan: f64) -> Fluency {
    let robot_acting = acting(job, robot, makespan);
    let mut f = Fluency {
        makespan,
        robot_idle: (makespan - length(&robot_acting)).max(0.0),
        ..Fluency::default()
    };
    let Some(human) = human else {
        return f;
    };
    let human_acting = acting(job, human, makespan);
    f.human_idle = (makespan - length(&human_acting)).max(0.0);
    f.concurrent = overlap(&robot_acting, &human_acting);
    let uses = area_uses(job);
    for pair in uses.windows(2) {
        let (first, second) = (&pair[0], &pair[1]);
        // A hand-over: the other agent takes the area, having been ready before it was free.
        if first.agent != second.agent && second.prep_start < first.exec_end {
            f.functional_delay += (second.exec_start - first.exec_end).max(0.0);
        }
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unions_merge_overlaps_and_drop_empty_spans() {
        assert_eq!(
            union(vec![(3.0, 5.0), (0.0, 1.0), (0.5, 2.0), (4.0, 4.0)]),
            vec![(0.0, 2.0), (3.0, 5.0)]
        );
        assert_eq!(length(&union(vec![(0.0, 1.0), (1.0, 3.0)])), 3.0);
    }

    #[test]
    fn overlap_is_the_common_time_of_two_timelines() {
        let a = [(0.0, 4.0), (6.0, 10.0)];
        let b = [(2.0, 7.0), (9.0, 12.0)];
        // [2, 4) + [6, 7) + [9, 10)
        assert_eq!(overlap(&a, &b), 4.0);
        assert_eq!(overlap(&a, &[]), 0.0);
        assert_eq!(overlap(&[(0.0, 1.0)], &[(1.0, 2.0)]), 0.0);
    }
}
