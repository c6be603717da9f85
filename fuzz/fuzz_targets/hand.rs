//! The worker's hand as it arrives: a tracker's JSON line or CSV row (UDP datagrams and
//! recordings), and a whole recording replayed as a hand source. Any text gives a sample or a
//! reason; a recording that loads can be sampled at any time, and every pose the source gives
//! is finite.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tandem_agents::human::recorded::{Format, RecordedSource, Recording};
use tandem_agents::human::{HandSource, HandState, PoseGuard, TrackingConfig, wire};

fn finite(state: &HandState) -> bool {
    match state.pose() {
        Some(p) => {
            p.translation.vector.iter().all(|x| x.is_finite())
                && p.rotation.quaternion().coords.iter().all(|x| x.is_finite())
        }
        None => true,
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let config = TrackingConfig::default();
    // Every line as a live datagram, through the guard the live source uses.
    let mut guard = PoseGuard::new(config.guard.clone());
    for (i, line) in text.lines().enumerate() {
        let received = i as f64 * 0.01;
        if let Ok(sample) = wire::parse_json_line(line) {
            let palm = sample.pose.map(|p| config.calibration.palm(&p));
            guard.offer(received, sample.t, palm);
        }
        let _ = wire::parse_csv_row(line);
        assert!(finite(&guard.state(received)));
    }
    // The whole text as a recording, in the format its first character suggests.
    let format = if text.trim_start().starts_with('{') {
        Format::JsonLines
    } else {
        Format::Csv
    };
    let Ok(recording) = Recording::parse(text, format, "fuzz") else {
        return;
    };
    let duration = recording.duration();
    assert!(duration.is_finite() && duration >= 0.0, "{duration}");
    let csv = recording.to_csv();
    let _ = Recording::parse(&csv, Format::Csv, "written.csv");
    let mut source = RecordedSource::new(recording, config);
    for k in 0..=20 {
        let t = duration * f64::from(k) / 16.0 - 0.1;
        assert!(finite(&source.sample(t)), "at {t}");
    }
    // Back in time too: a source is sampled with increasing times, but must not break.
    assert!(finite(&source.sample(0.0)));
});
