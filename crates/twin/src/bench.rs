//! What `tandem bench twin` measures: robot-only episodes of the 1 kHz cell, each run plain
//! and then again recorded (the physics is deterministic, so the difference in wall time is
//! what logging costs), and the IK and FK solve times. The caller makes the recordings (the
//! rerun recorder lives in a crate above this one) and prints the table.

use std::path::Path;
use std::time::Instant;

use tandem_agents::robot::kinematics::{self, IkOptions, IkStats};
use tandem_agents::robot::panda;
use tandem_core::task::TaskSet;

use crate::telemetry::Telemetry;
use crate::{Human, TwinConfig, TwinError, TwinReport};

/// A recording of one benchmark episode into a file.
pub trait Recording {
    /// Where the episode's telemetry goes.
    fn telemetry(&mut self) -> &mut dyn Telemetry;
    /// The file the recording writes; its size is read once it is closed.
    fn path(&self) -> &Path;
    /// Ends the recording, writing out what is buffered. The recorded run's wall time
    /// includes this.
    fn close(self: Box<Self>) -> Result<(), String>;
}

/// Makes the recording of the episode with the given seed.
pub type MakeRecording<'a> = dyn FnMut(u64) -> Result<Box<dyn Recording>, String> + 'a;

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Twin(#[from] TwinError),
    /// Making, writing or closing a recording failed.
    #[error("{0}")]
    Recording(String),
}

/// One seed: the episode run plain and recorded.
#[derive(Clone, Debug)]
pub struct BenchRun {
    pub seed: u64,
    pub plain: TwinReport,
    pub recorded: TwinReport,
    /// Wall time of the recorded run, closing the recording included.
    pub recorded_wall_s: f64,
    /// The recording's size (0 if it could not be read).
    pub recording_bytes: u64,
    /// Wall time per physics step of the plain run, in microseconds.
    pub step_us: f64,
}

impl BenchRun {
    /// The recorded run should be the plain one: the physics is deterministic.
    pub fn recorded_differs(&self) -> bool {
        self.recorded.makespan_s != self.plain.makespan_s
    }

    pub fn recorded_real_time_factor(&self) -> f64 {
        self.recorded.sim_time_s / self.recorded_wall_s
    }

    /// The share of the recorded run's wall time spent logging, in percent.
    pub fn logging_share_percent(&self) -> f64 {
        100.0 * (self.recorded_wall_s - self.plain.wall_s).max(0.0) / self.recorded_wall_s
    }

    pub fn recording_mb(&self) -> f64 {
        self.recording_bytes as f64 / 1e6
    }
}

/// Everything `tandem bench twin` measured.
#[derive(Clone, Debug)]
pub struct TwinBench {
    pub runs: Vec<BenchRun>,
    /// IK on random reachable poses.
    pub ik: IkStats,
    /// Wall time of one FK (flange and TCP), in microseconds.
    pub fk_us: f64,
}

/// Runs seeds `0..runs` robot-only, each plain and then recorded by `record`, telling
/// `on_run` about each as it finishes; then times IK on `ik_poses` random poses, and FK.
pub fn run(
    set: &TaskSet,
    runs: usize,
    ik_poses: usize,
    record: &mut MakeRecording<'_>,
    on_run: &mut dyn FnMut(&BenchRun),
) -> Result<TwinBench, BenchError> {
    let mut measured = Vec::new();
    for seed in 0..runs as u64 {
        let run = run_seed(set, seed, record)?;
        on_run(&run);
        measured.push(run);
    }
    let (ik, fk_us) = kinematics_times(ik_poses);
    Ok(TwinBench {
        runs: measured,
        ik,
        fk_us,
    })
}

/// One seed's episode, plain and then recorded.
fn run_seed(
    set: &TaskSet,
    seed: u64,
    record: &mut MakeRecording<'_>,
) -> Result<BenchRun, BenchError> {
    let config = TwinConfig {
        seed,
        ..TwinConfig::default()
    };
    let plain = crate::run_robot_only(set, &config)?;
    let mut recording = record(seed).map_err(BenchError::Recording)?;
    let path = recording.path().to_path_buf();
    let started = Instant::now();
    let recorded = crate::run_episode_with(set, &config, Human::Absent, recording.telemetry())?;
    recording.close().map_err(BenchError::Recording)?;
    let recorded_wall_s = started.elapsed().as_secs_f64();
    let recording_bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let step_us = plain.wall_s / (plain.sim_time_s / config.dt) * 1e6;
    Ok(BenchRun {
        seed,
        plain,
        recorded,
        recorded_wall_s,
        recording_bytes,
        step_us,
    })
}

/// IK on `ik_poses` random reachable poses (seeded), and the wall time of one FK in
/// microseconds (averaged over 200 ms).
fn kinematics_times(ik_poses: usize) -> (IkStats, f64) {
    let mut arm = kinematics::Arm::panda();
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(7);
    let stats = kinematics::measure_ik(&mut arm, ik_poses, &mut rng, &IkOptions::default());
    let started = Instant::now();
    let mut fk = 0usize;
    while started.elapsed().as_millis() < 200 {
        let _ = arm.fk(&panda::Q_READY);
        fk += 1;
    }
    let fk_us = started.elapsed().as_secs_f64() / fk as f64 * 1e6;
    (stats, fk_us)
}
