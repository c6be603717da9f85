//! One episode of the study, as a row of `episodes.csv`.

/// What identifies an episode: a rerun with the same key reproduces it bit for bit.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct EpisodeKey {
    /// Paper case 1-8.
    pub case: u8,
    /// Policy name: `cobos`, `cobos-paper`, `ra`, `md`, `da`, ...
    pub method: String,
    /// Draws the case's task set.
    pub dist_seed: u64,
    /// Draws the planner's duration samples and the random baseline's choices.
    pub schedule_seed: u64,
    /// Draws the true durations, the human's answers and response times.
    pub sim_seed: u64,
    /// Perfect knowledge of the human's answers: tasks that will be rejected are robot-only.
    pub det_job: bool,
}

/// The outcome of one episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeRecord {
    pub key: EpisodeKey,
    /// Makespan of the first plan, in seconds; `None` for policies that do not plan.
    pub planned_makespan: Option<f64>,
    /// When the last task completed, in seconds.
    pub final_makespan: f64,
    /// `final_makespan` over the paper's lower bound for the case and dist_seed.
    pub normalized_makespan: f64,
    pub rejections: u32,
    pub replans: u32,
    /// Median and maximum re-plan time of the episode, in milliseconds (0 without re-plans).
    pub solve_ms_p50: f64,
    pub solve_ms_max: f64,
    /// Wall-clock time of the whole episode, in milliseconds.
    pub wall_ms: f64,
}

/// The columns of `episodes.csv`, in order.
pub const COLUMNS: [&str; 14] = [
    "case",
    "method",
    "dist_seed",
    "schedule_seed",
    "sim_seed",
    "det_job",
    "planned_makespan",
    "final_makespan",
    "normalized_makespan",
    "rejections",
    "replans",
    "solve_ms_p50",
    "solve_ms_max",
    "wall_ms",
];

/// Columns that measure time and so differ between otherwise identical runs.
pub const TIMING_COLUMNS: [&str; 3] = ["solve_ms_p50", "solve_ms_max", "wall_ms"];
