//! Tasks: the model of a collaborative job, its TOML file format and the paper's case generator.

pub mod edit;
pub mod file;
pub mod generate;
pub mod model;

pub use file::{LoadError, load, parse, to_toml};
pub use model::*;
