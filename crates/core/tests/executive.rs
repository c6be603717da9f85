//! The executive under scripted event sequences, and each baseline's choice rule on
//! hand-built situations.

use std::time::Duration;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tandem_core::executive::baselines::TaskDurations;
use tandem_core::executive::{
    Cobos, CobosConfig, Command, Da, Event, ExecError, Executive, JobState, Md, Policy, Ra, Timed,
};
use tandem_core::scheduler::{AutoSolver, Problem, SearchStats, Solution, SolveSettings, Solver};
use tandem_core::task::{Phase, TaskSet, parse};

const ROBOT: usize = 0;
const HUMAN: usize = 1;

/// One allowed agent: (name, preparation, execution, completion, rejection probability).
type Opt<'a> = (&'a str, f64, f64, f64, f64);

/// Tasks given as (id, options, after).
fn job(tasks: &[(&str, &[Opt], &[&str])]) -> TaskSet {
    let mut text = String::from(
        "version = 1\nname = \"scripted\"\nagents = [\"robot\", \"human\"]\nresources = [\"area\"]\n\
         [defaults]\nresources = { execution = [\"area\"] }\n",
    );
    for (id, options, after) in tasks {
        let agents: Vec<String> = options.iter().map(|o| format!("\"{}\"", o.0)).collect();
        let after: Vec<String> = after.iter().map(|a| format!("\"{a}\"")).collect();
        text.push_str(&format!(
            "[[task]]\nid = \"{id}\"\nagents = [{}]\nafter = [{}]\n",
            agents.join(", "),
            after.join(", ")
        ));
        let rejects: Vec<String> = options
            .iter()
            .filter(|o| o.4 > 0.0)
            .map(|o| format!("{} = {}", o.0, o.4))
            .collect();
        if !rejects.is_empty() {
            text.push_str(&format!("reject = {{ {} }}\n", rejects.join(", ")));
        }
        for (agent, p, e, c, _) in options.iter() {
            text.push_str(&format!(
                "[task.duration.{agent}]\npreparation = {p}\nexecution = {e}\ncompletion = {c}\n"
            ));
        }
    }
    parse(&text, "scripted.toml").expect("the scripted job parses")
}

fn at(time: f64, event: Event) -> Timed {
    Timed { time, event }
}

fn cobos() -> Box<Cobos> {
    Box::new(Cobos::new(CobosConfig {
        params: tandem_core::scheduler::PlanParams {
            lambda: 0.0,
            ..Default::default()
        },
        ..Default::default()
    }))
}

fn replans(exec: &Executive) -> usize {
    exec.policy().stats().solve_ms.len()
}

/// Two tasks: `a` only the robot can do, `b` either, the human much faster at it.
fn two_tasks() -> TaskSet {
    job(&[
        ("a", &[("robot", 2.0, 3.0, 1.0, 0.0)], &[]),
        (
            "b",
            &[("robot", 5.0, 9.0, 5.0, 0.0), ("human", 1.0, 2.0, 1.0, 0.5)],
            &[],
        ),
    ])
}

#[test]
fn a_rejection_removes_the_agent_and_replans() {
    let mut exec = Executive::new(two_tasks(), cobos());
    let first = exec.update(0.0, &[]).expect("start");
    // The human may decline b, so it is offered, not assigned; the robot starts a.
    assert!(first.commands.contains(&Command::Offer {
        task: 1,
        agent: HUMAN
    }));
    assert!(first.commands.contains(&Command::Assign {
        task: 0,
        agent: ROBOT
    }));
    let before = replans(&exec);
    let next = exec
        .update(
            1.0,
            &[
                at(
                    0.0,
                    Event::PhaseStarted {
                        task: 0,
                        agent: ROBOT,
                        phase: Phase::Preparation,
                    },
                ),
                at(
                    1.0,
                    Event::Rejected {
                        task: 1,
                        agent: HUMAN,
                    },
                ),
            ],
        )
        .expect("rejection");
    assert!(replans(&exec) > before, "a rejection re-plans");
    assert_eq!(exec.job().allowed(1).collect::<Vec<_>>(), vec![ROBOT]);
    assert_eq!(exec.job().rejections(), 1);
    // The robot is busy with a; the new plan gives b to the robot after it.
    assert!(next.commands.is_empty());
    let plan = exec.policy().plan().expect("a plan");
    assert_eq!(plan.tasks[1].agent, ROBOT);
    assert!(plan.tasks[1].start >= plan.tasks[0].end);
    // When a is done, the robot takes b.
    exec.update(
        2.0,
        &[at(
            2.0,
            Event::PhaseStarted {
                task: 0,
                agent: ROBOT,
                phase: Phase::Execution,
            },
        )],
    )
    .expect("execution");
    exec.update(
        5.0,
        &[at(
            5.0,
            Event::PhaseStarted {
                task: 0,
                agent: ROBOT,
                phase: Phase::Completion,
            },
        )],
    )
    .expect("completion");
    let last = exec
        .update(
            6.0,
            &[at(
                6.0,
                Event::Completed {
                    task: 0,
                    agent: ROBOT,
                },
            )],
        )
        .expect("done");
    assert_eq!(
        last.commands,
        vec![Command::Assign {
            task: 1,
            agent: ROBOT
        }]
    );
}

#[test]
fn an_overrun_replans_once_and_asks_to_be_woken() {
    let set = job(&[
        ("a", &[("robot", 2.0, 3.0, 1.0, 0.0)], &[]),
        ("b", &[("human", 1.0, 1.0, 1.0, 0.0)], &["a"]),
    ]);
    let mut exec = Executive::new(set, cobos());
    exec.update(0.0, &[]).expect("start");
    let d = exec
        .update(
            0.0,
            &[at(
                0.0,
                Event::PhaseStarted {
                    task: 0,
                    agent: ROBOT,
                    phase: Phase::Preparation,
                },
            )],
        )
        .expect("prep");
    // Preparation is planned to end at 2; the executive wants to look again at 3.
    assert_eq!(d.wake_at, Some(3.0));
    let before = replans(&exec);
    exec.update(3.0, &[]).expect("overrun");
    assert_eq!(replans(&exec), before + 1, "the overrun re-plans");
    let plan = exec.policy().plan().expect("plan");
    assert!(
        plan.tasks[0].execution_start >= 3,
        "the new plan starts a's execution no earlier than now"
    );
    exec.update(4.0, &[]).expect("still overrunning");
    assert_eq!(
        replans(&exec),
        before + 1,
        "the same overrun is not re-planned twice"
    );
}

#[test]
fn undone_progress_is_done_again() {
    let set = job(&[("a", &[("robot", 1.0, 1.0, 1.0, 0.0)], &[])]);
    let mut exec = Executive::new(set, cobos());
    exec.update(0.0, &[]).expect("start");
    exec.update(
        3.0,
        &[
            at(
                0.0,
                Event::PhaseStarted {
                    task: 0,
                    agent: ROBOT,
                    phase: Phase::Preparation,
                },
            ),
            at(
                1.0,
                Event::PhaseStarted {
                    task: 0,
                    agent: ROBOT,
                    phase: Phase::Execution,
                },
            ),
            at(
                2.0,
                Event::PhaseStarted {
                    task: 0,
                    agent: ROBOT,
                    phase: Phase::Completion,
                },
            ),
            at(
                3.0,
                Event::Completed {
                    task: 0,
                    agent: ROBOT,
                },
            ),
        ],
    )
    .expect("done");
    assert!(exec.job().all_done());
    let before = replans(&exec);
    let d = exec
        .update(5.0, &[at(5.0, Event::Undone { task: 0 })])
        .expect("undo");
    assert!(replans(&exec) > before);
    assert_eq!(exec.job().undos(), 1);
    assert_eq!(
        d.commands,
        vec![Command::Assign {
            task: 0,
            agent: ROBOT
        }]
    );
    assert!(!exec.job().all_done());
}

/// Starts `task`'s preparation by `agent` at time 0.
fn started(task: usize, agent: usize) -> Timed {
    at(
        0.0,
        Event::PhaseStarted {
            task,
            agent,
            phase: Phase::Preparation,
        },
    )
}

#[test]
fn a_task_the_robot_fails_goes_to_the_human_and_is_not_given_back() {
    // b is either agent's; put the robot on it by having the human decline a first.
    let set = job(&[
        ("a", &[("human", 1.0, 1.0, 1.0, 0.0)], &[]),
        (
            "b",
            &[("robot", 1.0, 1.0, 1.0, 0.0), ("human", 4.0, 4.0, 4.0, 0.0)],
            &[],
        ),
    ]);
    let mut exec = Executive::new(set, cobos());
    let first = exec.update(0.0, &[]).expect("start");
    assert!(first.commands.contains(&Command::Assign {
        task: 1,
        agent: ROBOT
    }));
    exec.update(0.5, &[started(1, ROBOT)]).expect("started");
    let before = replans(&exec);
    let d = exec
        .update(
            1.5,
            &[at(
                1.5,
                Event::Failed {
                    task: 1,
                    agent: ROBOT,
                },
            )],
        )
        .expect("a failure is taken");
    assert!(replans(&exec) > before, "a failure re-plans");
    assert_eq!(exec.job().failures(), 1);
    let rec = exec.job().task(1);
    assert_eq!(rec.phase_start, [None; 3], "its progress is lost");
    assert_eq!(exec.job().allowed(1).collect::<Vec<_>>(), vec![HUMAN]);
    assert!(
        d.commands
            .iter()
            .all(|c| c.agent() != ROBOT || c.task() != 1),
        "the robot is not given b again: {:?}",
        d.commands
    );
}

#[test]
fn a_task_only_the_failing_agent_may_do_waits_for_it() {
    let set = job(&[("a", &[("robot", 1.0, 1.0, 1.0, 0.0)], &[])]);
    let mut exec = Executive::new(set, cobos());
    exec.update(0.0, &[]).expect("start");
    exec.update(0.5, &[started(0, ROBOT)]).expect("started");
    let d = exec
        .update(
            1.0,
            &[at(
                1.0,
                Event::Failed {
                    task: 0,
                    agent: ROBOT,
                },
            )],
        )
        .expect("a failure is taken");
    assert_eq!(exec.job().allowed(0).collect::<Vec<_>>(), vec![ROBOT]);
    assert_eq!(
        d.commands,
        vec![Command::Assign {
            task: 0,
            agent: ROBOT
        }]
    );
    // Only a task the agent holds can fail; the human holds nothing.
    let err = exec
        .update(
            2.0,
            &[at(
                2.0,
                Event::Failed {
                    task: 0,
                    agent: HUMAN,
                },
            )],
        )
        .expect_err("the human was not doing a");
    assert!(err.to_string().contains("human fails a"), "{err}");
}

#[test]
fn the_human_starting_a_robot_planned_task_replans() {
    let set = job(&[
        (
            "a",
            &[("robot", 1.0, 1.0, 1.0, 0.0), ("human", 5.0, 5.0, 5.0, 0.0)],
            &[],
        ),
        (
            "b",
            &[("robot", 1.0, 1.0, 1.0, 0.0), ("human", 5.0, 5.0, 5.0, 0.0)],
            &[],
        ),
        (
            "c",
            &[("robot", 1.0, 1.0, 1.0, 0.0), ("human", 5.0, 5.0, 5.0, 0.0)],
            &[],
        ),
    ]);
    let mut exec = Executive::new(set, cobos());
    let d = exec.update(0.0, &[]).expect("start");
    let plan = exec.policy().plan().expect("plan").clone();
    // Some task is planned for the robot but not handed out yet.
    let later = (0..3)
        .find(|&t| plan.tasks[t].agent == ROBOT && !d.commands.iter().any(|c| c.task() == t))
        .expect("the robot has a later task");
    // The human is far slower at everything, so the plan gives it nothing.
    assert!(exec.job().is_idle(HUMAN));
    let before = replans(&exec);
    exec.update(
        1.0,
        &[at(
            1.0,
            Event::PhaseStarted {
                task: later,
                agent: HUMAN,
                phase: Phase::Preparation,
            },
        )],
    )
    .expect("the human takes it on its own initiative");
    assert!(replans(&exec) > before, "the plan is obsolete");
    assert_eq!(
        exec.policy().plan().expect("plan").tasks[later].agent,
        HUMAN
    );
}

/// A solver that takes longer than any budget and finds nothing.
struct Slow;

impl Solver for Slow {
    fn name(&self) -> &'static str {
        "slow"
    }
    fn supports(&self, _: &Problem) -> bool {
        true
    }
    fn solve(&self, _: &Problem, settings: &SolveSettings) -> Solution {
        std::thread::sleep(settings.time_limit + Duration::from_millis(5));
        Solution {
            status: tandem_core::scheduler::Status::Unknown,
            schedule: None,
            objective: None,
            bound: 0,
            solve_time: settings.time_limit + Duration::from_millis(5),
            solver: "slow",
            stats: SearchStats::default(),
            ended: tandem_core::scheduler::Ended::WallCap { at: 0 },
        }
    }
}

/// Solves well the first time, then never again.
struct FirstOnly(std::sync::atomic::AtomicBool);

impl Solver for FirstOnly {
    fn name(&self) -> &'static str {
        "first-only"
    }
    fn supports(&self, _: &Problem) -> bool {
        true
    }
    fn solve(&self, p: &Problem, s: &SolveSettings) -> Solution {
        if self.0.swap(true, std::sync::atomic::Ordering::SeqCst) {
            Slow.solve(p, s)
        } else {
            AutoSolver.solve(p, s)
        }
    }
}

fn with_solver(solver: Box<dyn Solver>) -> Box<Cobos> {
    Box::new(Cobos::with_solver(
        CobosConfig {
            budget: Duration::from_millis(5),
            ..Default::default()
        },
        solver,
    ))
}

#[test]
fn a_solver_that_never_answers_does_not_stall_the_agents() {
    let set = job(&[
        ("a", &[("robot", 2.0, 3.0, 1.0, 0.0)], &[]),
        ("b", &[("human", 1.0, 2.0, 1.0, 0.0)], &[]),
    ]);
    let mut exec = Executive::new(set, with_solver(Box::new(Slow)));
    let d = exec.update(0.0, &[]).expect("start");
    // Greedy dispatch: both agents get work although no solve succeeded.
    assert_eq!(d.commands.len(), 2);
    let stats = exec.policy().stats();
    assert_eq!(stats.failed_solves, 1);
    assert_eq!(stats.greedy_fallbacks, 1);
}

#[test]
fn after_a_failed_solve_the_last_valid_plan_is_kept_or_repaired() {
    let set = job(&[
        ("a", &[("robot", 2.0, 3.0, 1.0, 0.0)], &[]),
        (
            "b",
            &[("robot", 1.0, 1.0, 1.0, 0.0), ("human", 1.0, 2.0, 1.0, 0.0)],
            &[],
        ),
        ("c", &[("robot", 1.0, 1.0, 1.0, 0.0)], &["a"]),
    ]);
    let solver = FirstOnly(std::sync::atomic::AtomicBool::new(false));
    let mut exec = Executive::new(set, with_solver(Box::new(solver)));
    let first = exec.update(0.0, &[]).expect("start");
    let plan = exec.policy().plan().expect("first plan").clone();
    let mut events = Vec::new();
    for c in &first.commands {
        events.push(at(
            0.0,
            Event::PhaseStarted {
                task: c.task(),
                agent: c.agent(),
                phase: Phase::Preparation,
            },
        ));
    }
    exec.update(0.0, &events).expect("the phases start");
    // At 3 s "a" is still in its preparation, planned to end at 2 s: an overrun, so the
    // policy re-solves, and the solver fails from now on.
    exec.update(3.0, &[]).expect("an update after the overrun");
    let stats = exec.policy().stats();
    assert_eq!(stats.solve_ms.len(), 2, "the overrun made a second solve");
    assert_eq!(stats.failed_solves, 1);
    // The first plan had "a" executing from 2 s, in the past now: it no longer fits, so the
    // policy fell back on it repaired in its own order (the greedy fallback).
    assert_eq!(stats.greedy_fallbacks, 1);
    let kept = exec.policy().plan().expect("a plan survives").clone();
    let problem = Cobos::new(CobosConfig::default())
        .problem(exec.job())
        .expect("the job's problem");
    tandem_core::scheduler::validate(&problem, &kept).expect("the repaired plan fits the job now");
    assert!(kept.tasks[0].execution_start >= 3, "{kept:?}");
    // Repaired in the same allocation.
    for t in 0..3 {
        assert_eq!(kept.tasks[t].agent, plan.tasks[t].agent);
    }
}

#[test]
fn bad_events_are_refused_with_a_reason() {
    let mut exec = Executive::new(two_tasks(), cobos());
    exec.update(0.0, &[]).expect("start");
    let err = exec
        .update(
            1.0,
            &[at(
                1.0,
                Event::Completed {
                    task: 0,
                    agent: ROBOT,
                },
            )],
        )
        .expect_err("completing a task that never started");
    assert!(matches!(err, ExecError::Unexpected { .. }), "{err}");
    assert!(err.to_string().contains("robot completes a"), "{err}");
    let err = exec
        .update(1.0, &[at(1.0, Event::Undone { task: 9 })])
        .expect_err("unknown task");
    assert_eq!(err, ExecError::UnknownTask(9));
    let err = exec.update(0.5, &[]).expect_err("time runs backwards");
    assert!(matches!(err, ExecError::TimeWentBack { .. }));
    let err = exec.update(f64::NAN, &[]).expect_err("NaN time");
    assert_eq!(
        err,
        ExecError::OutOfRange("now NaN is out of range [0, 1e7] s".into())
    );
    let err = exec
        .update(1e300, &[])
        .expect_err("a time past any episode");
    assert_eq!(
        err,
        ExecError::OutOfRange("now 1e300 is out of range [0, 1e7] s".into())
    );
    let err = exec
        .update(
            1.0,
            &[at(
                -1.0,
                Event::Rejected {
                    task: 1,
                    agent: HUMAN,
                },
            )],
        )
        .expect_err("an event before the episode");
    assert_eq!(
        err,
        ExecError::OutOfRange("event time -1 is out of range [0, 1e7] s".into())
    );
    let err = exec
        .update(
            2.0,
            &[at(
                3.0,
                Event::Rejected {
                    task: 1,
                    agent: HUMAN,
                },
            )],
        )
        .expect_err("an event from the future");
    assert!(matches!(err, ExecError::EventTime { .. }));
    // The human may not reject a task it was never offered... but it was offered b.
    let ok = exec.update(
        2.0,
        &[at(
            2.0,
            Event::Rejected {
                task: 1,
                agent: HUMAN,
            },
        )],
    );
    assert!(ok.is_ok());
    let err = exec
        .update(
            2.0,
            &[at(
                2.0,
                Event::Rejected {
                    task: 1,
                    agent: ROBOT,
                },
            )],
        )
        .expect_err("rejecting a task that was neither offered nor assigned");
    assert!(matches!(err, ExecError::Unexpected { .. }));
}

#[test]
fn rejecting_a_task_nobody_else_may_do_is_an_error() {
    let set = job(&[("a", &[("human", 1.0, 1.0, 1.0, 0.0)], &[])]);
    let mut job = JobState::new(set);
    job.commit(&Command::Offer {
        task: 0,
        agent: HUMAN,
    })
    .expect("offer");
    let err = job
        .apply(&at(
            0.0,
            Event::Rejected {
                task: 0,
                agent: HUMAN,
            },
        ))
        .expect_err("nobody left");
    assert_eq!(
        err.to_string(),
        "a was rejected by every agent allowed to do it"
    );
}

// ---- baselines -------------------------------------------------------------------------------

/// Three available tasks: x robot-only, y human-only, z allocatable.
fn three() -> (JobState, TaskDurations) {
    let set = job(&[
        ("x", &[("robot", 1.0, 1.0, 1.0, 0.0)], &[]),
        ("y", &[("human", 1.0, 1.0, 1.0, 0.0)], &[]),
        (
            "z",
            &[("robot", 1.0, 1.0, 1.0, 0.0), ("human", 1.0, 1.0, 1.0, 0.2)],
            &[],
        ),
    ]);
    // Planned seconds [task][agent][phase].
    let d = TaskDurations(vec![
        vec![[3.0, 3.0, 3.0], [3.0, 3.0, 3.0]],
        vec![[1.0, 1.0, 1.0], [4.0, 4.0, 4.0]],
        vec![[2.0, 2.0, 2.0], [1.0, 1.0, 1.0]],
    ]);
    (JobState::new(set), d)
}

#[test]
fn md_takes_the_shortest_with_lexicographic_ties() {
    let (job, d) = three();
    let md = Md::new(d);
    // Robot: x 9 s, z 6 s.
    assert_eq!(md.choose(ROBOT, &[0, 2]), Some(2));
    // Human: y 12 s, z 3 s.
    assert_eq!(md.choose(HUMAN, &[1, 2]), Some(2));
    // Equal totals: the shorter preparation wins, then the lower index.
    let tie = Md::new(TaskDurations(vec![
        vec![[2.0, 1.0, 1.0]],
        vec![[1.0, 2.0, 1.0]],
        vec![[1.0, 2.0, 1.0]],
    ]));
    assert_eq!(tie.choose(ROBOT, &[0, 1, 2]), Some(1));
    assert_eq!(tie.choose(ROBOT, &[2, 0]), Some(2));
    let _ = job;
}

#[test]
fn da_prefers_own_tasks_then_the_largest_advantage() {
    let (job, d) = three();
    let da = Da::new(d.clone());
    // The robot's own x first, although z is shorter for it.
    assert_eq!(da.choose(&job, ROBOT, &[0, 2]), Some(0));
    // Without own tasks: z, whose advantage is negative for the robot (6 - 3): DA does not
    // require a positive advantage.
    assert_eq!(da.choose(&job, ROBOT, &[2]), Some(2));
    // Two allocatable tasks: the larger advantage wins.
    let set = job_two_allocatable();
    let job2 = JobState::new(set);
    let da2 = Da::new(TaskDurations(vec![
        vec![[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]], // robot advantage 3
        vec![[1.0, 1.0, 1.0], [4.0, 4.0, 4.0]], // robot advantage 9
    ]));
    assert_eq!(da2.choose(&job2, ROBOT, &[0, 1]), Some(1));
    assert_eq!(da2.choose(&job2, HUMAN, &[0, 1]), Some(0));
}

fn job_two_allocatable() -> TaskSet {
    job(&[
        (
            "p",
            &[("robot", 1.0, 1.0, 1.0, 0.0), ("human", 1.0, 1.0, 1.0, 0.0)],
            &[],
        ),
        (
            "q",
            &[("robot", 1.0, 1.0, 1.0, 0.0), ("human", 1.0, 1.0, 1.0, 0.0)],
            &[],
        ),
    ])
}

#[test]
fn ra_is_uniform_and_seeded() {
    let draw = |seed| {
        let mut ra = Ra::new(ChaCha8Rng::seed_from_u64(seed));
        (0..3000)
            .map(|_| ra.choose(&[4, 5, 6]).expect("a pick"))
            .collect::<Vec<_>>()
    };
    let a = draw(1);
    assert_eq!(a, draw(1));
    assert_ne!(a, draw(2));
    for t in [4, 5, 6] {
        let share = a.iter().filter(|&&x| x == t).count() as f64 / a.len() as f64;
        assert!((share - 1.0 / 3.0).abs() < 0.04, "task {t}: {share}");
    }
    assert_eq!(Ra::new(ChaCha8Rng::seed_from_u64(0)).choose(&[]), None);
}

#[test]
fn baselines_serve_the_priority_agent_first_and_never_hand_out_a_task_twice() {
    let set = job(&[(
        "z",
        &[("robot", 1.0, 1.0, 1.0, 0.0), ("human", 1.0, 1.0, 1.0, 0.0)],
        &[],
    )]);
    let d = TaskDurations::means(&set);
    let mut exec = Executive::with_priority(set, Box::new(Md::new(d)), vec![HUMAN, ROBOT]);
    let first = exec.update(0.0, &[]).expect("start");
    assert_eq!(
        first.commands,
        vec![Command::Assign {
            task: 0,
            agent: HUMAN
        }]
    );
}

#[test]
fn a_task_is_available_once_its_predecessors_have_started() {
    let set = job(&[
        ("a", &[("robot", 1.0, 1.0, 1.0, 0.0)], &[]),
        ("b", &[("human", 1.0, 1.0, 1.0, 0.0)], &["a"]),
    ]);
    let mut job = JobState::new(set);
    assert!(job.is_available(0) && !job.is_available(1));
    job.commit(&Command::Assign {
        task: 0,
        agent: ROBOT,
    })
    .expect("assign");
    job.apply(&at(
        0.0,
        Event::PhaseStarted {
            task: 0,
            agent: ROBOT,
            phase: Phase::Preparation,
        },
    ))
    .expect("start");
    assert!(job.is_available(1));
    let md: Box<dyn Policy> = Box::new(Md::new(TaskDurations::means(job.set())));
    assert_eq!(md.name(), "md");
}

/// Drives an executive over `set` with a scripted world that accepts every offer and runs each
/// task 1 s a phase, writing the journal to `path`; returns the commands it gave.
fn journalled_run(set: &TaskSet, path: &std::path::Path) -> Vec<Command> {
    journalled_run_with(
        set,
        path,
        CobosConfig {
            node_limit: Some(2_000),
            ..CobosConfig::default()
        },
    )
}

/// [`journalled_run`] under the policy `config`.
fn journalled_run_with(set: &TaskSet, path: &std::path::Path, config: CobosConfig) -> Vec<Command> {
    use tandem_core::executive::journal::{FORMAT, Header, JournalWriter, PolicySpec};
    let header = Header {
        format: FORMAT.into(),
        world: "scripted".into(),
        seed: 0,
        policy: PolicySpec::of(&config).expect("a mean estimate"),
        task_set: tandem_core::task::to_toml(set),
    };
    let mut writer = JournalWriter::create(path, header, set).expect("journal opens");
    let mut exec = Executive::new(set.clone(), Box::new(Cobos::new(config)));
    let mut future: Vec<Timed> = Vec::new();
    let mut given = Vec::new();
    let run_task = |future: &mut Vec<Timed>, start: f64, task: usize, agent: usize| {
        for (k, phase) in [Phase::Preparation, Phase::Execution, Phase::Completion]
            .into_iter()
            .enumerate()
        {
            future.push(Timed {
                time: start + k as f64,
                event: Event::PhaseStarted { task, agent, phase },
            });
        }
        future.push(Timed {
            time: start + 3.0,
            event: Event::Completed { task, agent },
        });
    };
    for step in 0..5000 {
        let now = step as f64 * 0.1;
        let (due, later): (Vec<Timed>, Vec<Timed>) =
            future.drain(..).partition(|e| e.time <= now + 1e-9);
        future = later;
        let decision = exec.update(now, &due).expect("the scripted world fits");
        writer.update(now, &due, &decision).expect("journal writes");
        for c in &decision.commands {
            given.push(*c);
            match *c {
                Command::Assign { task, agent } => run_task(&mut future, now + 0.1, task, agent),
                Command::Offer { task, agent } => {
                    future.push(Timed {
                        time: now + 0.5,
                        event: Event::Accepted { task, agent },
                    });
                    run_task(&mut future, now + 0.6, task, agent);
                }
                Command::Withdraw { task, .. } => future.retain(|e| match e.event {
                    Event::PhaseStarted { task: t, .. } | Event::Completed { task: t, .. } => {
                        t != task
                    }
                    _ => true,
                }),
            }
        }
        if exec.job().all_done() {
            break;
        }
    }
    assert!(exec.job().all_done(), "the scripted job finishes");
    given
}

#[test]
fn a_journal_replays_to_the_same_commands_and_a_changed_one_is_caught_at_its_line() {
    use tandem_core::executive::journal::{self, CommandRecord, JournalError};
    let set = tandem_core::task::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tasks/wall.toml"),
    )
    .expect("wall loads");
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("journal");
    let path = dir.join("wall.jsonl");
    let given = journalled_run(&set, &path);
    assert!(given.len() >= set.tasks.len());

    let log = journal::read(&path).expect("the journal reads back");
    assert_eq!(log.set, set);
    let result = journal::replay(&path, &log, |_, _| {}).expect("replays");
    assert_eq!(result.divergence, None);
    assert_eq!(result.updates, log.updates.len());
    assert_eq!(result.commands, given.len());

    // Give the first assignment to the other agent: the replay must stop on that line.
    let text = std::fs::read_to_string(&path).expect("reads");
    let (index, line) = text
        .lines()
        .enumerate()
        .find(|(_, l)| l.contains("\"command\":\"assign\""))
        .expect("an assignment");
    let swapped = if line.contains("\"agent\":\"robot\"") {
        line.replacen("\"agent\":\"robot\"", "\"agent\":\"human\"", 1)
    } else {
        line.replacen("\"agent\":\"human\"", "\"agent\":\"robot\"", 1)
    };
    let changed: Vec<&str> = text
        .lines()
        .enumerate()
        .map(|(i, l)| if i == index { swapped.as_str() } else { l })
        .collect();
    let tampered = dir.join("tampered.jsonl");
    std::fs::write(&tampered, changed.join("\n")).expect("writes");
    let log = journal::read(&tampered).expect("still a journal");
    let result = journal::replay(&tampered, &log, |_, _| {}).expect("replays");
    let d = result.divergence.expect("the changed command is caught");
    assert_eq!(d.line, index + 1);
    assert!(matches!(d.recorded[0], CommandRecord::Assign { .. }));
    assert_ne!(d.recorded, d.replayed);

    // A broken line and an unknown task name the line.
    let broken = dir.join("broken.jsonl");
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[2] = "{\"update\": {\"now\": 1.0".into();
    std::fs::write(&broken, lines.join("\n")).expect("writes");
    match journal::read(&broken) {
        Err(e @ JournalError::Format { line: 3, .. }) => {
            assert!(e.to_string().contains("broken.jsonl:3"), "{e}")
        }
        other => panic!("expected a format error on line 3, got {other:?}"),
    }
    let unknown = dir.join("unknown.jsonl");
    let (index, _) = text
        .lines()
        .enumerate()
        .find(|(_, l)| l.contains("\"event\":\"phase_started\""))
        .expect("an event");
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[index] = lines[index].replacen("\"task\":\"t", "\"task\":\"zz", 1);
    std::fs::write(&unknown, lines.join("\n")).expect("writes");
    let log = journal::read(&unknown).expect("well-formed");
    match journal::replay(&unknown, &log, |_, _| {}) {
        Err(JournalError::Format { line, message, .. }) => {
            assert_eq!(line, index + 1);
            assert!(message.contains("unknown task \"zz"), "{message}");
        }
        other => panic!("expected an unknown-task error, got {other:?}"),
    }
}

/// Runs `f` while every core but none of the test's own work spins: the replay must give the
/// same commands on a loaded machine, where any solve bound by the clock would stop earlier.
fn with_machine_loaded<T>(f: impl FnOnce() -> T) -> T {
    use std::sync::atomic::{AtomicBool, Ordering};
    let stop = AtomicBool::new(false);
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    std::thread::scope(|scope| {
        for _ in 0..cores {
            scope.spawn(|| {
                let mut x = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            });
        }
        let out = f();
        stop.store(true, Ordering::Relaxed);
        out
    })
}

/// How the journal's solves ended: (wall-capped, node-limited, complete).
fn solve_ends(log: &tandem_core::executive::journal::Journal) -> (usize, usize, usize) {
    use tandem_core::executive::journal::EndedRecord;
    let all: Vec<EndedRecord> = log
        .updates
        .iter()
        .flat_map(|(_, u)| u.solves.iter().flatten().map(|s| s.ended))
        .collect();
    let count = |e: EndedRecord| all.iter().filter(|&&x| x == e).count();
    (
        count(EndedRecord::WallCap),
        count(EndedRecord::NodeLimit),
        count(EndedRecord::Complete),
    )
}

/// A journal whose solves the clock stopped (a 1 ms budget, no node limit) replays to the
/// same commands, each solve stopping at the node it stopped at, on a loaded machine.
#[test]
fn a_replay_stops_each_solve_where_the_clock_stopped_it_even_on_a_loaded_machine() {
    use tandem_core::executive::journal;
    // The solver benchmark's random 40-task jobs: their first plans take a few milliseconds
    // (median 2.5 ms, p90 36 ms in docs/scheduler.md), so a 1 ms budget cuts most of them.
    let groups = tandem_core::bench::default_groups(&[40], 6, 0);
    let sets = &groups.last().expect("the random group").sets;
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("journal-wall");
    let config = CobosConfig {
        budget: Duration::from_millis(1),
        node_limit: None,
        ..CobosConfig::default()
    };
    let mut capped = 0;
    for (k, set) in sets.iter().enumerate() {
        let path = dir.join(format!("random40-{k}.jsonl"));
        let given = journalled_run_with(set, &path, config.clone());
        let log = journal::read(&path).expect("reads back");
        capped += solve_ends(&log).0;
        let result =
            with_machine_loaded(|| journal::replay(&path, &log, |_, _| {})).expect("replays");
        assert_eq!(result.divergence, None, "{}", path.display());
        assert_eq!(result.commands, given.len());
    }
    eprintln!("{capped} solves were stopped by the 1 ms budget and replayed to their node");
    assert!(capped > 0, "some solve must have hit the 1 ms budget");
}

/// A replay does not use the recorded wall budget: the same journal with its budget cut to
/// 1 ms replays the same, since every solve ended on its node limit or ran to its end.
#[test]
fn a_replay_under_a_1_ms_budget_matches_its_journal() {
    use tandem_core::executive::journal;
    let set = tandem_core::task::generate::case(6, 0).expect("case 6");
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("journal-1ms");
    let path = dir.join("case6.jsonl");
    // The twin's policy: 10 000 nodes a solve, the clock only a safety cap.
    let given = journalled_run_with(&set, &path, CobosConfig::default());
    let text = std::fs::read_to_string(&path).expect("reads");
    let (header, rest) = text.split_once('\n').expect("a header line");
    assert!(header.contains("\"budget_ms\":10000.0"), "{header}");
    let cut = dir.join("case6-1ms.jsonl");
    std::fs::write(
        &cut,
        format!(
            "{}\n{rest}",
            header.replace("\"budget_ms\":10000.0", "\"budget_ms\":1.0")
        ),
    )
    .expect("writes");
    let log = journal::read(&cut).expect("reads back");
    assert_eq!(log.header.policy.budget_ms, 1.0);
    let (capped, limited, complete) = solve_ends(&log);
    assert_eq!(capped, 0);
    assert!(limited + complete > 0);
    let result = with_machine_loaded(|| journal::replay(&cut, &log, |_, _| {})).expect("replays");
    assert_eq!(result.divergence, None);
    assert_eq!(result.commands, given.len());

    // A solve recorded as stopping at another node is caught, with the solves named.
    let (index, line) = rest
        .lines()
        .enumerate()
        .find(|(_, l)| l.contains("\"solver\":\"exact\""))
        .expect("an exact solve");
    let nodes: String = line
        .split("\"nodes\":")
        .nth(1)
        .expect("a node count")
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    let bumped = line.replacen(
        &format!("\"nodes\":{nodes}"),
        &format!("\"nodes\":{}", nodes.parse::<u64>().expect("a number") + 1),
        1,
    );
    let lines: Vec<&str> = rest
        .lines()
        .enumerate()
        .map(|(i, l)| if i == index { bumped.as_str() } else { l })
        .collect();
    let tampered = dir.join("case6-nodes.jsonl");
    std::fs::write(&tampered, format!("{header}\n{}\n", lines.join("\n"))).expect("writes");
    let log = journal::read(&tampered).expect("reads back");
    let result = journal::replay(&tampered, &log, |_, _| {}).expect("replays");
    let d = result.divergence.expect("the changed node count is caught");
    // Line 1 is the header.
    assert_eq!(d.line, index + 2);
    assert!(d.solves.is_some(), "{d:?}");
}

#[test]
fn every_event_survives_the_journal_record() {
    use tandem_core::executive::journal::EventRecord;
    let set = two_tasks();
    let events = [
        Event::Accepted {
            task: 1,
            agent: HUMAN,
        },
        Event::Rejected {
            task: 1,
            agent: HUMAN,
        },
        Event::PhaseStarted {
            task: 0,
            agent: ROBOT,
            phase: Phase::Execution,
        },
        Event::Completed {
            task: 0,
            agent: ROBOT,
        },
        Event::Undone { task: 0 },
        Event::Failed {
            task: 1,
            agent: ROBOT,
        },
    ];
    for (k, event) in events.into_iter().enumerate() {
        let timed = at(k as f64 + 0.25, event);
        let line = serde_json::to_string(&EventRecord::of(&set, &timed)).expect("serialises");
        let back: EventRecord = serde_json::from_str(&line).expect("parses");
        assert_eq!(back.timed(&set).expect("names resolve"), timed, "{line}");
    }
}
