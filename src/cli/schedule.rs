//! `tandem check`, `tandem generate` and `tandem schedule`: task files and the exact
//! scheduler; also the argument checks `tandem bench solver` shares.

use std::path::{Path, PathBuf};

use crate::scheduler::{self, PlanParams};
use crate::{gantt, limits, task};

use super::CliError;
use super::args::ScheduleArgs;
use super::error::{count_in_range, in_range};

/// Loads every file, prints a summary line for each good one and every error, and fails if
/// any file is bad.
pub fn check(files: &[PathBuf]) -> Result<(), CliError> {
    let mut bad = 0;
    for path in files {
        match task::load(path) {
            Ok(set) => println!(
                "{}: ok: {:?}, {} tasks ({} allocatable), {} edges, {} agents, {} resources, {} blocks",
                path.display(),
                set.name,
                set.tasks.len(),
                set.allocatable_count(),
                set.edge_count(),
                set.agents.len(),
                set.resources.len(),
                set.blocks.len()
            ),
            Err(e) => {
                eprintln!("error: {e}");
                bad += 1;
            }
        }
    }
    if bad > 0 {
        return Err(CliError::bad_input(format!(
            "{bad} of {} files failed to load",
            files.len()
        )));
    }
    Ok(())
}

/// Writes the paper's benchmark case `case` drawn with `seed` to `output` or standard output.
pub fn generate(case: u8, seed: u64, output: Option<PathBuf>) -> Result<(), CliError> {
    let set = task::generate::case(case, seed)
        .ok_or_else(|| CliError::bad_input(format!("unknown case {case} (1-8)")))?;
    let text = task::to_toml(&set);
    match output {
        Some(path) => std::fs::write(&path, text).map_err(|e| CliError {
            code: 1,
            message: format!("cannot write {}: {e}", path.display()),
        })?,
        None => print!("{text}"),
    }
    Ok(())
}

/// Solves one file and prints the chart and summary, or the spec's JSON; with
/// `robustness`, also the makespans the plan gives when executed under the file's model.
pub fn schedule(args: &ScheduleArgs) -> Result<(), CliError> {
    let file = args.file.as_path();
    let set = task::load(file)?;
    let solver = solver_arg(&args.solver)?;
    let params = PlanParams {
        lambda: check_lambda(args.lambda)?,
        tick: in_range(&limits::TICK_S, "--tick", args.tick)?,
        ..PlanParams::default()
    };
    let episodes = args
        .robustness
        .map(|n| count_in_range(&limits::ROBUSTNESS_EPISODES, "--robustness", n))
        .transpose()?;
    let problem = scheduler::Problem::new(&set, &params)
        .map_err(|e| CliError::bad_input(format!("{}: {e}", file.display())))?;
    let settings = scheduler::SolveSettings {
        time_limit: time_limit_arg(args.time_limit)?,
        incumbent: None,
        ..Default::default()
    };
    let solution = solver.solve(&problem, &settings);
    if let Some(s) = &solution.schedule
        && let Err(violations) = scheduler::validate(&problem, s)
    {
        return Err(CliError {
            code: 1,
            message: format!(
                "internal error: the solver returned an invalid schedule: {}",
                violations[0]
            ),
        });
    }
    let robustness = match (episodes, &solution.schedule) {
        (Some(n), Some(plan)) => Some(robustness(file, &set, plan, problem.tick, n)?),
        _ => None,
    };
    if args.json {
        let mut out = solution.to_json(&problem);
        if let Some(r) = &robustness {
            out["robustness"] = r.to_json();
        }
        println!("{out}");
    } else {
        print_chart(&problem, &solution);
        print_summary(&set, &problem, &solution);
        if let Some(r) = &robustness {
            println!("{}", r.line());
        }
    }
    status(file, &solution)
}

/// The makespans a plan gives when executed as it stands, summarised.
struct Robustness {
    episodes: u64,
    plan_s: f64,
    deciles: [f64; 3],
}

impl Robustness {
    fn line(&self) -> String {
        let [p10, p50, p90] = self.deciles;
        format!(
            "robustness: the plan ({:.1} s) executed as it stands in {} episodes of the file's model: makespan p10 {p10:.1} s, p50 {p50:.1} s, p90 {p90:.1} s",
            self.plan_s, self.episodes
        )
    }

    fn to_json(&self) -> serde_json::Value {
        // Milliseconds are far below what a task file's durations can say.
        let [p10, p50, p90] = self.deciles.map(|v| (v * 1e3).round() / 1e3);
        serde_json::json!({
            "episodes": self.episodes,
            "plan_makespan_s": self.plan_s,
            "makespan_p10_s": p10,
            "makespan_p50_s": p50,
            "makespan_p90_s": p90,
        })
    }
}

fn robustness(
    file: &Path,
    set: &task::TaskSet,
    plan: &scheduler::Schedule,
    tick: f64,
    episodes: u64,
) -> Result<Robustness, CliError> {
    let makespans =
        crate::sim::robustness::makespans(set, plan, tick, episodes).map_err(|e| CliError {
            code: 1,
            message: format!("{}: executing the plan: {e}", file.display()),
        })?;
    Ok(Robustness {
        episodes,
        plan_s: plan.makespan() as f64 * tick,
        deciles: crate::sim::robustness::deciles(&makespans),
    })
}

/// The Gantt chart of the solution's schedule, if it has one.
fn print_chart(problem: &scheduler::Problem, solution: &scheduler::Solution) {
    if let Some(s) = &solution.schedule {
        let bars: Vec<gantt::Bar> = s
            .tasks
            .iter()
            .zip(&problem.tasks)
            .map(|(t, pt)| gantt::Bar {
                lane: t.agent,
                bounds: [t.start, t.execution_start, t.completion_start, t.end],
                label: pt.id.clone(),
            })
            .collect();
        print!("{}", gantt::render(&problem.agents, &bars, 100));
    }
}

/// A solve without a schedule is a failure (exit code 1).
fn status(file: &Path, solution: &scheduler::Solution) -> Result<(), CliError> {
    match solution.status {
        scheduler::Status::Optimal | scheduler::Status::Feasible => Ok(()),
        scheduler::Status::Infeasible => Err(CliError {
            code: 1,
            message: format!("{}: no schedule satisfies the rules", file.display()),
        }),
        scheduler::Status::Unknown => Err(CliError {
            code: 1,
            message: format!(
                "{}: no schedule found within the time limit",
                file.display()
            ),
        }),
    }
}

fn print_summary(
    set: &task::TaskSet,
    problem: &scheduler::Problem,
    solution: &scheduler::Solution,
) {
    let per_agent: Vec<String> = problem
        .agents
        .iter()
        .enumerate()
        .map(|(a, name)| {
            let n = solution
                .schedule
                .iter()
                .flat_map(|s| &s.tasks)
                .filter(|t| t.agent == a)
                .count();
            format!("{name} {n}")
        })
        .collect();
    println!(
        "{}: {} tasks ({} allocatable), lambda {}, tick {} s",
        set.name,
        set.tasks.len(),
        set.allocatable_count(),
        problem.lambda,
        problem.tick
    );
    println!(
        "status {} | makespan {} | objective {} | lower bound {:.6} | gap {:.2} % | {:.2} ms ({}, {} nodes)",
        solution.status.name(),
        solution.makespan().map_or("-".into(), |m| m.to_string()),
        solution
            .objective_ticks()
            .map_or("-".into(), |o| format!("{o:.6}")),
        solution.lower_bound_ticks(),
        100.0 * solution.gap().unwrap_or(1.0),
        solution.solve_ms(),
        solution.solver,
        solution.stats.nodes
    );
    println!("tasks per agent: {}", per_agent.join(", "));
}

pub fn solver_arg(name: &str) -> Result<Box<dyn scheduler::Solver>, CliError> {
    scheduler::solver_by_name(name)
        .ok_or_else(|| CliError::bad_input(format!("unknown solver {name:?} (auto, exact, cp)")))
}

pub fn check_lambda(lambda: f64) -> Result<f64, CliError> {
    in_range(&limits::LAMBDA, "--lambda", lambda)
}

pub fn time_limit_arg(seconds: f64) -> Result<std::time::Duration, CliError> {
    let seconds = in_range(&limits::TIME_LIMIT_S, "--time-limit", seconds)?;
    Ok(std::time::Duration::from_secs_f64(seconds))
}
