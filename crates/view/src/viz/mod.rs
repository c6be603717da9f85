//! The episode on rerun: the cell in 3D ([`cell`]), the schedule as a Gantt chart and the
//! dependency graph ([`schedule`]), scalar plots and the executive's log as text.
//!
//! Entity paths (the blueprint in `viewer-config/` lays these out):
//!
//! | path | what |
//! |---|---|
//! | `cell/robot/<link>`, `cell/blocks/<id>`, `cell/hand` | bodies: a pose per frame, shapes once |
//! | `cell/table`, `cell/zones/<name>` | the table, the plate and the named volumes |
//! | `cell/tcp_path` | where the TCP has been |
//! | `schedule/gantt/{plan,actual,now,lanes}` | plan against actual, one lane pair per agent |
//! | `schedule/graph` | tasks and their dependencies, coloured by status |
//! | `plots/{predicted_makespan_s,solve_ms,separation_m,joint_limit_use,evading}` | scalars |
//! | `events` | every event into and command out of the executive |
//!
//! Timelines: `sim_time` (simulated seconds) and `step` (physics steps). The 3D poses are
//! thinned to [`FRAME_RATE`], which keeps a 16-task episode's file to a few megabytes.

pub mod cell;
pub mod schedule;

use std::path::{Path, PathBuf};

use tandem_core::task::TaskSet;
use tandem_twin::telemetry::{ExecutiveView, Telemetry, TickView};
use tandem_twin::world::Cell;

/// 3D poses and per-tick scalars are logged at this rate (Hz) of simulated time.
pub const FRAME_RATE: f64 = 30.0;
/// The application id the viewer groups recordings by (and the blueprint is made for).
pub const APPLICATION_ID: &str = "tandem";

/// Where a recording goes.
#[derive(Clone, Debug, PartialEq)]
pub enum Sink {
    /// An `.rrd` file (the default: no viewer needed).
    File(PathBuf),
    /// A running viewer's gRPC endpoint, such as `rerun+http://127.0.0.1:9876/proxy`.
    Connect(String),
}

/// The default viewer endpoint of `rerun` 0.36.
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error("cannot write the recording {path}: {why}")]
    File { path: PathBuf, why: String },
    #[error("cannot connect to the rerun viewer at {url}: {why}")]
    Connect { url: String, why: String },
    #[error("the recording could not be completed: {0}")]
    Flush(String),
}

/// Streams an episode to rerun. Implements [`Telemetry`], so the episode never sees rerun.
pub struct Recorder {
    rec: rerun::RecordingStream,
    cell: cell::CellLog,
    schedule: schedule::ScheduleLog,
    next_frame: f64,
    /// Entity paths logged so far (for tests and the bench's report).
    entities: std::collections::BTreeSet<String>,
}

impl Recorder {
    /// A recording into `sink`, named `recording` (the episode's name in the viewer).
    pub fn new(sink: &Sink, recording: &str) -> Result<Recorder, VizError> {
        let builder = rerun::RecordingStreamBuilder::new(APPLICATION_ID)
            .recording_name(recording)
            .send_properties(true);
        let rec = match sink {
            Sink::File(path) => builder.save(path).map_err(|e| VizError::File {
                path: path.clone(),
                why: e.to_string(),
            })?,
            Sink::Connect(url) => {
                builder
                    .connect_grpc_opts(url.clone())
                    .map_err(|e| VizError::Connect {
                        url: url.clone(),
                        why: e.to_string(),
                    })?
            }
        };
        Ok(Recorder {
            rec,
            cell: cell::CellLog::default(),
            schedule: schedule::ScheduleLog::default(),
            next_frame: 0.0,
            entities: Default::default(),
        })
    }

    /// Writes out everything buffered; for a file sink, the file is complete afterwards.
    pub fn close(self) -> Result<(), VizError> {
        self.rec
            .flush_blocking()
            .map_err(|e| VizError::Flush(e.to_string()))
    }

    /// Every entity path this recorder has logged to.
    pub fn entities(&self) -> impl Iterator<Item = &str> {
        self.entities.iter().map(String::as_str)
    }

    /// For a session without a cell (a replayed journal): the schedule views only, from `set`.
    pub fn start_schedule(&mut self, set: &TaskSet) {
        self.set_time(0.0, 0);
        let mut out = Out {
            rec: &self.rec,
            entities: &mut self.entities,
        };
        self.schedule.start(&mut out, set);
    }

    /// The schedule views after an executive update, with the "now" line at its time.
    pub fn schedule_update(&mut self, view: &ExecutiveView<'_>) {
        self.set_time(view.time, view.step);
        let mut out = Out {
            rec: &self.rec,
            entities: &mut self.entities,
        };
        self.schedule.update(&mut out, view);
        self.schedule.now(&mut out, view.time);
    }

    fn set_time(&self, time: f64, step: u64) {
        self.rec.set_duration_secs("sim_time", time);
        self.rec.set_time_sequence("step", step as i64);
    }
}

/// What a log call needs: the stream, and a note of the path for [`Recorder::entities`].
pub(crate) struct Out<'a> {
    rec: &'a rerun::RecordingStream,
    entities: &'a mut std::collections::BTreeSet<String>,
}

impl Out<'_> {
    /// Logs `what` at `path` on the current time. A logging error loses one frame of the view,
    /// never the episode, so it is reported once on stderr and otherwise ignored.
    pub(crate) fn log(&mut self, path: &str, what: &impl rerun::AsComponents) {
        self.note(path);
        if let Err(e) = self.rec.log(path, what) {
            report_once(&e);
        }
    }

    /// Logs `what` at `path` for all time.
    pub(crate) fn log_static(&mut self, path: &str, what: &impl rerun::AsComponents) {
        self.note(path);
        if let Err(e) = self.rec.log_static(path, what) {
            report_once(&e);
        }
    }

    fn note(&mut self, path: &str) {
        if !self.entities.contains(path) {
            self.entities.insert(path.to_string());
        }
    }
}

fn report_once(e: &dyn std::fmt::Display) {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| eprintln!("tandem: rerun logging failed ({e}); the episode goes on"));
}

impl Telemetry for Recorder {
    fn start(&mut self, set: &TaskSet, cell: &Cell) {
        self.set_time(0.0, 0);
        let mut out = Out {
            rec: &self.rec,
            entities: &mut self.entities,
        };
        self.cell.start(&mut out, cell);
        self.schedule.start(&mut out, set);
    }

    fn tick(&mut self, view: &TickView<'_>) {
        if view.time + 1e-9 < self.next_frame {
            return;
        }
        self.next_frame += 1.0 / FRAME_RATE;
        self.set_time(view.time, view.step);
        let mut out = Out {
            rec: &self.rec,
            entities: &mut self.entities,
        };
        self.cell.frame(&mut out, view);
        self.schedule.now(&mut out, view.time);
        if let Some(d) = view.separation {
            out.log("plots/separation_m", &rerun::Scalars::single(d));
        }
        out.log(
            "plots/joint_limit_use",
            &rerun::Scalars::single(view.joint_limit_use),
        );
        out.log(
            "plots/evading",
            &rerun::Scalars::single(if view.evading { 1.0 } else { 0.0 }),
        );
    }

    fn executive(&mut self, view: &ExecutiveView<'_>) {
        self.set_time(view.time, view.step);
        let mut out = Out {
            rec: &self.rec,
            entities: &mut self.entities,
        };
        self.schedule.update(&mut out, view);
    }

    fn finish(&mut self, _time: f64) {}
}

/// The default recording path of `tandem run`.
pub fn default_path() -> &'static Path {
    Path::new("episode.rrd")
}
