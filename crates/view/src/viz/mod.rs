//! The episode on rerun: the cell in 3D ([`cell`]), the schedule as a Gantt chart and the
//! dependency graph ([`schedule`]), scalar plots and the executive's log as text.
//!
//! Entity paths (the blueprint in `viewer-config/` lays these out):
//!
//! | path | what |
//! |---|---|
//! | `cell/robot/<link>`, `cell/blocks/<id>`, `cell/hand` | bodies: a pose per frame, shapes once |
//! | `cell/robot/<body>/visual/<link>` | the Panda's links: our primitives, or its meshes ([`meshes`]) |
//! | `cell/table`, `cell/zones/<name>` (and `/label`) | the table, the plate and the named volumes |
//! | `cell/tcp_path` | where the TCP has been |
//! | `schedule/gantt/{plan,actual}` (`_outline`, `_labels`) | plan against actual, a lane pair per agent |
//! | `schedule/gantt/{now,now_label,lanes,grid,axis,axis_labels,legend,frame}` | the chart around them |
//! | `schedule/graph` | tasks and their dependencies, coloured by status |
//! | `plots/{predicted_makespan_s,solve_ms,joint_limit_use}` | scalars |
//! | `plots/{separation_m,clearance_m,protective_distance_m}` | the hand against the limits |
//! | `plots/speed_scale` | the speed scale speed and separation monitoring commands (0 held, 1 full) |
//! | `plots/markers/{evasion,hold,stop,rejection}` | the moments the work was interrupted: an evasion or a hold starts, the arm stops, the worker rejects |
//! | `events` | every event into and command out of the executive, evasions and stops |
//!
//! Timelines: `sim_time` (simulated seconds; the blueprint opens on it, playing in real time)
//! and `step` (physics steps, for looking at single steps). The SDK's wall-clock `log_time` is
//! turned off: it only says when the file was written. The 3D poses are thinned to
//! [`FRAME_RATE`], which keeps a 16-task episode's file to a few megabytes.

pub mod cell;
pub mod meshes;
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
    #[error("cannot use the Panda meshes at {path} (${env}): {why}", env = meshes::MESHES_ENV)]
    Meshes { path: PathBuf, why: String },
}

/// The clearance the hand must keep from the robot at all times (m): the safety monitor's
/// allowance holds it (`tandem_twin::safety`), and the safety plot draws it as a line.
pub const CLEARANCE_M: f64 = 0.10;

/// Streams an episode to rerun. Implements [`Telemetry`], so the episode never sees rerun.
pub struct Recorder {
    rec: rerun::RecordingStream,
    cell: cell::CellLog,
    schedule: schedule::ScheduleLog,
    next_frame: f64,
    /// When the evasion under way started, and the hand's distance then.
    evading_since: Option<f64>,
    /// When speed and separation monitoring began holding the robot (scale 0), if it does.
    held_since: Option<f64>,
    /// Entity paths logged so far (for tests and the bench's report).
    entities: std::collections::BTreeSet<String>,
}

impl Recorder {
    /// A recording into `sink`, named `recording` (the episode's name in the viewer). The
    /// Panda is drawn from the meshes `$TANDEM_PANDA_MESHES` points at, if it is set
    /// ([`meshes`]); a folder without them is an error, not a silent fallback.
    pub fn new(sink: &Sink, recording: &str) -> Result<Recorder, VizError> {
        let meshes = meshes::PandaMeshes::from_env()?;
        Ok(Self::open(sink, recording)?.with_panda_meshes(meshes))
    }

    /// Draw the Panda from `meshes` (or, with `None`, from our primitives).
    pub fn with_panda_meshes(mut self, meshes: Option<meshes::PandaMeshes>) -> Self {
        self.cell.meshes = meshes;
        self
    }

    fn open(sink: &Sink, recording: &str) -> Result<Recorder, VizError> {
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
        // Wall-clock time of logging: a third timeline that says nothing about the episode.
        rec.set_log_time_enabled(false);
        Ok(Recorder {
            rec,
            cell: cell::CellLog::default(),
            schedule: schedule::ScheduleLog::default(),
            next_frame: 0.0,
            evading_since: None,
            held_since: None,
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
        log_series_styles(&mut out);
    }

    fn tick(&mut self, view: &TickView<'_>) {
        // Evasions and holds are marked when they start and end, whatever the frame thinning
        // drops.
        self.mark(Interruption::Evasion, view.evading, view);
        self.mark(Interruption::Hold, view.speed_scale <= 0.0, view);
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
        out.log("plots/clearance_m", &rerun::Scalars::single(CLEARANCE_M));
        if let Some(d) = view.protective_distance {
            out.log("plots/protective_distance_m", &rerun::Scalars::single(d));
        }
        out.log(
            "plots/speed_scale",
            &rerun::Scalars::single(view.speed_scale),
        );
        out.log(
            "plots/joint_limit_use",
            &rerun::Scalars::single(view.joint_limit_use),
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

    fn stopped(&mut self, time: f64, why: &str) {
        self.set_time(time, (time * 1000.0).round() as u64);
        let mut out = Out {
            rec: &self.rec,
            entities: &mut self.entities,
        };
        out.log("plots/markers/stop", &rerun::Scalars::single(0.0));
        out.log(
            "events",
            &event(rerun::TextLogLevel::ERROR, &format!("stopped: {why}")),
        );
    }

    fn finish(&mut self, _time: f64) {}
}

/// The interruptions of the robot's work that the recording marks as they start and end.
#[derive(Clone, Copy)]
enum Interruption {
    /// The evade branch has the robot.
    Evasion,
    /// Speed and separation monitoring holds the robot (speed scale 0).
    Hold,
}

impl Interruption {
    /// The marker's entity, the start's words and the end's words.
    fn words(self) -> (&'static str, &'static str, &'static str) {
        match self {
            Interruption::Evasion => (
                "plots/markers/evasion",
                "robot evades",
                "robot resumes after evading",
            ),
            Interruption::Hold => (
                "plots/markers/hold",
                "robot held",
                "robot moves on after a hold of",
            ),
        }
    }
}

impl Recorder {
    /// An interruption's start: a marker on the safety plot at the hand's distance then, and a
    /// warning in the log; its end: a line in the log with how long it lasted.
    fn mark(&mut self, which: Interruption, on: bool, view: &TickView<'_>) {
        let since = match which {
            Interruption::Evasion => self.evading_since,
            Interruption::Hold => self.held_since,
        };
        if on == since.is_some() {
            return;
        }
        let (marker, starts, ends) = which.words();
        self.set_time(view.time, view.step);
        let mut out = Out {
            rec: &self.rec,
            entities: &mut self.entities,
        };
        let since = if on {
            let at = view.separation.unwrap_or(0.0);
            out.log(marker, &rerun::Scalars::single(at));
            let text = match view.separation {
                Some(d) => format!("{starts}: the hand is {d:.2} m away"),
                None => format!("{starts}: the hand is not tracked"),
            };
            out.log("events", &event(rerun::TextLogLevel::WARN, &text));
            Some(view.time)
        } else {
            let text = format!("{ends} {:.1} s", view.time - since.unwrap_or(view.time));
            out.log("events", &event(rerun::TextLogLevel::INFO, &text));
            None
        };
        match which {
            Interruption::Evasion => self.evading_since = since,
            Interruption::Hold => self.held_since = since,
        }
    }
}

/// A line of the events view. Its level says how much it matters, and a warning or an error
/// is also coloured, so it stands out in a view that shows only the time and the message.
/// Every line gets a colour (plain information the view's own text grey): the view would carry
/// the last one over to a line without.
fn event(level: &str, text: &str) -> rerun::TextLog {
    let color = match level {
        rerun::TextLogLevel::ERROR => [255, 90, 90],
        rerun::TextLogLevel::WARN => [255, 190, 60],
        _ => [200, 204, 210],
    };
    rerun::TextLog::new(text)
        .with_level(level)
        .with_color(color)
}

/// Names, colours and markers of the plotted series, once, so the legends read in words.
fn log_series_styles(out: &mut Out<'_>) {
    let line = |out: &mut Out<'_>, path: &str, name: &str, color: [u8; 4], width: f32| {
        out.log_static(
            path,
            &rerun::SeriesLines::new()
                .with_names([name])
                .with_colors([color])
                .with_widths([width]),
        );
    };
    line(
        out,
        "plots/separation_m",
        "hand to robot (m)",
        [80, 200, 120, 255],
        2.0,
    );
    line(
        out,
        "plots/clearance_m",
        "clearance 0.10 m",
        [255, 80, 80, 255],
        1.5,
    );
    line(
        out,
        "plots/protective_distance_m",
        "protective distance (m)",
        [255, 170, 40, 255],
        1.5,
    );
    line(
        out,
        "plots/speed_scale",
        "speed scale",
        [80, 200, 120, 255],
        2.0,
    );
    line(
        out,
        "plots/joint_limit_use",
        "joint-limit use",
        [120, 170, 255, 255],
        2.0,
    );
    let marker = |out: &mut Out<'_>, path: &str, name: &str, color: [u8; 4], shape| {
        out.log_static(
            path,
            &rerun::SeriesPoints::new()
                .with_names([name])
                .with_colors([color])
                .with_markers([shape])
                .with_marker_sizes([9.0]),
        );
    };
    use rerun::components::MarkerShape;
    marker(
        out,
        "plots/markers/evasion",
        "evasion starts",
        [255, 120, 40, 255],
        MarkerShape::Down,
    );
    marker(
        out,
        "plots/markers/hold",
        "robot held",
        [210, 110, 255, 255],
        MarkerShape::Square,
    );
    marker(
        out,
        "plots/markers/stop",
        "stop",
        [255, 40, 40, 255],
        MarkerShape::Cross,
    );
}

/// The default recording path of `tandem run`.
pub fn default_path() -> &'static Path {
    Path::new("episode.rrd")
}
