use std::time::Duration;
use tandem::scheduler::{exact::ExactSearch, PlanParams, Problem, SolveSettings, Solver, Status};
use tandem::task::generate;
fn main() {
    let n: usize = std::env::args().nth(1).unwrap().parse().unwrap();
    let lim: u64 = std::env::args().nth(2).unwrap().parse().unwrap();
    for seed in 0..30u64 {
        let set = generate::random_instance(n, seed);
        for lambda in [0.0, 1.0] {
        let p = Problem::new(&set, &PlanParams { lambda, ..PlanParams::default() }).unwrap();
        let s = ExactSearch::default().solve(&p, &SolveSettings { time_limit: Duration::from_millis(lim), incumbent: None });
        if s.status != Status::Optimal || s.solve_ms() > 20.0 {
            println!("seed {seed} lambda {lambda} {} {:?} obj {:?} bound {} ms {:.1} nodes {} alloc {} edges {}", set.description, s.status, s.objective_ticks(), s.lower_bound_ticks(), s.solve_ms(), s.stats.nodes, set.allocatable_count(), set.edge_count());
        }
        }
    }
}
