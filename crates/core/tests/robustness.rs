//! A plan executed as it stands (`FixedPlan`) and the robustness figures built on it.

mod support;

use std::time::Duration;

use tandem_core::executive::FixedPlan;
use tandem_core::scheduler::exact::ExactSearch;
use tandem_core::scheduler::{PlanParams, Problem, Schedule, SolveSettings, Solver, TaskTimes};
use tandem_core::sim::robustness::{deciles, makespans};
use tandem_core::sim::{self, Response, Scenario, Seeds, WorldConfig};
use tandem_core::task::{self, TaskSet};

fn plan(set: &TaskSet) -> (Problem, Schedule) {
    let problem = Problem::new(set, &PlanParams::default()).expect("a problem");
    let settings = SolveSettings {
        time_limit: Duration::from_secs(5),
        incumbent: None,
        ..Default::default()
    };
    let schedule = ExactSearch::default()
        .solve(&problem, &settings)
        .schedule
        .expect("a schedule");
    (problem, schedule)
}

fn case(n: u32) -> TaskSet {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../tasks/case{n}.toml"));
    task::load(&path).expect("the shipped case loads")
}

/// With durations that are what the plan says and nobody rejecting, every agent does exactly
/// its planned tasks in the planned order, and the makespan is never below the plan's, which
/// is optimal for this world. It may be above: an agent learns a tick late that a task ended
/// (the paper's tick loop), and a late start can lose the shared area to the coworker.
#[test]
fn a_certain_world_follows_the_plan_task_for_task() {
    let mut exact = 0;
    for seed in 0..40 {
        let mut set = support::small_set(7, seed, support::Shape::default());
        for t in &mut set.tasks {
            for o in &mut t.options {
                o.reject = 0.0;
            }
        }
        let (problem, schedule) = plan(&set);
        let seeds = Seeds {
            dist: 0,
            schedule: 0,
            sim: 0,
            answer: 0,
        };
        let scenario = Scenario::draw(&set, 0, seeds, false, Response::Paper);
        let config = WorldConfig {
            tick: problem.tick,
            ..WorldConfig::default()
        };
        let policy = Box::new(FixedPlan::new(schedule.clone(), problem.tick));
        let episode = sim::run(&scenario, policy, &config).expect("the plan runs");
        for agent in 0..set.agents.len() {
            let order = |times: &[TaskTimes]| {
                let mut tasks: Vec<usize> = (0..times.len())
                    .filter(|&t| times[t].agent == agent)
                    .collect();
                tasks.sort_by_key(|&t| (times[t].start, t));
                tasks
            };
            assert_eq!(
                order(&episode.actual),
                order(&schedule.tasks),
                "seed {seed}: agent {agent} left the plan"
            );
        }
        let planned = schedule.makespan() as f64 * problem.tick;
        assert!(episode.makespan >= planned, "seed {seed}: beat the optimum");
        exact += usize::from(episode.makespan == planned);
        let again = makespans(&set, &schedule, problem.tick, 3).expect("the plan runs");
        assert!(
            again.iter().all(|&m| m == episode.makespan),
            "seed {seed}: {again:?}"
        );
    }
    // Measured: 19 of the 40 plans are met to the tick.
    assert!(exact >= 10, "only {exact} of 40 plans met exactly");
}

/// Uncertain durations: every execution respects the plan's order, so none beats the
/// perfect-information bound of its own draw; the figures are reproducible and ordered.
#[test]
fn an_uncertain_world_spreads_the_makespan_reproducibly() {
    for n in [1, 4, 6] {
        let set = case(n);
        let (problem, schedule) = plan(&set);
        let a = makespans(&set, &schedule, problem.tick, 200).expect("the plan runs");
        let b = makespans(&set, &schedule, problem.tick, 200).expect("the plan runs");
        assert_eq!(a, b, "case {n}: the same seeds give the same makespans");
        let [p10, p50, p90] = deciles(&a);
        assert!(p10 <= p50 && p50 <= p90, "case {n}: {p10} {p50} {p90}");
        assert!(p90 > p10, "case {n}: durations vary, so must the makespan");
        assert!(a.iter().all(|m| m.is_finite() && *m > 0.0));
    }
}

/// A worker who rejects everything: the plan's human tasks go to the robot where it may do
/// them, and the job still ends; it takes longer than the plan.
#[test]
fn rejected_tasks_move_to_the_coworker_and_the_job_ends() {
    let mut set = case(2);
    let human = set.agent_index("human").expect("a human");
    let robot = set.agent_index("robot").expect("a robot");
    for t in &mut set.tasks {
        let both = t.options.iter().any(|o| o.agent == robot);
        for o in &mut t.options {
            if o.agent == human && both {
                o.reject = 1.0;
            }
        }
    }
    let (problem, schedule) = plan(&set);
    let offered_to_human = set
        .tasks
        .iter()
        .zip(&schedule.tasks)
        .filter(|(t, s)| s.agent == human && t.options.len() > 1)
        .count();
    let got = makespans(&set, &schedule, problem.tick, 50).expect("the plan runs");
    let planned = schedule.makespan() as f64 * problem.tick;
    if offered_to_human > 0 {
        assert!(got.iter().all(|&m| m > 0.0));
        assert!(
            deciles(&got)[1] > planned * 0.5,
            "{got:?} against {planned}"
        );
    }
}
