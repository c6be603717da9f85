//! The paper's simulation study: the grid of episodes, its CSV files, summary and box plot.

pub mod boxplot;
pub mod csv;
pub mod episode;
pub mod record;
pub mod summary;

pub use episode::{lower_bound, run_episode};
pub use record::{EpisodeKey, EpisodeRecord};
