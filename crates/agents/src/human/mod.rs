//! The human worker's hand as the cell sees it: a pose in the table frame, or *unknown*.
//!
//! A [`HandSource`] is polled once per control tick and never blocks. Three sources implement
//! it: [`recorded::RecordedSource`] (a file of tracker poses), [`live::LiveSource`] (poses over
//! UDP from a tracking PC) and, later, the simulated worker. Every pose goes through the same
//! [`guard`]: a pose that is stale, not finite, out of range or jumping faster than a hand
//! moves makes the state [`HandState::Unknown`], and an unknown hand counts as a human in the
//! shared area.

pub mod buttons;
pub mod calibration;
pub mod guard;
pub mod live;
pub mod recorded;
pub mod synthetic;
pub mod wire;

use std::fmt;

use crate::pose::Pose;

pub use calibration::{Calibration, TrackingConfig};
pub use guard::{GuardLimits, PoseGuard};

/// What the cell knows of the hand at one instant.
#[derive(Clone, Debug, PartialEq)]
pub enum HandState {
    /// The palm's pose in the table frame.
    Known(Pose),
    /// No pose to trust; safety stops the robot until the hand is seen again.
    Unknown(Unknown),
    /// The worker has left the cell (a recording that ended): there is no hand to keep clear
    /// of, and no worker to wait for.
    Gone,
}

impl HandState {
    pub fn pose(&self) -> Option<&Pose> {
        match self {
            HandState::Known(p) => Some(p),
            HandState::Unknown(_) | HandState::Gone => None,
        }
    }

    pub fn is_known(&self) -> bool {
        matches!(self, HandState::Known(_))
    }
}

/// Why the hand is unknown.
#[derive(Clone, Debug, PartialEq)]
pub enum Unknown {
    /// No pose has arrived yet (or the recording has not started).
    NoData,
    /// The newest pose is older than the limit.
    Stale { age_s: f64 },
    /// The pose had a NaN or infinite number in it.
    NonFinite,
    /// The tracker itself flagged the pose as invalid (OpenVR's `bPoseIsValid = false`).
    TrackerInvalid,
    /// The palm is outside the volume where a hand can be.
    OutOfRange { position: [f64; 3] },
    /// The palm moved faster than a hand can.
    Jump { speed_m_s: f64 },
    /// The stream carried something that is not a pose (a malformed line, time running back).
    Malformed(String),
}

impl fmt::Display for Unknown {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Unknown::NoData => write!(f, "no pose yet"),
            Unknown::Stale { age_s } => write!(f, "stale: the newest pose is {age_s:.3} s old"),
            Unknown::NonFinite => write!(f, "the pose is not finite (NaN or infinity)"),
            Unknown::TrackerInvalid => write!(f, "the tracker marked the pose invalid"),
            Unknown::OutOfRange { position: p } => write!(
                f,
                "the palm at ({:.3}, {:.3}, {:.3}) m is outside the tracked volume",
                p[0], p[1], p[2]
            ),
            Unknown::Jump { speed_m_s } => {
                write!(
                    f,
                    "the palm jumped at {speed_m_s:.1} m/s, faster than a hand"
                )
            }
            Unknown::Malformed(why) => write!(f, "malformed pose: {why}"),
        }
    }
}

/// Anything that tells the cell where the hand is.
pub trait HandSource {
    /// The hand at episode time `t` (seconds). Called once per control tick, with `t` never
    /// decreasing; it must return at once.
    fn sample(&mut self, t: f64) -> HandState;

    /// Problems with the stream since the last call (malformed lines, dropped packets), for the
    /// episode's event log. Nothing is dropped silently.
    fn take_notes(&mut self) -> Vec<String> {
        Vec::new()
    }
}

/// A file or stream the hand sources could not use. `Display` gives `ORIGIN:LINE: problem`
/// when the line is known.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct SourceError {
    pub origin: String,
    pub line: Option<usize>,
    pub message: String,
}

impl SourceError {
    pub fn new(origin: &str, line: Option<usize>, message: impl Into<String>) -> Self {
        SourceError {
            origin: origin.to_string(),
            line,
            message: message.into(),
        }
    }
}

impl fmt::Display for SourceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}: {}", self.origin, l, self.message),
            None => write!(f, "{}: {}", self.origin, self.message),
        }
    }
}
