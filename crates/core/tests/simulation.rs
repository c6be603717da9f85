//! The simulation's samplers, its world rules and whole episodes: reproducible, physically
//! consistent, and the same executive for every method.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tandem_core::executive::future::{self, Choice};
use tandem_core::executive::{Decision, Event, JobState, PlanStats, Policy};
use tandem_core::scheduler::{Estimate, PlanParams, Problem, Schedule, TaskTimes, repair};
use tandem_core::sim::draws::{self, Response};
use tandem_core::sim::{self, AreaRule, Scenario, Seeds, WorldConfig, methods};
use tandem_core::task::{Duration, Mode, Phase, generate};

fn mixture() -> Duration {
    Duration {
        modes: vec![
            Mode {
                mean: 4.0,
                std: 1.0,
                weight: 0.7,
            },
            Mode {
                mean: 12.0,
                std: 7.0,
                weight: 0.3,
            },
        ],
    }
}

#[test]
fn duration_samples_match_the_mixture_mean_and_weights() {
    let d = mixture();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let draws: Vec<f64> = (0..40_000).map(|_| d.sample(&mut rng)).collect();
    let mean = draws.iter().sum::<f64>() / draws.len() as f64;
    // Mixture mean 6.4; the floor at 1 lifts the long mode's low tail a little.
    assert!((mean - d.mean()).abs() < 0.15, "mean {mean}");
    // The short mode lies within 4 +- 3 almost surely; the long mode mostly beyond it.
    let short = draws.iter().filter(|&&x| x <= 7.0).count() as f64 / draws.len() as f64;
    let long_below = 0.3 * 0.33; // P(N(12, 7) <= 7.5) is about a third.
    assert!(
        (short - (0.7 + long_below)).abs() < 0.03,
        "short share {short}"
    );
    assert!(draws.iter().all(|&x| x >= 1.0 && x.fract() == 0.0));
}

#[test]
fn quantiles_invert_the_mixture() {
    let d = mixture();
    let median = d.quantile(0.5);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let below = (0..20_000)
        .filter(|_| d.sample(&mut rng) <= median.round())
        .count() as f64
        / 2e4;
    assert!((below - 0.5).abs() < 0.06, "{below}");
    assert!(d.quantile(0.9) > d.quantile(0.6));
    assert_eq!(Duration::fixed(3.0).quantile(0.9), 3.0);
}

#[test]
fn answers_follow_the_rejection_probability_and_response_times_are_uniform() {
    let set = generate::case(4, 0).expect("case 4");
    let human = 1;
    let mut rejected = 0.0;
    let mut expected = 0.0;
    let mut delays = Vec::new();
    for seed in 0..2000 {
        let a = draws::answers(
            &set,
            Response::Uniform { min: 1, max: 10 },
            &mut draws::stream(draws::ANSWERS, 7, seed),
        );
        for (t, task) in set.tasks.iter().enumerate() {
            let p = task.option_for(human).map_or(0.0, |o| o.reject);
            expected += p;
            rejected += a.rejects[t][human] as u8 as f64;
            // The robot never rejects.
            assert!(!a.rejects[t][0]);
        }
        delays.extend(a.delay);
    }
    assert!(
        (rejected - expected).abs() / expected < 0.03,
        "{rejected} vs {expected}"
    );
    assert!(
        delays
            .iter()
            .all(|&d| (1.0..10.0).contains(&d) && d.fract() == 0.0)
    );
    for v in 1..10 {
        let share = delays.iter().filter(|&&d| d == v as f64).count() as f64 / delays.len() as f64;
        assert!((share - 1.0 / 9.0).abs() < 0.01, "{v}: {share}");
    }
}

#[test]
fn det_job_makes_the_rejected_tasks_robot_only() {
    let set = generate::case(4, 1).expect("case 4");
    let seeds = Seeds::paper(1, 0, 0);
    let tag = draws::case_scenario(4, 1);
    let open = Scenario::draw(&set, tag, seeds, false, Response::Paper);
    let det = Scenario::draw(&set, tag, seeds, true, Response::Paper);
    assert_eq!(
        open.truth, det.truth,
        "det_job does not change the durations"
    );
    for (t, task) in det.job.tasks.iter().enumerate() {
        let will_reject = open.answers.rejects[t][1];
        if set.tasks[t].is_allocatable() {
            assert_eq!(
                task.options.len(),
                if will_reject { 1 } else { 2 },
                "{}",
                task.id
            );
        }
        assert!(task.options.iter().all(|o| o.reject == 0.0));
    }
}

#[test]
fn the_schedule_seed_equal_to_the_sim_seed_plans_with_the_truth() {
    // The paper's code has this property, and its lower bound relies on it.
    let set = generate::case(5, 2).expect("case 5");
    let tag = draws::case_scenario(5, 2);
    let same = Scenario::draw(&set, tag, Seeds::paper(2, 0, 0), false, Response::Paper);
    assert_eq!(same.planning_samples(), same.truth);
    let other = Scenario::draw(&set, tag, Seeds::paper(2, 1, 0), false, Response::Paper);
    assert_ne!(other.planning_samples(), other.truth);
}

/// The rules of the cell, checked on what actually happened.
fn check_physics(scenario: &Scenario, actual: &[TaskTimes]) {
    let job = &scenario.job;
    for (i, a) in actual.iter().enumerate() {
        let [p, e, c] = scenario.truth[i][a.agent];
        assert!(job.tasks[i].option_for(a.agent).is_some(), "allowed agent");
        assert!(
            a.execution_start - a.start >= p as i64,
            "preparation at least its duration"
        );
        assert_eq!(a.completion_start - a.execution_start, e as i64);
        assert_eq!(a.end - a.completion_start, c as i64);
        for &d in &job.tasks[i].after {
            assert!(
                a.execution_start >= actual[d].completion_start,
                "precedence"
            );
        }
        for (j, b) in actual.iter().enumerate().skip(i + 1) {
            assert!(
                a.completion_start <= b.execution_start || b.completion_start <= a.execution_start,
                "executions of {} and {} overlap",
                job.tasks[i].id,
                job.tasks[j].id
            );
            if a.agent == b.agent {
                assert!(a.end <= b.start || b.end <= a.start, "one task at a time");
            }
        }
    }
}

#[test]
fn every_method_finishes_every_case_within_the_rules_and_reproducibly() {
    for case in [1u8, 2, 3, 4, 5, 6, 7, 8] {
        let set = generate::case(case, 3).expect("case");
        let tag = draws::case_scenario(case, 3);
        for method in methods::DEFAULT_METHODS {
            for (det, area) in [(false, AreaRule::Reservation), (true, AreaRule::FirstReady)] {
                let scenario =
                    Scenario::draw(&set, tag, Seeds::paper(3, 5, 0), det, Response::Paper);
                let world = WorldConfig {
                    area,
                    priority: methods::human_first(&set),
                    ..Default::default()
                };
                let run = || {
                    let policy = methods::build(method, &scenario, methods::Budget::default())
                        .expect("method");
                    sim::run(&scenario, policy, &world).expect("the episode completes")
                };
                let a = run();
                check_physics(&scenario, &a.actual);
                assert_eq!(
                    a.makespan,
                    a.actual.iter().map(|t| t.end).max().unwrap_or(0) as f64
                );
                // Bit for bit: the same log and times again.
                let b = run();
                assert_eq!(a.actual, b.actual, "case {case} {method}");
                assert_eq!(a.executive.log(), b.executive.log());
                if det {
                    assert_eq!(a.executive.job().rejections(), 0);
                }
            }
        }
    }
}

#[test]
fn response_times_delay_the_human() {
    let set = generate::case(6, 0).expect("case 6");
    let tag = draws::case_scenario(6, 0);
    let scenario = Scenario::draw(
        &set,
        tag,
        Seeds::paper(0, 1, 0),
        false,
        Response::Uniform { min: 1, max: 10 },
    );
    let world = WorldConfig {
        response: Response::Uniform { min: 1, max: 10 },
        priority: methods::human_first(&set),
        ..Default::default()
    };
    let policy = methods::build("md", &scenario, methods::Budget::default()).expect("md");
    let episode = sim::run(&scenario, policy, &world).expect("completes");
    check_physics(&scenario, &episode.actual);
    // An offer is answered after the drawn delay.
    use tandem_core::executive::{Command, Entry, Event};
    let log = episode.executive.log();
    let mut checked = 0;
    for (i, l) in log.iter().enumerate() {
        if let Entry::Out(Command::Offer { task, .. }) = l.entry {
            let answer = log[i..].iter().find(|m| {
                matches!(m.entry, Entry::In(Event::Accepted { task: t, .. } | Event::Rejected { task: t, .. }) if t == task)
            });
            let answer = answer.expect("every offer is answered");
            assert_eq!(answer.time - l.time, scenario.answers.delay[task]);
            checked += 1;
        }
    }
    assert!(checked > 0, "case 6 offers allocatable tasks to the human");
    let _ = Phase::Execution;
}

/// Two tasks, one for each agent, both executing in the area. The robot's is ready first, and
/// the human's preparation is long: the robot goes first only if the human starts a tick after
/// it.
const TURN: &str = r#"
version = 1
name = "turn"
agents = ["robot", "human"]
resources = ["area"]
[defaults]
resources = { execution = ["area"] }
[[task]]
id = "h"
agents = ["human"]
[task.duration.human]
preparation = 5
execution = 3
completion = 1
[[task]]
id = "r"
agents = ["robot"]
[task.duration.robot]
preparation = 1
execution = 5
completion = 1
"#;

#[test]
fn the_reservation_rule_gives_the_area_to_the_earlier_starter() {
    // Two agents, one task each, both executing in the area, both started at 0 (the human
    // first). The robot is ready first, but its execution would overlap the human's planned
    // window: under the paper's reservation it waits for the human's to end; first-ready lets
    // it go, and the human waits instead.
    let set = tandem_core::task::parse(TURN, "turn.toml").expect("parses");
    for (area, human_exec, robot_exec, makespan) in [
        (AreaRule::Reservation, 5, 8, 14.0),
        (AreaRule::FirstReady, 6, 1, 10.0),
    ] {
        let scenario = Scenario::draw(&set, 0, Seeds::paper(0, 0, 0), false, Response::Paper);
        let world = WorldConfig {
            area,
            priority: Some(vec![1, 0]),
            ..Default::default()
        };
        let policy = methods::build("md", &scenario, methods::Budget::default()).expect("md");
        let e = sim::run(&scenario, policy, &world).expect("runs");
        assert_eq!(e.actual[0].execution_start, human_exec, "{area:?}");
        assert_eq!(e.actual[1].execution_start, robot_exec, "{area:?}");
        assert_eq!(e.makespan, makespan);
    }
}

/// The world and the scheduling model agree: told the realised durations, `cobos` realises
/// the perfect-knowledge optimum to the tick where only the area is shared (case 1: no
/// dependencies, no allocatable tasks), whether it starts each task when its plan says or
/// holds back only a start that would take a coworker's turn in the area. Starting each task
/// as early as it can does not: the world fixes a task's turn in the area at its start.
#[test]
fn the_oracle_that_keeps_the_plans_turns_realises_the_optimum() {
    use tandem_core::study::episode::lower_bound;
    let mut early_above = 0;
    for dist in 0..5u64 {
        let set = generate::case(1, dist).expect("case 1");
        let tag = draws::case_scenario(1, dist);
        let world = WorldConfig {
            priority: methods::human_first(&set),
            ..Default::default()
        };
        let (bound, optimal) = lower_bound(1, dist, 0, &world).expect("a bound");
        assert!(optimal, "dist {dist}: the bound is proven");
        for det in [false, true] {
            let scenario =
                Scenario::draw(&set, tag, Seeds::paper(dist, 1, 0), det, Response::Paper);
            let run = |method: &str| {
                let policy =
                    methods::build(method, &scenario, methods::Budget::default()).expect("method");
                sim::run(&scenario, policy, &world).expect("the episode completes")
            };
            for hold in ["true", "area"] {
                let held = run(&format!("cobos:estimate=truth:rollout=0:hold={hold}"));
                check_physics(&scenario, &held.actual);
                assert_eq!(
                    held.makespan, bound,
                    "dist {dist} det_job {det} hold={hold}"
                );
            }
            let early = run("cobos:estimate=truth:rollout=0");
            assert!(early.makespan >= bound, "dist {dist}: below the optimum");
            early_above += usize::from(early.makespan > bound);
        }
    }
    assert!(early_above > 0, "early starts never cost anything here");
}

/// One episode of the paper's case `case` (dist seed `dist`, schedule seed `schedule`, sim
/// seed `sim`, det_job false) under `method`, its physics checked.
fn case_episode(case: u8, dist: u64, schedule: u64, sim: u64, method: &str) -> sim::Episode {
    let set = generate::case(case, dist).expect("case");
    let scenario = Scenario::draw(
        &set,
        draws::case_scenario(case, dist),
        Seeds::paper(dist, schedule, sim),
        false,
        Response::Paper,
    );
    let world = WorldConfig {
        priority: methods::human_first(&set),
        ..Default::default()
    };
    let policy = methods::build(method, &scenario, methods::Budget::default()).expect("method");
    let e = sim::run(&scenario, policy, &world).expect("the episode completes");
    check_physics(&scenario, &e.actual);
    e
}

/// `cobos` holds a task back when its rollout's samples say that keeping a coworker's turn in
/// the area pays (`hold=rollout`, the default). On the cases where the area is what is shared,
/// that beats starting every task early (`hold=false`), and every episode stays physically
/// consistent.
#[test]
fn holding_back_by_the_rollout_beats_starting_early_where_the_area_is_shared() {
    let episodes = every_episode(&[1, 3], 4, 5, 1);
    let (held, early, differ) = paired_totals(&episodes, "cobos", "cobos:hold=false");
    assert!(differ > 0, "the rollout never held a task back");
    assert!(held < early, "held {held} against early {early}");
    // Without a rollout there is nothing to hold by: the setting changes nothing.
    assert_eq!(
        case_episode(1, 0, 3, 0, "cobos:rollout=0:hold=rollout").actual,
        case_episode(1, 0, 3, 0, "cobos:rollout=0:hold=false").actual
    );
}

/// Every (case, dist seed, schedule seed, sim seed) of `cases` with seeds below these counts.
fn every_episode(cases: &[u8], dists: u64, schedules: u64, sims: u64) -> Vec<(u8, u64, u64, u64)> {
    let mut episodes = Vec::new();
    for &case in cases {
        for dist in 0..dists {
            for schedule in 0..schedules {
                for sim in 0..sims {
                    episodes.push((case, dist, schedule, sim));
                }
            }
        }
    }
    episodes
}

/// The summed makespans of methods `a` and `b` over the same episodes (case, dist seed,
/// schedule seed, sim seed), and in how many of them the two differ.
fn paired_totals(episodes: &[(u8, u64, u64, u64)], a: &str, b: &str) -> (f64, f64, usize) {
    let mut totals = (0.0, 0.0, 0);
    for &(case, dist, schedule, sim) in episodes {
        let x = case_episode(case, dist, schedule, sim, a).makespan;
        let y = case_episode(case, dist, schedule, sim, b).makespan;
        totals.0 += x;
        totals.1 += y;
        totals.2 += usize::from(x != y);
    }
    totals
}

/// `cobos` plans a phase under way at its mean given how long it has lasted (`elapsed=true`,
/// the default): a phase that has run long is likely in its mixture's long mode. Where tasks
/// are allocatable, that beats planning it at its plain mean, and every episode stays
/// physically consistent. Measured with the rollout that laid its futures out in the plan's
/// order (8 samples, a one-tick margin), where the gain is clear; with the cell's futures it
/// is within a standard error in every case (docs/study.md).
#[test]
fn planning_a_running_phase_given_its_elapsed_time_beats_its_plain_mean() {
    // Many worlds (sim seeds), as the gain is a few tenths of a percent a case.
    let episodes = every_episode(&[4, 5], 10, 2, 4);
    let layout = "cobos:future=plan:rollout=8:margin=1";
    let (given, plain, differ) =
        paired_totals(&episodes, layout, &format!("{layout}:elapsed=false"));
    assert!(differ > 0, "the elapsed time never changed a plan");
    assert!(
        given < plain,
        "given the elapsed time {given} against the plain mean {plain}"
    );
}

/// `cobos`'s rollout plays each sampled future out as the cell runs it (`future=world`, the
/// default): a start takes its turn in the area when it is made. Where the area is what the
/// agents share, that beats laying the futures out in the plan's order, with the same samples
/// and margin, and every episode stays physically consistent.
#[test]
fn futures_played_out_as_the_cell_runs_them_beat_the_plans_layout() {
    let episodes = every_episode(&[1, 4], 4, 2, 2);
    let (world, layout, differ) = paired_totals(&episodes, "cobos", "cobos:future=plan");
    assert!(differ > 0, "the two futures never chose differently");
    assert!(
        world < layout,
        "the cell's futures {world} against the plan's layout {layout}"
    );
}

/// A plan followed without re-planning (each agent starts the first available task of its
/// own plan as soon as it is free), with the truth's durations. A task its plan's agent
/// declined joins the queue of a coworker who may do it, in the plan's order.
struct PlanQueues {
    plan: Schedule,
}

impl Policy for PlanQueues {
    fn name(&self) -> &str {
        "plan-queues"
    }

    fn decide(&mut self, job: &JobState, _events: &[Event]) -> Decision {
        let mut commands = Vec::new();
        let mut taken = Vec::new();
        for &agent in job.priority() {
            if !job.is_idle(agent) {
                continue;
            }
            let next = job
                .available_for(agent)
                .filter(|&t| {
                    let planned = self.plan.tasks[t].agent;
                    (planned == agent || job.tasks()[t].rejected_by.contains(&planned))
                        && !taken.contains(&t)
                })
                .min_by_key(|&t| {
                    (
                        self.plan.tasks[t].start,
                        self.plan.tasks[t].execution_start,
                        t,
                    )
                });
            if let Some(t) = next {
                taken.push(t);
                commands.push(job.hand_over(t, agent));
            }
        }
        Decision {
            commands,
            ..Decision::default()
        }
    }

    fn plan(&self) -> Option<&Schedule> {
        Some(&self.plan)
    }

    fn tick(&self) -> f64 {
        1.0
    }

    fn stats(&self) -> PlanStats {
        PlanStats::default()
    }
}

/// The rollout's model of the cell against the simulated world: with the true durations and
/// answers, a future played out from the empty cell ends when the world's episode of the same
/// plan does, in every case, with and without det_job, whatever the area's turns, the
/// dependencies and the rejections make of the plan's order.
#[test]
fn a_future_played_out_with_the_truth_ends_with_the_worlds_episode() {
    let mut checked = 0;
    let mut declined = 0;
    for case in [1, 2, 3, 4, 5, 6, 7, 8] {
        for (dist, det_job) in (0..3).flat_map(|d| [(d, true), (d, false)]) {
            for sim in 0..3 {
                let set = generate::case(case, dist).expect("case");
                let scenario = Scenario::draw(
                    &set,
                    draws::case_scenario(case, dist),
                    Seeds::paper(dist, sim + 1, sim),
                    det_job,
                    Response::Paper,
                );
                let job = &scenario.job;
                let params = PlanParams {
                    estimate: Estimate::Seconds(draws::per_option(
                        job,
                        &scenario.planning_samples(),
                    )),
                    ..PlanParams::default()
                };
                let problem = Problem::new(job, &params).expect("problem");
                let plan = repair::serial(&problem, None).expect("a greedy plan");
                let priority =
                    methods::human_first(job).unwrap_or_else(|| (0..job.agents.len()).collect());
                let world = WorldConfig {
                    priority: Some(priority.clone()),
                    ..Default::default()
                };
                let episode = sim::run(
                    &scenario,
                    Box::new(PlanQueues { plan: plan.clone() }),
                    &world,
                )
                .expect("the episode completes");
                check_physics(&scenario, &episode.actual);
                // The first agent in priority order with a task available starts its first one.
                let state = JobState::with_priority(job.clone(), priority.clone());
                let (agent, first) = priority
                    .iter()
                    .find_map(|&a| {
                        state
                            .available_for(a)
                            .filter(|&t| plan.tasks[t].agent == a)
                            .min_by_key(|&t| {
                                (plan.tasks[t].start, plan.tasks[t].execution_start, t)
                            })
                            .map(|t| (a, t))
                    })
                    .expect("some agent can start");
                let truth = |t: usize, a: usize| scenario.truth[t][a].map(|x| x as i64);
                let answers = |t: usize, a: usize| scenario.answers.rejects[t][a];
                let played = future::Cell::new(&state, &plan, 1.0)
                    .makespan(truth, answers, &[(agent, Choice::Start(first))])
                    .expect("the future finishes");
                assert_eq!(
                    played as f64, episode.makespan,
                    "case {case}, dist seed {dist}, sim seed {sim}, det_job {det_job}"
                );
                checked += 1;
                declined += episode.executive.job().rejections();
            }
        }
    }
    assert_eq!(checked, 144);
    assert!(
        declined > 20,
        "only {declined} rejections: the answers go untested"
    );
}

/// A future keeps what this decision has already chosen: a coworker held back starts nothing
/// before its hold ends, and one that starts takes its turn in the area first.
#[test]
fn a_future_keeps_the_coworkers_choices_of_the_same_decision() {
    use Choice::Start;
    let set = tandem_core::task::parse(TURN, "turn.toml").expect("parses");
    let (robot, human) = (0, 1);
    let params = PlanParams::default();
    let problem = Problem::new(&set, &params).expect("problem");
    let plan = repair::serial(&problem, None).expect("a plan");
    let state = JobState::with_priority(set.clone(), vec![human, robot]);
    let cell = future::Cell::new(&state, &plan, 1.0);
    let ticks = |t: usize, _: usize| if t == 0 { [5, 3, 1] } else { [1, 5, 1] };
    let play = |decided: &[(usize, Choice)]| cell.makespan(ticks, |_, _| false, decided);
    // Both at 0, the human first: its execution is fixed at [5, 8) and the robot's, which
    // does not fit before it, at [8, 13).
    assert_eq!(play(&[(human, Start(0)), (robot, Start(1))]), Some(14));
    // A human not named follows its plan, which starts it now.
    assert_eq!(play(&[(robot, Start(1))]), Some(14));
    // Held for a tick, the human finds the robot's execution fixed at [1, 6) and goes after.
    assert_eq!(
        play(&[(human, Choice::WaitUntil(1)), (robot, Start(1))]),
        Some(10)
    );
}

/// On the two-task job, where the human (served first) must let the robot's execution go
/// first, `cobos` holds the human back for a tick and realises the optimum, 10 s, whether the
/// idle agents choose together or in turn; starting the human at once would give 14 s.
#[test]
fn the_rollout_holds_the_human_back_a_tick_for_the_robots_turn() {
    let set = tandem_core::task::parse(TURN, "turn.toml").expect("parses");
    for method in ["cobos", "cobos:joint=false"] {
        let scenario = Scenario::draw(&set, 0, Seeds::paper(0, 0, 0), false, Response::Paper);
        let world = WorldConfig {
            priority: Some(vec![1, 0]),
            ..Default::default()
        };
        let policy = methods::build(method, &scenario, methods::Budget::default()).expect(method);
        let e = sim::run(&scenario, policy, &world).expect("runs");
        check_physics(&scenario, &e.actual);
        assert_eq!(e.makespan, 10.0, "{method}");
        assert_eq!(e.actual[0].start, 1, "{method}: the human's start");
    }
}

/// The futures draw answers only where an agent may decline: with det_job nobody may, and
/// `answers=false` gives the same episodes to the tick. Without det_job the answers change
/// some of them.
#[test]
fn answers_are_drawn_only_where_a_task_may_be_declined() {
    let mut changed = 0;
    for (dist, det_job) in (0..3).flat_map(|d| [(d, true), (d, false)]) {
        let set = generate::case(8, dist).expect("case 8");
        let scenario = Scenario::draw(
            &set,
            draws::case_scenario(8, dist),
            Seeds::paper(dist, 1, 0),
            det_job,
            Response::Paper,
        );
        let world = WorldConfig {
            priority: methods::human_first(&set),
            ..Default::default()
        };
        let run = |method: &str| {
            let policy =
                methods::build(method, &scenario, methods::Budget::default()).expect("method");
            let e = sim::run(&scenario, policy, &world).expect("runs");
            check_physics(&scenario, &e.actual);
            e.actual
        };
        let (drawn, accepted) = (
            run("cobos:rollout=32"),
            run("cobos:rollout=32:answers=false"),
        );
        if det_job {
            assert_eq!(drawn, accepted, "dist seed {dist}");
        } else {
            changed += usize::from(drawn != accepted);
        }
    }
    assert!(changed > 0, "the answers never changed an episode");
}
