//! The physical cell: the Rapier world with the table, plate, storages, zones, blocks and the
//! Panda's multibody ([`cell`], [`robot`]), and the one conversion boundary between our
//! nalgebra kinematics and rapier's glam ([`convert`]).

pub mod cell;
pub mod convert;
pub mod hand;
pub mod lump;
pub mod robot;

pub use cell::{BlockBody, Cell, CellError, CellLayout, Zone, goal_error};
pub use robot::RobotBody;
