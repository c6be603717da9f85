//! What an episode shows the outside while it runs: the cell after every physics step, and the
//! executive after every update. The episode only pushes; nothing here feeds back into it.
//! `viz::Recorder` streams this to rerun; [`NoTelemetry`] drops it.

use crate::world::Cell;
use tandem_agents::human::recorded::Recording;
use tandem_agents::human::wire::TrackerSample;
use tandem_agents::human::{Calibration, HandState};
use tandem_core::executive::PlanStats;
use tandem_core::executive::job::JobState;
use tandem_core::scheduler::Schedule;
use tandem_core::task::TaskSet;

/// The cell after one physics step.
pub struct TickView<'a> {
    /// Simulated seconds.
    pub time: f64,
    pub step: u64,
    pub cell: &'a Cell,
    /// The TCP in the table frame, as the physics has it.
    pub tcp: [f64; 3],
    /// Hand to robot distance (m), when a hand is in the cell and known.
    pub separation: Option<f64>,
    /// The speed scale speed and separation monitoring commands (1 without a hand).
    pub speed_scale: f64,
    /// The protective distance at the robot's measured speed (m), when a hand is in the cell.
    pub protective_distance: Option<f64>,
    /// What the cell knew of the hand this tick, when a hand source is in the episode.
    pub hand: Option<&'a HandState>,
    /// Whether the evade branch has the robot.
    pub evading: bool,
    /// The largest of |q|, |dq| and |tau| over their limits so far.
    pub joint_limit_use: f64,
}

/// The executive after an update that changed something.
pub struct ExecutiveView<'a> {
    pub time: f64,
    pub step: u64,
    pub set: &'a TaskSet,
    pub job: &'a JobState,
    /// The current plan, in ticks of `tick` seconds from the start of the job.
    pub plan: Option<&'a Schedule>,
    pub tick: f64,
    pub stats: &'a PlanStats,
    /// The log entries (events in, commands out) added by this update, as text.
    pub new_entries: &'a [(f64, String)],
    /// The played worker's tasks whose bricks the cell has seen placed, awaiting "done".
    pub awaiting_done: &'a [usize],
}

/// A receiver of an episode's progress.
pub trait Telemetry {
    /// Once, before the first step: the cell as built.
    fn start(&mut self, set: &TaskSet, cell: &Cell);
    /// After every physics step. Implementations thin this themselves.
    fn tick(&mut self, view: &TickView<'_>);
    /// After every executive update that took events or gave commands, and periodically.
    fn executive(&mut self, view: &ExecutiveView<'_>);
    /// The episode stops early, and why (an arm fault, a lost connection).
    fn stopped(&mut self, _time: f64, _why: &str) {}
    /// Once, after the last step.
    fn finish(&mut self, _time: f64) {}
}

/// Telemetry that goes nowhere.
pub struct NoTelemetry;

impl Telemetry for NoTelemetry {
    fn start(&mut self, _: &TaskSet, _: &Cell) {}
    fn tick(&mut self, _: &TickView<'_>) {}
    fn executive(&mut self, _: &ExecutiveView<'_>) {}
}

/// Several receivers of one episode.
pub struct Tee<'a>(pub Vec<&'a mut dyn Telemetry>);

impl Telemetry for Tee<'_> {
    fn start(&mut self, set: &TaskSet, cell: &Cell) {
        self.0.iter_mut().for_each(|t| t.start(set, cell));
    }
    fn tick(&mut self, view: &TickView<'_>) {
        self.0.iter_mut().for_each(|t| t.tick(view));
    }
    fn executive(&mut self, view: &ExecutiveView<'_>) {
        self.0.iter_mut().for_each(|t| t.executive(view));
    }
    fn stopped(&mut self, time: f64, why: &str) {
        self.0.iter_mut().for_each(|t| t.stopped(time, why));
    }
    fn finish(&mut self, time: f64) {
        self.0.iter_mut().for_each(|t| t.finish(time));
    }
}

/// Records the hand as a tracker would have seen it: known palm poses mapped back through the
/// calibration into the tracking frame, at `rate` Hz. Ticks where the hand is unknown leave a
/// gap, which a replay reads as stale. This is how `assets/recordings/` is made from the
/// simulated worker, and how a live session's poses are kept.
pub struct HandTrace {
    calibration: Calibration,
    period: f64,
    next: f64,
    samples: Vec<TrackerSample>,
}

impl HandTrace {
    pub fn new(calibration: Calibration, rate: f64) -> Self {
        HandTrace {
            calibration,
            period: 1.0 / rate,
            next: 0.0,
            samples: Vec::new(),
        }
    }

    pub fn recording(&self) -> Recording {
        Recording {
            samples: self.samples.clone(),
        }
    }
}

impl Telemetry for HandTrace {
    fn start(&mut self, _: &TaskSet, _: &Cell) {}
    fn executive(&mut self, _: &ExecutiveView<'_>) {}
    fn tick(&mut self, view: &TickView<'_>) {
        if view.time + 1e-9 < self.next {
            return;
        }
        self.next += self.period;
        if let Some(HandState::Known(palm)) = view.hand {
            self.samples.push(TrackerSample {
                t: view.time,
                pose: Ok(self.calibration.tracker(palm)),
            });
        }
    }
}
