//! The executive's journal: every update it took (the time and the events in) and what it
//! answered (the commands out and when to wake it), as JSON lines. A run in the twin or the
//! real cell writes one; `tandem replay` feeds it through a fresh executive with the same task
//! set and policy and checks that the same commands come out, so a session can be debugged
//! offline.
//!
//! ```text
//! {"header":{"format":"tandem-journal/1","world":"twin","seed":3,"policy":{..},"task_set":"version = 1\n.."}}
//! {"update":{"now":0.0,"events":[],"commands":[{"command":"assign","task":"t00","agent":"robot"}],"wake_at":6.0}}
//! {"update":{"now":0.1,"events":[{"event":"phase_started","time":0.05,"task":"t00","agent":"robot","phase":"preparation"}],..}}
//! ```
//!
//! Tasks and agents are named by their ids, not by index, so that a journal reads on its own.
//! Every update is kept, also those without events or commands: the policy may re-plan when
//! only time has passed (an overrun), and a replay must see the same calls.
//!
//! Each update also says how each of its solves ended (`"solves":[{"solver":"exact",
//! "ended":"node_limit","nodes":10000}]`: `complete`, `node_limit` or `wall_cap`, and the node
//! it stopped at). A replay gives every solve the node limit it ended on and no wall budget to
//! speak of, so a solve that the clock stopped on a busy machine stops at the same node again,
//! and the replay gives the same commands on any machine. (A journal without `solves`, from an
//! older tandem, is replayed under its recorded budget.)
//!
//! Every number read back is range-checked ([`crate::limits`]) with the line it is on.

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::cobos::{Cobos, CobosConfig, Dispatch, Future, Hold, SolveEnd};
use super::{Command, Decision, Event, ExecError, Executive, Timed};
use crate::limits::{self, OutOfRange};
use crate::scheduler::{Ended, Estimate, PlanParams};
use crate::task::{self, Phase, TaskSet};

pub const FORMAT: &str = "tandem-journal/1";

/// The first line: what is needed to rebuild the executive.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub format: String,
    /// Where the run happened: "twin" or "cell".
    pub world: String,
    pub seed: u64,
    pub policy: PolicySpec,
    /// The task set the executive was given, as a version-1 task file.
    pub task_set: String,
}

fn is_never(hold: &Hold) -> bool {
    *hold == Hold::Never
}

/// A replayable CoBOS configuration: everything but an explicit duration estimate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicySpec {
    pub name: String,
    pub lambda: f64,
    pub tick: f64,
    pub budget_ms: f64,
    /// The deterministic budget. Without one a solve stops on the clock and a replay may differ.
    pub node_limit: Option<u64>,
    pub replan_on_overrun: bool,
    pub dispatch: DispatchSpec,
    pub rollout_seed: u64,
    /// [`CobosConfig::hold`]. Written only when set, so journals of the default policy read
    /// as they did before it existed.
    #[serde(default, skip_serializing_if = "is_never")]
    pub hold: Hold,
    /// [`CobosConfig::elapsed`]. Written only when set, as `hold` is.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub elapsed: bool,
    /// [`CobosConfig::future`]. Written only when set, as `hold` is.
    #[serde(default, skip_serializing_if = "is_plan")]
    pub future: Future,
    /// [`CobosConfig::joint`]. Written only when set, as `hold` is.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub joint: bool,
    /// [`CobosConfig::answers`]. Written only when set, as `hold` is.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub answers: bool,
}

fn is_plan(future: &Future) -> bool {
    *future == Future::Plan
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "snake_case")]
pub enum DispatchSpec {
    FirstAvailable,
    Rollout {
        samples: usize,
        candidates: usize,
        margin: f64,
    },
}

impl PolicySpec {
    /// `None` for a configuration with explicit per-task estimates, which the journal does not
    /// carry.
    pub fn of(config: &CobosConfig) -> Option<PolicySpec> {
        if config.params.estimate != Estimate::Mean {
            return None;
        }
        Some(PolicySpec {
            name: config.name.clone(),
            lambda: config.params.lambda,
            tick: config.params.tick,
            budget_ms: config.budget.as_secs_f64() * 1e3,
            node_limit: config.node_limit,
            replan_on_overrun: config.replan_on_overrun,
            dispatch: match config.dispatch {
                Dispatch::FirstAvailable => DispatchSpec::FirstAvailable,
                Dispatch::Rollout {
                    samples,
                    candidates,
                    margin,
                } => DispatchSpec::Rollout {
                    samples,
                    candidates,
                    margin,
                },
            },
            rollout_seed: config.rollout_seed,
            hold: config.hold,
            elapsed: config.elapsed,
            future: config.future,
            joint: config.joint,
            answers: config.answers,
        })
    }

    /// Every number within its range ([`crate::limits`]), so that a hand-edited header cannot
    /// make a replay spin for ever.
    pub fn check(&self) -> Result<(), OutOfRange> {
        limits::LAMBDA.check("lambda", self.lambda)?;
        limits::TICK_S.check("tick", self.tick)?;
        limits::SOLVE_BUDGET_MS.check("budget_ms", self.budget_ms)?;
        if let Some(n) = self.node_limit {
            limits::NODE_LIMIT.check_count("node_limit", n)?;
        }
        if let DispatchSpec::Rollout {
            samples,
            candidates,
            margin,
        } = self.dispatch
        {
            limits::ROLLOUT_SAMPLES.check_count("samples", samples as u64)?;
            limits::ROLLOUT_CANDIDATES.check_count("candidates", candidates as u64)?;
            limits::MARGIN_TICKS.check("margin", margin)?;
        }
        Ok(())
    }

    /// The policy's configuration; [`PolicySpec::check`] it first (out of range, the budget is
    /// clamped to an hour).
    pub fn config(&self) -> CobosConfig {
        CobosConfig {
            name: self.name.clone(),
            params: PlanParams {
                lambda: self.lambda,
                tick: self.tick,
                estimate: Estimate::Mean,
            },
            budget: Duration::from_secs_f64((self.budget_ms / 1e3).clamp(0.0, 3600.0)),
            node_limit: self.node_limit,
            replan_on_overrun: self.replan_on_overrun,
            dispatch: match self.dispatch {
                DispatchSpec::FirstAvailable => Dispatch::FirstAvailable,
                DispatchSpec::Rollout {
                    samples,
                    candidates,
                    margin,
                } => Dispatch::Rollout {
                    samples,
                    candidates,
                    margin,
                },
            },
            rollout_seed: self.rollout_seed,
            authors: None,
            hold: self.hold,
            elapsed: self.elapsed,
            future: self.future,
            joint: self.joint,
            answers: self.answers,
        }
    }
}

/// An event in, by ids.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum EventRecord {
    Accepted {
        time: f64,
        task: String,
        agent: String,
    },
    Rejected {
        time: f64,
        task: String,
        agent: String,
    },
    PhaseStarted {
        time: f64,
        task: String,
        agent: String,
        phase: Phase,
    },
    Completed {
        time: f64,
        task: String,
        agent: String,
    },
    Undone {
        time: f64,
        task: String,
    },
    Failed {
        time: f64,
        task: String,
        agent: String,
    },
}

/// A command out, by ids.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "command", rename_all = "snake_case")]
pub enum CommandRecord {
    Assign { task: String, agent: String },
    Offer { task: String, agent: String },
    Withdraw { task: String, agent: String },
}

/// What ended a solve, as a journal names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndedRecord {
    /// The search ran to its end (the plan is proven optimal, or no plan exists).
    Complete,
    NodeLimit,
    WallCap,
}

/// How one solve ended.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SolveRecord {
    pub solver: String,
    pub ended: EndedRecord,
    /// The node it stopped at (its last node when complete).
    pub nodes: u64,
}

impl SolveRecord {
    pub fn of(end: &SolveEnd) -> SolveRecord {
        SolveRecord {
            solver: end.solver.to_string(),
            ended: match end.ended {
                Ended::Complete => EndedRecord::Complete,
                Ended::NodeLimit { .. } => EndedRecord::NodeLimit,
                Ended::WallCap { .. } => EndedRecord::WallCap,
            },
            nodes: end.nodes,
        }
    }

    /// The solve end a replay is told to repeat.
    pub fn end(&self) -> SolveEnd {
        let at = self.nodes;
        SolveEnd {
            // Only "exact" and "cp" are ever written; anything else is replayed like CP.
            solver: if self.solver == "exact" {
                "exact"
            } else {
                "cp"
            },
            ended: match self.ended {
                EndedRecord::Complete => Ended::Complete,
                EndedRecord::NodeLimit => Ended::NodeLimit { at },
                EndedRecord::WallCap => Ended::WallCap { at },
            },
            nodes: at,
        }
    }

    /// Whether a replayed solve repeated this one: the same solver, and for the exact search
    /// the same node it stopped at (the CP model's clock-bound search is not compared node for
    /// node).
    fn repeated_by(&self, replayed: &SolveRecord) -> bool {
        self.solver == replayed.solver && (self.solver != "exact" || self.nodes == replayed.nodes)
    }
}

/// One call of [`Executive::update`] and its answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Update {
    pub now: f64,
    pub events: Vec<EventRecord>,
    pub commands: Vec<CommandRecord>,
    pub wake_at: Option<f64>,
    /// How each solve of this update ended; absent in journals of older versions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solves: Option<Vec<SolveRecord>>,
}

/// Most nodes a recorded solve may name: an hour's cap at a few million nodes a second.
const RECORDED_NODES: limits::Range = limits::Range::new(0.0, 1e10, "nodes");

impl Update {
    /// Every time and node count within its range.
    fn check(&self) -> Result<(), OutOfRange> {
        limits::CLOCK_S.check("now", self.now)?;
        if let Some(w) = self.wake_at {
            // A wake-up may lie a plan's length past now.
            limits::CLOCK_S.check("wake_at", w)?;
        }
        for e in &self.events {
            limits::CLOCK_S.check("event time", e.time())?;
        }
        for s in self.solves.iter().flatten() {
            RECORDED_NODES.check_count("solve nodes", s.nodes)?;
        }
        Ok(())
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Line {
    Header(Header),
    Update(Update),
}

#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    Format {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{path}:{line}: the executive refused the update: {source}")]
    Refused {
        path: PathBuf,
        line: usize,
        source: ExecError,
    },
}

fn id(set: &TaskSet, task: usize) -> String {
    set.tasks
        .get(task)
        .map_or_else(|| format!("#{task}"), |t| t.id.clone())
}

fn agent(set: &TaskSet, agent: usize) -> String {
    set.agents
        .get(agent)
        .cloned()
        .unwrap_or_else(|| format!("#{agent}"))
}

impl EventRecord {
    pub fn time(&self) -> f64 {
        match self {
            EventRecord::Accepted { time, .. }
            | EventRecord::Rejected { time, .. }
            | EventRecord::PhaseStarted { time, .. }
            | EventRecord::Completed { time, .. }
            | EventRecord::Undone { time, .. }
            | EventRecord::Failed { time, .. } => *time,
        }
    }

    pub fn of(set: &TaskSet, timed: &Timed) -> EventRecord {
        let time = timed.time;
        match timed.event {
            Event::Accepted { task, agent: a } => EventRecord::Accepted {
                time,
                task: id(set, task),
                agent: agent(set, a),
            },
            Event::Rejected { task, agent: a } => EventRecord::Rejected {
                time,
                task: id(set, task),
                agent: agent(set, a),
            },
            Event::PhaseStarted {
                task,
                agent: a,
                phase,
            } => EventRecord::PhaseStarted {
                time,
                task: id(set, task),
                agent: agent(set, a),
                phase,
            },
            Event::Completed { task, agent: a } => EventRecord::Completed {
                time,
                task: id(set, task),
                agent: agent(set, a),
            },
            Event::Undone { task } => EventRecord::Undone {
                time,
                task: id(set, task),
            },
            Event::Failed { task, agent: a } => EventRecord::Failed {
                time,
                task: id(set, task),
                agent: agent(set, a),
            },
        }
    }

    /// The event, with its ids looked up in `set`.
    pub fn timed(&self, set: &TaskSet) -> Result<Timed, String> {
        let task = |t: &str| {
            set.task_index(t)
                .ok_or_else(|| format!("unknown task \"{t}\""))
        };
        let who = |a: &str| {
            set.agent_index(a)
                .ok_or_else(|| format!("unknown agent \"{a}\""))
        };
        let (time, event) = match self {
            EventRecord::Accepted {
                time,
                task: t,
                agent: a,
            } => (
                *time,
                Event::Accepted {
                    task: task(t)?,
                    agent: who(a)?,
                },
            ),
            EventRecord::Rejected {
                time,
                task: t,
                agent: a,
            } => (
                *time,
                Event::Rejected {
                    task: task(t)?,
                    agent: who(a)?,
                },
            ),
            EventRecord::PhaseStarted {
                time,
                task: t,
                agent: a,
                phase,
            } => (
                *time,
                Event::PhaseStarted {
                    task: task(t)?,
                    agent: who(a)?,
                    phase: *phase,
                },
            ),
            EventRecord::Completed {
                time,
                task: t,
                agent: a,
            } => (
                *time,
                Event::Completed {
                    task: task(t)?,
                    agent: who(a)?,
                },
            ),
            EventRecord::Undone { time, task: t } => (*time, Event::Undone { task: task(t)? }),
            EventRecord::Failed {
                time,
                task: t,
                agent: a,
            } => (
                *time,
                Event::Failed {
                    task: task(t)?,
                    agent: who(a)?,
                },
            ),
        };
        limits::CLOCK_S
            .check("event time", time)
            .map_err(|e| e.to_string())?;
        Ok(Timed { time, event })
    }
}

impl CommandRecord {
    pub fn of(set: &TaskSet, command: &Command) -> CommandRecord {
        let (task, who) = (id(set, command.task()), agent(set, command.agent()));
        match command {
            Command::Assign { .. } => CommandRecord::Assign { task, agent: who },
            Command::Offer { .. } => CommandRecord::Offer { task, agent: who },
            Command::Withdraw { .. } => CommandRecord::Withdraw { task, agent: who },
        }
    }
}

impl Update {
    pub fn of(set: &TaskSet, now: f64, events: &[Timed], decision: &Decision) -> Update {
        Update {
            now,
            events: events.iter().map(|e| EventRecord::of(set, e)).collect(),
            commands: decision
                .commands
                .iter()
                .map(|c| CommandRecord::of(set, c))
                .collect(),
            wake_at: decision.wake_at,
            solves: Some(decision.solves.iter().map(SolveRecord::of).collect()),
        }
    }
}

/// Writes a journal line by line, flushing each, so that a run that ends abruptly keeps every
/// update up to its end.
pub struct JournalWriter {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    set: TaskSet,
}

impl JournalWriter {
    pub fn create(path: &Path, header: Header, set: &TaskSet) -> Result<Self, JournalError> {
        let io = |source| JournalError::Io {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = std::fs::File::create(path).map_err(io)?;
        let mut writer = JournalWriter {
            path: path.to_path_buf(),
            out: std::io::BufWriter::new(file),
            set: set.clone(),
        };
        writer.line(&Line::Header(header))?;
        Ok(writer)
    }

    fn line(&mut self, line: &Line) -> Result<(), JournalError> {
        let io = |source| JournalError::Io {
            path: self.path.clone(),
            source,
        };
        // Invariant: the records hold only strings, finite or null numbers and enums.
        let text = serde_json::to_string(line).expect("journal lines serialise");
        writeln!(self.out, "{text}").map_err(io)?;
        self.out.flush().map_err(io)
    }

    pub fn update(
        &mut self,
        now: f64,
        events: &[Timed],
        decision: &Decision,
    ) -> Result<(), JournalError> {
        let update = Update::of(&self.set, now, events, decision);
        self.line(&Line::Update(update))
    }
}

/// A journal read back.
#[derive(Clone, Debug)]
pub struct Journal {
    pub header: Header,
    pub set: TaskSet,
    /// Each update with its line number in the file.
    pub updates: Vec<(usize, Update)>,
}

pub fn read(path: &Path) -> Result<Journal, JournalError> {
    let file = std::fs::File::open(path).map_err(|source| JournalError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let format = |line: usize, message: String| JournalError::Format {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut header: Option<(Header, TaskSet)> = None;
    let mut updates = Vec::new();
    for (i, text) in std::io::BufReader::new(file).lines().enumerate() {
        let number = i + 1;
        let text = text.map_err(|source| JournalError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if text.trim().is_empty() {
            continue;
        }
        let line: Line = serde_json::from_str(&text).map_err(|e| format(number, e.to_string()))?;
        match (line, &header) {
            (Line::Header(h), None) => {
                if h.format != FORMAT {
                    return Err(format(
                        number,
                        format!("format \"{}\", expected \"{FORMAT}\"", h.format),
                    ));
                }
                h.policy
                    .check()
                    .map_err(|e| format(number, format!("the header's policy: {e}")))?;
                let set = task::parse(&h.task_set, &format!("{}:{number}", path.display()))
                    .map_err(|e| format(number, format!("the header's task set: {e}")))?;
                header = Some((h, set));
            }
            (Line::Header(_), Some(_)) => {
                return Err(format(number, "a second header".into()));
            }
            (Line::Update(_), None) => {
                return Err(format(number, "an update before the header".into()));
            }
            (Line::Update(u), Some(_)) => {
                u.check().map_err(|e| format(number, e.to_string()))?;
                updates.push((number, u));
            }
        }
    }
    let (header, set) = header.ok_or_else(|| format(1, "no header: the file is empty".into()))?;
    Ok(Journal {
        header,
        set,
        updates,
    })
}

/// Where a replay left the journal.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    pub line: usize,
    pub now: f64,
    pub recorded: Vec<CommandRecord>,
    pub replayed: Vec<CommandRecord>,
    /// When the commands agree but the solves did not stop where the recorded ones did: the
    /// recorded and the replayed solves.
    pub solves: Option<(Vec<SolveRecord>, Vec<SolveRecord>)>,
}

/// What a replay found.
#[derive(Clone, Debug, PartialEq)]
pub struct Replay {
    pub updates: usize,
    pub commands: usize,
    /// The first update whose commands differ, if any.
    pub divergence: Option<Divergence>,
}

/// Feeds every update of `journal` through a fresh executive and compares its commands with the
/// recorded ones, up to the first update where they differ. `each` sees every replayed update
/// (for a recording of the replay).
pub fn replay(
    path: &Path,
    journal: &Journal,
    mut each: impl FnMut(&Executive, &Update),
) -> Result<Replay, JournalError> {
    let config = journal.header.policy.config();
    // Every solve as it ended, if the journal says so for every update.
    let script: Option<Vec<SolveEnd>> = journal
        .updates
        .iter()
        .map(|(_, u)| u.solves.as_ref())
        .collect::<Option<Vec<_>>>()
        .map(|all| all.into_iter().flatten().map(SolveRecord::end).collect());
    let scripted = script.is_some();
    let policy = match script {
        Some(script) => Cobos::replaying(config, script),
        None => Cobos::new(config),
    };
    let mut executive = Executive::new(journal.set.clone(), Box::new(policy));
    let mut result = Replay {
        updates: 0,
        commands: 0,
        divergence: None,
    };
    for (line, update) in &journal.updates {
        let events = update
            .events
            .iter()
            .map(|e| e.timed(&journal.set))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|message| JournalError::Format {
                path: path.to_path_buf(),
                line: *line,
                message,
            })?;
        let decision =
            executive
                .update(update.now, &events)
                .map_err(|source| JournalError::Refused {
                    path: path.to_path_buf(),
                    line: *line,
                    source,
                })?;
        let replayed = Update::of(&journal.set, update.now, &events, &decision);
        result.updates += 1;
        result.commands += replayed.commands.len();
        each(&executive, &replayed);
        let recorded_solves = update.solves.clone().unwrap_or_default();
        let replayed_solves = replayed.solves.clone().unwrap_or_default();
        let same_solves = !scripted
            || (recorded_solves.len() == replayed_solves.len()
                && recorded_solves
                    .iter()
                    .zip(&replayed_solves)
                    .all(|(r, p)| r.repeated_by(p)));
        if replayed.commands != update.commands || !same_solves {
            // The job now differs from the recorded one: later events may not even fit it.
            result.divergence = Some(Divergence {
                line: *line,
                now: update.now,
                recorded: update.commands.clone(),
                solves: (replayed.commands == update.commands)
                    .then_some((recorded_solves, replayed_solves)),
                replayed: replayed.commands,
            });
            break;
        }
    }
    Ok(result)
}
