//! The robot's behavior tree, on the bonsai-bt engine.
//!
//! As in BehaviorTree.CPP the tree, its leaves and the blackboard are kept apart:
//! - the tree is data: a bonsai [`Behavior`] over our [`Leaf`] vocabulary, read from
//!   BehaviorTree.CPP v4 XML ([`xml`]; `assets/bt/robot.xml`, embedded as [`ROBOT_TREE_XML`],
//!   the default, which Groot2 opens) or from bonsai's own RON (`assets/bt/robot.ron`,
//!   embedded as [`ROBOT_TREE`], the same tree);
//! - the leaves are the [`Condition`] and [`Action`] enums ([`nodes`]); what they do is the
//!   robot side's [`Skills`] implementation, the only thing this module knows about the robot;
//! - the [`Blackboard`] ([`blackboard`]) is owned by the caller and lent to each tick.
//!
//! # Reactivity in bonsai terms
//!
//! bonsai's `Select` and `Sequence` keep memory: a running child is resumed on the next tick and
//! the children before it are not looked at again, so a `Select` whose work branch is running
//! would never re-check `HumanNear`. bonsai 0.14 also has memoryless variants,
//! `Select(..).memory(false)` and `Sequence(..).memory(false)`, spelled `MemorylessSelector` and
//! `MemorylessSequence` in the file: they walk their children from the first one on every tick,
//! rebuilding each child's state as they go. The robot tree is a `MemorylessSelector` of
//! `MemorylessSequence`s, so every tick evaluates `HumanNear` first, then `HasDueTask`, then
//! walks the work steps from `Pick`.
//!
//! That is more reactive than BehaviorTree.CPP's `ReactiveFallback`, which keeps the running
//! branch's memory while it stays selected: here nothing below the root remembers progress
//! between ticks. The leaves carry it instead. Each action answers `Success` at once when its
//! effect already holds in the world (the block is in the gripper, so `Pick` succeeds), so the
//! walk passes the done steps and reaches the step under way. That is the same restartability a
//! resume after an interruption needs anyway; here it is exercised on every tick.
//!
//! bonsai has no halt: an abandoned child's state is simply dropped. [`RobotTree::tick`] adds
//! halts by bookkeeping. It records which actions answered `Running`; an action that was
//! running on the previous tick and is not ticked at all on this one was abandoned, and gets
//! exactly one [`Skills::halt`], at the end of the tick (after the newly chosen leaf has been
//! ticked, as BehaviorTree.CPP's reactive nodes halt after ticking the new child). So `halt`
//! must stop what that action started (its trajectory), not blindly whatever the arm is doing.

pub mod blackboard;
pub mod nodes;
pub mod xml;

use std::fmt;
use std::path::Path;

pub use bonsai_bt::Behavior;
use bonsai_bt::{ActionArgs, BT, Event, Status, UpdateArgs};

pub use self::blackboard::{Blackboard, DueTask};
pub use self::nodes::{Action, Condition, Leaf, LeafStatus, Skills};
use tandem_core::task::file::Position;

/// The robot's tree in RON, embedded so the binary works from any directory. The same tree as
/// [`ROBOT_TREE_XML`] (a test holds them equal); the XML is the one that runs.
pub const ROBOT_TREE: &str = include_str!("../../../../assets/bt/robot.ron");

/// The name [`ROBOT_TREE`] has in messages.
pub const ROBOT_TREE_ORIGIN: &str = "assets/bt/robot.ron";

/// The robot's tree in BehaviorTree.CPP v4 XML: the one [`RobotTree::default_robot`] runs.
pub const ROBOT_TREE_XML: &str = include_str!("../../../../assets/bt/robot.xml");

/// The name [`RobotTree::default_robot`] gives [`ROBOT_TREE_XML`] in messages.
pub const ROBOT_TREE_XML_ORIGIN: &str = "assets/bt/robot.xml";

/// A tree file that cannot be used. `Display` gives `FILE:LINE:COL: problem`, or
/// `FILE: problem` when no position is known.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct TreeError {
    pub origin: String,
    pub position: Option<Position>,
    pub message: String,
}

impl fmt::Display for TreeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.position {
            Some(p) => write!(
                f,
                "{}:{}:{}: {}",
                self.origin, p.line, p.column, self.message
            ),
            None => write!(f, "{}: {}", self.origin, self.message),
        }
    }
}

/// One leaf ticked during a tick, with its answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LeafTick {
    pub leaf: Leaf,
    pub status: LeafStatus,
}

/// A loaded, validated tree and its execution state.
#[derive(Clone, Debug)]
pub struct RobotTree {
    behavior: Behavior<Leaf>,
    bt: BT<Leaf, ()>,
    running: Vec<Action>,
    halted: Vec<Action>,
    trace: Vec<LeafTick>,
    status: Option<LeafStatus>,
}

impl RobotTree {
    /// The robot's tree ([`ROBOT_TREE_XML`]).
    pub fn default_robot() -> Self {
        Self::from_xml(ROBOT_TREE_XML, ROBOT_TREE_XML_ORIGIN)
            .expect("the embedded robot tree is valid (tested)")
    }

    /// Read and validate a tree file: BehaviorTree.CPP XML when its name ends in `.xml`, RON
    /// otherwise.
    pub fn load(path: &Path) -> Result<Self, TreeError> {
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("xml"))
        {
            let (text, origin) = read_tree(path)?;
            return Self::from_xml(&text, &origin);
        }
        Self::load_ron(path)
    }

    /// Parse and validate BehaviorTree.CPP v4 XML `text` ([`xml`]); `origin` names it in errors.
    pub fn from_xml(text: &str, origin: &str) -> Result<Self, TreeError> {
        let behavior = xml::parse(text, origin)?;
        // The XML reader refuses what it cannot map, but the rules bonsai needs (no empty
        // composite, finite waits) are checked once, here, for both forms.
        Self::from_behavior(behavior, origin)
    }

    /// Read and validate a RON tree file.
    pub fn load_ron(path: &Path) -> Result<Self, TreeError> {
        let (text, origin) = read_tree(path)?;
        Self::from_str(&text, &origin)
    }

    /// Parse and validate RON `text`; `origin` names it in errors (usually the file path).
    pub fn from_str(text: &str, origin: &str) -> Result<Self, TreeError> {
        let behavior: Behavior<Leaf> = ron::from_str(text).map_err(|e| TreeError {
            origin: origin.to_string(),
            position: Some(Position {
                line: e.span.start.line,
                column: e.span.start.col,
            }),
            message: e.code.to_string(),
        })?;
        Self::new(behavior).map_err(|invalid| TreeError {
            origin: origin.to_string(),
            position: node_positions(text)
                .get(invalid.node)
                .filter(|(name, _)| *name == invalid.variant)
                .map(|&(_, p)| p),
            message: invalid.message,
        })
    }

    /// A tree built in code; validated like a file.
    pub fn from_behavior(behavior: Behavior<Leaf>, origin: &str) -> Result<Self, TreeError> {
        Self::new(behavior).map_err(|invalid| TreeError {
            origin: origin.to_string(),
            position: None,
            message: invalid.message,
        })
    }

    fn new(behavior: Behavior<Leaf>) -> Result<Self, Invalid> {
        validate(&behavior, &mut 0)?;
        Ok(RobotTree {
            bt: BT::new(behavior.clone(), ()),
            behavior,
            running: Vec::new(),
            halted: Vec::new(),
            trace: Vec::new(),
            status: None,
        })
    }

    /// Tick the tree once, `dt` seconds after the previous tick, and issue the halts owed.
    ///
    /// The tree runs forever: once the root answers `Success` or `Failure`, the next tick starts
    /// it afresh. Every leaf ticked sees the whole `dt`.
    pub fn tick(&mut self, skills: &mut dyn Skills, bb: &mut Blackboard, dt: f64) -> LeafStatus {
        if self.bt.is_finished() {
            self.bt.reset_bt();
        }
        self.trace.clear();
        self.halted.clear();
        let trace = &mut self.trace;
        let event: Event = UpdateArgs { dt }.into();
        let mut leaf = |args: ActionArgs<Event, Leaf>, _: &mut ()| {
            let status = match *args.action {
                Leaf::Condition(c) => LeafStatus::from(skills.check(c, bb)),
                Leaf::Action(a) => skills.act(a, bb, args.dt),
            };
            trace.push(LeafTick {
                leaf: *args.action,
                status,
            });
            match status {
                LeafStatus::Running => (Status::Running, 0.0),
                done => (done.into(), args.dt),
            }
        };
        let (status, _) = self
            .bt
            .tick(&event, &mut leaf)
            .expect("bonsai ticks any tree that has not finished, and a finished one was reset");
        let status = LeafStatus::from(status);

        // Halt what was running and is no longer reached.
        for &a in &self.running {
            let ticked = self.trace.iter().any(|t| t.leaf == Leaf::Action(a));
            if !ticked && !self.halted.contains(&a) {
                self.halted.push(a);
            }
        }
        let mut running = Vec::new();
        for t in &self.trace {
            if let (Leaf::Action(a), LeafStatus::Running) = (t.leaf, t.status)
                && !running.contains(&a)
            {
                running.push(a);
            }
        }
        if status != LeafStatus::Running {
            // The root finished while a parallel branch still ran: the restart abandons it.
            for &a in &running {
                if !self.halted.contains(&a) {
                    self.halted.push(a);
                }
            }
            running.clear();
        }
        for &a in &self.halted {
            skills.halt(a, bb);
        }
        self.running = running;
        self.status = Some(status);
        status
    }

    /// The actions that answered `Running` on the last tick, in tick order (one, unless the tree
    /// has parallel nodes).
    pub fn running_actions(&self) -> &[Action] {
        &self.running
    }

    /// The first action that answered `Running` on the last tick.
    pub fn running_action(&self) -> Option<Action> {
        self.running.first().copied()
    }

    /// The actions halted at the end of the last tick.
    pub fn halted(&self) -> &[Action] {
        &self.halted
    }

    /// The leaves ticked on the last tick, in order, with their answers: the path the tick
    /// took through the tree, for display.
    pub fn trace(&self) -> &[LeafTick] {
        &self.trace
    }

    /// The root's answer on the last tick (`None` before the first).
    pub fn status(&self) -> Option<LeafStatus> {
        self.status
    }

    /// The tree as loaded.
    pub fn behavior(&self) -> &Behavior<Leaf> {
        &self.behavior
    }

    /// The tree as RON (comments are not kept).
    pub fn to_ron(&self) -> String {
        let config = ron::ser::PrettyConfig::new().indentor("    ".to_string());
        ron::ser::to_string_pretty(&self.behavior, config)
            .expect("a Behavior<Leaf> has no maps or non-string keys, so RON can write it")
    }
}

/// A rule broken by the `node`-th node of the tree (pre-order), a `variant`.
struct Invalid {
    node: usize,
    variant: &'static str,
    message: String,
}

/// The name a `Behavior` variant has in RON.
fn variant_name(b: &Behavior<Leaf>) -> &'static str {
    match b {
        Behavior::Wait(_) => "Wait",
        Behavior::WaitForever => "WaitForever",
        Behavior::Action(_) => "Action",
        Behavior::Invert(_) => "Invert",
        Behavior::AlwaysSucceed(_) => "AlwaysSucceed",
        Behavior::Timeout(..) => "Timeout",
        Behavior::Select(_) => "Select",
        Behavior::If(..) => "If",
        Behavior::Sequence(_) => "Sequence",
        Behavior::MemorylessSequence(_) => "MemorylessSequence",
        Behavior::MemorylessSelector(_) => "MemorylessSelector",
        Behavior::While(..) => "While",
        Behavior::WhileAll(..) => "WhileAll",
        Behavior::WhenAll(_) => "WhenAll",
        Behavior::WhenAny(_) => "WhenAny",
        Behavior::After(_) => "After",
        Behavior::Race(_) => "Race",
    }
}

/// Every `Behavior` variant name.
const VARIANTS: [&str; 17] = [
    "Wait",
    "WaitForever",
    "Action",
    "Invert",
    "AlwaysSucceed",
    "Timeout",
    "Select",
    "If",
    "Sequence",
    "MemorylessSequence",
    "MemorylessSelector",
    "While",
    "WhileAll",
    "WhenAll",
    "WhenAny",
    "After",
    "Race",
];

/// Check what bonsai would panic or hang on. `next` is the pre-order index of `b`.
fn validate(b: &Behavior<Leaf>, next: &mut usize) -> Result<(), Invalid> {
    let node = *next;
    *next += 1;
    let variant = variant_name(b);
    let invalid = |message: String| Invalid {
        node,
        variant,
        message,
    };
    let seconds = |t: f64| {
        tandem_core::limits::TREE_SECONDS
            .check(&format!("{variant} seconds"), t)
            .map(|_| ())
            .map_err(|e| invalid(e.to_string()))
    };
    match b {
        Behavior::Action(_) | Behavior::WaitForever => Ok(()),
        Behavior::Wait(t) => seconds(*t),
        Behavior::Timeout(t, child) => {
            seconds(*t)?;
            validate(child, next)
        }
        Behavior::Invert(child) | Behavior::AlwaysSucceed(child) => validate(child, next),
        Behavior::If(condition, then, otherwise) => {
            validate(condition, next)?;
            validate(then, next)?;
            validate(otherwise, next)
        }
        Behavior::While(..) | Behavior::WhileAll(..) => Err(invalid(format!(
            "{variant} is not allowed: bonsai repeats its body within one tick for as long as \
             the body succeeds, and restartable leaves succeed at once, so the tick would never \
             end (the tree is restarted after it finishes anyway)"
        ))),
        Behavior::Select(children)
        | Behavior::Sequence(children)
        | Behavior::MemorylessSequence(children)
        | Behavior::MemorylessSelector(children)
        | Behavior::WhenAll(children)
        | Behavior::WhenAny(children)
        | Behavior::After(children)
        | Behavior::Race(children) => {
            if children.is_empty() {
                return Err(invalid(format!("{variant} needs at least one child")));
            }
            children.iter().try_for_each(|c| validate(c, next))
        }
    }
}

/// The `Behavior` variant names in `text`, in order, with their positions: the k-th is the
/// k-th node of the parsed tree in pre-order. Comments, strings and numbers are skipped; this is
/// only used to place validation errors, which fall back to no position if it disagrees.
fn node_positions(text: &str) -> Vec<(&str, Position)> {
    let mut found = Vec::new();
    // Bytes, not `&text[i..]`: `i` steps one byte at a time through comments and other text,
    // and may stand inside a multi-byte character there (slicing a str at it panics). Every
    // word taken below starts and ends at an ASCII byte, so its slice is safe.
    let bytes = text.as_bytes();
    let at = |i: usize, s: &[u8]| bytes[i..].starts_with(s);
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        if at(i, b"//") {
            i = bytes[i..]
                .iter()
                .position(|&b| b == b'\n')
                .map_or(bytes.len(), |n| i + n);
        } else if at(i, b"/*") {
            // RON block comments nest.
            let mut depth = 0usize;
            while i < bytes.len() {
                if at(i, b"/*") {
                    depth += 1;
                    i += 2;
                } else if at(i, b"*/") {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if c == b'"' {
            i += 1;
            while i < bytes.len() && bytes[i] != b'"' {
                i += if bytes[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
        } else if c.is_ascii_alphabetic() || c == b'_' {
            let start = i;
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            let word = &text[start..i];
            if let Some(&name) = VARIANTS.iter().find(|&&v| v == word) {
                found.push((name, Position::of_offset(text, start)));
            }
        } else if c.is_ascii_digit() {
            // Numbers such as 1e3 or 0x1F: skip the whole token, so no identifier starts in it.
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || b"._".contains(&bytes[i]))
            {
                i += 1;
            }
        } else {
            i += 1;
        }
    }
    found
}

/// A tree file's text and the name its errors give it (the path).
fn read_tree(path: &Path) -> Result<(String, String), TreeError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| TreeError {
        origin: origin.clone(),
        position: None,
        message: format!("cannot read: {e}"),
    })?;
    Ok((text, origin))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_tree_is_valid_and_round_trips() {
        let tree = RobotTree::default_robot();
        let again = RobotTree::from_str(&tree.to_ron(), "again").expect("re-reads");
        assert_eq!(again.behavior(), tree.behavior());
    }

    #[test]
    fn leaf_names_are_not_behavior_names() {
        for leaf in Leaf::all() {
            assert!(!VARIANTS.contains(&leaf.name()), "{leaf}");
            assert_eq!(Leaf::from_name(leaf.name()), Some(leaf));
        }
    }

    #[test]
    fn every_variant_is_listed() {
        let leaf = || Box::new(Behavior::Action(Leaf::Action(Action::Pick)));
        let all = [
            Behavior::Wait(1.0),
            Behavior::WaitForever,
            *leaf(),
            Behavior::Invert(leaf()),
            Behavior::AlwaysSucceed(leaf()),
            Behavior::Timeout(1.0, leaf()),
            Behavior::Select(vec![]),
            Behavior::If(leaf(), leaf(), leaf()),
            Behavior::Sequence(vec![]),
            Behavior::MemorylessSequence(vec![]),
            Behavior::MemorylessSelector(vec![]),
            Behavior::While(leaf(), vec![]),
            Behavior::WhileAll(leaf(), vec![]),
            Behavior::WhenAll(vec![]),
            Behavior::WhenAny(vec![]),
            Behavior::After(vec![]),
            Behavior::Race(vec![]),
        ];
        let names: Vec<_> = all.iter().map(variant_name).collect();
        assert_eq!(names, VARIANTS);
        for b in &all {
            let text = ron::to_string(b).expect("writes");
            assert!(text.starts_with(variant_name(b)), "{text}");
        }
    }

    #[test]
    fn bonsai_while_spins_inside_one_tick_while_its_body_succeeds() {
        // Why `validate` rejects While: a body that succeeds at once is repeated within the same
        // tick until it fails (here: forced after 1000 calls), never answering Running.
        let mut bt = BT::new(
            Behavior::While(
                Box::new(Behavior::WaitForever),
                vec![Behavior::Action(Leaf::Action(Action::Pick))],
            ),
            (),
        );
        let mut calls = 0;
        let event: Event = UpdateArgs { dt: 0.1 }.into();
        let result = bt.tick(&event, &mut |args: ActionArgs<Event, Leaf>, _: &mut ()| {
            calls += 1;
            if calls < 1000 {
                (Status::Success, args.dt)
            } else {
                (Status::Failure, args.dt)
            }
        });
        assert_eq!(result.map(|r| r.0), Some(Status::Failure));
        assert_eq!(calls, 1000);
    }

    #[test]
    fn node_positions_follow_pre_order_and_skip_comments() {
        let text = "// Select(\n/* Race( /* nested */ */ MemorylessSelector([\n  Action(Pick), // Wait\n  Wait(1e3),\n])";
        let found: Vec<_> = node_positions(text)
            .into_iter()
            .map(|(n, p)| (n, p.line, p.column))
            .collect();
        assert_eq!(
            found,
            [
                ("MemorylessSelector", 2, 26),
                ("Action", 3, 3),
                ("Wait", 4, 3)
            ]
        );
    }
}
