//! The validator catches each broken rule: valid optimal schedules, broken one rule at a time.

mod support;

use std::collections::BTreeMap;

use tandem_core::scheduler::exact::ExactSearch;
use tandem_core::scheduler::{
    Frozen, Observed, PlanParams, Problem, Schedule, SolveSettings, Solver, validate,
};
use tandem_core::task::generate;

fn solved(problem: &Problem) -> Schedule {
    let sol = ExactSearch::default().solve(problem, &SolveSettings::default());
    let schedule = sol.schedule.expect("a schedule");
    validate(problem, &schedule).expect("the optimum is valid");
    schedule
}

fn violations(problem: &Problem, schedule: &Schedule) -> String {
    match validate(problem, schedule) {
        Ok(_) => panic!("the validator accepted a broken schedule"),
        Err(v) => v
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join("; "),
    }
}

fn shift(schedule: &mut Schedule, task: usize, by: i64) {
    let t = &mut schedule.tasks[task];
    t.start += by;
    t.execution_start += by;
    t.completion_start += by;
    t.end += by;
}

#[test]
fn each_rule_is_checked() {
    let set = generate::case(6, 0).expect("case 6");
    let problem = Problem::new(&set, &PlanParams::default()).expect("problem");
    let good = solved(&problem);
    let eval = validate(&problem, &good).expect("valid");
    assert_eq!(eval.makespan, good.makespan());

    // Rule 1: two tasks of one agent overlap.
    let agent = good.tasks[0].agent;
    let other = (1..good.tasks.len())
        .find(|&j| good.tasks[j].agent == agent)
        .expect("an agent has two tasks");
    let mut bad = good.clone();
    let by = good.tasks[0].start - good.tasks[other].start;
    shift(&mut bad, other, by);
    assert!(violations(&problem, &bad).contains("overlap on agent"));

    // Rule 2: two executions share the assembly area.
    let human = (0..good.tasks.len())
        .find(|&j| good.tasks[j].agent != agent)
        .expect("the other agent works too");
    let mut bad = good.clone();
    let by = good.tasks[0].execution_start - good.tasks[human].execution_start;
    shift(&mut bad, human, by);
    assert!(violations(&problem, &bad).contains("on resource assembly_area"));

    // Rule 3: execution before a predecessor's execution ends.
    let (i, j) = problem
        .tasks
        .iter()
        .enumerate()
        .find_map(|(i, t)| t.after.first().map(|&j| (i, j)))
        .expect("case 6 has dependencies");
    let mut bad = good.clone();
    let by = good.tasks[j].execution_start - good.tasks[i].execution_start;
    shift(&mut bad, i, by);
    assert!(violations(&problem, &bad).contains("before"));

    // Durations follow the plan.
    let mut bad = good.clone();
    bad.tasks[0].end += 1;
    assert!(violations(&problem, &bad).contains("planned"));

    // Only allowed agents.
    let fixed = (0..problem.tasks.len())
        .find(|&k| problem.tasks[k].agents.len() == 1)
        .expect("a fixed task");
    let mut bad = good.clone();
    bad.tasks[fixed].agent = 1 - bad.tasks[fixed].agent;
    assert!(violations(&problem, &bad).contains("not allowed"));

    // Phases in order.
    let mut bad = good.clone();
    bad.tasks[0].execution_start = bad.tasks[0].start - 1;
    assert!(violations(&problem, &bad).contains("not in order"));

    // One entry per task.
    let mut bad = good.clone();
    bad.tasks.pop();
    assert!(violations(&problem, &bad).contains("tasks"));
}

#[test]
fn frozen_facts_are_checked() {
    let set = support::small_set(6, 3, support::Shape::default());
    let offline = Problem::new(&set, &PlanParams::default()).expect("problem");
    let plan = solved(&offline);
    // Freeze the first task as completed exactly as planned, at now = its end.
    let first = (0..plan.tasks.len())
        .min_by_key(|&k| plan.tasks[k].end)
        .expect("tasks");
    let t = plan.tasks[first];
    let frozen = Frozen {
        now: t.end,
        observed: BTreeMap::from([(
            first,
            Observed {
                agent: t.agent,
                start: t.start,
                execution_start: Some(t.execution_start),
                completion_start: Some(t.completion_start),
                end: Some(t.end),
            },
        )]),
    };
    let problem = Problem::with_frozen(&set, &PlanParams::default(), &frozen).expect("problem");
    let good = solved(&problem);
    assert_eq!(
        good.tasks[first], t,
        "a completed task keeps its observed times"
    );
    // A changed observation is caught.
    let mut bad = good.clone();
    bad.tasks[first].end += 1;
    assert!(violations(&problem, &bad).contains("observed boundary"));
    // Nothing new starts before now.
    let later = (0..good.tasks.len())
        .find(|&k| k != first)
        .expect("another task");
    let mut bad = good.clone();
    let by = -good.tasks[later].start - 1;
    shift(&mut bad, later, by);
    assert!(violations(&problem, &bad).contains("before now"));
}

#[test]
fn the_objective_is_recomputed() {
    let set = generate::case(4, 1).expect("case 4");
    for lambda in [0.0, 1.0, 2.5] {
        let params = PlanParams {
            lambda,
            ..PlanParams::default()
        };
        let problem = Problem::new(&set, &params).expect("problem");
        let schedule = solved(&problem);
        let eval = validate(&problem, &schedule).expect("valid");
        // makespan + lambda * sum reject * (end - start), from the task file itself.
        let mut expected = schedule.makespan() as f64;
        for (t, tt) in set.tasks.iter().zip(&schedule.tasks) {
            let reject = t.option_for(tt.agent).expect("allowed").reject;
            expected += lambda * reject * (tt.end - tt.start) as f64;
        }
        let got = Problem::units_to_ticks(eval.objective);
        assert!(
            (got - expected).abs() < 1e-4,
            "lambda {lambda}: {got} vs {expected}"
        );
    }
}
