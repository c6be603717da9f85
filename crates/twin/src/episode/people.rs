//! The people in the cell as the episode wires them: a hand that only moves (a recording, live
//! poses), the simulated worker (answering by itself or played at the console), or a real
//! worker (the tracked hand and the console's buttons). Here the executive's commands reach
//! them, and their answers and presses become the executive's events.

use tandem_agents::bt::{Blackboard, DueTask};
use tandem_agents::human::HandSource;
use tandem_agents::human::buttons::{Press, Refusal, WorkerButtons};
use tandem_agents::human::synthetic::{RobotSeen, SyntheticWorker};
use tandem_core::executive::job::JobState;
use tandem_core::executive::{Command, Event, Timed};
use tandem_core::task::{AgentIdx, TaskSet};

use crate::live_worker::LiveWorker;
use crate::observer::{Observer, Work};
use crate::world::{Cell, Zone};

/// Who else is in the cell, and what carries over between ticks.
pub(super) struct People<'a> {
    /// A hand that moves but does no tasks (a recording, live poses), or a real worker's
    /// tracked hand.
    pub hand: Option<&'a mut dyn HandSource>,
    /// The simulated worker, who does the human's tasks in the physics.
    pub worker: Option<SyntheticWorker>,
    /// A real worker: phases from the tracked hand, answers and "done" from the buttons.
    pub live: Option<LiveWorker>,
    /// The worker's buttons, when a person answers.
    pub buttons: Option<&'a mut dyn WorkerButtons>,
    /// The played worker's completions the cell has seen, awaiting the person's "done".
    pub awaiting_done: Vec<usize>,
    /// What the worker saw of the robot: last tick's, as a person reacts a moment late.
    pub seen: Option<RobotSeen>,
}

impl<'a> People<'a> {
    /// Whether the people leave the assembly area to the robot. The simulated worker has it
    /// from the end of its wait until its hand is out of the approach after letting go; a real
    /// worker has it while their hand is over the plate.
    pub fn leave_area(&self, approach: &Zone) -> bool {
        self.worker.as_ref().is_none_or(|w| {
            let palm = w.palm().translation.vector.into();
            !w.progress()
                .is_some_and(|p| p.waited && (!p.released || approach.contains(palm)))
        }) && self
            .live
            .as_ref()
            .is_none_or(|l| !l.palm.is_some_and(|p| approach.contains(p)))
    }

    /// Whether a worker is bringing a brick to the assembly area (holding it) or using the
    /// area. A real worker's intent is not seen, so for them this is their hand over the plate.
    pub fn claim_area(&self, approach: &Zone) -> bool {
        !self.leave_area(approach)
            || self
                .worker
                .as_ref()
                .is_some_and(|w| w.progress().is_some_and(|p| p.holding && !p.released))
    }

    /// The worker's side of the executive's events this tick: presses of the buttons, the
    /// simulated worker's answers, and the worker's phases as the cell shows them. Returns
    /// whether the executive should be asked at once (a completion now awaits "done").
    #[allow(clippy::too_many_arguments)]
    pub fn listen(
        &mut self,
        now: f64,
        set: &TaskSet,
        job: &JobState,
        cell: &mut Cell,
        observer: &mut Observer,
        area: &Zone,
        pending: &mut Vec<Timed>,
    ) -> bool {
        let mut ask_now = false;
        if let Some(w) = &mut self.worker {
            let work = w.progress().map(|p| Work {
                task: p.task,
                loaded: p.holding,
                released: p.released,
            });
            let palm = w.palm().translation.vector.into();
            if let Some(b) = self.buttons.as_deref_mut() {
                while let Some(pressed) = b.next_press(now) {
                    let verdict = take_press(
                        pressed.press,
                        now,
                        w,
                        set,
                        job,
                        &mut self.awaiting_done,
                        pending,
                    );
                    pressed.answer(verdict);
                }
            }
            // Answers first: an accepted task starts in the same tick as its answer.
            for a in w.take_answers() {
                let (task, agent) = (a.task, w.agent());
                pending.push(Timed {
                    time: a.time,
                    event: if a.accept {
                        Event::Accepted { task, agent }
                    } else {
                        Event::Rejected { task, agent }
                    },
                });
            }
            let seen = observer.observe(now, cell, w.agent(), work, palm);
            for timed in seen {
                match timed.event {
                    // A played worker's task ends when the person says so, not when the cell
                    // sees the brick down: as in the real cell, where only the button tells.
                    Event::Completed { task, .. } if self.buttons.is_some() => {
                        self.awaiting_done.push(task);
                        ask_now = true;
                    }
                    _ => pending.push(timed),
                }
            }
        }
        if let Some(l) = self.live.as_mut() {
            if let Some(b) = self.buttons.as_deref_mut() {
                while let Some(pressed) = b.next_press(now) {
                    let verdict = l.press(pressed.press, now, set, job, cell, observer, pending);
                    pressed.answer(verdict);
                }
            }
            pending.extend(l.observe(now, cell, observer, area));
        }
        ask_now
    }

    /// The simulated worker's move this tick. It may start on the area when the TCP is out of
    /// the approach and the bricks its task builds on are placed.
    pub fn move_worker(
        &mut self,
        now: f64,
        dt: f64,
        cell: &mut Cell,
        may_enter: impl Fn(Option<usize>) -> bool,
    ) {
        if let Some(w) = &mut self.worker {
            let may_enter = may_enter(w.progress().map(|p| p.task));
            w.advance(now, dt, cell, may_enter, self.seen);
        }
    }

    /// Where this tick's hand pose comes from: the simulated worker's hand, or the hand source.
    pub fn hand_source(&mut self) -> Option<&mut (dyn HandSource + 'a)> {
        match (&mut self.worker, self.hand.as_deref_mut()) {
            (Some(w), _) => Some(w),
            (None, h) => h,
        }
    }
}

/// Carries out one press of the played worker's buttons, or says why not.
pub(super) fn take_press(
    press: Press,
    now: f64,
    worker: &mut SyntheticWorker,
    set: &TaskSet,
    job: &tandem_core::executive::job::JobState,
    awaiting_done: &mut Vec<usize>,
    pending: &mut Vec<Timed>,
) -> Result<String, Refusal> {
    let id = |task: usize| set.tasks.get(task).map_or("?", |t| t.id.as_str());
    match press {
        Press::Answer { task, accept } => {
            worker
                .answer(task, accept, now)
                .map_err(Refusal::Conflict)?;
            Ok(format!(
                "{} {}",
                if accept { "accepted" } else { "rejected" },
                id(task)
            ))
        }
        Press::Done { task } => {
            if let Some(at) = awaiting_done.iter().position(|&t| t == task) {
                awaiting_done.remove(at);
                pending.push(Timed {
                    time: now,
                    event: Event::Completed {
                        task,
                        agent: worker.agent(),
                    },
                });
                return Ok(format!("{} done", id(task)));
            }
            let status = job.tasks().get(task).map(|r| r.status);
            let mine = |agent: usize| agent == worker.agent();
            use tandem_core::executive::job::Status;
            Err(Refusal::Conflict(match status {
                Some(Status::Running { agent, .. }) if mine(agent) => format!(
                    "{} is not finished: the cell has not yet seen its brick placed and the hand withdrawn",
                    id(task)
                ),
                Some(Status::Assigned { agent } | Status::Offered { agent }) if mine(agent) => {
                    format!("{} has not started", id(task))
                }
                Some(Status::Done { .. }) => format!("{} is already done", id(task)),
                _ => format!("{} is not the worker's task", id(task)),
            }))
        }
    }
}

/// Whether every task that `task` builds on has finished its execution (its block is placed):
/// an agent waits for that before it enters the area, as it would see the wall.
pub(super) fn predecessors_placed(
    set: &TaskSet,
    job: &tandem_core::executive::job::JobState,
    task: usize,
) -> bool {
    set.tasks[task].after.iter().all(|&p| {
        let r = &job.tasks()[p];
        r.is_done() || r.phase_start[tandem_core::task::Phase::Completion.index()].is_some()
    })
}

/// Carries out one executive command: the robot's through the blackboard, the worker's by
/// telling the worker.
#[allow(clippy::too_many_arguments)]
pub(super) fn dispatch(
    command: &Command,
    robot: AgentIdx,
    set: &TaskSet,
    bb: &mut Blackboard,
    observer: &mut Observer,
    worker: Option<&mut SyntheticWorker>,
    live: Option<&mut LiveWorker>,
    pending: &mut Vec<Timed>,
    now: f64,
) {
    let block_of = |task: usize| {
        set.tasks[task]
            .block
            .and_then(|b| set.blocks.get(b))
            .map(|b| b.id.as_str())
    };
    match *command {
        Command::Assign { task, agent } if agent == robot => {
            bb.push_due(DueTask::new(task, block_of(task)));
        }
        Command::Offer { task, agent } if agent == robot => {
            // The robot takes every task it is offered.
            pending.push(Timed {
                time: now,
                event: Event::Accepted { task, agent },
            });
            bb.push_due(DueTask::new(task, block_of(task)));
        }
        Command::Withdraw { task, agent } if agent == robot => {
            bb.withdraw(task);
            observer.reset(task);
        }
        _ => {}
    }
    if let Some(l) = live.filter(|l| l.agent() == command.agent()) {
        match *command {
            Command::Assign { task, .. } => l.assign(task),
            Command::Offer { task, .. } => l.offer(task),
            Command::Withdraw { task, .. } => {
                l.withdraw(task);
                observer.reset(task);
            }
        }
        return;
    }
    let Some(w) = worker.filter(|w| w.agent() == command.agent()) else {
        return;
    };
    match *command {
        Command::Assign { task, .. } => w.assign(task),
        Command::Offer { task, .. } => w.offer(task, now),
        Command::Withdraw { task, .. } => {
            w.withdraw(task);
            observer.reset(task);
        }
    }
}
