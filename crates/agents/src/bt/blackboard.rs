//! The robot's blackboard: what the executive asks of it, and what its skills note down.
//!
//! Due tasks form a FIFO: first added, first done. The executive writes it ([`Blackboard::push_due`],
//! [`Blackboard::withdraw`], [`Blackboard::requeue`]); the tree works the first entry
//! ([`Blackboard::current`]) and drops it when done ([`Blackboard::finish_current`]).

use std::collections::{BTreeMap, VecDeque};

use tandem_core::task::TaskIdx;

/// A task the robot should do now.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DueTask {
    pub task: TaskIdx,
    /// The block the task places, if it places one.
    pub block: Option<String>,
}

impl DueTask {
    pub fn new(task: TaskIdx, block: Option<&str>) -> Self {
        DueTask {
            task,
            block: block.map(str::to_string),
        }
    }
}

/// Shared state between the executive, the tree and the skills. No task is ever queued twice.
#[derive(Clone, Debug, Default)]
pub struct Blackboard {
    due: VecDeque<DueTask>,
    finished: Vec<DueTask>,
    /// Set by the skills (or the world) when the human is in the shared area or too close.
    pub human_near: bool,
    values: BTreeMap<String, String>,
}

impl Blackboard {
    pub fn new() -> Self {
        Self::default()
    }

    /// Queue a due task at the end. Returns false (and changes nothing) when that task is
    /// already queued.
    pub fn push_due(&mut self, task: DueTask) -> bool {
        if self.is_due(task.task) {
            return false;
        }
        self.due.push_back(task);
        true
    }

    /// The task being worked: the first one queued.
    pub fn current(&self) -> Option<&DueTask> {
        self.due.front()
    }

    /// The current task is done: drop it from the queue and remember it as finished.
    pub fn finish_current(&mut self) -> Option<DueTask> {
        let done = self.due.pop_front()?;
        self.finished.push(done.clone());
        Some(done)
    }

    /// The executive no longer wants `task` from the robot: drop it wherever it is in the queue.
    /// If it was the current task, the next one becomes current (the skills must cope with
    /// whatever the withdrawn task left behind, e.g. a block in the gripper).
    pub fn withdraw(&mut self, task: TaskIdx) -> Option<DueTask> {
        let at = self.due.iter().position(|d| d.task == task)?;
        self.due.remove(at)
    }

    /// A finished task was undone (its block moved off its goal): queue it again, at the end,
    /// so the robot repairs it. Returns false when `task` is not among the finished tasks.
    pub fn requeue(&mut self, task: TaskIdx) -> bool {
        let Some(at) = self.finished.iter().rposition(|d| d.task == task) else {
            return false;
        };
        let undone = self.finished.remove(at);
        self.due.push_back(undone);
        true
    }

    /// Whether `task` is queued.
    pub fn is_due(&self, task: TaskIdx) -> bool {
        self.due.iter().any(|d| d.task == task)
    }

    /// The queue, current task first.
    pub fn due(&self) -> impl ExactSizeIterator<Item = &DueTask> {
        self.due.iter()
    }

    /// Finished tasks in the order they were finished (requeued ones leave this list).
    pub fn finished(&self) -> &[DueTask] {
        &self.finished
    }

    /// Set a free-form note (e.g. a skill's progress, for display).
    pub fn set(&mut self, key: &str, value: impl Into<String>) {
        self.values.insert(key.to_string(), value.into());
    }

    pub fn get(&self, key: &str) -> Option<&str> {
        self.values.get(key).map(String::as_str)
    }

    pub fn remove(&mut self, key: &str) -> Option<String> {
        self.values.remove(key)
    }

    /// All notes, by key.
    pub fn values(&self) -> &BTreeMap<String, String> {
        &self.values
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn queued(bb: &Blackboard) -> Vec<TaskIdx> {
        bb.due().map(|d| d.task).collect()
    }

    #[test]
    fn first_added_first_done_and_duplicates_ignored() {
        let mut bb = Blackboard::new();
        assert!(bb.current().is_none());
        assert!(bb.push_due(DueTask::new(3, Some("b3"))));
        assert!(bb.push_due(DueTask::new(1, None)));
        assert!(!bb.push_due(DueTask::new(3, Some("other"))));
        assert_eq!(queued(&bb), [3, 1]);
        assert_eq!(bb.current().and_then(|d| d.block.as_deref()), Some("b3"));
        assert_eq!(bb.finish_current().map(|d| d.task), Some(3));
        assert_eq!(bb.current().map(|d| d.task), Some(1));
        // A finished task may be commanded again.
        assert!(bb.push_due(DueTask::new(3, Some("b3"))));
        assert_eq!(queued(&bb), [1, 3]);
    }

    #[test]
    fn withdraw_anywhere() {
        let mut bb = Blackboard::new();
        for t in 0..4 {
            bb.push_due(DueTask::new(t, None));
        }
        assert_eq!(bb.withdraw(2).map(|d| d.task), Some(2));
        assert_eq!(bb.withdraw(2), None);
        assert_eq!(bb.withdraw(0).map(|d| d.task), Some(0));
        assert_eq!(queued(&bb), [1, 3]);
        assert!(bb.finished().is_empty());
    }

    #[test]
    fn requeue_only_finished_tasks_at_the_end() {
        let mut bb = Blackboard::new();
        bb.push_due(DueTask::new(0, Some("a")));
        bb.push_due(DueTask::new(1, Some("b")));
        assert!(!bb.requeue(0), "queued, not finished");
        bb.finish_current();
        bb.push_due(DueTask::new(2, Some("c")));
        assert!(bb.requeue(0));
        assert_eq!(queued(&bb), [1, 2, 0]);
        assert_eq!(bb.due().last().and_then(|d| d.block.as_deref()), Some("a"));
        assert!(!bb.requeue(0), "already back in the queue");
        assert!(!bb.requeue(7), "never seen");
    }

    #[test]
    fn notes() {
        let mut bb = Blackboard::new();
        bb.set("pick", "approach");
        assert_eq!(bb.get("pick"), Some("approach"));
        assert_eq!(bb.remove("pick").as_deref(), Some("approach"));
        assert_eq!(bb.get("pick"), None);
    }
}
