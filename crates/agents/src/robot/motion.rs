//! Motion generation for the Panda: point-to-point joint moves ([`joint_motion`]) and straight
//! TCP lines ([`cartesian_line`]), both sampled into the [`JointTrajectory`] that an arm
//! follows at 1 kHz, and [`limit_use`], which measures how much of each joint limit a sampled
//! trajectory uses.
//!
//! Both motions follow the quintic minimum-jerk profile
//! `σ(τ) = 10τ³ − 15τ⁴ + 6τ⁵` on `τ = t/T ∈ [0, 1]`: it starts and ends at rest with zero
//! acceleration, and its peaks are known exactly (`max σ' = 1.875`, `max |σ''| = 10/√3`,
//! `max |σ'''| = 60`, the last at both ends). A joint moving `D` over `T` therefore peaks at
//! `1.875 D/T` rad/s, `10/√3 D/T²` rad/s² and `60 D/T³` rad/s³, which gives the shortest `T`
//! for every limit in closed form.
//!
//! Finite differences of a sampled motion never exceed its analytic peaks: the k-th difference
//! divided by `dtᵏ` is an average of the k-th derivative (with a B-spline weight, by Peano's
//! kernel theorem), and that holds across the first and last samples too, where the arm is at
//! rest. So a trajectory whose analytic derivatives stay within the limits also passes
//! [`limit_use`], up to floating-point round-off.

use k::nalgebra as na;
use thiserror::Error;

use super::driver::JointTrajectory;
use super::kinematics::{Arm, IkOptions, KinematicsError, Pose};
use super::limits::{LimitUse, nan_max};
use super::panda::{self, DOF};

/// The fraction of Franka's velocity, acceleration and jerk limits that the robot plans with
/// by default ([`MotionLimits::default`]). Half leaves room for tracking error and for the
/// controller's own corrections, and keeps a collaborative cell's arm at a speed people
/// expect; the position limits are never scaled.
pub const DEFAULT_SCALE: f64 = 0.5;

/// No motion is sampled into more than this many samples (1 000 s at 1 kHz): a longer one
/// means a bad period or a path the arm cannot follow at a useful speed.
pub const MAX_SAMPLES: usize = 1_000_000;

/// `max σ'` of the minimum-jerk profile, at τ = 1/2.
pub const MIN_JERK_PEAK_VELOCITY: f64 = 1.875;
/// `max |σ''|` of the minimum-jerk profile, `10/√3`, at τ = (1 ∓ 1/√3)/2.
pub const MIN_JERK_PEAK_ACCELERATION: f64 = 5.773_502_691_896_258;
/// `max |σ'''|` of the minimum-jerk profile, at τ = 0 and τ = 1.
pub const MIN_JERK_PEAK_JERK: f64 = 60.0;

/// TCP spacing of the IK points along a [`cartesian_line`] (m)...
pub const LINE_STEP: f64 = 0.002;
/// ... and their angular spacing (1°, in rad); the finer of the two decides.
pub const LINE_ANGLE_STEP: f64 = std::f64::consts::PI / 180.0;
/// The largest change of any joint between neighbouring IK points of a line (rad). A
/// 2 mm / 1° step moves a Panda joint by a few milliradians away from singularities; a step
/// this large means the solver jumped to another branch of the arm's redundancy (or the line
/// runs so close to a singularity that no useful speed is possible), so the line is refused.
pub const MAX_JOINT_STEP: f64 = 0.1;
/// How far the TCP of a [`cartesian_line`] may leave its nominal point on the line at any
/// sample (m) ...
pub const MAX_LINE_DEVIATION: f64 = 1e-3;
/// ... and how far its orientation may leave the slerp (rad).
pub const MAX_LINE_ANGLE_DEVIATION: f64 = 1e-2;

/// A line shorter than this (m) and turning less than this (rad) is a one-sample hold.
pub const ZERO_LINE: f64 = 1e-9;

/// The IK settings along a line: each point starts from the previous solution, which is a
/// few millimetres away, so Newton steps converge in a handful of iterations. The tolerances
/// are tight because the joint path is differentiated (solver noise `ε` becomes jerk of order
/// `ε / h³`). Random restarts (attempts 2 and 3) only matter if the seeded start fails, and
/// then almost surely land on another branch, which [`MAX_JOINT_STEP`] rejects.
fn line_ik_options() -> IkOptions {
    IkOptions {
        attempts: 3,
        iterations: 100,
        gain: 1.0,
        position_tolerance: 1e-6,
        rotation_tolerance: 1e-5,
    }
}

/// Why a motion could not be planned. Joints are numbered from 1 in messages (panda_joint1 to
/// panda_joint7) and from 0 in the `joint` fields.
#[derive(Debug, Error)]
pub enum MotionError {
    #[error("limit scale {0} is not in (0, 1]")]
    BadScale(f64),
    #[error("joint {} {what} limit {value} is not a positive finite number", .joint + 1)]
    BadLimit {
        joint: usize,
        what: &'static str,
        value: f64,
    },
    #[error("joint {} position range [{min}, {max}] is empty or not finite", .joint + 1)]
    BadRange { joint: usize, min: f64, max: f64 },
    #[error("sample period {0} s is not a positive finite number")]
    BadPeriod(f64),
    #[error("{what}: joint {} is {value}, not a finite number", .joint + 1)]
    NonFinite {
        what: String,
        joint: usize,
        value: f64,
    },
    #[error("{what}: joint {} at {value} rad is outside its limits [{min}, {max}]", .joint + 1)]
    OutOfLimits {
        what: String,
        joint: usize,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error("the target pose is not finite")]
    NonFiniteTarget,
    #[error("the arm has {0} joints, motions are planned for the {DOF}-joint Panda")]
    DofMismatch(usize),
    #[error("forward kinematics failed: {0}")]
    Kinematics(#[source] KinematicsError),
    #[error(
        "no IK solution at s = {s:.4} along the line ({distance:.4} m, {angle:.4} rad from \
         the start): {source}"
    )]
    Ik {
        s: f64,
        distance: f64,
        angle: f64,
        #[source]
        source: KinematicsError,
    },
    #[error(
        "branch flip at s = {s:.4} along the line: joint {} would step {step:.4} rad between \
         neighbouring points (at most {MAX_JOINT_STEP} rad)",
        .joint + 1
    )]
    BranchFlip { s: f64, joint: usize, step: f64 },
    #[error(
        "the TCP leaves the line at t = {t:.4} s: {position_error:.3e} m from its nominal \
         point (at most {MAX_LINE_DEVIATION:e}), {angle_error:.3e} rad from its nominal \
         orientation (at most {MAX_LINE_ANGLE_DEVIATION:e})"
    )]
    Deviation {
        t: f64,
        position_error: f64,
        angle_error: f64,
    },
    #[error("a {duration:.3} s motion at dt = {dt} s needs more than {MAX_SAMPLES} samples")]
    TooLong { duration: f64, dt: f64 },
    #[error(
        "time scaling did not bring joint {} within its {what} limit (use {use_:.4})",
        .joint + 1
    )]
    LimitsNotMet {
        joint: usize,
        what: &'static str,
        use_: f64,
    },
}

type Result<T, E = MotionError> = std::result::Result<T, E>;

/// Per-joint limits that motions are planned within: positions (rad) and the maxima of
/// |velocity| (rad/s), |acceleration| (rad/s²) and |jerk| (rad/s³).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionLimits {
    pub q_min: [f64; DOF],
    pub q_max: [f64; DOF],
    pub velocity: [f64; DOF],
    pub acceleration: [f64; DOF],
    pub jerk: [f64; DOF],
}

impl MotionLimits {
    /// Franka's Panda limits ([`panda::LIMITS`]) with velocity, acceleration and jerk
    /// multiplied by `scale` ∈ (0, 1]; positions unscaled. `panda(1.0)` is the hardware.
    ///
    /// With the minimum-jerk profile the jerk limit only decides moves shorter than about a
    /// milliradian, so one factor for all three is enough.
    pub fn panda(scale: f64) -> Result<Self> {
        if !(scale > 0.0 && scale <= 1.0) {
            return Err(MotionError::BadScale(scale));
        }
        Ok(Self::panda_scaled(scale))
    }

    fn panda_scaled(scale: f64) -> Self {
        let l = panda::LIMITS;
        Self {
            q_min: l.map(|j| j.q_min),
            q_max: l.map(|j| j.q_max),
            velocity: l.map(|j| j.qd * scale),
            acceleration: l.map(|j| j.qdd * scale),
            jerk: l.map(|j| j.qddd * scale),
        }
    }

    /// The same limits for a motion played `factor` (≥ 1) times slower: velocity over
    /// `factor`, acceleration over its square, jerk over its cube.
    pub fn slowed(&self, factor: f64) -> Self {
        let k = factor.max(1.0);
        Self {
            velocity: self.velocity.map(|v| v / k),
            acceleration: self.acceleration.map(|a| a / (k * k)),
            jerk: self.jerk.map(|j| j / (k * k * k)),
            ..*self
        }
    }

    /// Rejects non-finite or non-positive maxima and empty position ranges (the fields are
    /// public, so every planner checks them).
    pub fn check(&self) -> Result<()> {
        for joint in 0..DOF {
            let (min, max) = (self.q_min[joint], self.q_max[joint]);
            if !(min.is_finite() && max.is_finite() && min < max) {
                return Err(MotionError::BadRange { joint, min, max });
            }
            for (what, value) in [
                ("velocity", self.velocity[joint]),
                ("acceleration", self.acceleration[joint]),
                ("jerk", self.jerk[joint]),
            ] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(MotionError::BadLimit { joint, what, value });
                }
            }
        }
        Ok(())
    }

    /// Checks that `q` is finite and within the position limits; `what` names it in errors.
    pub fn check_position(&self, what: &str, q: &[f64; DOF]) -> Result<()> {
        for (joint, &value) in q.iter().enumerate() {
            if !value.is_finite() {
                return Err(MotionError::NonFinite {
                    what: what.to_string(),
                    joint,
                    value,
                });
            }
            let (min, max) = (self.q_min[joint], self.q_max[joint]);
            if !(min..=max).contains(&value) {
                return Err(MotionError::OutOfLimits {
                    what: what.to_string(),
                    joint,
                    value,
                    min,
                    max,
                });
            }
        }
        Ok(())
    }
}

impl Default for MotionLimits {
    /// [`MotionLimits::panda`] at [`DEFAULT_SCALE`] (half of Franka's velocity, acceleration
    /// and jerk limits).
    fn default() -> Self {
        Self::panda_scaled(DEFAULT_SCALE)
    }
}

/// `[σ, σ', σ'', σ''']` of the minimum-jerk profile at `tau` ∈ [0, 1].
pub fn min_jerk(tau: f64) -> [f64; 4] {
    let t = tau;
    let t2 = t * t;
    let t3 = t2 * t;
    [
        t3 * (10.0 - 15.0 * t + 6.0 * t2),
        30.0 * t2 * (1.0 - 2.0 * t + t2),
        60.0 * t * (1.0 - 3.0 * t + 2.0 * t2),
        60.0 - 360.0 * t + 360.0 * t2,
    ]
}

/// The shortest duration of a minimum-jerk move of `distance` (≥ 0) that stays within the
/// given velocity, acceleration and jerk maxima.
pub fn min_jerk_duration(distance: f64, velocity: f64, acceleration: f64, jerk: f64) -> f64 {
    let d = distance.abs();
    (MIN_JERK_PEAK_VELOCITY * d / velocity)
        .max((MIN_JERK_PEAK_ACCELERATION * d / acceleration).sqrt())
        .max((MIN_JERK_PEAK_JERK * d / jerk).cbrt())
}

fn check_period(dt: f64) -> Result<()> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(MotionError::BadPeriod(dt))
    }
}

/// Sample intervals for a motion of at least `duration` seconds: rounded up to whole periods.
fn intervals(duration: f64, dt: f64) -> Result<usize> {
    let n = (duration / dt).ceil().max(1.0);
    if n.is_finite() && n < MAX_SAMPLES as f64 {
        Ok(n as usize)
    } else {
        Err(MotionError::TooLong { duration, dt })
    }
}

/// A point-to-point joint move from `from` to `to`, at rest with zero acceleration at both
/// ends: every joint follows the same minimum-jerk profile (so all arrive together and the
/// path is a straight line in joint space), over the shortest duration that keeps every
/// joint within its velocity, acceleration and jerk limits, rounded up to whole periods `dt`.
///
/// Samples `k = 0..=N` are at `k dt`; the first is exactly `from`, the last exactly `to`, and
/// `dq` is the analytic velocity. A move of zero length is a one-sample hold.
pub fn joint_motion(
    from: [f64; DOF],
    to: [f64; DOF],
    limits: &MotionLimits,
    dt: f64,
) -> Result<JointTrajectory> {
    limits.check()?;
    check_period(dt)?;
    limits.check_position("start", &from)?;
    limits.check_position("goal", &to)?;
    let d: [f64; DOF] = std::array::from_fn(|j| to[j] - from[j]);
    let duration = (0..DOF)
        .map(|j| {
            min_jerk_duration(
                d[j],
                limits.velocity[j],
                limits.acceleration[j],
                limits.jerk[j],
            )
        })
        .fold(0.0, f64::max);
    if duration == 0.0 {
        return Ok(JointTrajectory::hold(to, dt));
    }
    let n = intervals(duration, dt)?;
    let total = n as f64 * dt;
    // σ ∈ [0, 1], so every sample lies between the two in-limit ends; clamping to them only
    // removes round-off.
    let lo: [f64; DOF] = std::array::from_fn(|j| from[j].min(to[j]));
    let hi: [f64; DOF] = std::array::from_fn(|j| from[j].max(to[j]));
    let mut q = Vec::with_capacity(n + 1);
    let mut dq = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let [s, ds, ..] = min_jerk(k as f64 / n as f64);
        q.push(std::array::from_fn(|j| {
            (from[j] + d[j] * s).clamp(lo[j], hi[j])
        }));
        dq.push(std::array::from_fn(|j| d[j] * ds / total));
    }
    q[0] = from;
    q[n] = to;
    dq[0] = [0.0; DOF];
    dq[n] = [0.0; DOF];
    Ok(JointTrajectory { dt, q, dq })
}

/// The straight line from one TCP pose to another: position linear, orientation along the
/// shortest rotation between them.
struct Line {
    start: Pose,
    delta: na::Vector3<f64>,
    /// The rotation from start to target, as a scaled axis (angle ≤ π), in the base frame.
    rotation: na::Vector3<f64>,
}

impl Line {
    fn new(start: &Pose, target: &Pose) -> Self {
        Self {
            start: *start,
            delta: target.translation.vector - start.translation.vector,
            rotation: (target.rotation * start.rotation.inverse()).scaled_axis(),
        }
    }

    fn distance(&self) -> f64 {
        self.delta.norm()
    }

    fn angle(&self) -> f64 {
        self.rotation.norm()
    }

    fn at(&self, s: f64) -> Pose {
        Pose::from_parts(
            na::Translation3::from(self.start.translation.vector + self.delta * s),
            na::UnitQuaternion::from_scaled_axis(self.rotation * s) * self.start.rotation,
        )
    }
}

/// A natural cubic spline of the joint path `q(s)` through knots at `s = i/n`.
struct PathSpline {
    h: f64,
    y: Vec<[f64; DOF]>,
    /// Second derivatives at the knots (zero at both ends).
    m: Vec<[f64; DOF]>,
}

/// `q`, `q'`, `q''` and `q'''` with respect to the path parameter.
type PathDerivatives = [[f64; DOF]; 4];

impl PathSpline {
    /// `y` has at least two knots.
    fn new(y: Vec<[f64; DOF]>) -> Self {
        let n = y.len() - 1;
        let h = 1.0 / n as f64;
        let mut m = vec![[0.0; DOF]; n + 1];
        if n >= 2 {
            // Rows i = 1..n-1 of M[i-1] + 4 M[i] + M[i+1] = 6 (y[i+1] - 2 y[i] + y[i-1]) / h²,
            // by the Thomas algorithm (diagonally dominant, so stable).
            let mut c = vec![0.0; n];
            let mut r = vec![[0.0; DOF]; n];
            for i in 1..n {
                let prev_c = if i == 1 { 0.0 } else { c[i - 1] };
                let denom = 4.0 - prev_c;
                c[i] = 1.0 / denom;
                for j in 0..DOF {
                    let rhs = 6.0 * (y[i + 1][j] - 2.0 * y[i][j] + y[i - 1][j]) / (h * h);
                    let prev_r = if i == 1 { 0.0 } else { r[i - 1][j] };
                    r[i][j] = (rhs - prev_r) / denom;
                }
            }
            for i in (1..n).rev() {
                for j in 0..DOF {
                    m[i][j] = r[i][j] - c[i] * m[i + 1][j];
                }
            }
        }
        Self { h, y, m }
    }

    fn eval(&self, s: f64) -> PathDerivatives {
        let n = self.y.len() - 1;
        let i = ((s / self.h).floor().max(0.0) as usize).min(n - 1);
        let t = (s - i as f64 * self.h) / self.h;
        let u = 1.0 - t;
        let h = self.h;
        let (y0, y1, m0, m1) = (&self.y[i], &self.y[i + 1], &self.m[i], &self.m[i + 1]);
        let mut out = [[0.0; DOF]; 4];
        for j in 0..DOF {
            out[0][j] = u * y0[j]
                + t * y1[j]
                + h * h / 6.0 * ((u * u * u - u) * m0[j] + (t * t * t - t) * m1[j]);
            out[1][j] = (y1[j] - y0[j]) / h
                + h / 6.0 * (-(3.0 * u * u - 1.0) * m0[j] + (3.0 * t * t - 1.0) * m1[j]);
            out[2][j] = u * m0[j] + t * m1[j];
            out[3][j] = (m1[j] - m0[j]) / h;
        }
        out
    }
}

/// Joint velocity, acceleration and jerk of the path timed by `s = σ(τ)` over a unit
/// duration; over `T` they scale by `1/T`, `1/T²` and `1/T³`.
fn unit_time_derivatives(path: &PathDerivatives, sigma: &[f64; 4], j: usize) -> [f64; 3] {
    let [_, d1, d2, d3] = path;
    let [_, s1, s2, s3] = *sigma;
    [
        d1[j] * s1,
        d2[j] * s1 * s1 + d1[j] * s2,
        d3[j] * s1 * s1 * s1 + 3.0 * d2[j] * s1 * s2 + d1[j] * s3,
    ]
}

/// The shortest duration for which the timed path keeps within the limits on a dense grid of
/// τ (the sampled trajectory is checked afterwards).
fn path_duration(spline: &PathSpline, limits: &MotionLimits) -> f64 {
    let grid = (40 * (spline.y.len() - 1)).max(4000);
    let mut t: f64 = 0.0;
    for g in 0..=grid {
        let sigma = min_jerk(g as f64 / grid as f64);
        let path = spline.eval(sigma[0]);
        for j in 0..DOF {
            let [v, a, k] = unit_time_derivatives(&path, &sigma, j);
            t = t
                .max(v.abs() / limits.velocity[j])
                .max((a.abs() / limits.acceleration[j]).sqrt())
                .max((k.abs() / limits.jerk[j]).cbrt());
        }
    }
    t
}

fn sample_path(spline: &PathSpline, duration: f64, dt: f64) -> Result<JointTrajectory> {
    let n = intervals(duration, dt)?;
    let total = n as f64 * dt;
    let mut q = Vec::with_capacity(n + 1);
    let mut dq = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let sigma = min_jerk(k as f64 / n as f64);
        let [p, d1, ..] = spline.eval(sigma[0]);
        q.push(p);
        dq.push(std::array::from_fn(|j| d1[j] * sigma[1] / total));
    }
    // The spline passes through its knots, so these only remove round-off.
    q[0] = spline.y[0];
    q[n] = spline.y[spline.y.len() - 1];
    dq[0] = [0.0; DOF];
    dq[n] = [0.0; DOF];
    Ok(JointTrajectory { dt, q, dq })
}

/// A straight TCP line from the pose at `q_start` to `target` (TCP in the base frame):
/// position linear, orientation along the shortest rotation (slerp), for grasp approach and
/// retreat.
///
/// IK is solved every [`LINE_STEP`] / [`LINE_ANGLE_STEP`] along the line, each point seeded
/// from the previous solution; a joint step over [`MAX_JOINT_STEP`] is a branch flip and an
/// error. The joint path through those points (a natural cubic spline in the line parameter
/// `s`) is timed by a minimum-jerk `s(t)` over the shortest whole number of periods for which
/// every joint's velocity, acceleration and jerk (analytic, then checked on the samples with
/// [`limit_use`]) stay within `limits`. Every sample is checked within the position limits
/// and, by forward kinematics, within [`MAX_LINE_DEVIATION`] of its nominal point on the line
/// (and [`MAX_LINE_ANGLE_DEVIATION`] of its orientation).
///
/// The first sample is exactly `q_start`; the last is the IK solution at the target.
pub fn cartesian_line<R: rand::Rng + ?Sized>(
    arm: &mut Arm,
    q_start: [f64; DOF],
    target: &Pose,
    limits: &MotionLimits,
    dt: f64,
    rng: &mut R,
) -> Result<JointTrajectory> {
    limits.check()?;
    check_period(dt)?;
    limits.check_position("start", &q_start)?;
    if arm.dof() != DOF {
        return Err(MotionError::DofMismatch(arm.dof()));
    }
    let finite = target
        .translation
        .vector
        .iter()
        .chain(target.rotation.coords.iter())
        .all(|x| x.is_finite());
    if !finite {
        return Err(MotionError::NonFiniteTarget);
    }
    let start = arm.fk(&q_start).map_err(MotionError::Kinematics)?.tcp;
    let line = Line::new(&start, target);
    let (distance, angle) = (line.distance(), line.angle());
    // The round trip through FK and quaternions leaves ~1e-16 of either behind when the
    // target is the start pose itself.
    if distance <= ZERO_LINE && angle <= ZERO_LINE {
        return Ok(JointTrajectory::hold(q_start, dt));
    }
    let steps = (distance / LINE_STEP).max(angle / LINE_ANGLE_STEP).ceil();
    if !steps.is_finite() || steps >= MAX_SAMPLES as f64 {
        return Err(MotionError::TooLong {
            duration: f64::INFINITY,
            dt,
        });
    }
    let n = steps as usize;
    let options = line_ik_options();
    let mut knots = Vec::with_capacity(n + 1);
    knots.push(q_start);
    let mut prev = q_start;
    for i in 1..=n {
        let s = i as f64 / n as f64;
        let sol = arm
            .ik(&line.at(s), Some(&prev), rng, &options)
            .map_err(|source| MotionError::Ik {
                s,
                distance: distance * s,
                angle: angle * s,
                source,
            })?;
        let mut q = [0.0; DOF];
        // Invariant: IK returns one position per joint, and the arm has DOF (checked above).
        q.copy_from_slice(&sol.q);
        let (joint, step) = (0..DOF)
            .map(|j| (j, (q[j] - prev[j]).abs()))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        if step > MAX_JOINT_STEP {
            return Err(MotionError::BranchFlip { s, joint, step });
        }
        knots.push(q);
        prev = q;
    }
    let spline = PathSpline::new(knots);
    let mut duration = path_duration(&spline, limits);
    // The grid may miss a peak between its points (or the jerk's jump at a knot) by a little:
    // check the samples and stretch until they pass.
    for _ in 0..8 {
        let traj = sample_path(&spline, duration, dt)?;
        let used = limit_use(&traj, limits);
        let stretch = used
            .max_velocity()
            .max(used.max_acceleration().sqrt())
            .max(used.max_jerk().cbrt());
        if stretch <= 1.0 {
            check_line(arm, &traj, &line, limits)?;
            return Ok(traj);
        }
        duration = traj.duration() * stretch * (1.0 + 1e-3);
    }
    let used = limit_use(&sample_path(&spline, duration, dt)?, limits);
    let (what, joint, use_) = used.worst();
    Err(MotionError::LimitsNotMet { joint, what, use_ })
}

/// Every sample of `traj` within the position limits and on the line.
fn check_line(
    arm: &mut Arm,
    traj: &JointTrajectory,
    line: &Line,
    limits: &MotionLimits,
) -> Result<()> {
    // sample_path gives at least two samples.
    let n = traj.q.len().saturating_sub(1).max(1);
    for (k, q) in traj.q.iter().enumerate() {
        limits.check_position(&format!("cartesian line sample {k}"), q)?;
        let tcp = arm.fk(q).map_err(MotionError::Kinematics)?.tcp;
        let nominal = line.at(min_jerk(k as f64 / n as f64)[0]);
        let position_error = (tcp.translation.vector - nominal.translation.vector).norm();
        let angle_error = tcp.rotation.angle_to(&nominal.rotation);
        if !(position_error < MAX_LINE_DEVIATION && angle_error < MAX_LINE_ANGLE_DEVIATION) {
            return Err(MotionError::Deviation {
                t: k as f64 * traj.dt,
                position_error,
                angle_error,
            });
        }
    }
    Ok(())
}

/// How much of `limits` the trajectory uses (see [`LimitUse`]; a trajectory has no torque, so
/// its torque use is 0). Differences are taken as the
/// arm sees the samples: at rest on the first before it starts and holding the last after it
/// ends ([`JointTrajectory::sample`]), so a trajectory that starts or stops moving shows the
/// jump. Velocity is the first difference of the positions, not the `dq` column.
pub fn limit_use(traj: &JointTrajectory, limits: &MotionLimits) -> LimitUse {
    let mut out = LimitUse::default();
    let Some(last) = traj.q.len().checked_sub(1) else {
        return out;
    };
    let dt = traj.dt;
    // Index -3..=last+3, clamped: the held samples before and after.
    let at = |k: isize, j: usize| traj.q[k.clamp(0, last as isize) as usize][j];
    for j in 0..DOF {
        let centre = 0.5 * (limits.q_min[j] + limits.q_max[j]);
        let half = 0.5 * (limits.q_max[j] - limits.q_min[j]);
        let (mut p, mut v, mut a, mut k) = (0.0, 0.0, 0.0, 0.0);
        for q in &traj.q {
            p = nan_max(p, (q[j] - centre).abs() / half);
        }
        for i in -3..=(last as isize + 2) {
            let (q0, q1, q2, q3) = (at(i, j), at(i + 1, j), at(i + 2, j), at(i + 3, j));
            v = nan_max(v, ((q1 - q0) / dt).abs());
            a = nan_max(a, ((q2 - 2.0 * q1 + q0) / (dt * dt)).abs());
            k = nan_max(k, ((q3 - 3.0 * q2 + 3.0 * q1 - q0) / (dt * dt * dt)).abs());
        }
        out.position[j] = p;
        out.velocity[j] = v / limits.velocity[j];
        out.acceleration[j] = a / limits.acceleration[j];
        out.jerk[j] = k / limits.jerk[j];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_jerk_peaks_are_the_stated_constants() {
        let n = 200_000;
        let mut peak = [0.0f64; 4];
        for i in 0..=n {
            let s = min_jerk(i as f64 / n as f64);
            for (p, x) in peak.iter_mut().zip(s) {
                *p = p.max(x.abs());
            }
        }
        assert_eq!(min_jerk(0.0), [0.0, 0.0, 0.0, 60.0]);
        assert_eq!(min_jerk(1.0), [1.0, 0.0, 0.0, 60.0]);
        assert!((peak[1] - MIN_JERK_PEAK_VELOCITY).abs() < 1e-9);
        assert!((peak[2] - MIN_JERK_PEAK_ACCELERATION).abs() < 1e-8);
        assert!((MIN_JERK_PEAK_ACCELERATION - 10.0 / 3f64.sqrt()).abs() < 1e-15);
        assert_eq!(peak[3], MIN_JERK_PEAK_JERK);
    }

    #[test]
    fn scale_must_lie_in_the_unit_interval() -> Result<()> {
        for bad in [0.0, -0.5, 1.5, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                MotionLimits::panda(bad),
                Err(MotionError::BadScale(_))
            ));
        }
        let half = MotionLimits::default();
        assert_eq!(half, MotionLimits::panda(DEFAULT_SCALE)?);
        assert_eq!(half.velocity[0], 0.5 * panda::LIMITS[0].qd);
        assert_eq!(half.q_max[5], panda::LIMITS[5].q_max);
        let mut broken = half;
        broken.jerk[2] = 0.0;
        let err = broken.check().expect_err("zero jerk limit").to_string();
        assert!(err.contains("joint 3 jerk"), "{err}");
        Ok(())
    }

    #[test]
    fn spline_interpolates_its_knots_and_lines_exactly() {
        let knots: Vec<[f64; DOF]> = (0..=10)
            .map(|i| std::array::from_fn(|j| (i as f64 * 0.3 + j as f64).sin()))
            .collect();
        let spline = PathSpline::new(knots.clone());
        for (i, k) in knots.iter().enumerate() {
            let q = spline.eval(i as f64 / 10.0)[0];
            for j in 0..DOF {
                assert!((q[j] - k[j]).abs() < 1e-12);
            }
        }
        // A straight joint path has no curvature: the natural spline reproduces it.
        let line: Vec<[f64; DOF]> = (0..=5).map(|i| [i as f64 * 0.2; DOF]).collect();
        let [q, d1, d2, d3] = PathSpline::new(line).eval(0.37);
        assert!((q[0] - 0.37).abs() < 1e-12 && (d1[0] - 1.0).abs() < 1e-12);
        assert!(d2[0].abs() < 1e-9 && d3[0].abs() < 1e-9);
    }

    #[test]
    fn long_moves_are_velocity_bound_short_ones_acceleration_then_jerk_bound() -> Result<()> {
        let limits = MotionLimits::default();
        let from = panda::Q_READY;
        // J1 over 2 rad: velocity decides (1.875 * 2 / 1.0875 = 3.45 s).
        let mut to = from;
        to[0] += 2.0;
        let traj = joint_motion(from, to, &limits, 1e-3)?;
        let used = limit_use(&traj, &limits);
        assert!(
            (traj.duration() - 3.449).abs() < 1e-9,
            "{}",
            traj.duration()
        );
        assert!(
            used.velocity[0] > 0.999 && used.velocity[0] <= 1.0,
            "{used}"
        );
        assert!(used.acceleration[0] < 0.7, "{used}");
        // J2 over 0.05 rad: acceleration decides (sqrt(5.7735 * 0.05 / 3.75) = 0.277 s).
        let mut to = from;
        to[1] += 0.05;
        let traj = joint_motion(from, to, &limits, 1e-3)?;
        let used = limit_use(&traj, &limits);
        assert!(
            used.acceleration[1] > 0.99 && used.acceleration[1] <= 1.0,
            "{used}"
        );
        // J2 over 0.1 mrad: jerk decides; at a fine period the differences reach the peak.
        let mut to = from;
        to[1] += 1e-4;
        let traj = joint_motion(from, to, &limits, 1e-5)?;
        let used = limit_use(&traj, &limits);
        assert!(used.jerk[1] > 0.99 && used.jerk[1] <= 1.0, "{used}");
        Ok(())
    }

    #[test]
    fn zero_moves_hold_and_errors_name_the_joint() -> Result<()> {
        let limits = MotionLimits::default();
        let q = panda::Q_READY;
        assert_eq!(
            joint_motion(q, q, &limits, 1e-3)?,
            JointTrajectory::hold(q, 1e-3)
        );
        let mut bad = q;
        bad[3] = 0.5;
        let err = joint_motion(q, bad, &limits, 1e-3)
            .expect_err("goal out of limits")
            .to_string();
        assert!(err.contains("goal: joint 4 at 0.5 rad"), "{err}");
        bad[3] = f64::NAN;
        let err = joint_motion(bad, q, &limits, 1e-3)
            .expect_err("NaN start")
            .to_string();
        assert!(err.contains("start: joint 4 is NaN"), "{err}");
        Ok(())
    }

    #[test]
    fn limit_use_sees_the_jump_into_motion_and_nan() -> Result<()> {
        let limits = MotionLimits::panda(1.0)?;
        let mut q0 = panda::Q_READY;
        let traj = JointTrajectory::hold(q0, 1e-3);
        let used = limit_use(&traj, &limits);
        assert_eq!(
            used.max_velocity() + used.max_acceleration() + used.max_jerk(),
            0.0
        );
        // J2 sits at -π/4 in [-1.7628, 1.7628].
        assert!((used.position[1] - FRAC_PI_4_OVER_J2).abs() < 1e-12);
        // A step of 1 mrad in one period: differences 1, ±1 and (1, -2, 1) mrad, so 1 rad/s,
        // 1000 rad/s² and 2e6 rad/s³.
        q0[0] += 1e-3;
        let mut step = traj.clone();
        step.q.push(q0);
        step.dq.push([0.0; DOF]);
        let used = limit_use(&step, &limits);
        assert!((used.velocity[0] - 1.0 / 2.175).abs() < 1e-9);
        assert!((used.acceleration[0] - 1e3 / 15.0).abs() < 1e-6);
        assert!((used.jerk[0] - 2e6 / 7500.0).abs() < 1e-3);
        assert_eq!(used.worst(), ("jerk", 0, used.jerk[0]));
        step.q[1][2] = f64::NAN;
        assert!(limit_use(&step, &limits).max().is_nan());
        Ok(())
    }

    const FRAC_PI_4_OVER_J2: f64 = std::f64::consts::FRAC_PI_4 / 1.7628;
}
