//! A recording of tracker poses, replayed as a hand source.
//!
//! Files are CSV or JSON lines (see [`wire`](crate::human::wire)), told apart by extension
//! (`.csv`; `.jsonl`, `.ndjson` or `.json`). A recording is checked whole when it loads: every
//! row must parse, times must increase, and a NaN is an error naming its line. The episode's
//! time 0 is the recording's first sample.

use std::path::Path;

use k::nalgebra as na;

use crate::human::calibration::TrackingConfig;
use crate::human::wire::{self, TrackerSample};
use crate::human::{HandSource, HandState, SourceError, Unknown};
use crate::pose::Pose;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Csv,
    JsonLines,
}

impl Format {
    pub fn of(path: &Path) -> Option<Format> {
        match path.extension()?.to_str()? {
            "csv" => Some(Format::Csv),
            "jsonl" | "ndjson" | "json" => Some(Format::JsonLines),
            _ => None,
        }
    }
}

/// The samples of a recording, in the tracking frame, times increasing.
#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    pub samples: Vec<TrackerSample>,
}

impl Recording {
    pub fn load(path: &Path) -> Result<Recording, SourceError> {
        let origin = path.display().to_string();
        let format = Format::of(path).ok_or_else(|| {
            SourceError::new(
                &origin,
                None,
                "unknown recording format: name it .csv or .jsonl",
            )
        })?;
        let text = std::fs::read_to_string(path)
            .map_err(|e| SourceError::new(&origin, None, format!("cannot read file: {e}")))?;
        Self::parse(&text, format, &origin)
    }

    pub fn parse(text: &str, format: Format, origin: &str) -> Result<Recording, SourceError> {
        let mut samples: Vec<TrackerSample> = Vec::new();
        let mut header_seen = false;
        for (i, line) in text.lines().enumerate() {
            let n = i + 1;
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let sample = match format {
                Format::Csv if !header_seen => {
                    header_seen = true;
                    let header: String = line.chars().filter(|c| !c.is_whitespace()).collect();
                    if header != wire::CSV_HEADER {
                        return Err(SourceError::new(
                            origin,
                            Some(n),
                            format!("the header must be `{}`", wire::CSV_HEADER),
                        ));
                    }
                    continue;
                }
                Format::Csv => wire::parse_csv_row(line),
                Format::JsonLines => wire::parse_json_line(line),
            }
            .map_err(|e| SourceError::new(origin, Some(n), e))?;
            // A recording is data we keep: a NaN in it is a broken file, not a dropout.
            if sample.pose == Err(Unknown::NonFinite) {
                return Err(SourceError::new(
                    origin,
                    Some(n),
                    "the pose is not finite (NaN)",
                ));
            }
            if let Err(Unknown::Malformed(why)) = &sample.pose {
                return Err(SourceError::new(origin, Some(n), why.clone()));
            }
            if let Some(last) = samples.last()
                && sample.t <= last.t
            {
                return Err(SourceError::new(
                    origin,
                    Some(n),
                    format!("time {} does not come after {}", sample.t, last.t),
                ));
            }
            samples.push(sample);
        }
        if samples.is_empty() {
            return Err(SourceError::new(origin, None, "the recording has no poses"));
        }
        Ok(Recording { samples })
    }

    /// The recording as CSV, header first.
    pub fn to_csv(&self) -> String {
        let mut out = format!("{}\n", wire::CSV_HEADER);
        for s in &self.samples {
            if let Ok(p) = &s.pose {
                out.push_str(&wire::csv_row(s.t, p));
                out.push('\n');
            }
        }
        out
    }

    pub fn duration(&self) -> f64 {
        match (self.samples.first(), self.samples.last()) {
            (Some(a), Some(b)) => b.t - a.t,
            _ => 0.0,
        }
    }
}

/// Replays a recording: poses interpolated (linear in position, slerp in rotation), mapped
/// into the table frame, and judged like live ones.
#[derive(Clone)]
pub struct RecordedSource {
    recording: Recording,
    config: TrackingConfig,
    /// Index of the segment last used; `sample` is called with increasing times.
    cursor: usize,
}

impl RecordedSource {
    pub fn new(recording: Recording, config: TrackingConfig) -> Self {
        RecordedSource {
            recording,
            config,
            cursor: 0,
        }
    }

    pub fn load(path: &Path, config: TrackingConfig) -> Result<Self, SourceError> {
        Ok(Self::new(Recording::load(path)?, config))
    }
}

impl HandSource for RecordedSource {
    fn sample(&mut self, t: f64) -> HandState {
        let samples = &self.recording.samples;
        let limits = &self.config.guard;
        let Some(first) = samples.first() else {
            return HandState::Unknown(Unknown::NoData);
        };
        let r = first.t + t;
        if r < first.t {
            return HandState::Unknown(Unknown::NoData);
        }
        // Invariant: samples is not empty, so there is a last sample.
        let last = samples.last().expect("not empty");
        let judged = |pose: &Pose| {
            let palm = self.config.calibration.palm(pose);
            match limits.check_position(&palm) {
                Ok(()) => HandState::Known(palm),
                Err(why) => HandState::Unknown(why),
            }
        };
        if r >= last.t {
            let age = r - last.t;
            return match &last.pose {
                // The recording is over: the worker it recorded has left the cell.
                _ if age > limits.max_age_s => HandState::Gone,
                Ok(p) => judged(p),
                Err(why) => HandState::Unknown(why.clone()),
            };
        }
        if self.cursor >= samples.len() - 1 || samples[self.cursor].t > r {
            self.cursor = 0;
        }
        while samples[self.cursor + 1].t <= r {
            self.cursor += 1;
        }
        let (a, b) = (&samples[self.cursor], &samples[self.cursor + 1]);
        let gap = b.t - a.t;
        if gap > limits.max_age_s && r - a.t > limits.max_age_s {
            return HandState::Unknown(Unknown::Stale { age_s: r - a.t });
        }
        let (pa, pb) = match (&a.pose, &b.pose) {
            (Ok(pa), Ok(pb)) => (pa, pb),
            (Err(why), _) | (_, Err(why)) => return HandState::Unknown(why.clone()),
        };
        let (ca, cb) = (
            self.config.calibration.palm(pa),
            self.config.calibration.palm(pb),
        );
        if let Err(why) = limits.check_speed(&ca, &cb, gap) {
            return HandState::Unknown(why);
        }
        let s = (r - a.t) / gap;
        let position = ca.translation.vector.lerp(&cb.translation.vector, s);
        let rotation = ca.rotation.slerp(&cb.rotation, s);
        let palm = Pose::from_parts(na::Translation3::from(position), rotation);
        match limits.check_position(&palm) {
            Ok(()) => HandState::Known(palm),
            Err(why) => HandState::Unknown(why),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CSV: &str = "# a hand moving along x\nt,x,y,z,qx,qy,qz,qw\n100.0,0.5,0,0.3,0,0,0,1\n100.1,0.6,0,0.3,0,0,0,1\n100.2,0.7,0,0.3,0,0,0.7071067811865476,0.7071067811865476\n";

    #[test]
    fn poses_are_interpolated_from_the_first_sample_on() {
        let rec = Recording::parse(CSV, Format::Csv, "hand.csv").expect("parses");
        assert!((rec.duration() - 0.2).abs() < 1e-12);
        let mut src = RecordedSource::new(rec, TrackingConfig::default());
        let x = |s: HandState| s.pose().map(|p| p.translation.x);
        assert_eq!(x(src.sample(0.0)), Some(0.5));
        assert!((x(src.sample(0.05)).expect("known") - 0.55).abs() < 1e-12);
        let mid = src.sample(0.15);
        let angle = mid.pose().expect("known").rotation.angle();
        assert!(
            (angle - std::f64::consts::FRAC_PI_4).abs() < 1e-9,
            "{angle}"
        );
        assert!(
            src.sample(0.25).is_known(),
            "the last pose holds for 100 ms"
        );
        // Past the last pose's allowed age the recording is over: the worker has left.
        assert_eq!(src.sample(0.31), HandState::Gone);
    }

    #[test]
    fn gaps_and_glitches_make_the_hand_unknown() {
        let csv = "t,x,y,z,qx,qy,qz,qw\n0,0.5,0,0.3,0,0,0,1\n0.5,0.5,0,0.3,0,0,0,1\n0.51,1.5,0,0.3,0,0,0,1\n";
        let rec = Recording::parse(csv, Format::Csv, "gap.csv").expect("parses");
        let mut src = RecordedSource::new(rec, TrackingConfig::default());
        assert!(src.sample(0.05).is_known());
        assert!(matches!(
            src.sample(0.2),
            HandState::Unknown(Unknown::Stale { .. })
        ));
        assert!(matches!(
            src.sample(0.505),
            HandState::Unknown(Unknown::Jump { .. })
        ));
    }

    #[test]
    fn broken_files_name_the_line() {
        let err = |text: &str, f: Format| Recording::parse(text, f, "r").unwrap_err().to_string();
        assert!(err("t,x\n", Format::Csv).starts_with("r:1: the header"));
        assert!(
            err(
                "t,x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,0,1\n\n0,0,0,0,0,0,0,1\n",
                Format::Csv
            )
            .starts_with("r:4: time 0 does not come after 0")
        );
        assert!(
            err("t,x,y,z,qx,qy,qz,qw\n0,NaN,0,0,0,0,0,1\n", Format::Csv)
                .starts_with("r:2: the pose is not finite")
        );
        assert!(err("{\"t\":0,\"position\":[0,0,0]}\n", Format::JsonLines).starts_with("r:1:"));
        assert!(err("", Format::JsonLines).contains("no poses"));
    }

    #[test]
    fn csv_written_reads_back() {
        let rec = Recording::parse(CSV, Format::Csv, "hand.csv").expect("parses");
        let again = Recording::parse(&rec.to_csv(), Format::Csv, "again.csv").expect("parses");
        assert_eq!(rec, again);
    }
}
