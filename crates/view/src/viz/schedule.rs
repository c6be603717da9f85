//! The schedule in 2D: a Gantt chart with one plan lane and one actual lane per agent (the plan
//! as outlined slots, what happened as filled bars, both coloured by the task's status), a time
//! axis in seconds, a legend and a "now" line; the dependency graph with its nodes coloured the
//! same way; the predicted makespan, solve times and rejections as scalars; the executive's log
//! as text, without the time it repeats and with a level only on what needs attention.

use super::Out;
use tandem_core::executive::job::{JobState, Status};
use tandem_core::scheduler::Schedule;
use tandem_core::task::TaskSet;
use tandem_twin::telemetry::ExecutiveView;

/// The Gantt chart's geometry. The x axis is seconds; the 2D view keeps x and y at one scale,
/// so the lane height is set from the time span the chart first shows, which keeps the chart
/// about 2.4 times as wide as it is high whatever the job's length.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Chart {
    /// Lanes: a plan lane and an actual lane per agent.
    lanes: usize,
    /// Lane height (chart units).
    lane: f32,
    /// The time axis runs from 0 to this (s), a multiple of `step`.
    span: f32,
    /// Seconds between tick marks.
    step: f32,
}

impl Chart {
    fn new(lanes: usize, first_makespan: f64) -> Chart {
        // Room for the plan to slip by half before the axis has to grow.
        let span = nice_span(1.5 * first_makespan);
        Chart {
            lanes,
            lane: span / 11.0,
            span,
            step: tick_step(span),
        }
    }

    fn bar(&self) -> f32 {
        0.7 * self.lane
    }

    /// The centre line of `lane` (y grows downwards in rerun's 2D view: lane 0 is the top).
    fn mid(&self, lane: usize) -> f32 {
        (lane as f32 + 0.5) * self.lane
    }

    fn bottom(&self) -> f32 {
        self.lanes as f32 * self.lane
    }

    /// Room left of 0 for the lane names (their text is drawn centred on a point).
    fn margin(&self) -> f32 {
        0.17 * self.span
    }
}

/// A span of at least 30 s, rounded up to a multiple of 10 s.
fn nice_span(seconds: f64) -> f32 {
    let s = seconds.max(30.0);
    ((s / 10.0).ceil() * 10.0) as f32
}

/// Tick spacing for about 6 to 12 ticks.
fn tick_step(span: f32) -> f32 {
    [5.0, 10.0, 20.0, 30.0, 60.0, 120.0, 300.0, 600.0]
        .into_iter()
        .find(|&s| span / s <= 12.0)
        .unwrap_or(1200.0)
}

/// Stacked thin strips draw a filled bar: a single thick strip would get round caps half a
/// bar high, which would stretch short tasks. Each strip is shortened by its own radius and
/// drawn a little thicker than its share, so that neighbours overlap without seams.
const STRIPS: usize = 8;

/// A filled bar from `x0` to `x1` centred on `y`, `height` high, as `STRIPS` strips.
fn bar_strips(x0: f32, x1: f32, y: f32, height: f32) -> (Vec<[[f32; 2]; 2]>, f32) {
    let r = height / (2.0 * STRIPS as f32);
    let (a, b) = if x1 - x0 > 2.0 * r {
        (x0 + r, x1 - r)
    } else {
        let m = 0.5 * (x0 + x1);
        (m, m)
    };
    let strips = (0..STRIPS)
        .map(|k| {
            let yk = y - 0.5 * height + r * (2 * k + 1) as f32;
            [[a, yk], [b, yk]]
        })
        .collect();
    (strips, r)
}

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
    agents: Vec<String>,
    chart: Option<Chart>,
    last_plan: Option<Schedule>,
    last_status: Vec<Status>,
    last_makespan: Option<f64>,
    solves_logged: usize,
    /// Rejections seen so far, per task.
    rejections: Vec<usize>,
    /// Whether any task is running (its actual box grows with time).
    running: bool,
}

impl ScheduleLog {
    pub(crate) fn start(&mut self, out: &mut Out<'_>, set: &TaskSet) {
        self.agents = set.agents.clone();
        self.rejections = vec![0; set.tasks.len()];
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
        out.log_static(
            "plots/predicted_makespan_s",
            &rerun::SeriesLines::new()
                .with_names(["predicted makespan (s)"])
                .with_colors([[90, 160, 255, 255]])
                .with_widths([2.0]),
        );
        out.log_static(
            "plots/solve_ms",
            &rerun::SeriesPoints::new()
                .with_names(["solve time (ms)"])
                .with_colors([[200, 120, 255, 255]])
                .with_marker_sizes([2.5]),
        );
        out.log_static(
            "plots/markers/rejection",
            &rerun::SeriesPoints::new()
                .with_names(["rejection"])
                .with_colors([[255, 200, 40, 255]])
                .with_markers([rerun::components::MarkerShape::Cross])
                .with_marker_sizes([9.0]),
        );
    }

    /// The lanes, their names, the time axis and the legend: once the first plan fixes the
    /// scale, and again whenever the axis has to grow.
    fn log_frame(&self, out: &mut Out<'_>, chart: &Chart) {
        let mut centres = Vec::new();
        let mut labels = Vec::new();
        for (a, name) in self.agents.iter().enumerate() {
            for (k, what) in ["plan", "actual"].iter().enumerate() {
                centres.push([-0.5 * chart.margin(), chart.mid(2 * a + k)]);
                labels.push(format!("{name} {what}"));
            }
        }
        out.log(
            "schedule/gantt/lanes",
            &rerun::Points2D::new(centres)
                .with_labels(labels)
                .with_colors([[225, 225, 230, 255]])
                .with_radii([0.0])
                .with_show_labels(true),
        );
        // Faint gridlines at every tick, heavier lines between the agents.
        let top = -0.1 * chart.lane;
        let bottom = chart.bottom() + 0.15 * chart.lane;
        let ticks: Vec<f32> = (0..)
            .map(|k| k as f32 * chart.step)
            .take_while(|&t| t <= chart.span + 1e-3)
            .collect();
        let mut grid: Vec<[[f32; 2]; 2]> = ticks.iter().map(|&t| [[t, top], [t, bottom]]).collect();
        for a in 0..=self.agents.len() {
            let y = (2 * a) as f32 * chart.lane;
            grid.push([[-chart.margin(), y], [chart.span, y]]);
        }
        out.log(
            "schedule/gantt/grid",
            &rerun::LineStrips2D::new(grid)
                .with_colors([[110, 110, 120, 120]])
                .with_radii([-0.6])
                .with_draw_order(-10.0),
        );
        let axis_y = bottom;
        let mut axis: Vec<Vec<[f32; 2]>> = vec![vec![[0.0, axis_y], [chart.span, axis_y]]];
        axis.extend(
            ticks
                .iter()
                .map(|&t| vec![[t, axis_y], [t, axis_y + 0.12 * chart.lane]]),
        );
        out.log(
            "schedule/gantt/axis",
            &rerun::LineStrips2D::new(axis)
                .with_colors([[200, 200, 205, 255]])
                .with_radii([-1.0]),
        );
        out.log(
            "schedule/gantt/axis_labels",
            &rerun::Points2D::new(ticks.iter().map(|&t| [t, axis_y + 0.3 * chart.lane]))
                .with_labels(ticks.iter().map(|t| format!("{t:.0} s")))
                .with_colors([[200, 200, 205, 255]])
                .with_radii([0.0])
                .with_show_labels(true),
        );
        // The legend under the axis: what outline and fill mean, and the status colours.
        let legend_y = chart.bottom() + 1.0 * chart.lane;
        let entries: Vec<(String, [u8; 4])> = [
            ("plan: outline".to_string(), [225, 225, 230, 255]),
            ("actual: filled".to_string(), [225, 225, 230, 255]),
        ]
        .into_iter()
        .chain(
            STATUSES
                .iter()
                .map(|s| (status_name(s).to_string(), status_color(s))),
        )
        .collect();
        let gap = chart.span / entries.len() as f32;
        out.log(
            "schedule/gantt/legend",
            &rerun::Points2D::new((0..entries.len()).map(|i| [(i as f32 + 0.5) * gap, legend_y]))
                .with_labels(entries.iter().map(|(l, _)| l.clone()))
                .with_colors(entries.iter().map(|&(_, c)| c))
                .with_radii([0.0])
                .with_show_labels(true),
        );
        // An invisible frame around it all, so that the view's automatic bounds take in the
        // lane names and the legend (text is not part of a scene's extent).
        out.log(
            "schedule/gantt/frame",
            &rerun::Boxes2D::from_mins_and_sizes(
                [[-chart.margin(), -0.8 * chart.lane]],
                [[
                    chart.margin() + chart.span + 0.03 * chart.span,
                    chart.bottom() + 2.2 * chart.lane,
                ]],
            )
            .with_colors([[0, 0, 0, 0]]),
        );
    }

    /// The chart once it is known, grown to take in `until` seconds.
    fn chart_for(
        &mut self,
        out: &mut Out<'_>,
        first_makespan: Option<f64>,
        until: f64,
    ) -> Option<Chart> {
        let mut chart = match (self.chart, first_makespan) {
            (Some(c), _) => c,
            (None, Some(m)) => {
                let c = Chart::new(2 * self.agents.len(), m.max(until));
                self.log_frame(out, &c);
                self.chart = Some(c);
                c
            }
            (None, None) => return None,
        };
        if until as f32 > chart.span - 0.02 * chart.span {
            chart.span = nice_span(until + 0.1 * chart.span as f64);
            chart.step = tick_step(chart.span);
            self.log_frame(out, &chart);
            self.chart = Some(chart);
        }
        Some(chart)
    }

    pub(crate) fn update(&mut self, out: &mut Out<'_>, view: &ExecutiveView<'_>) {
        let statuses: Vec<Status> = view.job.tasks().iter().map(|r| r.status).collect();
        let status_changed = statuses != self.last_status;
        let plan_changed = view.plan != self.last_plan.as_ref();
        if plan_changed {
            self.last_plan = view.plan.cloned();
        }
        let plan_end = view.plan.map(|p| p.makespan() as f64 * view.tick);
        let until = plan_end.unwrap_or(0.0).max(view.time);
        if let Some(chart) = self.chart_for(out, plan_end, until) {
            if (plan_changed || status_changed)
                && let Some(plan) = view.plan
            {
                log_plan(out, &chart, view.set, view.job, plan, view.tick);
            }
            if status_changed || self.running {
                log_actual(out, &chart, view.set, view.job, view.time);
            }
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
        // A rejection: a marker on the makespan plot, at the makespan it leads to.
        for (i, record) in view.job.tasks().iter().enumerate() {
            let seen = self.rejections.get(i).copied().unwrap_or(0);
            if record.rejected_by.len() > seen {
                if let Some(m) = predicted.or(self.last_makespan) {
                    out.log("plots/markers/rejection", &rerun::Scalars::single(m));
                }
                if let Some(n) = self.rejections.get_mut(i) {
                    *n = record.rejected_by.len();
                }
            }
        }
        for (_, text) in view.new_entries {
            let body = without_time(text);
            out.log("events", &super::event(level_of(body), body));
        }
    }

    /// The "now" line across every lane, named above the chart.
    pub(crate) fn now(&mut self, out: &mut Out<'_>, time: f64) {
        let Some(chart) = self.chart_for(out, None, time) else {
            return;
        };
        let t = time as f32;
        let top = -0.3 * chart.lane;
        out.log(
            "schedule/gantt/now",
            &rerun::LineStrips2D::new([[[t, top], [t, chart.bottom() + 0.15 * chart.lane]]])
                .with_colors([[255, 70, 70, 255]])
                .with_radii([-1.5])
                .with_draw_order(40.0),
        );
        out.log(
            "schedule/gantt/now_label",
            &rerun::Points2D::new([[t, -0.55 * chart.lane]])
                .with_labels([format!("now {time:.1} s")])
                .with_colors([[255, 90, 90, 255]])
                .with_radii([0.0])
                .with_show_labels(true)
                .with_draw_order(40.0),
        );
    }
}

/// Every status, in the order a task goes through them (for the legend).
const STATUSES: [Status; 5] = [
    Status::Waiting,
    Status::Offered { agent: 0 },
    Status::Assigned { agent: 0 },
    Status::Running {
        agent: 0,
        phase: tandem_core::task::Phase::Execution,
    },
    Status::Done { agent: 0 },
];

/// The executive's log lines start with their time, which the view's time column shows.
fn without_time(text: &str) -> &str {
    let t = text.trim_start();
    match t.split_once(char::is_whitespace) {
        Some((first, rest)) if first.parse::<f64>().is_ok() => rest.trim_start(),
        _ => t,
    }
}

/// A level that means something: a refusal is a warning, a fault an error, and the routine
/// flow of offers, starts and completions is plain information, so the warnings stand out.
/// (Every line needs a level: the view would carry the last one over to a line without.)
fn level_of(body: &str) -> &'static str {
    let lower = body.to_lowercase();
    if ["fault", "stopped", "lost", "error"]
        .iter()
        .any(|w| lower.contains(w))
    {
        rerun::TextLogLevel::ERROR
    } else if ["reject", "undo", "withdraw", "fail", "overrun"]
        .iter()
        .any(|w| lower.contains(w))
    {
        rerun::TextLogLevel::WARN
    } else {
        rerun::TextLogLevel::INFO
    }
}

/// Bars, one per task: fill strips at `path`, ids at `path`_labels; with `outline`, also the
/// box around each bar at `path`.
struct Bars {
    strips: Vec<[[f32; 2]; 2]>,
    strip_colors: Vec<[u8; 4]>,
    radius: f32,
    centres: Vec<[f32; 2]>,
    labels: Vec<String>,
    mins: Vec<[f32; 2]>,
    sizes: Vec<[f32; 2]>,
    colors: Vec<[u8; 4]>,
}

impl Bars {
    fn new() -> Self {
        Bars {
            strips: Vec::new(),
            strip_colors: Vec::new(),
            radius: 0.0,
            centres: Vec::new(),
            labels: Vec::new(),
            mins: Vec::new(),
            sizes: Vec::new(),
            colors: Vec::new(),
        }
    }

    // One bar's lane, span, colour and label: each a different thing, so no struct would read
    // better than the arguments.
    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        chart: &Chart,
        lane: usize,
        start: f32,
        end: f32,
        fill: [u8; 4],
        color: [u8; 4],
        label: String,
    ) {
        // A hair's gap between back-to-back tasks, so that they read as two bars.
        let gap = 0.003 * chart.span;
        let (start, end) = if end - start > 4.0 * gap {
            (start + gap, end - gap)
        } else {
            (start, end.max(start + 0.05))
        };
        let (strips, r) = bar_strips(start, end, chart.mid(lane), chart.bar());
        self.radius = r;
        self.strip_colors
            .extend(std::iter::repeat_n(fill, strips.len()));
        self.strips.extend(strips);
        self.centres.push([0.5 * (start + end), chart.mid(lane)]);
        self.labels.push(label);
        self.mins.push([start, chart.mid(lane) - 0.5 * chart.bar()]);
        self.sizes.push([end - start, chart.bar()]);
        self.colors.push(color);
    }

    fn log(self, out: &mut Out<'_>, path: &str, outline: bool) {
        out.log(
            path,
            &rerun::LineStrips2D::new(self.strips)
                .with_colors(self.strip_colors)
                .with_radii([self.radius * 1.4])
                .with_draw_order(10.0),
        );
        if outline {
            out.log(
                &format!("{path}_outline"),
                &rerun::Boxes2D::from_mins_and_sizes(self.mins, self.sizes)
                    .with_colors(self.colors)
                    .with_radii([-1.5])
                    .with_draw_order(11.0),
            );
        }
        out.log(
            &format!("{path}_labels"),
            &rerun::Points2D::new(self.centres)
                .with_labels(self.labels)
                .with_colors([[245, 245, 245, 255]])
                .with_radii([0.0])
                .with_show_labels(true)
                .with_draw_order(20.0),
        );
    }
}

/// The plan: each task's planned slot on its agent's plan lane, a faint fill inside an
/// outline in its status colour.
fn log_plan(
    out: &mut Out<'_>,
    chart: &Chart,
    set: &TaskSet,
    job: &JobState,
    plan: &Schedule,
    tick: f64,
) {
    let mut bars = Bars::new();
    for (i, (times, record)) in plan.tasks.iter().zip(job.tasks()).enumerate() {
        let start = (times.start as f64 * tick) as f32;
        let end = (times.end as f64 * tick) as f32;
        let [r, g, b, _] = status_color(&record.status);
        bars.push(
            chart,
            2 * times.agent,
            start,
            end,
            [r, g, b, 60],
            [r, g, b, 255],
            set.tasks[i].id.clone(),
        );
    }
    bars.log(out, "schedule/gantt/plan", true);
}

/// What happened: each started task from its first phase to its end (or now), filled in its
/// status colour on its agent's actual lane.
fn log_actual(out: &mut Out<'_>, chart: &Chart, set: &TaskSet, job: &JobState, now: f64) {
    let mut bars = Bars::new();
    for (i, record) in job.tasks().iter().enumerate() {
        let (Some(start), Some(agent)) = (record.phase_start[0], record.agent()) else {
            continue;
        };
        let end = record.end.unwrap_or(now);
        let color = status_color(&record.status);
        let mut label = set.tasks[i].id.clone();
        if !record.rejected_by.is_empty() {
            let by: Vec<&str> = record
                .rejected_by
                .iter()
                .filter_map(|&a| set.agents.get(a).map(String::as_str))
                .collect();
            label.push_str(&format!(" (rejected by {})", by.join(", ")));
        }
        bars.push(
            chart,
            2 * agent + 1,
            start as f32,
            end as f32,
            color,
            color,
            label,
        );
    }
    bars.log(out, "schedule/gantt/actual", false);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_lines_lose_the_time_the_view_shows() {
        assert_eq!(
            without_time("    12.1  <- human completes t01"),
            "<- human completes t01"
        );
        assert_eq!(without_time("human rejects t06"), "human rejects t06");
        assert_eq!(without_time("t06 done"), "t06 done");
    }

    #[test]
    fn only_what_needs_attention_has_a_warning_or_error_level() {
        assert_eq!(level_of("<- human rejects t06"), rerun::TextLogLevel::WARN);
        assert_eq!(level_of("arm fault: reflex"), rerun::TextLogLevel::ERROR);
        assert_eq!(
            level_of("-> assign t02 to human"),
            rerun::TextLogLevel::INFO
        );
        assert_eq!(
            level_of("<- robot completes t00"),
            rerun::TextLogLevel::INFO
        );
    }

    #[test]
    fn the_chart_keeps_its_aspect_and_grows_in_whole_ticks() {
        let c = Chart::new(4, 54.0);
        assert_eq!(c.span, 90.0);
        assert_eq!(c.step, 10.0);
        // Width (names, axis) against height (lanes, axis, legend): the same for a short and
        // a long job, because the lanes scale with the span.
        let aspect = |c: &Chart| (c.margin() + c.span) / (c.bottom() + 3.0 * c.lane);
        let long = Chart::new(4, 600.0);
        assert!((1.6..2.6).contains(&aspect(&c)), "{}", aspect(&c));
        assert!((aspect(&c) - aspect(&long)).abs() < 0.01);
        assert_eq!(nice_span(12.0), 30.0);
        assert_eq!(nice_span(301.0), 310.0);
        assert!(tick_step(310.0) >= 30.0);
        assert!(long.span / long.step <= 12.0);
    }

    #[test]
    fn a_bar_is_filled_edge_to_edge_and_a_short_one_stays_short() {
        let (strips, r) = bar_strips(10.0, 20.0, 5.0, 2.0);
        assert_eq!(strips.len(), STRIPS);
        // With round caps of radius r, each strip spans exactly 10..20.
        for s in &strips {
            assert!((s[0][0] - r - 10.0).abs() < 1e-5 && (s[1][0] + r - 20.0).abs() < 1e-5);
        }
        let ys: Vec<f32> = strips.iter().map(|s| s[0][1]).collect();
        assert!((ys[0] - r - 4.0).abs() < 1e-5 && (ys[STRIPS - 1] + r - 6.0).abs() < 1e-5);
        let (short, _) = bar_strips(10.0, 10.1, 5.0, 2.0);
        assert!(short.iter().all(|s| s[0][0] == s[1][0]));
    }
}
