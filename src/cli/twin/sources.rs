//! The devices `tandem run` names: the worker's hand (`--human`) and an arm outside the twin
//! (`--arm`).

use std::path::Path;

use crate::human::live::LiveSource;
use crate::human::recorded::RecordedSource;
use crate::human::{HandSource, TrackingConfig};
use crate::twin::TwinConfig;

use crate::cli::CliError;

/// The cell config `--cell` names, or the built-in `assets/cell.toml`.
pub(super) fn cell_config(cell: Option<&Path>) -> Result<TrackingConfig, CliError> {
    match cell {
        Some(path) => TrackingConfig::load(path),
        None => TrackingConfig::builtin(),
    }
    .map_err(|e| CliError::bad_input(e.to_string()))
}

/// The hand source a `--human` argument names.
pub(super) fn hand_source(
    spec: &str,
    cell: Option<&Path>,
) -> Result<(Box<dyn HandSource>, bool), CliError> {
    let config = cell_config(cell)?;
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
                .ok_or_else(|| {
                    CliError::bad_input(format!(
                        "--arm {spec}: expected ideal or ideal:fail-at=SECONDS"
                    ))
                })?;
            let at =
                crate::cli::error::in_range(&crate::limits::FAIL_AT_S, "--arm ideal:fail-at", at)?;
            arm = arm.fail_at(
                at,
                Fault::CommunicationLost(format!("the stand-in arm's link was cut at {at} s")),
            );
        }
        return Ok(Some((Box::new(arm), false)));
    }
    if let Some(address) = spec.strip_prefix("franka:") {
        return franka_arm(address, config.skills.home).map(|a| Some((a, true)));
    }
    Err(CliError::bad_input(format!(
        "--arm `{spec}`: expected sim, franka:IP or ideal[:fail-at=SECONDS]"
    )))
}

/// The Franka arm at `address`: a Panda or an FR3, as the robot's FCI version says, brought to
/// the skills' start pose `home`. The model is printed, so that a run's log says which arm it
/// drove. `TANDEM_FRANKA_REALTIME=ignore` runs the 1 kHz loop without a realtime kernel (a
/// simulator, or trying things out); a real arm needs one.
#[cfg(feature = "franka")]
fn franka_arm(
    address: &str,
    home: [f64; crate::robot::panda::DOF],
) -> Result<Box<dyn crate::robot::driver::ExternalArm>, CliError> {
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
    let mut arm = FrankaArm::connect_with(address, options).map_err(|e| CliError {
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
    go_home(&mut arm, home).map_err(|message| CliError {
        code: 1,
        message: format!("--arm franka:{address}: {message}"),
    })?;
    Ok(Box::new(arm))
}

/// Moves the arm to `home` at a quarter of its planning limits, unless it is there. The skills
/// plan every motion from the measured joints, but their first moves assume the arm starts near
/// their home (as the twin's arm does); from elsewhere (a robot's own park pose, say) the first
/// line can run through a singularity and never be planned.
#[cfg(feature = "franka")]
fn go_home(
    arm: &mut crate::robot::franka::FrankaArm,
    home: [f64; crate::robot::panda::DOF],
) -> Result<(), String> {
    use crate::robot::driver::{JointStateSensor, JointTrajectoryClient, MotionStatus};
    use std::time::{Duration, Instant};
    let here = arm.joint_state().q;
    let off = here
        .iter()
        .zip(home)
        .map(|(q, h)| (q - h).abs())
        .fold(0.0, f64::max);
    if off < 1e-3 {
        return Ok(());
    }
    let limits = arm
        .model()
        .motion_limits(0.25)
        .map_err(|e| format!("homing: {e}"))?;
    let trajectory = crate::robot::motion::joint_motion(here, home, &limits, 0.001)
        .map_err(|e| format!("cannot plan the move to the start pose {home:.3?}: {e}"))?;
    let duration = trajectory.duration();
    eprintln!("arm: moving to the start pose ({duration:.1} s, up to {off:.2} rad a joint)");
    arm.follow(trajectory)
        .map_err(|e| format!("the move to the start pose was refused: {e}"))?;
    // A guard against a hang only: the robot (or a simulator slower than real time) sets the
    // pace, and its motion status says when it is done.
    let guard = Duration::from_secs_f64(4.0 * duration + 30.0);
    let started = Instant::now();
    loop {
        match arm.motion() {
            MotionStatus::Done => return Ok(()),
            MotionStatus::Moving { .. } if started.elapsed() < guard => {
                std::thread::sleep(Duration::from_millis(10));
            }
            MotionStatus::Moving { .. } => {
                return Err(format!(
                    "the move to the start pose did not end within {:.0} s",
                    guard.as_secs_f64()
                ));
            }
            MotionStatus::Failed(fault) => {
                return Err(format!("the move to the start pose failed: {fault}"));
            }
            other => return Err(format!("the move to the start pose ended as {other:?}")),
        }
    }
}

#[cfg(not(feature = "franka"))]
fn franka_arm(
    address: &str,
    _home: [f64; crate::robot::panda::DOF],
) -> Result<Box<dyn crate::robot::driver::ExternalArm>, CliError> {
    Err(CliError::bad_input(format!(
        "--arm franka:{address}: this tandem was built without the real arm's driver; build \
         it with `cargo run --release --features franka -- run --arm franka:{address}`"
    )))
}
