//! The leaf vocabulary of the robot's tree and the [`Skills`] trait the robot side implements.
//!
//! The tree file names leaves by these identifiers (`Action(Pick)`, `Action(HumanNear)`): bonsai
//! calls every leaf an "action", whether it only tests the world (a [`Condition`]: `Success` or
//! `Failure`, never `Running`) or changes it (an [`Action`]).

use std::fmt;

use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize, Serializer};

use super::blackboard::Blackboard;

/// A test of the world or the blackboard: true is `Success`, false is `Failure`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Condition {
    /// The human is in the shared area or too close to the robot.
    HumanNear,
    /// The blackboard holds a due task for the robot.
    HasDueTask,
}

/// A skill of the robot. Every action is written restartable: it decides from the world state
/// where to continue, and returns `Success` at once when its effect already holds (see
/// [`super::RobotTree`] for why this matters).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Action {
    /// Move to, or hold, a safe pose; `Running` while the human stays.
    Evade,
    /// Grasp the current task's block.
    Pick,
    /// Carry the block to above its goal.
    Transport,
    /// Wait until the robot may enter the assembly area.
    WaitForArea,
    /// Put the block on its goal and open the gripper.
    Place,
    /// Back off from the placed block.
    Retreat,
    /// Report the current task done and drop it from the blackboard.
    FinishTask,
    /// Go to (and hold) the home pose.
    GoHome,
}

impl Condition {
    pub const ALL: [Condition; 2] = [Condition::HumanNear, Condition::HasDueTask];

    /// The identifier used in tree files.
    pub fn name(self) -> &'static str {
        match self {
            Condition::HumanNear => "HumanNear",
            Condition::HasDueTask => "HasDueTask",
        }
    }
}

impl Action {
    pub const ALL: [Action; 8] = [
        Action::Evade,
        Action::Pick,
        Action::Transport,
        Action::WaitForArea,
        Action::Place,
        Action::Retreat,
        Action::FinishTask,
        Action::GoHome,
    ];

    /// The identifier used in tree files.
    pub fn name(self) -> &'static str {
        match self {
            Action::Evade => "Evade",
            Action::Pick => "Pick",
            Action::Transport => "Transport",
            Action::WaitForArea => "WaitForArea",
            Action::Place => "Place",
            Action::Retreat => "Retreat",
            Action::FinishTask => "FinishTask",
            Action::GoHome => "GoHome",
        }
    }
}

impl fmt::Display for Condition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A leaf of the tree: the `A` of bonsai's `Behavior<A>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Leaf {
    Condition(Condition),
    Action(Action),
}

impl Leaf {
    /// Every leaf, conditions first.
    pub fn all() -> impl Iterator<Item = Leaf> {
        Condition::ALL
            .into_iter()
            .map(Leaf::Condition)
            .chain(Action::ALL.into_iter().map(Leaf::Action))
    }

    /// The identifier used in tree files.
    pub fn name(self) -> &'static str {
        match self {
            Leaf::Condition(c) => c.name(),
            Leaf::Action(a) => a.name(),
        }
    }

    /// The leaf a tree file calls `name`, if any (case-sensitive).
    pub fn from_name(name: &str) -> Option<Leaf> {
        Leaf::all().find(|leaf| leaf.name() == name)
    }

    /// Every identifier, comma-separated, for error messages.
    pub fn names() -> String {
        Leaf::all().map(Leaf::name).collect::<Vec<_>>().join(", ")
    }
}

impl fmt::Display for Leaf {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// In a tree file a leaf is a bare identifier: `Action(Pick)`, not `Action(Action(Pick))`.
impl Serialize for Leaf {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let index = Leaf::all().position(|leaf| leaf == *self).unwrap_or(0);
        // Variant indices are only used by binary formats; the name is what RON writes.
        serializer.serialize_unit_variant("Leaf", index as u32, self.name())
    }
}

impl<'de> Deserialize<'de> for Leaf {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct LeafName;

        impl Visitor<'_> for LeafName {
            type Value = Leaf;

            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "a leaf name ({})", Leaf::names())
            }

            fn visit_str<E: de::Error>(self, name: &str) -> Result<Leaf, E> {
                Leaf::from_name(name).ok_or_else(|| {
                    E::custom(format!(
                        "unknown leaf `{name}`; the leaves are {}",
                        Leaf::names()
                    ))
                })
            }
        }

        deserializer.deserialize_identifier(LeafName)
    }
}

/// The result of ticking a leaf, or the whole tree.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LeafStatus {
    Running,
    Success,
    Failure,
}

impl From<bool> for LeafStatus {
    fn from(holds: bool) -> Self {
        if holds {
            LeafStatus::Success
        } else {
            LeafStatus::Failure
        }
    }
}

impl From<bonsai_bt::Status> for LeafStatus {
    fn from(status: bonsai_bt::Status) -> Self {
        match status {
            bonsai_bt::Status::Running => LeafStatus::Running,
            bonsai_bt::Status::Success => LeafStatus::Success,
            bonsai_bt::Status::Failure => LeafStatus::Failure,
        }
    }
}

impl From<LeafStatus> for bonsai_bt::Status {
    fn from(status: LeafStatus) -> Self {
        match status {
            LeafStatus::Running => bonsai_bt::Status::Running,
            LeafStatus::Success => bonsai_bt::Status::Success,
            LeafStatus::Failure => bonsai_bt::Status::Failure,
        }
    }
}

/// What the robot side implements; the tree knows nothing else about the robot.
pub trait Skills {
    /// Evaluate a condition. Called on every tick that reaches it; should not move anything.
    fn check(&mut self, c: Condition, bb: &Blackboard) -> bool;
    /// Tick an action for `dt` seconds. Called on every tick that reaches it, also after it
    /// succeeded on an earlier tick: it must then return `Success` at once.
    fn act(&mut self, a: Action, bb: &mut Blackboard, dt: f64) -> LeafStatus;
    /// The action was running and the tree moved elsewhere: stop it (e.g. halt the arm).
    fn halt(&mut self, a: Action, bb: &mut Blackboard);
}
