//! `tandem simulate`: one episode of the abstract simulation, as a log and a Gantt chart.

use std::path::Path;

use serde_json::{Value, json};

use crate::executive::{Describe, Entry, Event, Logged};
use crate::gantt;
use crate::scheduler::{Schedule, TaskTimes};
use crate::sim::{self, Episode, Scenario, Seeds, WorldConfig, methods};
use crate::task::{self, TaskSet};

use super::CliError;
use super::args::{SimulateArgs, world_config};

pub struct Options<'a> {
    pub set: TaskSet,
    /// Names the random streams (see `sim::draws::case_scenario`).
    pub tag: u64,
    pub origin: String,
    pub method: &'a str,
    pub seeds: Seeds,
    pub det_job: bool,
    /// Realised durations and answers (and maybe the planner's sample) given, not drawn.
    pub truth: Option<sim::Truth>,
    pub world: WorldConfig,
    pub json: bool,
}

/// `tandem simulate`: the arguments turned into [`Options`], then [`run`].
pub fn command(args: SimulateArgs) -> Result<(), CliError> {
    let (set, tag) = task_set(&args.file, args.dist_seed)?;
    let truth = match &args.truth {
        Some(path) => Some(read_truth(path, &set)?),
        None => None,
    };
    let mut world = world_config(args.area, args.response);
    // Agents named "human" go first, as in the paper's code.
    world.priority = sim::methods::human_first(&set);
    run(Options {
        set,
        tag,
        origin: args.file,
        method: &args.method,
        seeds: Seeds {
            dist: args.dist_seed,
            schedule: args.schedule_seed.unwrap_or(args.seed),
            sim: args.seed,
            answer: args.answer_seed.unwrap_or(args.seed),
        },
        det_job: args.det_job,
        truth,
        world,
        json: args.json,
    })
}

/// Reads and checks a truth file against the task set (exit 2 on any problem).
pub fn read_truth(path: &Path, set: &TaskSet) -> Result<sim::Truth, CliError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::bad_input(format!("cannot read {origin}: {e}")))?;
    sim::truth::parse(&text, &origin, set).map_err(|e| CliError::bad_input(e.to_string()))
}

/// The task set of a file, or of `case:N` drawn with `dist_seed`, and its stream tag.
pub fn task_set(file: &str, dist_seed: u64) -> Result<(TaskSet, u64), CliError> {
    if let Some(n) = file.strip_prefix("case:") {
        let case: u8 = n
            .parse()
            .ok()
            .filter(|c| (1..=8).contains(c))
            .ok_or_else(|| CliError::bad_input(format!("unknown case \"{n}\" (1-8)")))?;
        let set = task::generate::case(case, dist_seed)
            .ok_or_else(|| CliError::bad_input(format!("unknown case {case}")))?;
        return Ok((set, sim::draws::case_scenario(case, dist_seed)));
    }
    Ok((task::load(Path::new(file))?, 0))
}

pub fn run(opts: Options) -> Result<(), CliError> {
    let set = opts.set;
    let scenario = match &opts.truth {
        Some(truth) => Scenario::with_truth(
            &set,
            opts.tag,
            opts.seeds,
            opts.det_job,
            opts.world.response,
            truth,
        ),
        None => Scenario::draw(
            &set,
            opts.tag,
            opts.seeds,
            opts.det_job,
            opts.world.response,
        ),
    };
    let policy = methods::build(opts.method, &scenario, methods::Budget::default())
        .map_err(|e| CliError::bad_input(e.to_string()))?;
    let episode = sim::run(&scenario, policy, &opts.world).map_err(|e| CliError {
        code: 1,
        message: format!("{}: {e}", opts.origin),
    })?;
    if opts.json {
        println!("{:#}", to_json(&scenario, &episode, opts.method));
    } else {
        print!("{}", text(&scenario, &episode, opts.method));
    }
    Ok(())
}

fn bounds(t: &TaskTimes) -> [i64; 4] {
    [t.start, t.execution_start, t.completion_start, t.end]
}

/// The event log, a plan-against-actual chart and a summary.
pub fn text(scenario: &Scenario, episode: &Episode, method: &str) -> String {
    let job = &scenario.job;
    let mut out = String::new();
    out.push_str(&format!(
        "{}: method {method}, seeds dist {} schedule {} sim {} answer {}, det_job {}\n\n",
        job.name,
        scenario.seeds.dist,
        scenario.seeds.schedule,
        scenario.seeds.sim,
        scenario.seeds.answer,
        scenario.det_job
    ));
    out.push_str("    time  event (<- in, -> out)\n");
    for entry in episode.executive.log() {
        out.push_str(&format!("{}\n", Describe(job, entry)));
    }
    out.push('\n');
    out.push_str(&chart(job, episode.first_plan.as_ref(), &episode.actual));
    let stats = episode.executive.policy().stats();
    out.push_str(&format!("\nmakespan {:.0} s", episode.makespan));
    if let Some(p) = stats.first_makespan {
        out.push_str(&format!(" (first plan {p:.0} s)"));
    }
    out.push_str(&format!(
        ", rejections {}, re-plans {}",
        episode.executive.job().rejections(),
        stats.solve_ms.len()
    ));
    if let Some(max) = stats.solve_ms.iter().copied().reduce(f64::max) {
        out.push_str(&format!(", slowest solve {max:.2} ms"));
    }
    out.push('\n');
    out
}

/// One lane per agent for the first plan and one for what happened.
pub fn chart(job: &TaskSet, plan: Option<&Schedule>, actual: &[TaskTimes]) -> String {
    let mut lanes = Vec::new();
    let mut bars = Vec::new();
    let mut lane_of = |name: String, tasks: &[TaskTimes], agent: usize| {
        let lane = lanes.len();
        lanes.push(name);
        bars.extend(
            tasks
                .iter()
                .enumerate()
                .filter(|(_, t)| t.agent == agent)
                .map(|(i, t)| gantt::Bar {
                    lane,
                    bounds: bounds(t),
                    label: job.tasks[i].id.clone(),
                }),
        );
    };
    for (a, name) in job.agents.iter().enumerate() {
        if let Some(plan) = plan {
            lane_of(format!("{name} plan"), &plan.tasks, a);
        }
        lane_of(format!("{name} actual"), actual, a);
    }
    gantt::render(&lanes, &bars, 100)
}

fn entry_json(job: &TaskSet, logged: &Logged) -> Value {
    let id = |t: usize| job.tasks[t].id.clone();
    let who = |a: usize| job.agents[a].clone();
    match logged.entry {
        Entry::In(e) => match e {
            Event::Accepted { task, agent } => {
                json!({"time": logged.time, "event": "accepted", "task": id(task), "agent": who(agent)})
            }
            Event::Rejected { task, agent } => {
                json!({"time": logged.time, "event": "rejected", "task": id(task), "agent": who(agent)})
            }
            Event::PhaseStarted { task, agent, phase } => json!({
                "time": logged.time, "event": "phase_started", "task": id(task),
                "agent": who(agent), "phase": phase.name()
            }),
            Event::Completed { task, agent } => {
                json!({"time": logged.time, "event": "completed", "task": id(task), "agent": who(agent)})
            }
            Event::Undone { task } => {
                json!({"time": logged.time, "event": "undone", "task": id(task)})
            }
            Event::Failed { task, agent } => {
                json!({"time": logged.time, "event": "failed", "task": id(task), "agent": who(agent)})
            }
        },
        Entry::Out(c) => {
            let kind = match c {
                crate::executive::Command::Assign { .. } => "assign",
                crate::executive::Command::Offer { .. } => "offer",
                crate::executive::Command::Withdraw { .. } => "withdraw",
            };
            json!({"time": logged.time, "command": kind, "task": id(c.task()), "agent": who(c.agent())})
        }
    }
}

pub fn to_json(scenario: &Scenario, episode: &Episode, method: &str) -> Value {
    let job = &scenario.job;
    let stats = episode.executive.policy().stats();
    let phases = |t: &TaskTimes| {
        json!({
            "agent": job.agents[t.agent],
            "preparation": [t.start, t.execution_start],
            "execution": [t.execution_start, t.completion_start],
            "completion": [t.completion_start, t.end],
        })
    };
    let tasks: Vec<Value> = episode
        .actual
        .iter()
        .enumerate()
        .map(|(i, t)| {
            json!({
                "id": job.tasks[i].id,
                "actual": phases(t),
                "planned": episode.first_plan.as_ref().map(|p| phases(&p.tasks[i])),
            })
        })
        .collect();
    json!({
        "task_set": job.name,
        "method": method,
        "seeds": {
            "dist": scenario.seeds.dist, "schedule": scenario.seeds.schedule,
            "sim": scenario.seeds.sim, "answer": scenario.seeds.answer,
        },
        "det_job": scenario.det_job,
        "makespan": episode.makespan,
        "planned_makespan": stats.first_makespan,
        "rejections": episode.executive.job().rejections(),
        "replans": stats.solve_ms.len(),
        "solve_ms_max": stats.solve_ms.iter().copied().reduce(f64::max),
        "greedy_fallbacks": stats.greedy_fallbacks,
        "tasks": tasks,
        "log": episode.executive.log().iter().map(|l| entry_json(job, l)).collect::<Vec<_>>(),
    })
}
