//! The worker's buttons: "I'll do it", "I won't" and "done". A real worker presses them on the
//! console; the simulated worker gives the same answers itself. The episode reads presses here
//! and sends each one a verdict, so a press the cell cannot take (a task not offered, a brick
//! not yet on its goal) is refused with a reason instead of being lost or guessed at.

use std::sync::mpsc;

use tandem_core::task::TaskIdx;

/// What the worker pressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Press {
    /// An answer to an offered task.
    Answer { task: TaskIdx, accept: bool },
    /// The worker's current task is finished.
    Done { task: TaskIdx },
}

/// Why a press was not taken.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// The press does not fit the task's state now (HTTP 409).
    #[error("{0}")]
    Conflict(String),
    /// Nobody is there to take the press (the episode is over, or not playing this worker).
    #[error("{0}")]
    Unavailable(String),
}

/// A press waiting for the episode, and where its verdict goes.
pub struct Pressed {
    pub press: Press,
    reply: Option<mpsc::Sender<Result<String, Refusal>>>,
}

impl Pressed {
    pub fn new(press: Press, reply: mpsc::Sender<Result<String, Refusal>>) -> Self {
        Pressed {
            press,
            reply: Some(reply),
        }
    }

    /// A press nobody waits on (tests, scripted players).
    pub fn unanswered(press: Press) -> Self {
        Pressed { press, reply: None }
    }

    /// Tells the presser what became of the press. A presser that stopped waiting is no loss:
    /// the press took effect (or not) either way.
    pub fn answer(mut self, verdict: Result<String, Refusal>) {
        if let Some(reply) = self.reply.take() {
            let _ = reply.send(verdict);
        }
    }
}

/// A source of presses, polled once per control tick; it never blocks.
pub trait WorkerButtons {
    /// The next press waiting at simulated time `now`, if any.
    fn next_press(&mut self, now: f64) -> Option<Pressed>;
}

/// Presses that arrive over a channel (the console's server thread holds the sender).
pub struct ChannelButtons(pub mpsc::Receiver<Pressed>);

impl WorkerButtons for ChannelButtons {
    fn next_press(&mut self, _now: f64) -> Option<Pressed> {
        self.0.try_recv().ok()
    }
}

/// Presses given up front, each taken at the first tick at or after its time: a scripted
/// player for tests.
pub struct ScriptedButtons {
    presses: std::collections::VecDeque<(f64, Press)>,
}

impl ScriptedButtons {
    pub fn new(mut presses: Vec<(f64, Press)>) -> Self {
        presses.sort_by(|a, b| a.0.total_cmp(&b.0));
        ScriptedButtons {
            presses: presses.into(),
        }
    }
}

impl WorkerButtons for ScriptedButtons {
    fn next_press(&mut self, now: f64) -> Option<Pressed> {
        if self.presses.front().is_some_and(|(t, _)| *t <= now) {
            self.presses
                .pop_front()
                .map(|(_, p)| Pressed::unanswered(p))
        } else {
            None
        }
    }
}

/// Which button a press's request body is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PressKind {
    /// `{"task": "t01", "accept": true}`
    Answer,
    /// `{"task": "t01"}`
    Done,
}

impl PressKind {
    /// The body's expected shape, for the error that names it.
    pub fn shape(self) -> &'static str {
        match self {
            PressKind::Answer => r#"{"task": "t01", "accept": true}"#,
            PressKind::Done => r#"{"task": "t01"}"#,
        }
    }
}

/// The largest body a press may have (bytes): a task id and a flag need far less.
pub const MAX_PRESS_BODY: usize = 4096;

/// Why a press's body was refused before the episode saw it.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum BodyError {
    /// Longer than [`MAX_PRESS_BODY`] (HTTP 413).
    #[error("a press is at most {MAX_PRESS_BODY} bytes")]
    TooLarge,
    /// Not the JSON object the button sends (HTTP 400).
    #[error("the body must be JSON like {shape}: {why}")]
    Malformed { shape: &'static str, why: String },
    /// A task id this job does not have (HTTP 404).
    #[error("no task `{0}` in this job")]
    UnknownTask(String),
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct AnswerBody {
    task: String,
    accept: bool,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct DoneBody {
    task: String,
}

/// A press from the bytes of its request body, with the job's task ids in index order. This
/// is everything the body alone can tell; whether the press fits the episode's state now is
/// the episode's verdict.
pub fn parse_press(kind: PressKind, body: &[u8], task_ids: &[String]) -> Result<Press, BodyError> {
    if body.len() > MAX_PRESS_BODY {
        return Err(BodyError::TooLarge);
    }
    let malformed = |e: serde_json::Error| BodyError::Malformed {
        shape: kind.shape(),
        why: e.to_string(),
    };
    let (id, accept) = match kind {
        PressKind::Answer => serde_json::from_slice::<AnswerBody>(body)
            .map(|b| (b.task, Some(b.accept)))
            .map_err(malformed)?,
        PressKind::Done => serde_json::from_slice::<DoneBody>(body)
            .map(|b| (b.task, None))
            .map_err(malformed)?,
    };
    let Some(task) = task_ids.iter().position(|t| *t == id) else {
        return Err(BodyError::UnknownTask(id));
    };
    Ok(match accept {
        Some(accept) => Press::Answer { task, accept },
        None => Press::Done { task },
    })
}
