//! The paper's simulation study: the grid of episodes, its CSV files, summary and box plot.

pub mod record;

pub use record::{EpisodeKey, EpisodeRecord};
