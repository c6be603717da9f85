//! The simulated worker's hand in the physics: the twin's side of [`WorkerCell`]. The worker
//! decides where its palm goes and when it grabs; the cell moves the kinematic hand body and
//! welds the block to it.

use tandem_agents::human::synthetic::WorkerCell;
use tandem_agents::layout::Zone;
use tandem_agents::pose::Pose;
use tandem_core::task::Block;

use crate::world::Cell;

impl WorkerCell for Cell {
    fn zone(&self, name: &str) -> Option<&Zone> {
        Cell::zone(self, name)
    }

    fn block(&self, block: usize) -> Option<(&Block, Pose)> {
        let spec = &self.blocks.get(block)?.spec;
        let (bottom, _) = self.block_pose(block)?;
        Some((spec, bottom))
    }

    fn place_hand(&mut self, palm: &Pose) {
        Cell::place_hand(self, palm)
    }

    fn grab(&mut self, block: usize) {
        self.worker_grab(block)
    }

    fn release(&mut self) {
        self.worker_release()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{CellLayout, cell::ASSEMBLY_AREA};
    use tandem_agents::human::synthetic::{
        RobotSeen, STILL_BEFORE_PASSING, SyntheticWorker, WorkerConfig,
    };
    use tandem_agents::robot::kinematics::RobotModel;

    /// Runs `ticks` worker ticks that see the robot as `seen`; returns how far the palm moved.
    fn run(
        worker: &mut SyntheticWorker,
        cell: &mut Cell,
        now: &mut f64,
        ticks: usize,
        seen: Option<RobotSeen>,
    ) -> f64 {
        let dt = 0.001;
        let before = worker.palm().translation.vector;
        for _ in 0..ticks {
            worker.advance(*now, dt, cell, true, seen);
            *now += dt;
        }
        (worker.palm().translation.vector - before).norm()
    }

    #[test]
    fn the_hand_passes_a_near_robot_only_after_it_has_stood_still_for_a_moment() {
        let set = tandem_core::task::load(&crate::repo_root().join("tasks/wall.toml"))
            .expect("wall loads");
        let layout = CellLayout::default();
        let area = layout
            .zone(ASSEMBLY_AREA)
            .cloned()
            .expect("an assembly area");
        let mut cell = Cell::new(&RobotModel::panda(), &set, layout, 0.001).expect("a cell");
        let human = set.agent_index("human").expect("a human agent");
        let task = set.tasks.iter().position(|t| t.id == "t02").expect("t02");
        let mut worker = SyntheticWorker::new(&set, human, area, WorkerConfig::default(), 3);
        worker.assign(task);
        let near = |speed| {
            Some(RobotSeen {
                distance: 0.05,
                speed,
            })
        };
        let mut now = 0.0;
        // The task is taken up, but the hand stays while the robot moves near it...
        assert_eq!(run(&mut worker, &mut cell, &mut now, 2000, near(0.3)), 0.0);
        // ...and while it has stood still for less than the moment...
        let still = ((STILL_BEFORE_PASSING - 0.1) / 0.001) as usize;
        assert_eq!(run(&mut worker, &mut cell, &mut now, still, near(0.0)), 0.0);
        assert!(worker.held_ticks as usize >= 2000 + still - 1);
        // ...then goes on.
        let moved = run(&mut worker, &mut cell, &mut now, 600, near(0.0));
        assert!(moved > 0.001, "the hand moved {moved} m");
        // A robot moving far from the hand does not hold it.
        let far = Some(RobotSeen {
            distance: 1.0,
            speed: 0.3,
        });
        let moved = run(&mut worker, &mut cell, &mut now, 300, far);
        assert!(moved > 0.001, "the hand moved {moved} m");
    }
}
