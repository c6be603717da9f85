//! The exact scheduler against exhaustive enumeration, the validator and the general solver.

mod support;

use std::time::Duration;

use proptest::prelude::*;
use tandem_core::scheduler::brute::brute_force;
use tandem_core::scheduler::exact::ExactSearch;
use tandem_core::scheduler::{
    Estimate, PlanParams, Problem, SolveSettings, Solver, Status, validate,
};
use tandem_core::task::generate;

fn params(lambda: f64) -> PlanParams {
    PlanParams {
        lambda,
        tick: 1.0,
        estimate: Estimate::Mean,
    }
}

fn settings(ms: u64) -> SolveSettings {
    SolveSettings {
        time_limit: Duration::from_millis(ms),
        incumbent: None,
        ..Default::default()
    }
}

/// Solves with the exact search and checks it against brute force and the validator.
fn check_against_brute(problem: &Problem) -> Result<(), TestCaseError> {
    let exact = ExactSearch::default().solve(problem, &settings(10_000));
    let reference = brute_force(problem);
    match reference {
        None => prop_assert_eq!(exact.status, Status::Infeasible),
        Some((best, _)) => {
            prop_assert_eq!(exact.status, Status::Optimal);
            prop_assert_eq!(
                exact.objective,
                Some(best),
                "exact differs from brute force"
            );
            prop_assert_eq!(exact.bound, best);
            let schedule = exact.schedule.as_ref().expect("optimal has a schedule");
            let eval = validate(problem, schedule)
                .map_err(|v| TestCaseError::fail(format!("invalid schedule: {v:?}")))?;
            prop_assert_eq!(eval.objective, best);
        }
    }
    Ok(())
}

fn offline(n: usize, seed: u64, lambda: f64) -> Result<(), TestCaseError> {
    let set = support::small_set(n, seed, support::Shape::default());
    let problem = Problem::new(&set, &params(lambda)).expect("valid problem");
    check_against_brute(&problem)
}

fn with_frozen_past(n: usize, seed: u64, lambda: f64) -> Result<(), TestCaseError> {
    let set = support::small_set(n, seed, support::Shape::default());
    let offline = Problem::new(&set, &params(lambda)).expect("valid problem");
    let plan = ExactSearch::default().solve(&offline, &settings(10_000));
    let plan = plan.schedule.expect("offline problems are feasible");
    let frozen = support::frozen_from(&plan, seed);
    let problem = Problem::with_frozen(&set, &params(lambda), &frozen).expect("valid frozen past");
    check_against_brute(&problem)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn brute_force_offline_lambda_0(n in 1usize..=7, seed in any::<u64>()) {
        offline(n, seed, 0.0)?;
    }

    #[test]
    fn brute_force_offline_lambda_1(n in 1usize..=7, seed in any::<u64>()) {
        offline(n, seed, 1.0)?;
    }

    #[test]
    fn brute_force_frozen_lambda_0(n in 1usize..=7, seed in any::<u64>()) {
        with_frozen_past(n, seed, 0.0)?;
    }

    #[test]
    fn brute_force_frozen_lambda_1(n in 1usize..=7, seed in any::<u64>()) {
        with_frozen_past(n, seed, 1.0)?;
    }

    #[test]
    fn brute_force_three_agents(n in 1usize..=6, seed in any::<u64>(), lambda in prop::sample::select(vec![0.0, 1.0])) {
        let shape = support::Shape { agents: 3, ..support::Shape::default() };
        let set = support::small_set(n, seed, shape);
        let problem = Problem::new(&set, &params(lambda)).expect("valid problem");
        check_against_brute(&problem)?;
    }
}

#[test]
fn every_schedule_of_paper_sized_instances_is_valid() {
    for (n, count) in [(16, 6), (24, 4), (40, 3)] {
        for seed in 0..count {
            let set = generate::random_instance(n, seed);
            for lambda in [0.0, 1.0] {
                let problem = Problem::new(&set, &params(lambda)).expect("valid problem");
                let sol = ExactSearch::default().solve(&problem, &settings(200));
                assert!(matches!(sol.status, Status::Optimal | Status::Feasible));
                let schedule = sol.schedule.as_ref().expect("a schedule");
                let eval = validate(&problem, schedule).expect("valid schedule");
                assert_eq!(Some(eval.objective), sol.objective);
                assert!(sol.bound <= eval.objective);
            }
        }
    }
}

#[test]
fn exact_search_and_cp_model_agree() {
    use tandem_core::scheduler::cp::CpSolver;
    let mut compared = 0;
    for seed in 0..12u64 {
        let n = 6 + (seed as usize % 5);
        let set = generate::random_instance(n, seed);
        let small = support::small_set(n, seed, support::Shape::default());
        for (set, lambda) in [(&set, 0.0), (&set, 1.0), (&small, 1.0)] {
            let problem = Problem::new(set, &params(lambda)).expect("valid problem");
            let fast = ExactSearch::default().solve(&problem, &settings(5_000));
            let general = CpSolver.solve(&problem, &settings(5_000));
            assert_eq!(fast.status, Status::Optimal, "{}", set.name);
            if general.status != Status::Optimal {
                continue; // The general model may time out; it must never disagree.
            }
            assert_eq!(
                fast.objective, general.objective,
                "{} lambda {lambda}",
                set.name
            );
            for sol in [&fast, &general] {
                let eval = validate(&problem, sol.schedule.as_ref().expect("schedule"))
                    .expect("valid schedule");
                assert_eq!(Some(eval.objective), sol.objective);
            }
            compared += 1;
        }
    }
    assert!(compared >= 30, "only {compared} instances compared");
}

#[test]
fn a_tiny_time_limit_returns_a_valid_schedule_and_a_sound_bound() {
    for seed in 0..6 {
        let set = generate::random_instance(40, 1000 + seed);
        let problem = Problem::new(&set, &params(1.0)).expect("valid problem");
        let sol = ExactSearch::default().solve(&problem, &settings(1));
        assert!(
            matches!(sol.status, Status::Optimal | Status::Feasible),
            "{:?}",
            sol.status
        );
        let schedule = sol
            .schedule
            .as_ref()
            .expect("the opening dive always finishes");
        let eval = validate(&problem, schedule).expect("valid");
        assert_eq!(Some(eval.objective), sol.objective);
        assert!(sol.bound <= eval.objective);
        // The bound is a real bound: the proven optimum (long limit) is not below it.
        let full = ExactSearch::default().solve(&problem, &settings(20_000));
        if full.status == Status::Optimal {
            assert!(sol.bound <= full.objective.expect("objective"));
            assert!(full.objective <= sol.objective);
        }
    }
}

#[test]
fn a_valid_incumbent_warm_starts_and_an_invalid_one_is_ignored() {
    let set = generate::random_instance(24, 5);
    let problem = Problem::new(&set, &params(1.0)).expect("valid problem");
    let cold = ExactSearch::default().solve(&problem, &settings(5_000));
    assert_eq!(cold.status, Status::Optimal);
    let warm = ExactSearch::default().solve(
        &problem,
        &SolveSettings {
            time_limit: Duration::from_secs(5),
            incumbent: cold.schedule.clone(),
            ..Default::default()
        },
    );
    assert_eq!(warm.status, Status::Optimal);
    assert_eq!(warm.objective, cold.objective);
    assert_eq!(
        warm.stats.solutions, 0,
        "nothing beats an optimal incumbent"
    );
    let mut broken = cold.schedule.clone().expect("schedule");
    broken.tasks[0].start -= 1;
    let ignored = ExactSearch::default().solve(
        &problem,
        &SolveSettings {
            time_limit: Duration::from_secs(5),
            incumbent: Some(broken),
            ..Default::default()
        },
    );
    assert_eq!(ignored.objective, cold.objective);
    assert!(ignored.stats.solutions > 0);
}
