//! The robot's behavior tree against a scripted cell: order of the work steps, reactivity to
//! the human (halt and resume), requeued tasks, malformed tree files, and the blackboard's FIFO.

use proptest::prelude::*;
use tandem::bt::{
    Action, Blackboard, Condition, DueTask, Leaf, LeafStatus, LeafTick, ROBOT_TREE, RobotTree,
    Skills,
};

use Action::*;

/// The work branch's steps, in order.
const STEPS: [Action; 6] = [Pick, Transport, WaitForArea, Place, Retreat, FinishTask];

/// One call the tree made into the skills.
#[derive(Clone, Debug, PartialEq)]
enum Call {
    Check(Condition, bool),
    /// An action, its answer, whether it did work (false: its effect already held), and the
    /// current task at the time.
    Act(Action, LeafStatus, bool, Option<usize>),
    Halt(Action),
}

/// A scripted cell: the world state the skills read, and a log of every call.
struct Cell {
    /// Steps of the current task already done in the world.
    done_steps: usize,
    /// Ticks spent on the step under way; kept across a halt (the arm is where it stopped).
    progress: u32,
    /// Ticks a moving step takes.
    ticks_per_step: u32,
    area_free: bool,
    at_home: bool,
    tick: usize,
    log: Vec<(usize, Call)>,
}

impl Cell {
    fn new(ticks_per_step: u32) -> Self {
        Cell {
            done_steps: 0,
            progress: 0,
            ticks_per_step,
            area_free: true,
            at_home: false,
            tick: 0,
            log: Vec::new(),
        }
    }

    /// Advance `progress`; true when the step is complete.
    fn moving(&mut self) -> bool {
        self.progress += 1;
        if self.progress >= self.ticks_per_step {
            self.progress = 0;
            true
        } else {
            false
        }
    }

    fn calls(&self, tick: usize) -> Vec<Call> {
        self.log
            .iter()
            .filter(|(t, _)| *t == tick)
            .map(|(_, c)| c.clone())
            .collect()
    }

    /// The actions that did work, consecutive repeats merged, with their task.
    fn work(&self) -> Vec<(Action, Option<usize>)> {
        let mut out: Vec<(Action, Option<usize>)> = Vec::new();
        for (_, call) in &self.log {
            if let Call::Act(a, _, true, task) = *call
                && out.last() != Some(&(a, task))
            {
                out.push((a, task));
            }
        }
        out
    }

    fn halts(&self) -> Vec<Action> {
        self.log
            .iter()
            .filter_map(|(_, c)| match c {
                Call::Halt(a) => Some(*a),
                _ => None,
            })
            .collect()
    }
}

impl Skills for Cell {
    fn check(&mut self, c: Condition, bb: &Blackboard) -> bool {
        let holds = match c {
            Condition::HumanNear => bb.human_near,
            Condition::HasDueTask => bb.current().is_some(),
        };
        self.log.push((self.tick, Call::Check(c, holds)));
        holds
    }

    fn act(&mut self, a: Action, bb: &mut Blackboard, _dt: f64) -> LeafStatus {
        let task = bb.current().map(|d| d.task);
        let (status, worked) = match a {
            Evade => {
                self.at_home = false;
                (LeafStatus::Running, true)
            }
            GoHome if self.at_home => (LeafStatus::Success, false),
            GoHome => {
                let home = self.moving();
                self.at_home = home;
                (
                    if home {
                        LeafStatus::Success
                    } else {
                        LeafStatus::Running
                    },
                    true,
                )
            }
            step => {
                let k = STEPS.iter().position(|&s| s == step).expect("a work step");
                if self.done_steps > k {
                    (LeafStatus::Success, false)
                } else if self.done_steps < k {
                    (LeafStatus::Failure, false)
                } else {
                    self.at_home = false;
                    let done = match step {
                        WaitForArea => self.area_free,
                        FinishTask => {
                            bb.finish_current();
                            true
                        }
                        _ => self.moving(),
                    };
                    if done {
                        self.done_steps += 1;
                        if step == FinishTask {
                            self.done_steps = 0;
                        }
                        (LeafStatus::Success, true)
                    } else {
                        (LeafStatus::Running, true)
                    }
                }
            }
        };
        self.log
            .push((self.tick, Call::Act(a, status, worked, task)));
        status
    }

    fn halt(&mut self, a: Action, _bb: &mut Blackboard) {
        self.log.push((self.tick, Call::Halt(a)));
    }
}

/// Tick once, numbering the tick in the cell's log.
fn step(tree: &mut RobotTree, cell: &mut Cell, bb: &mut Blackboard) -> LeafStatus {
    cell.tick += 1;
    tree.tick(cell, bb, 0.1)
}

/// Tick until `done` holds after a tick; panics after `limit` ticks.
fn run_until(
    tree: &mut RobotTree,
    cell: &mut Cell,
    bb: &mut Blackboard,
    limit: usize,
    mut done: impl FnMut(&RobotTree, &Cell, &Blackboard) -> bool,
) {
    for _ in 0..limit {
        step(tree, cell, bb);
        if done(tree, cell, bb) {
            return;
        }
    }
    panic!(
        "not done after {limit} ticks; work so far: {:?}",
        cell.work()
    );
}

fn going_home(tree: &RobotTree, _: &Cell, _: &Blackboard) -> bool {
    tree.running_action() == Some(GoHome)
}

fn leaf_ticks(trace: &[LeafTick]) -> Vec<(Leaf, LeafStatus)> {
    trace.iter().map(|t| (t.leaf, t.status)).collect()
}

fn with_tasks(tasks: &[usize]) -> Blackboard {
    let mut bb = Blackboard::new();
    for &t in tasks {
        assert!(bb.push_due(DueTask::new(t, Some(&format!("b{t}")))));
    }
    bb
}

#[test]
fn two_tasks_are_worked_in_order_then_home() {
    let mut tree = RobotTree::default_robot();
    let mut cell = Cell::new(3);
    let mut bb = with_tasks(&[4, 2]);
    run_until(&mut tree, &mut cell, &mut bb, 200, going_home);
    let mut expected: Vec<(Action, Option<usize>)> = Vec::new();
    for task in [4, 2] {
        expected.extend(STEPS.iter().map(|&a| (a, Some(task))));
    }
    expected.push((GoHome, None));
    assert_eq!(cell.work(), expected);
    assert_eq!(cell.halts(), [], "steps that finish are not halted");
    assert_eq!(
        bb.finished().iter().map(|d| d.task).collect::<Vec<_>>(),
        [4, 2]
    );
    // Home reached: GoHome succeeds at once from then on, and the tree keeps answering.
    run_until(&mut tree, &mut cell, &mut bb, 10, |_, c, _| c.at_home);
    assert_eq!(step(&mut tree, &mut cell, &mut bb), LeafStatus::Success);
    assert_eq!(tree.running_action(), None);
}

#[test]
fn every_tick_walks_from_the_top() {
    // Mid-Transport, the tick checks both conditions and passes Pick (already done) again.
    let mut tree = RobotTree::default_robot();
    let mut cell = Cell::new(3);
    let mut bb = with_tasks(&[0]);
    run_until(&mut tree, &mut cell, &mut bb, 50, |t, _, _| {
        t.running_action() == Some(Transport)
    });
    step(&mut tree, &mut cell, &mut bb);
    assert_eq!(
        leaf_ticks(tree.trace()),
        [
            (Leaf::Condition(Condition::HumanNear), LeafStatus::Failure),
            (Leaf::Condition(Condition::HasDueTask), LeafStatus::Success),
            (Leaf::Action(Pick), LeafStatus::Success),
            (Leaf::Action(Transport), LeafStatus::Running),
        ]
    );
    assert!(
        cell.calls(cell.tick)
            .contains(&Call::Act(Pick, LeafStatus::Success, false, Some(0)))
    );
}

#[test]
fn human_near_interrupts_transport_in_the_same_tick_and_work_resumes() {
    let mut tree = RobotTree::default_robot();
    let ticks_per_step = 4;
    let mut cell = Cell::new(ticks_per_step);
    let mut bb = with_tasks(&[0]);
    run_until(&mut tree, &mut cell, &mut bb, 50, |t, _, _| {
        t.running_action() == Some(Transport)
    });
    let transport_ticks_before = cell.progress;
    assert!(transport_ticks_before >= 1);

    // The human steps in.
    bb.human_near = true;
    step(&mut tree, &mut cell, &mut bb);
    assert_eq!(
        leaf_ticks(tree.trace()),
        [
            (Leaf::Condition(Condition::HumanNear), LeafStatus::Success),
            (Leaf::Action(Evade), LeafStatus::Running),
        ]
    );
    assert_eq!(tree.halted(), [Transport]);
    assert_eq!(
        cell.calls(cell.tick),
        [
            Call::Check(Condition::HumanNear, true),
            Call::Act(Evade, LeafStatus::Running, true, Some(0)),
            Call::Halt(Transport),
        ],
        "Evade runs in the same tick; the halt comes at the end of it"
    );

    // The human stays: Evade keeps running, nothing else is halted.
    for _ in 0..5 {
        step(&mut tree, &mut cell, &mut bb);
        assert_eq!(tree.running_action(), Some(Evade));
        assert_eq!(tree.halted(), []);
    }
    assert_eq!(cell.halts(), [Transport]);

    // The human leaves: Evade is halted, Pick passes (the block is still held), Transport resumes.
    bb.human_near = false;
    step(&mut tree, &mut cell, &mut bb);
    assert_eq!(
        leaf_ticks(tree.trace()),
        [
            (Leaf::Condition(Condition::HumanNear), LeafStatus::Failure),
            (Leaf::Condition(Condition::HasDueTask), LeafStatus::Success),
            (Leaf::Action(Pick), LeafStatus::Success),
            (Leaf::Action(Transport), LeafStatus::Running),
        ]
    );
    assert_eq!(tree.halted(), [Evade]);
    assert_eq!(
        cell.progress,
        transport_ticks_before + 1,
        "resumed, not restarted"
    );

    run_until(&mut tree, &mut cell, &mut bb, 50, going_home);
    assert_eq!(cell.halts(), [Transport, Evade], "exactly one halt each");
    let work: Vec<Action> = cell.work().into_iter().map(|(a, _)| a).collect();
    assert_eq!(
        work,
        [
            Pick,
            Transport,
            Evade,
            Transport,
            WaitForArea,
            Place,
            Retreat,
            FinishTask,
            GoHome
        ]
    );
    // Transport took its ticks in total, across the interruption.
    let transport_work = cell
        .log
        .iter()
        .filter(|(_, c)| matches!(c, Call::Act(Transport, _, true, _)))
        .count();
    assert_eq!(transport_work, ticks_per_step as usize);
}

#[test]
fn a_due_task_preempts_going_home() {
    let mut tree = RobotTree::default_robot();
    let mut cell = Cell::new(5);
    let mut bb = Blackboard::new();
    step(&mut tree, &mut cell, &mut bb);
    assert_eq!(tree.running_action(), Some(GoHome));
    bb.push_due(DueTask::new(9, None));
    step(&mut tree, &mut cell, &mut bb);
    assert_eq!(tree.running_action(), Some(Pick));
    assert_eq!(tree.halted(), [GoHome]);
}

#[test]
fn waiting_for_the_area_holds_the_sequence() {
    let mut tree = RobotTree::default_robot();
    let mut cell = Cell::new(2);
    cell.area_free = false;
    let mut bb = with_tasks(&[0]);
    run_until(&mut tree, &mut cell, &mut bb, 20, |t, _, _| {
        t.running_action() == Some(WaitForArea)
    });
    for _ in 0..5 {
        step(&mut tree, &mut cell, &mut bb);
        assert_eq!(tree.running_action(), Some(WaitForArea));
    }
    cell.area_free = true;
    run_until(&mut tree, &mut cell, &mut bb, 20, going_home);
    assert_eq!(cell.halts(), []);
}

#[test]
fn a_requeued_task_goes_to_the_back_and_is_worked_again() {
    let mut tree = RobotTree::default_robot();
    let mut cell = Cell::new(2);
    let mut bb = with_tasks(&[0, 1, 2]);
    // Task 0 done, task 1 under way: then task 0's block is knocked off its goal.
    run_until(&mut tree, &mut cell, &mut bb, 100, |t, _, bb| {
        bb.current().map(|d| d.task) == Some(1) && t.running_action() == Some(Transport)
    });
    assert!(bb.requeue(0));
    assert_eq!(bb.due().map(|d| d.task).collect::<Vec<_>>(), [1, 2, 0]);
    assert_eq!(bb.due().last().and_then(|d| d.block.as_deref()), Some("b0"));
    run_until(&mut tree, &mut cell, &mut bb, 200, going_home);
    let finishes: Vec<Option<usize>> = cell
        .work()
        .into_iter()
        .filter(|&(a, _)| a == FinishTask)
        .map(|(_, t)| t)
        .collect();
    assert_eq!(finishes, [Some(0), Some(1), Some(2), Some(0)]);
    let picks = cell.work().into_iter().filter(|&(a, _)| a == Pick).count();
    assert_eq!(picks, 4);
    assert_eq!(cell.halts(), []);
}

#[test]
fn bonsai_select_with_memory_is_not_reactive() {
    // Why the file uses the memoryless variants: with bonsai's plain Select/Sequence the running
    // work branch is resumed and HumanNear is not looked at again.
    let text = ROBOT_TREE
        .replace("MemorylessSelector", "Select")
        .replace("MemorylessSequence", "Sequence");
    let mut tree = RobotTree::from_str(&text, "with-memory.ron").expect("valid");
    let mut cell = Cell::new(4);
    let mut bb = with_tasks(&[0]);
    run_until(&mut tree, &mut cell, &mut bb, 50, |t, _, _| {
        t.running_action() == Some(Transport)
    });
    bb.human_near = true;
    step(&mut tree, &mut cell, &mut bb);
    assert_eq!(
        leaf_ticks(tree.trace()),
        [(Leaf::Action(Transport), LeafStatus::Running)]
    );
    assert_eq!(tree.halted(), []);
}

#[test]
fn the_trees_on_disk_are_the_one_that_runs_and_evade_in_the_tick_the_human_steps_in() {
    // Loaded by path, as an edited copy would be: each file holds the tree `default_robot`
    // runs (the XML), and it behaves so: the work stops and the robot evades in the very tick
    // the human is near, the interrupted action is halted once, and the work resumes after.
    for file in ["assets/bt/robot.ron", "assets/bt/robot.xml"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
        let mut tree = RobotTree::load(&path).expect("loads");
        assert_eq!(
            tree.behavior(),
            RobotTree::default_robot().behavior(),
            "{file}"
        );
        let mut cell = Cell::new(4);
        let mut bb = with_tasks(&[0]);
        run_until(&mut tree, &mut cell, &mut bb, 50, |t, _, _| {
            t.running_action() == Some(Transport)
        });
        bb.human_near = true;
        step(&mut tree, &mut cell, &mut bb);
        assert_eq!(
            leaf_ticks(tree.trace()),
            [
                (Leaf::Condition(Condition::HumanNear), LeafStatus::Success),
                (Leaf::Action(Evade), LeafStatus::Running),
            ],
            "{file}"
        );
        assert_eq!(tree.halted(), [Transport], "{file}");
        bb.human_near = false;
        run_until(&mut tree, &mut cell, &mut bb, 50, |t, _, _| {
            t.running_action() == Some(Transport)
        });
        assert_eq!(
            tree.running_action(),
            Some(Transport),
            "{file}: work resumes"
        );
    }
}

// ---- malformed files -------------------------------------------------------------------

/// The error for `text`, with its position as (line, column).
fn error(text: &str) -> (Option<(usize, usize)>, String, String) {
    let e = RobotTree::from_str(text, "robot.ron").expect_err("should be rejected");
    (
        e.position.map(|p| (p.line, p.column)),
        e.message.clone(),
        e.to_string(),
    )
}

/// 1-based (line, column) of the first occurrence of `needle` in `text`.
fn where_is(text: &str, needle: &str) -> (usize, usize) {
    let at = text.find(needle).expect("needle present");
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let column = before[before.rfind('\n').map_or(0, |i| i + 1)..]
        .chars()
        .count()
        + 1;
    (line, column)
}

#[test]
fn an_unknown_leaf_is_named_with_its_position() {
    let text = ROBOT_TREE.replace("Action(Transport)", "Action(Teleport)");
    let (position, message, shown) = error(&text);
    let (line, column) = where_is(&text, "Teleport");
    assert_eq!(position, Some((line, column)), "{shown}");
    assert!(message.contains("unknown leaf `Teleport`"), "{message}");
    assert!(
        message.contains("HumanNear") && message.contains("GoHome"),
        "{message}"
    );
    assert!(
        shown.starts_with(&format!("robot.ron:{line}:{column}: ")),
        "{shown}"
    );
}

#[test]
fn syntax_errors_carry_line_and_column() {
    // A missing comma between two children.
    let text = ROBOT_TREE.replacen("Action(Pick),", "Action(Pick)", 1);
    let (position, _, shown) = error(&text);
    let (line, _) = where_is(&text, "Action(Transport)");
    assert_eq!(position.map(|p| p.0), Some(line), "{shown}");

    // An unknown node type.
    let text = ROBOT_TREE.replace("MemorylessSelector", "ReactiveFallback");
    let (position, message, shown) = error(&text);
    assert_eq!(
        position,
        Some(where_is(&text, "ReactiveFallback([")),
        "{shown}"
    );
    assert!(message.contains("ReactiveFallback"), "{message}");

    // Cut short.
    let text = &ROBOT_TREE[..ROBOT_TREE.len() - 4];
    let (position, _, shown) = error(text);
    assert!(position.is_some(), "{shown}");

    // Empty.
    let (position, _, shown) = error("");
    assert!(position.is_some(), "{shown}");
}

#[test]
fn what_bonsai_would_panic_or_hang_on_is_rejected_with_its_position() {
    let cases = [
        (
            "Sequence([Action(Pick), MemorylessSequence([])])",
            "MemorylessSequence",
            "at least one child",
        ),
        ("Select([])", "Select", "at least one child"),
        (
            "Race([Action(Pick), WhenAll([])])",
            "WhenAll",
            "at least one child",
        ),
        (
            "Select([While(WaitForever, [Action(Pick)])])",
            "While",
            "not allowed",
        ),
        (
            "WhileAll(Action(HasDueTask), [Action(Pick)])",
            "WhileAll",
            "not allowed",
        ),
        (
            "Sequence([Wait(1.0), Wait(-1.0)])",
            "Wait(-",
            "Wait seconds -1 is out of range [0, 86400] s",
        ),
        (
            "Timeout(inf, Action(Pick))",
            "Timeout",
            "Timeout seconds inf is out of range [0, 86400] s",
        ),
        (
            "Sequence([Wait(86400.0), Wait(1e300)])",
            "Wait(1e300",
            "Wait seconds 1e300 is out of range [0, 86400] s",
        ),
    ];
    for (text, at, why) in cases {
        let (position, message, shown) = error(text);
        assert_eq!(position, Some(where_is(text, at)), "{text}: {shown}");
        assert!(message.contains(why), "{text}: {message}");
    }
    // Positions also when the tree spans lines and has comments.
    let text = ROBOT_TREE.replace(
        "Action(HumanNear),\n        Action(Evade),",
        "/* Sequence([]) */ Action(HumanNear),\n        Sequence([]), // Select([])",
    );
    let (position, _, shown) = error(&text);
    assert_eq!(position, Some(where_is(&text, "Sequence([]),")), "{shown}");
}

#[test]
fn non_ascii_text_before_an_error_is_placed_by_characters_not_bytes() {
    // The position scan steps through comments and strings byte by byte; it must not slice
    // the text inside a multi-byte character (it used to panic).
    for text in [
        "/* Tür für Kühe — 😀 */ MemorylessSelector([])",
        "// é\nMemorylessSelector([])",
        "/* ü /* nested ö */ ä */ MemorylessSelector([])",
        "MemorylessSequence([Action(Pick), /* ß */ Select([])])",
    ] {
        let (position, message, shown) = error(text);
        let at = if text.contains("Select([])") && text.starts_with("MemorylessSequence") {
            "Select([])"
        } else {
            "MemorylessSelector"
        };
        assert_eq!(position, Some(where_is(text, at)), "{text}: {shown}");
        assert!(message.contains("at least one child"), "{text}: {message}");
    }
    // A string with a backslash escape before a multi-byte character (RON's parser rejects
    // the string, and the message keeps its place).
    let text = "MemorylessSelector([Action(\"\\é\")])";
    let (position, _, shown) = error(text);
    assert!(position.is_some(), "{shown}");
}

#[test]
fn a_missing_file_is_named() {
    let e = RobotTree::load(std::path::Path::new("/nonexistent/robot.ron")).expect_err("missing");
    assert_eq!(e.position, None);
    assert!(
        e.to_string()
            .starts_with("/nonexistent/robot.ron: cannot read"),
        "{e}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Cutting any piece out of the robot's tree never panics, in loading or in ticking.
    #[test]
    fn damaged_files_never_panic(start in 0usize..ROBOT_TREE.len(), len in 0usize..40,
                                 human in proptest::collection::vec(any::<bool>(), 20)) {
        let end = (start + len).min(ROBOT_TREE.len());
        let text = format!("{}{}", &ROBOT_TREE[..start], &ROBOT_TREE[end..]);
        match RobotTree::from_str(&text, "cut.ron") {
            Err(e) => prop_assert!(e.to_string().starts_with("cut.ron")),
            Ok(mut tree) => {
                let mut cell = Cell::new(2);
                let mut bb = with_tasks(&[0, 1]);
                for near in human {
                    bb.human_near = near;
                    step(&mut tree, &mut cell, &mut bb);
                }
            }
        }
    }

    /// Whatever happens, every halt is of an action that answered Running on the tick before,
    /// and was not ticked on the tick of the halt.
    #[test]
    fn halts_only_what_was_running_and_abandoned(
        script in proptest::collection::vec((any::<bool>(), any::<bool>(), 0u8..4), 1..60),
    ) {
        let mut tree = RobotTree::default_robot();
        let mut cell = Cell::new(2);
        let mut bb = Blackboard::new();
        let mut next_task = 0;
        let mut running_before: Vec<Action> = Vec::new();
        for (near, area, push) in script {
            bb.human_near = near;
            cell.area_free = area;
            if push == 0 {
                bb.push_due(DueTask::new(next_task, None));
                next_task += 1;
            }
            step(&mut tree, &mut cell, &mut bb);
            for &h in tree.halted() {
                prop_assert!(running_before.contains(&h));
                prop_assert!(!tree.trace().iter().any(|t| t.leaf == Leaf::Action(h)));
            }
            for &r in &running_before {
                let ticked = tree.trace().iter().any(|t| t.leaf == Leaf::Action(r));
                prop_assert_eq!(ticked, !tree.halted().contains(&r));
            }
            running_before = tree.running_actions().to_vec();
        }
    }
}

// ---- the blackboard's FIFO --------------------------------------------------------------

#[derive(Clone, Debug)]
enum Op {
    Push(usize),
    Finish,
    Withdraw(usize),
    Requeue(usize),
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        3 => (0usize..8).prop_map(Op::Push),
        2 => Just(Op::Finish),
        1 => (0usize..8).prop_map(Op::Withdraw),
        1 => (0usize..8).prop_map(Op::Requeue),
    ]
}

proptest! {
    /// The queue behaves as a list model: push appends new tasks, finish pops the front,
    /// withdraw removes, requeue appends a finished task; no task is ever queued twice.
    #[test]
    fn due_tasks_are_first_in_first_out(ops in proptest::collection::vec(op(), 0..80)) {
        let mut bb = Blackboard::new();
        let mut queue: Vec<usize> = Vec::new();
        let mut finished: Vec<usize> = Vec::new();
        for op in ops {
            match op {
                Op::Push(t) => {
                    let new = !queue.contains(&t);
                    prop_assert_eq!(bb.push_due(DueTask::new(t, None)), new);
                    if new { queue.push(t); }
                }
                Op::Finish => {
                    let front = (!queue.is_empty()).then(|| queue.remove(0));
                    prop_assert_eq!(bb.finish_current().map(|d| d.task), front);
                    finished.extend(front);
                }
                Op::Withdraw(t) => {
                    let at = queue.iter().position(|&q| q == t);
                    prop_assert_eq!(bb.withdraw(t).map(|d| d.task), at.map(|i| queue.remove(i)));
                }
                Op::Requeue(t) => {
                    let at = finished.iter().rposition(|&f| f == t);
                    prop_assert_eq!(bb.requeue(t), at.is_some());
                    if let Some(i) = at {
                        finished.remove(i);
                        queue.push(t);
                    }
                }
            }
            let got: Vec<usize> = bb.due().map(|d| d.task).collect();
            prop_assert_eq!(&got, &queue);
            prop_assert_eq!(bb.current().map(|d| d.task), queue.first().copied());
            let got: Vec<usize> = bb.finished().iter().map(|d| d.task).collect();
            prop_assert_eq!(&got, &finished);
        }
    }
}

// ---- the BehaviorTree.CPP v4 XML form ----------------------------------------------------

mod xml {
    use super::*;
    use tandem::bt::{ROBOT_TREE_XML, xml::tree_nodes_model};

    fn xml_error(text: &str) -> (Option<(usize, usize)>, String) {
        let e = RobotTree::from_xml(text, "robot.xml").expect_err("should be rejected");
        let shown = e.to_string();
        match e.position {
            Some(p) => {
                assert!(
                    shown.starts_with(&format!("robot.xml:{}:{}: ", p.line, p.column)),
                    "{shown}"
                );
                (Some((p.line, p.column)), e.message)
            }
            None => (None, e.message),
        }
    }

    #[test]
    fn the_xml_tree_is_the_ron_tree() {
        let xml = RobotTree::from_xml(ROBOT_TREE_XML, "robot.xml").expect("the XML loads");
        let ron = RobotTree::from_str(ROBOT_TREE, "robot.ron").expect("the RON loads");
        assert_eq!(xml.behavior(), ron.behavior());
        // And the XML is what runs by default.
        assert_eq!(RobotTree::default_robot().behavior(), xml.behavior());
    }

    #[test]
    fn the_asset_on_disk_is_the_embedded_xml_and_load_picks_the_form_by_extension() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/bt");
        let xml = RobotTree::load(&dir.join("robot.xml")).expect("loads");
        let ron = RobotTree::load(&dir.join("robot.ron")).expect("loads");
        assert_eq!(xml.behavior(), ron.behavior());
        assert_eq!(
            std::fs::read_to_string(dir.join("robot.xml")).expect("reads"),
            ROBOT_TREE_XML
        );
    }

    #[test]
    fn the_file_carries_the_node_model_the_code_has() {
        let model = tree_nodes_model();
        assert!(
            ROBOT_TREE_XML.contains(&model),
            "assets/bt/robot.xml should hold this <TreeNodesModel>:\n{model}"
        );
        // Groot2 needs every leaf modelled, with the ports the tree remaps.
        for leaf in Leaf::all() {
            assert!(model.contains(&format!("ID=\"{leaf}\"")), "{leaf}");
        }
        assert!(
            model.contains("<input_port name=\"task\" type=\"DueTask\" default=\"{due_task}\"")
        );
        assert!(model.contains("<inout_port name=\"task\""));
    }

    #[test]
    fn the_xml_tree_reacts_like_the_ron_tree() {
        // The same scripted cell, ticked through both trees with a human arriving mid-task:
        // every call into the skills is the same.
        let run = |mut tree: RobotTree| {
            let mut cell = Cell::new(3);
            let mut bb = with_tasks(&[0, 1]);
            for i in 0..60 {
                bb.human_near = (10..16).contains(&i);
                step(&mut tree, &mut cell, &mut bb);
            }
            cell.log
        };
        let xml = run(RobotTree::from_xml(ROBOT_TREE_XML, "x").expect("loads"));
        let ron = run(RobotTree::from_str(ROBOT_TREE, "r").expect("loads"));
        assert!(xml.len() > 60, "{xml:?}");
        assert_eq!(xml, ron);
        assert!(
            xml.iter().any(|(_, c)| matches!(c, Call::Halt(_))),
            "{xml:?}"
        );
    }

    #[test]
    fn btcpp_nodes_map_to_bonsai_nodes() {
        use tandem::bt::Behavior as B;
        let text = r#"<root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main">
            <Fallback>
              <Sequence name="s">
                <Condition ID="HasDueTask"/>
                <Timeout msec="1500"><Action ID="Pick"/></Timeout>
                <SubTree ID="Rest" _autoremap="true"/>
              </Sequence>
              <IfThenElse><HumanNear/><Evade/><Inverter><ForceSuccess><GoHome/></ForceSuccess></Inverter></IfThenElse>
              <Sleep msec="250"/>
            </Fallback>
          </BehaviorTree>
          <BehaviorTree ID="Rest"><ReactiveSequence><Place/><Retreat/></ReactiveSequence></BehaviorTree>
        </root>"#;
        let tree = RobotTree::from_xml(text, "t.xml").expect("loads");
        let leaf = |l: Leaf| B::Action(l);
        let expected = B::Select(vec![
            B::Sequence(vec![
                leaf(Leaf::Condition(Condition::HasDueTask)),
                B::Timeout(1.5, Box::new(leaf(Leaf::Action(Pick)))),
                B::MemorylessSequence(vec![leaf(Leaf::Action(Place)), leaf(Leaf::Action(Retreat))]),
            ]),
            B::If(
                Box::new(leaf(Leaf::Condition(Condition::HumanNear))),
                Box::new(leaf(Leaf::Action(Evade))),
                Box::new(B::Invert(Box::new(B::AlwaysSucceed(Box::new(leaf(
                    Leaf::Action(GoHome),
                )))))),
            ),
            B::Wait(0.25),
        ]);
        assert_eq!(tree.behavior(), &expected);
    }

    #[test]
    fn bad_xml_is_rejected_with_line_column_and_reason() {
        let at = |text: &str, needle: &str| Some(where_is(text, needle));
        let cases: Vec<(String, &str, &str)> = vec![
            // Not well-formed: the closing tag is missing its element.
            (
                ROBOT_TREE_XML.replacen("</ReactiveSequence>", "</ReactiveSequenc>", 1),
                "</ReactiveSequenc>",
                "not well-formed",
            ),
            (
                ROBOT_TREE_XML.replace("<Transport task", "<Teleport task"),
                "<Teleport",
                "unknown node `Teleport`",
            ),
            (
                ROBOT_TREE_XML.replace("BTCPP_format=\"4\"", "BTCPP_format=\"3\""),
                "3\" main",
                "only format 4",
            ),
            (
                ROBOT_TREE_XML.replace("<Pick task=\"{due_task}\"/>", "<Pick task=\"{job}\"/>"),
                "{job}",
                "write task=\"{due_task}\"",
            ),
            (
                ROBOT_TREE_XML.replace("<Evade/>", "<Evade speed=\"2\"/>"),
                "speed=",
                "no port or attribute `speed`",
            ),
            (
                ROBOT_TREE_XML.replace("<GoHome/>", "<GoHome _skipIf=\"x\"/>"),
                "_skipIf",
                "scripted",
            ),
            (
                ROBOT_TREE_XML.replace("<GoHome/>", "<Sequence/>"),
                "<Sequence/>",
                "at least one child",
            ),
            (
                ROBOT_TREE_XML.replace("<GoHome/>", "<Timeout msec=\"-5\"><GoHome/></Timeout>"),
                "-5",
                "whole number",
            ),
            (
                ROBOT_TREE_XML.replace("<GoHome/>", "<Condition ID=\"GoHome\"/>"),
                "<Condition ID=\"GoHome\"/>",
                "is an action",
            ),
            (
                ROBOT_TREE_XML.replace(
                    "main_tree_to_execute=\"Robot\"",
                    "main_tree_to_execute=\"Main\"",
                ),
                "Main\"",
                "no BehaviorTree with that ID",
            ),
            (
                ROBOT_TREE_XML.replace("<GoHome/>", "<SubTree ID=\"Robot\"/>"),
                "<SubTree",
                "includes itself",
            ),
            (
                ROBOT_TREE_XML.replace("<Action ID=\"GoHome\"/>", "<Action ID=\"Fly\"/>"),
                "<Action ID=\"Fly\"/>",
                "not a leaf of the robot",
            ),
            (
                ROBOT_TREE_XML
                    .replace(
                        "<input_port name=\"human_near\"",
                        "<output_port name=\"human_near\"",
                    )
                    .replacen("</input_port>", "</output_port>", 1),
                "<output_port",
                "is an input_port",
            ),
        ];
        for (text, needle, why) in &cases {
            let (position, message) = xml_error(text);
            assert_eq!(position, at(text, needle), "{why}: {message}");
            assert!(message.contains(why), "{why}: {message}");
        }
        // Empty, cut short, not BehaviorTree.CPP at all: an error with a position, no panic.
        for text in [
            "",
            "<",
            &ROBOT_TREE_XML[..ROBOT_TREE_XML.len() / 2],
            "<tree/>",
        ] {
            let (position, _) = xml_error(text);
            assert!(position.is_some(), "{text:?}");
        }
        // Nesting past the limit is refused before anything recurses deeply.
        let deep = format!(
            "<root BTCPP_format=\"4\"><BehaviorTree ID=\"T\">{}<GoHome/>{}</BehaviorTree></root>",
            "<Inverter>".repeat(500),
            "</Inverter>".repeat(500)
        );
        let (_, message) = xml_error(&deep);
        assert!(message.contains("deeper than"), "{message}");
    }
}
