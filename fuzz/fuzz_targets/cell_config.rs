//! The cell config (`assets/cell.toml`): any text gives a `TrackingConfig` or a `SourceError`,
//! and a config that loads maps poses to finite poses.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tandem_agents::human::TrackingConfig;
use tandem_agents::pose::Pose;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(config) = TrackingConfig::parse(text, "cell.toml") else {
        return;
    };
    let tracker = Pose::translation(0.1, 1.0, 0.3);
    let palm = config.calibration.palm(&tracker);
    assert!(
        palm.translation.vector.iter().all(|x| x.is_finite()),
        "{config:?}"
    );
    let _ = config.calibration.tracker(&palm);
    let _ = config.guard.check_position(&palm);
    let _ = config.guard.check_speed(&tracker, &palm, 0.01);
    let _: Result<std::net::SocketAddr, _> = config.live_address.parse();
});
