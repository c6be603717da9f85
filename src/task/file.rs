//! Version-1 TOML task files (`shared/spec/task-file.md`): loading with every rule enforced,
//! and writing.

use std::path::Path;

use super::model::TaskSet;

/// A task file that cannot be used. `Display` gives `FILE:LINE:COL: problem`.
#[derive(Debug, thiserror::Error)]
#[error("{origin}: {message}")]
pub struct LoadError {
    pub origin: String,
    pub message: String,
}

pub fn load(path: &Path) -> Result<TaskSet, LoadError> {
    let text = std::fs::read_to_string(path).map_err(|e| LoadError {
        origin: path.display().to_string(),
        message: format!("cannot read file: {e}"),
    })?;
    parse(&text, &path.display().to_string())
}

pub fn parse(_text: &str, origin: &str) -> Result<TaskSet, LoadError> {
    Err(LoadError {
        origin: origin.to_string(),
        message: "loader not written yet".into(),
    })
}

pub fn to_toml(_set: &TaskSet) -> String {
    String::new()
}
