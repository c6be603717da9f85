//! The CP solver against hand-computed optima, the frozen past and the time limit.

use std::collections::BTreeMap;
use std::time::Duration;

use tandem_core::scheduler::cp::CpSolver;
use tandem_core::scheduler::{
    Estimate, Frozen, OBJECTIVE_SCALE, Observed, PlanParams, Problem, Solution, SolveSettings,
    Solver, Status, validate,
};
use tandem_core::task::{Duration as Dur, Task, TaskOption, TaskSet};

const ROBOT: usize = 0;
const HUMAN: usize = 1;
const AREA: usize = 0;
const STORAGE: usize = 1;

/// One allowed agent: its phase seconds and its rejection probability.
fn opt(agent: usize, [p, e, c]: [f64; 3], reject: f64) -> TaskOption {
    TaskOption {
        agent,
        duration: [Dur::fixed(p), Dur::fixed(e), Dur::fixed(c)],
        reject,
    }
}

fn task(id: &str, options: Vec<TaskOption>, after: Vec<usize>, execution_uses: Vec<usize>) -> Task {
    Task {
        id: id.into(),
        options,
        after,
        block: None,
        resources: [vec![], execution_uses, vec![]],
    }
}

fn set(tasks: Vec<Task>) -> TaskSet {
    TaskSet {
        name: "test".into(),
        description: String::new(),
        agents: vec!["robot".into(), "human".into()],
        resources: vec!["assembly_area".into()],
        tasks,
        blocks: vec![],
    }
}

fn params(lambda: f64) -> PlanParams {
    PlanParams {
        lambda,
        tick: 1.0,
        estimate: Estimate::Mean,
    }
}

fn solve(problem: &Problem, limit: Duration) -> Solution {
    let settings = SolveSettings {
        time_limit: limit,
        incumbent: None,
        ..Default::default()
    };
    let sol = CpSolver.solve(problem, &settings);
    check(problem, &sol);
    sol
}

/// Every returned schedule is valid and scores the reported objective.
fn check(problem: &Problem, sol: &Solution) {
    if let Some(s) = &sol.schedule {
        let ev = validate(problem, s).unwrap_or_else(|v| panic!("invalid schedule: {v:?}"));
        assert_eq!(Some(ev.objective), sol.objective);
        assert!(sol.bound <= ev.objective);
    }
}

fn optimal(problem: &Problem) -> Solution {
    let sol = solve(problem, Duration::from_secs(10));
    assert_eq!(sol.status, Status::Optimal);
    assert_eq!(sol.objective, Some(sol.bound));
    sol
}

#[test]
fn one_agent_serializes_two_tasks() {
    let ts = set(vec![
        task("a", vec![opt(ROBOT, [1.0, 2.0, 1.0], 0.0)], vec![], vec![]),
        task("b", vec![opt(ROBOT, [1.0, 2.0, 1.0], 0.0)], vec![], vec![]),
    ]);
    let sol = optimal(&Problem::new(&ts, &params(0.0)).expect("valid problem"));
    assert_eq!(sol.makespan(), Some(8));
    assert_eq!(sol.objective, Some(8 * OBJECTIVE_SCALE));
}

#[test]
fn shared_area_interleaves_two_agents() {
    // Both prepare in parallel; one executes in [2, 5), the other waits until 5 and ends at 9.
    let ts = set(vec![
        task(
            "a",
            vec![opt(ROBOT, [2.0, 3.0, 1.0], 0.0)],
            vec![],
            vec![AREA],
        ),
        task(
            "b",
            vec![opt(HUMAN, [2.0, 3.0, 1.0], 0.0)],
            vec![],
            vec![AREA],
        ),
    ]);
    let sol = optimal(&Problem::new(&ts, &params(0.0)).expect("valid problem"));
    assert_eq!(sol.makespan(), Some(9));
}

#[test]
fn precedence_waits_for_execution_end() {
    // b executes after a's execution [1, 3): b = [2, 3) prep, [3, 5) exec, end 6.
    let ts = set(vec![
        task("a", vec![opt(ROBOT, [1.0, 2.0, 1.0], 0.0)], vec![], vec![]),
        task("b", vec![opt(HUMAN, [1.0, 2.0, 1.0], 0.0)], vec![0], vec![]),
    ]);
    let sol = optimal(&Problem::new(&ts, &params(0.0)).expect("valid problem"));
    assert_eq!(sol.makespan(), Some(6));
    let s = sol.schedule.clone().expect("a schedule");
    assert!(s.tasks[1].execution_start >= s.tasks[0].completion_start);
}

#[test]
fn allocatable_task_goes_to_faster_agent() {
    let ts = set(vec![task(
        "a",
        vec![
            opt(ROBOT, [1.0, 5.0, 1.0], 0.0),
            opt(HUMAN, [1.0, 2.0, 1.0], 0.0),
        ],
        vec![],
        vec![],
    )]);
    let sol = optimal(&Problem::new(&ts, &params(0.0)).expect("valid problem"));
    assert_eq!(sol.makespan(), Some(4));
    assert_eq!(sol.schedule.expect("a schedule").tasks[0].agent, HUMAN);
}

#[test]
fn rejection_penalty_moves_task_to_reliable_agent() {
    // Human: 4 ticks + 1.0 * 0.5 * 4 = 6; robot: 5 ticks, no penalty.
    let ts = set(vec![task(
        "a",
        vec![
            opt(ROBOT, [1.0, 3.0, 1.0], 0.0),
            opt(HUMAN, [1.0, 2.0, 1.0], 0.5),
        ],
        vec![],
        vec![],
    )]);
    let sol = optimal(&Problem::new(&ts, &params(1.0)).expect("valid problem"));
    assert_eq!(
        sol.schedule.as_ref().expect("a schedule").tasks[0].agent,
        ROBOT
    );
    assert_eq!(sol.objective, Some(5 * OBJECTIVE_SCALE));
    // With no weight on rejection the human's speed wins.
    let sol = optimal(&Problem::new(&ts, &params(0.0)).expect("valid problem"));
    assert_eq!(sol.schedule.expect("a schedule").tasks[0].agent, HUMAN);
}

fn observed(agent: usize, start: i64, times: [Option<i64>; 3]) -> Observed {
    Observed {
        agent,
        start,
        execution_start: times[0],
        completion_start: times[1],
        end: times[2],
    }
}

#[test]
fn frozen_past_is_respected() {
    let ts = set(vec![
        task(
            "done",
            vec![opt(ROBOT, [1.0, 2.0, 1.0], 0.0)],
            vec![],
            vec![AREA],
        ),
        task(
            "executing",
            vec![opt(HUMAN, [1.0, 10.0, 1.0], 0.0)],
            vec![],
            vec![AREA],
        ),
        task(
            "preparing",
            vec![opt(ROBOT, [1.0, 2.0, 1.0], 0.0)],
            vec![],
            vec![AREA],
        ),
    ]);
    let frozen = Frozen {
        now: 6,
        observed: BTreeMap::from([
            (0, observed(ROBOT, 0, [Some(1), Some(3), Some(4)])),
            (1, observed(HUMAN, 0, [Some(2), None, None])),
            (2, observed(ROBOT, 5, [None, None, None])),
        ]),
    };
    let problem = Problem::with_frozen(&ts, &params(0.0), &frozen).expect("valid problem");
    let sol = optimal(&problem);
    let s = sol.schedule.clone().expect("a schedule");
    // The area is held by "executing" until 12; "preparing" keeps its start and waits.
    assert_eq!(s.tasks[1].completion_start, 12);
    assert_eq!((s.tasks[2].start, s.tasks[2].execution_start), (5, 12));
    assert_eq!(s.tasks[0].end, 4);
    assert_eq!(sol.makespan(), Some(15));
}

#[test]
fn execution_under_way_stretches_to_now() {
    let ts = set(vec![
        task(
            "executing",
            vec![opt(ROBOT, [1.0, 2.0, 1.0], 0.0)],
            vec![],
            vec![],
        ),
        task(
            "next",
            vec![opt(ROBOT, [1.0, 1.0, 1.0], 0.0)],
            vec![],
            vec![],
        ),
    ]);
    let frozen = Frozen {
        now: 5,
        observed: BTreeMap::from([(0, observed(ROBOT, 0, [Some(1), None, None]))]),
    };
    let sol = optimal(&Problem::with_frozen(&ts, &params(0.0), &frozen).expect("valid problem"));
    let s = sol.schedule.clone().expect("a schedule");
    assert_eq!((s.tasks[0].completion_start, s.tasks[0].end), (5, 6));
    assert_eq!(s.tasks[1].start, 6);
    assert_eq!(sol.makespan(), Some(9));
}

#[test]
fn preparing_task_blocked_by_unstarted_predecessor_is_infeasible() {
    // "b" holds the robot until it ends, but its execution needs "a", which only the robot can do.
    let ts = set(vec![
        task("a", vec![opt(ROBOT, [1.0, 2.0, 1.0], 0.0)], vec![], vec![]),
        task("b", vec![opt(ROBOT, [1.0, 2.0, 1.0], 0.0)], vec![0], vec![]),
    ]);
    let frozen = Frozen {
        now: 1,
        observed: BTreeMap::from([(1, observed(ROBOT, 0, [None, None, None]))]),
    };
    let sol = solve(
        &Problem::with_frozen(&ts, &params(0.0), &frozen).expect("valid problem"),
        Duration::from_secs(10),
    );
    assert_eq!(sol.status, Status::Infeasible);
    assert!(sol.schedule.is_none());
}

#[test]
fn optimal_incumbent_is_proven() {
    let ts = random_set(8, 3);
    let problem = Problem::new(&ts, &params(1.0)).expect("valid problem");
    let again = incumbent_proven(&problem);
    assert_eq!(again.stats.solutions, 0);
}

/// Solves `problem` to optimality, then again with that optimum as the incumbent, which must
/// come back proven optimal with the same objective (the second solve is returned).
fn incumbent_proven(problem: &Problem) -> Solution {
    let first = optimal(problem);
    let settings = SolveSettings {
        time_limit: Duration::from_secs(10),
        incumbent: first.schedule.clone(),
        ..Default::default()
    };
    let again = CpSolver.solve(problem, &settings);
    check(problem, &again);
    assert_eq!(again.status, Status::Optimal);
    assert_eq!(again.objective, first.objective);
    again
}

/// The executive re-plans with its last plan as the incumbent, so refuting an optimal one is
/// the common case: over random jobs whose storage is shared by preparations and completions,
/// it comes back proven and unchanged.
#[test]
fn optimal_incumbents_of_random_jobs_are_proven() {
    // Seed 484 crashed a model bounded by at most the incumbent's value.
    for seed in (0..100).chain([484]) {
        let ts = random_set(8 + (seed % 5) as usize, 100 + seed);
        incumbent_proven(&Problem::new(&ts, &params(1.0)).expect("valid problem"));
    }
}

#[test]
fn small_random_instances_are_solved_to_optimality() {
    for seed in 0..6 {
        let ts = random_set(7, seed);
        for lambda in [0.0, 1.0] {
            let problem = Problem::new(&ts, &params(lambda)).expect("valid problem");
            let sol = optimal(&problem);
            assert!(sol.stats.solutions >= 1);
        }
    }
}

#[test]
fn the_time_limit_stops_the_search_and_says_so() {
    use tandem_core::scheduler::Ended;
    let ts = random_set(30, 11);
    let problem = Problem::new(&ts, &params(1.0)).expect("valid problem");
    // No time at all: the model is not even built, nothing is claimed, and the solve says the
    // clock ended it.
    let none = solve(&problem, Duration::ZERO);
    assert_eq!(none.status, Status::Unknown);
    assert!(none.schedule.is_none());
    assert!(
        matches!(none.ended, Ended::WallCap { .. }),
        "{:?}",
        none.ended
    );
    assert!(none.bound <= optimal_objective(&ts));
    // With an incumbent and no time, the incumbent comes back unproven (or proven by the
    // root bound alone), never lost.
    let warm = tandem_core::scheduler::repair::serial(&problem, None).expect("a serial schedule");
    let objective = validate(&problem, &warm).expect("valid").objective;
    let kept = CpSolver.solve(
        &problem,
        &SolveSettings {
            time_limit: Duration::ZERO,
            incumbent: Some(warm),
            ..Default::default()
        },
    );
    check(&problem, &kept);
    assert_eq!(kept.objective, Some(objective));
    assert!(matches!(kept.status, Status::Feasible | Status::Optimal));
    // A small job with time to spare is proven, and the search says it ran to its end.
    let small = Problem::new(&random_set(6, 11), &params(1.0)).expect("valid problem");
    let done = optimal(&small);
    assert_eq!(done.ended, Ended::Complete);
}

/// The best objective the exact search finds for `ts` in 100 000 nodes (any schedule's
/// objective bounds the CP model's lower bound from above).
fn optimal_objective(ts: &TaskSet) -> i64 {
    let problem = Problem::new(ts, &params(1.0)).expect("valid problem");
    let sol = tandem_core::scheduler::exact::ExactSearch::default().solve(
        &problem,
        &SolveSettings {
            time_limit: Duration::from_secs(60),
            node_limit: Some(100_000),
            ..Default::default()
        },
    );
    sol.objective.expect("a schedule")
}

#[test]
fn an_incumbent_at_the_root_bound_is_optimal_without_a_search() {
    // One robot task, no shared area: the serial schedule is optimal and equals the root
    // bound, and the model with "better than the incumbent" has nothing left (huub's lowering
    // used to panic on that empty objective).
    let ts = TaskSet {
        resources: vec![],
        tasks: vec![Task {
            resources: [vec![], vec![], vec![]],
            ..task("t", vec![opt(ROBOT, [1.0, 3.0, 1.0], 0.0)], vec![], vec![])
        }],
        ..set(vec![])
    };
    let problem = Problem::new(&ts, &params(1.0)).expect("valid problem");
    let warm = tandem_core::scheduler::repair::serial(&problem, None).expect("a serial schedule");
    let sol = CpSolver.solve(
        &problem,
        &SolveSettings {
            time_limit: Duration::from_secs(10),
            incumbent: Some(warm),
            ..Default::default()
        },
    );
    check(&problem, &sol);
    assert_eq!(sol.status, Status::Optimal);
    assert_eq!(sol.objective, Some(5 * OBJECTIVE_SCALE));
}

/// A deterministic random job: two agents, one shared area, some allocatable tasks, a sparse
/// precedence DAG (edges only to earlier tasks).
fn random_set(n: usize, seed: u64) -> TaskSet {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut next = move |m: u64| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state % m
    };
    let mut tasks = Vec::with_capacity(n);
    for i in 0..n {
        let mut dur = || [1 + next(4), 1 + next(6), next(3)].map(|s| s as f64);
        let options = match dur()[2] as u64 {
            0 => vec![opt(ROBOT, dur(), 0.0)],
            1 => vec![opt(HUMAN, dur(), 0.1)],
            _ => {
                let (a, b, reject) = (dur(), dur(), dur()[2] / 4.0);
                vec![opt(ROBOT, a, 0.0), opt(HUMAN, b, reject)]
            }
        };
        let after = (0..i).filter(|_| next(n as u64) < 2).collect();
        let uses = if next(3) > 0 { vec![AREA] } else { vec![] };
        let mut t = task(&format!("t{i:02}"), options, after, uses);
        // Some preparations and completions pass through the shared storage.
        for k in [0, 2] {
            if next(4) == 0 {
                t.resources[k].push(STORAGE);
            }
        }
        tasks.push(t);
    }
    let mut ts = set(tasks);
    ts.resources.push("shared_storage".into());
    ts
}

/// The least objective over every agent choice and execution start, by enumeration.
fn brute_force(problem: &Problem) -> Option<i64> {
    let horizon = problem.horizon();
    let mut best = None;
    let mut pick = vec![(0usize, 0i64); problem.tasks.len()];
    fn go(
        problem: &Problem,
        i: usize,
        horizon: i64,
        pick: &mut Vec<(usize, i64)>,
        best: &mut Option<i64>,
    ) {
        if i == problem.tasks.len() {
            let tasks = problem
                .tasks
                .iter()
                .zip(pick.iter())
                .map(|(t, &(o, x))| t.times(&t.agents[o], x, problem.now))
                .collect();
            if let Ok(ev) = validate(problem, &tandem_core::scheduler::Schedule { tasks }) {
                *best = Some(best.map_or(ev.objective, |b: i64| b.min(ev.objective)));
            }
            return;
        }
        let task = &problem.tasks[i];
        for (o, ta) in task.agents.iter().enumerate() {
            let release = task.release(ta, problem.now);
            for x in release..=horizon {
                pick[i] = (o, x);
                go(problem, i + 1, horizon, pick, best);
            }
        }
    }
    go(problem, 0, horizon, &mut pick, &mut best);
    best
}

#[test]
fn optimum_matches_brute_force_on_tiny_instances() {
    for seed in 0..12 {
        let ts = random_set(3, 100 + seed);
        for lambda in [0.0, 2.0] {
            let problem = Problem::new(&ts, &params(lambda)).expect("valid problem");
            let sol = optimal(&problem);
            assert_eq!(
                sol.objective,
                brute_force(&problem),
                "seed {seed} lambda {lambda}"
            );
        }
    }
}

/// Observes an optimal plan exactly up to `now`: re-planning must find the same objective.
#[test]
fn replanning_an_observed_optimal_plan_keeps_its_objective() {
    for seed in 0..8 {
        let ts = random_set(8, 200 + seed);
        let offline = Problem::new(&ts, &params(1.0)).expect("valid problem");
        let first = optimal(&offline);
        let plan = first.schedule.clone().expect("a schedule");
        for now in [
            plan.makespan() / 3,
            plan.makespan() / 2,
            plan.makespan() - 1,
        ] {
            let seen = |t: i64| (t <= now).then_some(t);
            let observed = plan
                .tasks
                .iter()
                .enumerate()
                .filter(|(_, t)| t.start <= now)
                .map(|(i, t)| {
                    let exec = seen(t.execution_start);
                    let compl = exec.and(seen(t.completion_start));
                    let end = compl.and(seen(t.end));
                    (i, observed(t.agent, t.start, [exec, compl, end]))
                })
                .collect();
            let frozen = Frozen { now, observed };
            let online = Problem::with_frozen(&ts, &params(1.0), &frozen).expect("valid problem");
            assert!(validate(&online, &plan).is_ok(), "seed {seed} now {now}");
            let again = optimal(&online);
            assert_eq!(again.objective, first.objective, "seed {seed} now {now}");
        }
    }
}

/// The wall's job (its robot durations measured in a cell with the worker's bricks on the
/// worker's side) with one more resource, `near_plate`, held by the robot's preparations and by
/// every execution and completion: the plate and the space around it. A resource shared by
/// preparations and completions is the CP model's (the exact search leaves such pairs' order
/// open), and an executive re-plans with its last plan as the incumbent. Refuting this
/// optimal incumbent crashed huub's search (SIGSEGV in CaDiCaL's conflict analysis) when the
/// model bounded the objective by it.
#[test]
fn an_optimal_incumbent_of_a_job_with_a_plate_zone_is_proven() {
    let human = r#"[task.duration.human]
preparation = 4.0
execution = [{ mean = 3.0, std = 0.6, weight = 0.9 }, { mean = 7.0, std = 2.0, weight = 0.1 }]
completion = 2.0
"#;
    // id, agents, after, preparation resources, reject, robot (prep, exec): the shipped wall's
    // shape.
    let tasks = [
        ("t00", "robot", "", "near_plate", 0.0, Some((4.51, 2.81))),
        (
            "t01",
            "both",
            "",
            "shared_storage\", \"near_plate",
            0.3,
            Some((5.04, 1.48)),
        ),
        ("t02", "human", "", "", 0.0, None),
        (
            "t03",
            "both",
            "",
            "shared_storage\", \"near_plate",
            0.15,
            Some((5.44, 1.48)),
        ),
        ("t04", "robot", "", "near_plate", 0.0, Some((5.71, 1.47))),
        ("t05", "human", "t00\", \"t01", "", 0.0, None),
        (
            "t06",
            "both",
            "t01\", \"t02",
            "shared_storage\", \"near_plate",
            0.4,
            Some((4.95, 1.85)),
        ),
        (
            "t07",
            "robot",
            "t02\", \"t03",
            "near_plate",
            0.0,
            Some((3.99, 2.55)),
        ),
        ("t08", "human", "t03\", \"t04", "", 0.0, None),
    ];
    let mut text = String::from(
        r#"version = 1
name = "wall, near_plate"
agents = ["robot", "human"]
resources = ["assembly_area", "shared_storage", "near_plate"]
[defaults]
resources = { preparation = [], execution = ["assembly_area", "near_plate"], completion = ["near_plate"] }
"#,
    );
    for (id, agents, after, prep, reject, robot) in tasks {
        let agents = match agents {
            "both" => r#"["robot", "human"]"#,
            "robot" => r#"["robot"]"#,
            _ => r#"["human"]"#,
        };
        text += &format!("[[task]]\nid = \"{id}\"\nagents = {agents}\n");
        if !after.is_empty() {
            text += &format!("after = [\"{after}\"]\n");
        }
        if !prep.is_empty() {
            text += &format!("resources = {{ preparation = [\"{prep}\"] }}\n");
        }
        if reject > 0.0 {
            text += &format!("reject = {{ human = {reject} }}\n");
        }
        if let Some((p, e)) = robot {
            text += &format!(
                "[task.duration.robot]\npreparation = {p}\nexecution = {e}\ncompletion = 0.0\n"
            );
        }
        if !agents.contains("robot") || agents.contains("human") {
            text += human;
        }
    }
    let ts = tandem_core::task::parse(&text, "wall-near-plate.toml").expect("a valid file");
    incumbent_proven(&Problem::new(&ts, &params(1.0)).expect("valid problem"));
}
