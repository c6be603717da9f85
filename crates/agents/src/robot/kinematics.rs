//! Loading a URDF into a `k` chain, and forward and inverse kinematics of a serial arm in it.
//!
//! `k` 0.32 works in nalgebra 0.30 (re-exported as `k::nalgebra`); poses here are its
//! `Isometry3<f64>`, expressed in the arm's base link frame.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use k::InverseKinematicsSolver as _;
use k::nalgebra as na;
use rand::RngExt as _;
use thiserror::Error;

use super::panda;

/// A rigid transform (nalgebra 0.30, as `k` uses).
pub type Pose = na::Isometry3<f64>;

#[derive(Debug, Error)]
pub enum KinematicsError {
    #[error("cannot read URDF `{path}`: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("malformed URDF: {0}")]
    Parse(String),
    #[error("URDF tree is broken: {0}")]
    Tree(String),
    #[error("URDF has no link named `{0}`")]
    MissingLink(String),
    #[error("link `{tip}` is not below link `{base}`")]
    NotBelow { base: String, tip: String },
    #[error("joint `{joint}` lies between the URDF root and the base link `{base}` and moves")]
    MovableAboveBase { joint: String, base: String },
    #[error("cannot resolve `{uri}`: {reason}")]
    Resolve { uri: String, reason: String },
    #[error("expected {expected} joint positions, got {got}")]
    DofMismatch { expected: usize, got: usize },
    #[error("{0} is not finite")]
    NonFinite(String),
    #[error("joint `{joint}` at {value} is outside its limits [{min}, {max}]")]
    OutOfLimits {
        joint: String,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error(
        "no IK solution within joint limits after {attempts} attempts \
         (best: position error {position_error:.3e} m, rotation error {rotation_error:.3e} rad)"
    )]
    NotConverged {
        attempts: usize,
        position_error: f64,
        rotation_error: f64,
    },
}

type Result<T, E = KinematicsError> = std::result::Result<T, E>;

/// Where `package://NAME/...` paths point, without asking ROS (`rospack`): explicit
/// package directories first, then `ROOT/NAME` under each search root.
#[derive(Debug, Clone, Default)]
pub struct PackageMap {
    packages: BTreeMap<String, PathBuf>,
    roots: Vec<PathBuf>,
}

impl PackageMap {
    pub fn new() -> Self {
        Self::default()
    }

    /// `package://name/x` resolves to `dir/x`.
    pub fn with_package(mut self, name: impl Into<String>, dir: impl Into<PathBuf>) -> Self {
        self.packages.insert(name.into(), dir.into());
        self
    }

    /// `package://name/x` resolves to `root/name/x` when `root/name` is a directory (a ROS
    /// `share/` folder, for example).
    pub fn with_search_root(mut self, root: impl Into<PathBuf>) -> Self {
        self.roots.push(root.into());
        self
    }

    /// The file a URDF `filename` names: `package://`, `file://`, absolute, or relative to
    /// the URDF's directory. The file must exist.
    pub fn resolve(&self, uri: &str, urdf_dir: Option<&Path>) -> Result<PathBuf> {
        let err = |reason: String| KinematicsError::Resolve {
            uri: uri.to_string(),
            reason,
        };
        let path = if let Some(rest) = uri.strip_prefix("package://") {
            let (name, rel) = rest
                .split_once('/')
                .ok_or_else(|| err("no path after the package name".into()))?;
            let dir = match self.packages.get(name) {
                Some(dir) => dir.clone(),
                None => self
                    .roots
                    .iter()
                    .map(|r| r.join(name))
                    .find(|d| d.is_dir())
                    .ok_or_else(|| {
                        err(format!(
                            "package `{name}` is neither mapped nor under a search root"
                        ))
                    })?,
            };
            dir.join(rel)
        } else if let Some(abs) = uri.strip_prefix("file://") {
            PathBuf::from(abs)
        } else {
            let p = PathBuf::from(uri);
            match urdf_dir {
                Some(dir) if p.is_relative() => dir.join(p),
                _ => p,
            }
        };
        if path.is_file() {
            Ok(path)
        } else {
            Err(err(format!("`{}` does not exist", path.display())))
        }
    }
}

/// A parsed URDF whose mesh filenames have been resolved to existing files, and whose tree
/// has been checked (so that building a `k` chain from it cannot panic or loop).
#[derive(Debug, Clone)]
pub struct RobotModel {
    pub robot: urdf_rs::Robot,
}

impl RobotModel {
    /// Parses URDF text; relative mesh paths resolve against the working directory.
    pub fn from_urdf_str(text: &str, packages: &PackageMap) -> Result<Self> {
        Self::build(text, None, packages)
    }

    pub fn from_urdf_file(path: impl AsRef<Path>, packages: &PackageMap) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| KinematicsError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::build(&text, path.parent(), packages)
    }

    /// Our Panda ([`panda::urdf`]); it has no meshes.
    pub fn panda() -> Self {
        // Invariant: our generated URDF parses and is a tree (tested in panda.rs and here).
        Self::from_urdf_str(&panda::urdf(), &PackageMap::new()).expect("our Panda URDF is valid")
    }

    fn build(text: &str, dir: Option<&Path>, packages: &PackageMap) -> Result<Self> {
        let mut robot =
            urdf_rs::read_from_string(text).map_err(|e| KinematicsError::Parse(e.to_string()))?;
        check_tree(&robot)?;
        for link in &mut robot.links {
            let geoms = link
                .visual
                .iter_mut()
                .map(|v| &mut v.geometry)
                .chain(link.collision.iter_mut().map(|c| &mut c.geometry));
            for g in geoms {
                if let urdf_rs::Geometry::Mesh { filename, .. } = g {
                    *filename = packages
                        .resolve(filename, dir)?
                        .to_string_lossy()
                        .into_owned();
                }
            }
        }
        Ok(Self { robot })
    }

    pub fn chain(&self) -> k::Chain<f64> {
        k::Chain::from(&self.robot)
    }
}

/// Rejects what would make `k::Chain::from` panic (a mimic of a missing joint) or loop (a
/// cycle), and links named twice or joints to unknown links.
fn check_tree(robot: &urdf_rs::Robot) -> Result<()> {
    let tree = |m: String| Err(KinematicsError::Tree(m));
    let mut links = HashMap::new();
    for l in &robot.links {
        if links.insert(l.name.as_str(), ()).is_some() {
            return tree(format!("link `{}` is defined twice", l.name));
        }
    }
    let mut parent_of = HashMap::new();
    for j in &robot.joints {
        for end in [&j.parent.link, &j.child.link] {
            if !links.contains_key(end.as_str()) {
                return tree(format!("joint `{}` names unknown link `{end}`", j.name));
            }
        }
        if parent_of
            .insert(j.child.link.as_str(), j.parent.link.as_str())
            .is_some()
        {
            return tree(format!(
                "link `{}` is the child of two joints",
                j.child.link
            ));
        }
        if let Some(m) = &j.mimic
            && !robot.joints.iter().any(|o| o.name == m.joint)
        {
            return tree(format!(
                "joint `{}` mimics unknown joint `{}`",
                j.name, m.joint
            ));
        }
    }
    for start in parent_of.keys() {
        let mut at = *start;
        for _ in 0..=robot.joints.len() {
            match parent_of.get(at) {
                Some(p) => at = p,
                None => break,
            }
        }
        if parent_of.contains_key(at) {
            return tree(format!("the joints form a cycle through link `{start}`"));
        }
    }
    Ok(())
}

/// Which links make the arm: poses are given in `base`; IK moves `tcp`.
#[derive(Debug, Clone)]
pub struct ArmLinks {
    pub base: String,
    pub flange: String,
    pub tcp: String,
}

impl ArmLinks {
    pub fn panda() -> Self {
        Self {
            base: panda::BASE_LINK.into(),
            flange: panda::FLANGE_LINK.into(),
            tcp: panda::TCP_LINK.into(),
        }
    }
}

/// Flange and TCP poses in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPose {
    pub flange: Pose,
    pub tcp: Pose,
}

#[derive(Debug, Clone)]
pub struct IkOptions {
    /// Starts tried: the seed (if given), then uniform random in-limit vectors.
    pub attempts: usize,
    /// Iterations of `k`'s Jacobian solver per start.
    pub iterations: usize,
    /// Step gain of the Jacobian solver.
    pub gain: f64,
    pub position_tolerance: f64,
    pub rotation_tolerance: f64,
}

impl Default for IkOptions {
    /// Chosen by a sweep over 1 000 random reachable poses (release build): 50 starts of 60
    /// full-gain iterations solved 99.9 %, against 99.3 % for 20 starts of 100 at gain 0.8;
    /// more iterations per start helped less than more starts.
    fn default() -> Self {
        Self {
            attempts: 50,
            iterations: 60,
            gain: 1.0,
            position_tolerance: 1e-5,
            rotation_tolerance: 1e-4,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    pub q: Vec<f64>,
    /// Which start succeeded, from 1.
    pub attempts: usize,
    pub position_error: f64,
    pub rotation_error: f64,
}

/// A serial arm inside a `k` chain: base → flange → TCP.
///
/// `k` keeps joint state inside the chain, so FK and IK take `&mut self`: one `Arm` per thread.
pub struct Arm {
    // The whole tree: it keeps the nodes (and the fingers' mimic links) alive with the arm,
    // and it finds the path link that carries an off-path link.
    chain: k::Chain<f64>,
    /// From the URDF root to the TCP: `k`'s Jacobian mixes world-frame joint transforms with
    /// the chain's end transform, which agree only when the serial chain starts at the root.
    serial: k::SerialChain<f64>,
    base_in_world: Pose,
    flange: k::Node<f64>,
    tcp: k::Node<f64>,
    joint_names: Vec<String>,
    limits: Vec<(f64, f64)>,
}

impl std::fmt::Debug for Arm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Arm")
            .field("joint_names", &self.joint_names)
            .field("limits", &self.limits)
            .finish_non_exhaustive()
    }
}

impl Arm {
    pub fn new(model: &RobotModel, links: &ArmLinks) -> Result<Self> {
        let chain = model.chain();
        let find = |name: &str| {
            chain
                .find_link(name)
                .cloned()
                .ok_or_else(|| KinematicsError::MissingLink(name.to_string()))
        };
        let (base, flange, tcp) = (find(&links.base)?, find(&links.flange)?, find(&links.tcp)?);
        let not_below = |tip: &str| KinematicsError::NotBelow {
            base: links.base.clone(),
            tip: tip.to_string(),
        };
        let flange_to_tcp = tcp
            .iter_ancestors()
            .position(|n| n == flange)
            .ok_or_else(|| not_below(&links.tcp))?;
        let base_to_tcp = tcp
            .iter_ancestors()
            .position(|n| n == base)
            .ok_or_else(|| not_below(&links.tcp))?;
        if base_to_tcp < flange_to_tcp {
            return Err(not_below(&links.flange));
        }
        if let Some(joint) = base.iter_ancestors().find(|n| n.joint().is_movable()) {
            return Err(KinematicsError::MovableAboveBase {
                joint: joint.joint().name.clone(),
                base: links.base.clone(),
            });
        }
        let serial = k::SerialChain::from_end(&tcp);
        serial.update_transforms();
        // Invariant: update_transforms just filled every cache on the path, base included.
        let base_in_world = base.world_transform().expect("transform cached");
        let joint_names: Vec<String> = serial.iter_joints().map(|j| j.name.clone()).collect();
        let limits = serial
            .iter_joints()
            .map(|j| {
                j.limits
                    .as_ref()
                    .map_or((-std::f64::consts::PI, std::f64::consts::PI), |r| {
                        (r.min, r.max)
                    })
            })
            .collect();
        Ok(Self {
            chain,
            serial,
            base_in_world,
            flange,
            tcp,
            joint_names,
            limits,
        })
    }

    /// Our Panda, base `panda_link0`, TCP `panda_tcp`.
    pub fn panda() -> Self {
        // Invariant: our URDF has these links in one serial path (tested).
        Self::new(&RobotModel::panda(), &ArmLinks::panda())
            .expect("our Panda has a base-to-TCP chain")
    }

    pub fn dof(&self) -> usize {
        self.joint_names.len()
    }

    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// `(min, max)` per joint; joints without limits get `[-pi, pi]` for sampling.
    pub fn limits(&self) -> &[(f64, f64)] {
        &self.limits
    }

    fn check_q(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.dof() {
            return Err(KinematicsError::DofMismatch {
                expected: self.dof(),
                got: q.len(),
            });
        }
        if let Some(i) = q.iter().position(|x| !x.is_finite()) {
            return Err(KinematicsError::NonFinite(format!(
                "joint position {} ({})",
                i, self.joint_names[i]
            )));
        }
        Ok(())
    }

    /// Forward kinematics; every joint must be within its limits.
    pub fn fk(&mut self, q: &[f64]) -> Result<ArmPose> {
        self.check_q(q)?;
        for (i, (&v, &(min, max))) in q.iter().zip(&self.limits).enumerate() {
            if !(min..=max).contains(&v) {
                return Err(KinematicsError::OutOfLimits {
                    joint: self.joint_names[i].clone(),
                    value: v,
                    min,
                    max,
                });
            }
        }
        self.fk_unchecked(q)
    }

    /// Forward kinematics without the limit check (panda.md's q = 0 check value has J4
    /// outside its range).
    pub fn fk_unchecked(&mut self, q: &[f64]) -> Result<ArmPose> {
        self.check_q(q)?;
        self.serial.set_joint_positions_unchecked(q);
        Ok(self.current_pose())
    }

    fn current_pose(&self) -> ArmPose {
        self.serial.update_transforms();
        let inv = self.base_in_world.inverse();
        // Invariant: both nodes are on the serial path whose caches were just updated.
        let world = |n: &k::Node<f64>| n.world_transform().expect("transform cached");
        ArmPose {
            flange: inv * world(&self.flange),
            tcp: inv * world(&self.tcp),
        }
    }

    /// The base-frame pose of every link on the base-to-TCP path at `q` (no limit check),
    /// named as in the URDF: what a bound on the links' speeds along a trajectory needs.
    pub fn link_frames(&mut self, q: &[f64]) -> Result<Vec<(String, Pose)>> {
        self.check_q(q)?;
        self.serial.set_joint_positions_unchecked(q);
        self.serial.update_transforms();
        let inv = self.base_in_world.inverse();
        Ok(self
            .serial
            .iter()
            .filter_map(|n| {
                let name = n.link().as_ref()?.name.clone();
                Some((name, inv * n.world_transform()?))
            })
            .collect())
    }

    /// The link on the base-to-TCP path that carries `link`: the link itself if it is on the
    /// path, else its nearest ancestor there (a finger is carried by the hand). `None` for a
    /// link the model does not have or one off every path to the TCP.
    pub fn carrier(&self, link: &str) -> Option<String> {
        let on_path: Vec<String> = self
            .serial
            .iter()
            .filter_map(|n| Some(n.link().as_ref()?.name.clone()))
            .collect();
        let node = self.chain.find_link(link)?;
        node.iter_ancestors()
            .filter_map(|n| Some(n.link().as_ref()?.name.clone()))
            .find(|name| on_path.contains(name))
    }

    /// Joint positions that put the TCP at `target` (base frame), within the joint limits.
    ///
    /// Starts from `seed` if given, then from uniform random in-limit vectors drawn from `rng`;
    /// each start runs `k`'s `JacobianIkSolver::solve_with_constraints` (all six coordinates
    /// constrained; `k` clamps every step into the limits).
    pub fn ik<R: rand::Rng + ?Sized>(
        &mut self,
        target: &Pose,
        seed: Option<&[f64]>,
        rng: &mut R,
        options: &IkOptions,
    ) -> Result<IkSolution> {
        let t = target.translation.vector;
        let r = target.rotation.coords;
        if t.iter().chain(r.iter()).any(|x| !x.is_finite()) {
            return Err(KinematicsError::NonFinite("IK target".into()));
        }
        if let Some(s) = seed {
            self.check_q(s)?;
        }
        let solver = k::JacobianIkSolver::new(
            options.position_tolerance,
            options.rotation_tolerance,
            options.gain,
            options.iterations,
        );
        let world_target = self.base_in_world * target;
        let constraints = k::Constraints::default();
        let mut best = (f64::INFINITY, f64::INFINITY);
        for attempt in 1..=options.attempts {
            let start: Vec<f64> = match (attempt, seed) {
                (1, Some(s)) => s.to_vec(),
                _ => self
                    .limits
                    .iter()
                    .map(|&(lo, hi)| rng.random_range(lo..=hi))
                    .collect(),
            };
            self.serial.set_joint_positions_clamped(&start);
            // On failure k restores the start; either way we measure the error ourselves.
            let converged = solver
                .solve_with_constraints(&self.serial, &world_target, &constraints)
                .is_ok();
            let q = self.serial.joint_positions();
            let tcp = self.current_pose().tcp;
            let (pe, re) = pose_error(&tcp, target);
            let in_limits = q
                .iter()
                .zip(&self.limits)
                .all(|(v, &(lo, hi))| (lo..=hi).contains(v));
            if converged
                && in_limits
                && pe <= options.position_tolerance
                && re <= options.rotation_tolerance
            {
                return Ok(IkSolution {
                    q,
                    attempts: attempt,
                    position_error: pe,
                    rotation_error: re,
                });
            }
            if pe + re < best.0 + best.1 {
                best = (pe, re);
            }
        }
        Err(KinematicsError::NotConverged {
            attempts: options.attempts,
            position_error: best.0,
            rotation_error: best.1,
        })
    }
}

/// Position error (m) and rotation angle between two poses (rad).
pub fn pose_error(a: &Pose, b: &Pose) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        a.rotation.angle_to(&b.rotation),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panda_arm_has_seven_joints() {
        let arm = Arm::panda();
        assert_eq!(arm.joint_names(), panda::joint_names().as_slice());
        for (l, p) in arm.limits().iter().zip(panda::LIMITS) {
            assert_eq!(*l, (p.q_min, p.q_max));
        }
    }
}

/// What [`measure_ik`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct IkStats {
    pub poses: usize,
    pub successes: usize,
    /// Successes whose FK round trip is within 1e-4 m and 1e-3 rad of the target.
    pub round_trips: usize,
    pub median_ms: f64,
    pub p90_ms: f64,
    pub max_ms: f64,
    pub mean_attempts: f64,
}

/// IK on `poses` random reachable TCP targets: FK of a uniform in-limit joint vector, solved
/// from a different uniform random seed. Wall-clock times per solve (for the benchmark; the
/// tests assert only the success counts).
pub fn measure_ik<R: rand::Rng + ?Sized>(
    arm: &mut Arm,
    poses: usize,
    rng: &mut R,
    options: &IkOptions,
) -> IkStats {
    let limits = arm.limits().to_vec();
    let draw = |rng: &mut R| -> Vec<f64> {
        limits
            .iter()
            .map(|&(lo, hi)| rng.random_range(lo..=hi))
            .collect()
    };
    let (mut successes, mut round_trips, mut attempts) = (0, 0, 0);
    let mut times = Vec::with_capacity(poses);
    for _ in 0..poses {
        let q_true = draw(rng);
        // Invariant: drawn within the limits, finite and of the arm's length.
        let target = arm.fk(&q_true).expect("in-limit FK").tcp;
        let seed = draw(rng);
        let start = std::time::Instant::now();
        let result = arm.ik(&target, Some(&seed), rng, options);
        times.push(start.elapsed().as_secs_f64() * 1e3);
        if let Ok(sol) = result {
            successes += 1;
            attempts += sol.attempts;
            let reached = arm.fk(&sol.q).expect("IK returns in-limit joints").tcp;
            let (pe, re) = pose_error(&reached, &target);
            if pe <= 1e-4 && re <= 1e-3 {
                round_trips += 1;
            }
        }
    }
    times.sort_by(f64::total_cmp);
    let pct = |p: f64| tandem_core::stats::quantile(&times, p);
    IkStats {
        poses,
        successes,
        round_trips,
        median_ms: pct(0.5),
        p90_ms: pct(0.9),
        max_ms: times.last().copied().unwrap_or(f64::NAN),
        mean_attempts: attempts as f64 / successes.max(1) as f64,
    }
}
