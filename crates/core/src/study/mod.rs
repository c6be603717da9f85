//! The paper's simulation study: the grid of episodes, its CSV files, summary and box plot.

pub mod boxplot;
pub mod csv;
pub mod episode;
pub mod record;
pub mod run;
pub mod summary;

pub use episode::{Bound, lower_bound, paper_plan_makespan, run_episode};
pub use record::{EpisodeKey, EpisodeRecord};
