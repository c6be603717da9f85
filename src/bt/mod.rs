//! The robot's behavior tree, on the bonsai-bt engine: the leaf vocabulary and the [`Skills`]
//! trait the robot side implements ([`nodes`]), and the [`Blackboard`] ([`blackboard`]).

pub mod blackboard;
pub mod nodes;

pub use self::blackboard::{Blackboard, DueTask};
pub use self::nodes::{Action, Condition, Leaf, LeafStatus, Skills};
