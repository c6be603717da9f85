use std::time::Duration;
use tandem::scheduler::{exact::ExactSearch, cp::CpSolver, PlanParams, Problem, SolveSettings, Solver};
use tandem::task::generate;
fn main() {
    let n: usize = std::env::args().nth(1).unwrap().parse().unwrap();
    let seed: u64 = std::env::args().nth(2).unwrap().parse().unwrap();
    let lambda: f64 = std::env::args().nth(3).unwrap().parse().unwrap();
    let lim: u64 = std::env::args().nth(4).unwrap().parse().unwrap();
    let set = generate::random_instance(n, seed);
    let p = Problem::new(&set, &PlanParams { lambda, ..PlanParams::default() }).unwrap();
    for (name, s) in [("exact", &ExactSearch::default() as &dyn Solver), ("cp", &CpSolver)] {
        let sol = s.solve(&p, &SolveSettings { time_limit: Duration::from_millis(lim), incumbent: None });
        println!("{name}: {:?} obj {:?} bound {} ms {:.1} nodes {}", sol.status, sol.objective_ticks(), sol.lower_bound_ticks(), sol.solve_ms(), sol.stats.nodes);
    }
    for t in &p.tasks { println!("{} {:?}", t.id, t.agents.iter().map(|a| (a.agent, a.dur)).collect::<Vec<_>>()); }
}
