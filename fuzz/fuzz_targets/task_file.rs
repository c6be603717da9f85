//! The task-file loader and the scheduler behind it: any text either loads or gets a
//! `LoadError`; a task set that loads writes back (`to_toml`) to one that loads the same; and
//! its problem solves, under a small node limit, to a schedule the validator accepts. On
//! small problems the exact search's optimum is the brute-force optimum.
#![no_main]

use std::time::Duration;

use libfuzzer_sys::fuzz_target;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tandem_core::scheduler::exact::ExactSearch;
use tandem_core::scheduler::{
    self, PlanParams, Problem, SolveSettings, Solver, Status, brute::brute_force,
};
use tandem_core::task;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(set) = task::parse(text, "fuzz.toml") else {
        return;
    };
    let written = task::to_toml(&set);
    let again = task::parse(&written, "written.toml")
        .unwrap_or_else(|e| panic!("to_toml wrote a file that does not load: {e}\n{written}"));
    assert_eq!(again, set, "to_toml then parse changed the task set");
    let _ = set.graph_layout();
    // The simulation draws durations and the plans take quantiles: both must stay finite.
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    for option in set.tasks.iter().flat_map(|t| &t.options) {
        for d in &option.duration {
            assert!(d.mean().is_finite(), "{d:?}");
            assert!(d.quantile(0.9).is_finite(), "{d:?}");
            assert!(d.sample(&mut rng).is_finite(), "{d:?}");
        }
    }
    let Ok(problem) = Problem::new(&set, &PlanParams::default()) else {
        return;
    };
    let _ = problem.horizon();
    let settings = SolveSettings {
        time_limit: Duration::from_secs(2),
        incumbent: None,
        node_limit: Some(2_000),
    };
    let exact = ExactSearch { dominance: true };
    if !exact.supports(&problem) {
        return;
    }
    let solution = exact.solve(&problem, &settings);
    if let Some(schedule) = &solution.schedule
        && let Err(violations) = scheduler::validate(&problem, schedule)
    {
        panic!(
            "the exact search returned an invalid schedule: {}",
            violations[0]
        );
    }
    // Brute force is exponential: only a handful of tasks.
    if problem.tasks.len() <= 4 && matches!(solution.status, Status::Optimal | Status::Infeasible) {
        let brute = brute_force(&problem).map(|(objective, _)| objective);
        assert_eq!(
            solution.objective, brute,
            "exact and brute-force optima differ"
        );
    }
});
