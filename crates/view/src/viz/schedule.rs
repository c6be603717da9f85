//! The schedule in 2D: a Gantt chart with one plan lane and one actual lane per agent, boxes
//! coloured by the task's status and a "now" line; the dependency graph with its nodes
//! coloured the same way; the predicted makespan and solve times as scalars; the executive's
//! log as text.

use super::Out;
use tandem_core::executive::job::{JobState, Status};
use tandem_core::scheduler::Schedule;
use tandem_core::task::TaskSet;
use tandem_twin::telemetry::ExecutiveView;

/// Height of a Gantt lane in chart units (the x axis is seconds).
const LANE: f32 = 4.0;
const BOX: f32 = 0.8 * LANE;

/// The colour of a task's status, shared by the Gantt chart and the graph.
pub fn status_color(status: &Status) -> [u8; 4] {
    match status {
        Status::Waiting => [150, 150, 150, 255],
        Status::Offered { .. } => [240, 200, 40, 255],
        Status::Assigned { .. } => [70, 130, 230, 255],
        Status::Running { .. } => [250, 140, 30, 255],
        Status::Done { .. } => [60, 180, 80, 255],
    }
}

pub fn status_name(status: &Status) -> &'static str {
    match status {
        Status::Waiting => "waiting",
        Status::Offered { .. } => "offered",
        Status::Assigned { .. } => "assigned",
        Status::Running { .. } => "running",
        Status::Done { .. } => "done",
    }
}

#[derive(Default)]
pub(crate) struct ScheduleLog {
    lanes: usize,
    last_plan: Option<Schedule>,
    last_status: Vec<Status>,
    last_makespan: Option<f64>,
    solves_logged: usize,
    /// Whether any task is running (its actual box grows with time).
    running: bool,
}

impl ScheduleLog {
    pub(crate) fn start(&mut self, out: &mut Out<'_>, set: &TaskSet) {
        self.lanes = 2 * set.agents.len();
        let mut centres = Vec::new();
        let mut labels = Vec::new();
        for (a, name) in set.agents.iter().enumerate() {
            for (k, what) in ["plan", "actual"].iter().enumerate() {
                centres.push([-1.0, lane_y(2 * a + k) + 0.5 * BOX]);
                labels.push(format!("{name} {what}"));
            }
        }
        out.log_static(
            "schedule/gantt/lanes",
            &rerun::Points2D::new(centres)
                .with_labels(labels)
                .with_radii([0.01])
                .with_show_labels(true),
        );
        let edges: Vec<(String, String)> = set
            .tasks
            .iter()
            .flat_map(|t| {
                t.after
                    .iter()
                    .map(|&p| (set.tasks[p].id.clone(), t.id.clone()))
            })
            .collect();
        out.log_static(
            "schedule/graph",
            &rerun::GraphEdges::new(edges).with_directed_edges(),
        );
    }

    pub(crate) fn update(&mut self, out: &mut Out<'_>, view: &ExecutiveView<'_>) {
        let statuses: Vec<Status> = view.job.tasks().iter().map(|r| r.status).collect();
        let status_changed = statuses != self.last_status;
        let plan_changed = view.plan != self.last_plan.as_ref();
        if plan_changed {
            self.last_plan = view.plan.cloned();
        }
        if (plan_changed || status_changed)
            && let Some(plan) = view.plan
        {
            out.log(
                "schedule/gantt/plan",
                &plan_boxes(view.set, view.job, plan, view.tick),
            );
        }
        if status_changed || self.running {
            out.log(
                "schedule/gantt/actual",
                &actual_boxes(view.set, view.job, view.time),
            );
        }
        if status_changed {
            out.log("schedule/graph", &graph_nodes(view.set, view.job));
            self.last_status = statuses;
            self.running = view
                .job
                .tasks()
                .iter()
                .any(|r| matches!(r.status, Status::Running { .. }));
        }
        let predicted = view
            .plan
            .map(|p| p.makespan() as f64 * view.tick)
            .or_else(|| view.job.makespan());
        if predicted != self.last_makespan
            && let Some(m) = predicted
        {
            out.log("plots/predicted_makespan_s", &rerun::Scalars::single(m));
            self.last_makespan = predicted;
        }
        for &ms in view.stats.solve_ms.iter().skip(self.solves_logged) {
            out.log("plots/solve_ms", &rerun::Scalars::single(ms));
        }
        self.solves_logged = view.stats.solve_ms.len();
        for (_, text) in view.new_entries {
            out.log(
                "events",
                &rerun::TextLog::new(text.as_str()).with_level(rerun::TextLogLevel::INFO),
            );
        }
    }

    /// The "now" line across every lane.
    pub(crate) fn now(&mut self, out: &mut Out<'_>, time: f64) {
        let t = time as f32;
        let top = lane_y(self.lanes) + LANE;
        out.log(
            "schedule/gantt/now",
            &rerun::LineStrips2D::new([[[t, -LANE], [t, top]]])
                .with_colors([[255, 60, 60, 255]])
                .with_labels(["now"]),
        );
    }
}

fn lane_y(lane: usize) -> f32 {
    lane as f32 * LANE
}

fn plan_boxes(set: &TaskSet, job: &JobState, plan: &Schedule, tick: f64) -> rerun::Boxes2D {
    let mut mins = Vec::new();
    let mut sizes = Vec::new();
    let mut colors = Vec::new();
    let mut labels = Vec::new();
    for (i, (times, record)) in plan.tasks.iter().zip(job.tasks()).enumerate() {
        let start = (times.start as f64 * tick) as f32;
        let end = (times.end as f64 * tick) as f32;
        mins.push([start, lane_y(2 * times.agent)]);
        sizes.push([(end - start).max(0.05), BOX]);
        let [r, g, b, _] = status_color(&record.status);
        colors.push([r, g, b, 140]);
        labels.push(set.tasks[i].id.clone());
    }
    rerun::Boxes2D::from_mins_and_sizes(mins, sizes)
        .with_colors(colors)
        .with_labels(labels)
        .with_radii([0.03])
}

fn actual_boxes(set: &TaskSet, job: &JobState, now: f64) -> rerun::Boxes2D {
    let mut mins = Vec::new();
    let mut sizes = Vec::new();
    let mut colors = Vec::new();
    let mut labels = Vec::new();
    for (i, record) in job.tasks().iter().enumerate() {
        let (Some(start), Some(agent)) = (record.phase_start[0], record.agent()) else {
            continue;
        };
        let end = record.end.unwrap_or(now);
        mins.push([start as f32, lane_y(2 * agent + 1)]);
        sizes.push([((end - start) as f32).max(0.05), BOX]);
        colors.push(status_color(&record.status));
        let mut label = set.tasks[i].id.clone();
        if !record.rejected_by.is_empty() {
            label.push_str(" (rejected)");
        }
        labels.push(label);
    }
    rerun::Boxes2D::from_mins_and_sizes(mins, sizes)
        .with_colors(colors)
        .with_labels(labels)
        .with_radii([0.08])
}

/// Nodes placed by [`TaskSet::graph_layout`].
fn graph_nodes(set: &TaskSet, job: &JobState) -> rerun::GraphNodes {
    let n = set.tasks.len();
    let layout = set.graph_layout();
    let ids: Vec<String> = set.tasks.iter().map(|t| t.id.clone()).collect();
    let positions: Vec<[f32; 2]> = (0..n)
        .map(|t| [layout[t].0 as f32 * 120.0, layout[t].1 as f32 * 70.0])
        .collect();
    let labels: Vec<String> = set
        .tasks
        .iter()
        .zip(job.tasks())
        .map(|(t, r)| {
            let who = r.agent().map(|a| set.agents[a].as_str()).unwrap_or("-");
            format!("{} {} ({who})", t.id, status_name(&r.status))
        })
        .collect();
    let colors: Vec<[u8; 4]> = job
        .tasks()
        .iter()
        .map(|r| status_color(&r.status))
        .collect();
    rerun::GraphNodes::new(ids)
        .with_positions(positions)
        .with_labels(labels)
        .with_colors(colors)
}
