//! The devices `tandem run` names: the worker's hand (`--human`) and an arm outside the twin
//! (`--arm`).

use std::path::Path;

use crate::human::live::LiveSource;
use crate::human::recorded::RecordedSource;
use crate::human::{HandSource, TrackingConfig};
use crate::twin::TwinConfig;

use crate::cli::CliError;

/// The hand source a `--human` argument names.
pub(super) fn hand_source(
    spec: &str,
    cell: &Path,
) -> Result<(Box<dyn HandSource>, bool), CliError> {
    let config = TrackingConfig::load(cell).map_err(|e| CliError::bad_input(e.to_string()))?;
    let source_error = |e: crate::human::SourceError| CliError::bad_input(e.to_string());
    if let Some(path) = spec.strip_prefix("recorded:") {
        let source = RecordedSource::load(Path::new(path), config).map_err(source_error)?;
        return Ok((Box::new(source), false));
    }
    if spec == "live" || spec.starts_with("live:") {
        let address = spec
            .strip_prefix("live:")
            .filter(|a| !a.is_empty())
            .map_or_else(|| config.live_address.clone(), str::to_string);
        let source = LiveSource::bind(&address, config).map_err(source_error)?;
        return Ok((Box::new(source), true));
    }
    Err(CliError::bad_input(format!(
        "--human `{spec}`: expected recorded:PATH, live or live:ADDR"
    )))
}

/// An arm outside the twin, and whether it moves in real time.
pub(super) type External = (Box<dyn crate::robot::driver::ExternalArm>, bool);

/// The arm an `--arm` argument names, if it is not the simulated one.
pub(super) fn external_arm(spec: &str, config: &TwinConfig) -> Result<Option<External>, CliError> {
    use crate::robot::driver::Fault;
    use crate::robot::ideal_arm::IdealArm;
    if spec == "sim" {
        return Ok(None);
    }
    if spec == "ideal" || spec.starts_with("ideal:") {
        let mut arm = IdealArm::new(config.skills.home);
        if let Some(option) = spec.strip_prefix("ideal:") {
            let at = option
                .strip_prefix("fail-at=")
                .and_then(|t| t.parse::<f64>().ok())
                .filter(|t| t.is_finite() && *t >= 0.0)
                .ok_or_else(|| {
                    CliError::bad_input(format!(
                        "--arm {spec}: expected ideal or ideal:fail-at=SECONDS"
                    ))
                })?;
            arm = arm.fail_at(
                at,
                Fault::CommunicationLost(format!("the stand-in arm's link was cut at {at} s")),
            );
        }
        return Ok(Some((Box::new(arm), false)));
    }
    if let Some(address) = spec.strip_prefix("franka:") {
        return franka_arm(address).map(|a| Some((a, true)));
    }
    Err(CliError::bad_input(format!(
        "--arm `{spec}`: expected sim, franka:IP or ideal[:fail-at=SECONDS]"
    )))
}

/// The Franka arm at `address`: a Panda or an FR3, as the robot's FCI version says. The model
/// is printed, so that a run's log says which arm it drove. `TANDEM_FRANKA_REALTIME=ignore`
/// runs the 1 kHz loop without a realtime kernel (a simulator, or trying things out); a real
/// arm needs one.
#[cfg(feature = "franka")]
fn franka_arm(address: &str) -> Result<Box<dyn crate::robot::driver::ExternalArm>, CliError> {
    use crate::robot::franka::{FrankaArm, FrankaOptions};
    if address.is_empty() {
        return Err(CliError::bad_input(
            "--arm franka:IP needs the robot's address",
        ));
    }
    let realtime = std::env::var("TANDEM_FRANKA_REALTIME").ok();
    let require_realtime = match realtime.as_deref() {
        None | Some("" | "require") => true,
        Some("ignore") => false,
        Some(other) => {
            return Err(CliError::bad_input(format!(
                "TANDEM_FRANKA_REALTIME={other}: expected require (the default) or ignore"
            )));
        }
    };
    let options = FrankaOptions {
        require_realtime,
        ..FrankaOptions::default()
    };
    let arm = FrankaArm::connect_with(address, options).map_err(|e| CliError {
        code: 1,
        message: format!("--arm franka:{address}: {e}"),
    })?;
    eprintln!(
        "arm: a Franka {} (FCI version {}) at {address}; the twin mirrors it with our Panda's \
         geometry",
        arm.model(),
        arm.model().fci_version()
    );
    if let Some(why) = arm.hand_error() {
        eprintln!("arm: no hand: {why}");
    }
    Ok(Box::new(arm))
}

#[cfg(not(feature = "franka"))]
fn franka_arm(address: &str) -> Result<Box<dyn crate::robot::driver::ExternalArm>, CliError> {
    Err(CliError::bad_input(format!(
        "--arm franka:{address}: this tandem was built without the real arm's driver; build \
         it with `cargo run --release --features franka -- run --arm franka:{address}`"
    )))
}
