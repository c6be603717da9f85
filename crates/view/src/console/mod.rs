//! The worker's console: a web page served from the running episode. It shows the live Gantt
//! chart (plan against actual, a "now" line), the dependency graph, what the robot and the
//! worker are doing in words and the predicted finish, and it has the worker's buttons:
//! accept or reject an offered task, and "done".
//!
//! The console is one more [`Telemetry`] receiver of the episode: it sees the executive only
//! through [`ExecutiveView`], like the rerun recording. Presses go back through
//! [`tandem_agents::human::buttons`], the worker's feedback channel, which the episode turns into
//! the same `Accepted`, `Rejected` and `Completed` events the simulated worker gives.
//!
//! ```text
//! executive ──view──▶ ConsoleFeed ──snapshot──▶ server ──SSE──▶ page
//!     ▲                                                         │
//!     └──── events ◀── episode ◀── buttons ◀── POST /api/… ◀────┘
//! ```

pub mod http;
pub mod server;
pub mod snapshot;

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

pub use server::{Console, ConsoleConfig, ConsoleError};
pub use snapshot::Snapshot;

use tandem_core::scheduler::Schedule;
use tandem_core::task::TaskSet;
use tandem_twin::telemetry::{ExecutiveView, Telemetry, TickView};
use tandem_twin::world::Cell;

/// Snapshots with only time passing are sent at most this often (wall time): enough for the
/// "now" line, not a flood.
const TIME_ONLY_EVERY: Duration = Duration::from_millis(200);

/// Feeds a [`Console`] from an episode.
pub struct ConsoleFeed {
    publisher: server::Publisher,
    worker: Option<usize>,
    buttons: bool,
    log: Vec<(f64, String)>,
    last: Option<Snapshot>,
    last_plan: Option<Schedule>,
    last_awaiting: Vec<usize>,
    last_sent: Option<Instant>,
}

fn wall_ms() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64() * 1000.0)
}

impl ConsoleFeed {
    /// `worker` is the agent the buttons speak for (the job's `human`).
    pub fn new(console: &Console, set: &TaskSet) -> ConsoleFeed {
        ConsoleFeed {
            publisher: console.publisher(),
            worker: set.agent_index("human"),
            buttons: console.takes_presses(),
            log: Vec::new(),
            last: None,
            last_plan: None,
            last_awaiting: Vec::new(),
            last_sent: None,
        }
    }

    fn send(&mut self, mut snapshot: Snapshot) {
        snapshot.seq = self.publisher.next_seq();
        match serde_json::to_string(&snapshot) {
            Ok(json) => {
                self.publisher.publish(json);
            }
            // Invariant: a snapshot is plain data (strings, numbers, lists) and serialises.
            Err(e) => eprintln!("console: cannot serialise the state: {e}"),
        }
        self.last_sent = Some(Instant::now());
        self.last = Some(snapshot);
    }

    /// Tells the page the episode could not go on, and why.
    pub fn failed(&mut self, why: &str) {
        if let Some(mut s) = self.last.clone() {
            s.state = "stopped";
            s.message = Some(why.to_string());
            s.change = true;
            s.changed_ms = wall_ms();
            self.send(s);
        }
    }
}

impl Telemetry for ConsoleFeed {
    fn start(&mut self, _: &TaskSet, _: &Cell) {}

    fn tick(&mut self, _: &TickView<'_>) {}

    fn executive(&mut self, view: &ExecutiveView<'_>) {
        let changed_ms = wall_ms();
        let plan_changed = view.plan != self.last_plan.as_ref();
        if plan_changed {
            self.last_plan = view.plan.cloned();
        }
        let awaiting_changed = view.awaiting_done != self.last_awaiting.as_slice();
        if awaiting_changed {
            self.last_awaiting = view.awaiting_done.to_vec();
        }
        let change =
            self.last.is_none() || plan_changed || awaiting_changed || !view.new_entries.is_empty();
        // Decided before the snapshot is built: the twin calls this ten times a simulated
        // second, many times a wall second when it runs fast.
        if !change
            && self
                .last_sent
                .is_some_and(|t| t.elapsed() < TIME_ONLY_EVERY)
        {
            return;
        }
        let mut snapshot = Snapshot::of(view, self.worker, &mut self.log);
        snapshot.buttons = self.buttons;
        snapshot.change = change;
        snapshot.changed_ms = changed_ms;
        self.send(snapshot);
    }

    fn stopped(&mut self, time: f64, why: &str) {
        if let Some(s) = self.last.as_mut() {
            s.time = time;
        }
        self.failed(why);
    }

    fn finish(&mut self, time: f64) {
        if let Some(mut s) = self.last.clone() {
            s.time = time;
            s.change = true;
            s.changed_ms = wall_ms();
            if s.state != "done" {
                s.state = "stopped";
                s.message
                    .get_or_insert_with(|| "the episode ended before the job was done".into());
            }
            self.send(s);
        }
    }
}
