//! Joint-space paths: a transit between two poses (via home when the straight path would
//! sweep the hand low over the table) and the evasion to the safe pose.

use std::collections::VecDeque;

use tandem_agents::robot::driver::Arm;
use tandem_agents::robot::kinematics;
use tandem_agents::robot::motion;
use tandem_agents::robot::panda::DOF;

use super::{RobotSkills, SkillError, Step};

impl<A: Arm> RobotSkills<A> {
    /// Joint moves from `from` to `to`. A straight joint-space path can sweep the hand low
    /// across the table between two poses high above it; such a path goes via home instead.
    pub(super) fn transit(&mut self, from: [f64; DOF], to: [f64; DOF]) -> Vec<Step> {
        let dips = |kin: &mut kinematics::Arm, a: [f64; DOF], b: [f64; DOF]| {
            let z = |kin: &mut kinematics::Arm, q: &[f64; DOF]| {
                kin.fk_unchecked(q)
                    .map(|p| p.tcp.translation.z)
                    .unwrap_or(f64::NEG_INFINITY)
            };
            let floor = z(kin, &a).min(z(kin, &b)) - TRANSIT_DIP;
            (1..TRANSIT_SAMPLES).any(|i| {
                let s = i as f64 / TRANSIT_SAMPLES as f64;
                let q: [f64; DOF] = std::array::from_fn(|j| a[j] + s * (b[j] - a[j]));
                z(kin, &q) < floor
            })
        };
        let home = self.config.home;
        if dips(&mut self.kin, from, to) {
            vec![Step::Joint(home), Step::Joint(to)]
        } else {
            vec![Step::Joint(to)]
        }
    }

    /// To the safe pose. From low over the table (a block being set down between its
    /// neighbours, fingers around a block) the hand first rises straight up to the height it
    /// enters the area from, so that the joint move does not drag anything sideways.
    pub(super) fn evade_script(&mut self) -> Result<VecDeque<Step>, SkillError> {
        let safe = self.config.safe;
        let tcp = self.tcp();
        let mut steps = VecDeque::new();
        if tcp.translation.z < self.config.above_area - RISE_BEFORE_EVADE {
            let up = self.above_area(&tcp);
            // A rise that cannot be planned is skipped: getting away comes first.
            let q = self.arm.joint_state().q;
            if motion::cartesian_line(&mut self.kin, q, &up, &self.limits, self.dt, &mut self.rng)
                .is_ok()
            {
                steps.push_back(Step::Line(up));
            }
        }
        steps.push_back(Step::Joint(safe));
        Ok(steps)
    }
}

/// An evasion from a TCP more than this below the area's entry height rises first (m).
const RISE_BEFORE_EVADE: f64 = 0.02;
/// A joint-space transit may dip this far below its lower end before it goes via home (m).
const TRANSIT_DIP: f64 = 0.02;
const TRANSIT_SAMPLES: usize = 40;
