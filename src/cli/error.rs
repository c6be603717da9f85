//! The command line's errors: a message for the user and the exit code it maps to.

use crate::limits::{OutOfRange, Range};
use crate::task;

/// Exit code for unusable input (bad task file, bad arguments).
pub const EXIT_BAD_INPUT: u8 = 2;

/// An error for the user, with the exit code it maps to.
#[derive(Debug)]
pub struct CliError {
    pub code: u8,
    pub message: String,
}

impl CliError {
    pub fn bad_input(message: impl Into<String>) -> Self {
        CliError {
            code: EXIT_BAD_INPUT,
            message: message.into(),
        }
    }
}

impl From<task::LoadError> for CliError {
    fn from(e: task::LoadError) -> Self {
        CliError::bad_input(e.to_string())
    }
}

impl From<OutOfRange> for CliError {
    fn from(e: OutOfRange) -> Self {
        CliError::bad_input(e.to_string())
    }
}

/// A flag's number within its range, or a bad-input error that names the flag, the value and
/// the range.
pub fn in_range(range: &Range, flag: &str, value: f64) -> Result<f64, CliError> {
    Ok(range.check(flag, value)?)
}

/// The same for a count.
pub fn count_in_range(range: &Range, flag: &str, value: u64) -> Result<u64, CliError> {
    Ok(range.check_count(flag, value)?)
}
