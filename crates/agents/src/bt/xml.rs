//! The robot's tree in BehaviorTree.CPP v4 XML, the form Groot2 edits and Nav2 uses, read into
//! the same bonsai [`Behavior`] the RON form gives.
//!
//! What is read:
//!
//! | XML (BTCPP_format 4) | bonsai |
//! |---|---|
//! | `ReactiveFallback` | `MemorylessSelector` (`Select(..).memory(false)`) |
//! | `ReactiveSequence` | `MemorylessSequence` |
//! | `Fallback` | `Select` (resumes its running child) |
//! | `Sequence` | `Sequence` (resumes its running child) |
//! | `Inverter` | `Invert` |
//! | `ForceSuccess` | `AlwaysSucceed` |
//! | `Timeout msec="N"` | `Timeout(N / 1000 s)` |
//! | `Sleep msec="N"` | `Wait(N / 1000 s)` |
//! | `IfThenElse` (three children) | `If` |
//! | `SubTree ID="X"` | the tree `X` of the same file, inlined |
//! | `<Pick/>`, `<Action ID="Pick"/>`, `<Condition ID="HumanNear"/>` | the leaf |
//!
//! BehaviorTree.CPP's reactive nodes keep the running child's memory while it stays selected;
//! bonsai's memoryless ones do not (see [`super`]). Our leaves are restartable, so for this tree
//! the two behave alike; the mapping above is the closest bonsai has.
//!
//! Ports: a leaf that reads the blackboard declares it as a port ([`ports`]), and a leaf element
//! may remap the port to a blackboard entry (`task="{due_task}"`). Our skills read fixed entries
//! of the typed [`super::Blackboard`], so a remapping is checked, not followed: it must name the
//! entry the skill reads, and anything else is an error that says which entry that is.
//! BehaviorTree.CPP's scripting attributes (`_skipIf`, `_while`, ...) and port values that are
//! not remappings are rejected rather than ignored.
//!
//! Every error carries the line and column of the element or attribute at fault.

use std::collections::BTreeMap;

use bonsai_bt::Behavior;
use roxmltree::{Document, Node};

use super::nodes::{Condition, Leaf};
use super::{Action, TreeError};
use tandem_core::task::file::Position;

/// Nesting deeper than this is refused, so that no recursion here or in bonsai can overflow
/// the stack on a hostile file. The robot's tree is three levels deep.
const MAX_DEPTH: usize = 64;

/// A port's direction, as `<TreeNodesModel>` spells it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    Input,
    Output,
    InOut,
}

impl Direction {
    /// The element name in `<TreeNodesModel>`.
    pub fn element(self) -> &'static str {
        match self {
            Direction::Input => "input_port",
            Direction::Output => "output_port",
            Direction::InOut => "inout_port",
        }
    }
}

/// A blackboard port of a leaf: its name, its direction and the entry the skill reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Port {
    pub name: &'static str,
    pub direction: Direction,
    /// The blackboard entry behind it (without braces).
    pub entry: &'static str,
    pub type_name: &'static str,
    pub description: &'static str,
}

/// The blackboard entry of the due-task queue's head ([`super::Blackboard::current`]).
pub const DUE_TASK: &str = "due_task";
/// The blackboard entry of [`super::Blackboard::human_near`].
pub const HUMAN_NEAR: &str = "human_near";

const TASK_IN: Port = Port {
    name: "task",
    direction: Direction::Input,
    entry: DUE_TASK,
    type_name: "DueTask",
    description: "the task being worked (the head of the due queue)",
};

/// The ports of `leaf`: what it reads from (or writes to) the blackboard.
pub fn ports(leaf: Leaf) -> &'static [Port] {
    match leaf {
        Leaf::Condition(Condition::HumanNear) => &[Port {
            name: "human_near",
            direction: Direction::Input,
            entry: HUMAN_NEAR,
            type_name: "bool",
            description: "the human is in the shared area or too close",
        }],
        Leaf::Condition(Condition::HasDueTask) => &[TASK_IN],
        Leaf::Action(Action::Pick | Action::Transport | Action::Place | Action::Retreat) => {
            &[TASK_IN]
        }
        Leaf::Action(Action::FinishTask) => &[Port {
            name: "task",
            direction: Direction::InOut,
            entry: DUE_TASK,
            type_name: "DueTask",
            description: "reported done and dropped from the due queue",
        }],
        Leaf::Action(Action::Evade | Action::WaitForArea | Action::GoHome) => &[],
    }
}

/// The control and decorator nodes read, for error messages.
const NODES: &str = "ReactiveFallback, ReactiveSequence, Fallback, Sequence, Inverter, \
                     ForceSuccess, Timeout, Sleep, IfThenElse, SubTree";

/// Parse a BehaviorTree.CPP v4 file into a bonsai tree. Validation of what bonsai would panic or
/// hang on is left to the caller ([`super::RobotTree::from_xml`]), which shares it with RON.
pub fn parse(text: &str, origin: &str) -> Result<Behavior<Leaf>, TreeError> {
    let doc = Document::parse(text).map_err(|e| {
        let p = e.pos();
        TreeError {
            origin: origin.to_string(),
            position: Some(Position {
                line: p.row as usize,
                column: p.col as usize,
            }),
            message: format!("not well-formed XML: {e}"),
        }
    })?;
    let reader = Reader {
        text,
        origin,
        trees: BTreeMap::new(),
    };
    reader.read(&doc)
}

struct Reader<'t, 'o, 'a, 'input> {
    text: &'t str,
    origin: &'o str,
    /// `<BehaviorTree ID=..>` elements by id.
    trees: BTreeMap<&'a str, Node<'a, 'input>>,
}

impl<'a, 'input: 'a> Reader<'_, '_, 'a, 'input> {
    fn error_at(&self, offset: usize, message: impl Into<String>) -> TreeError {
        TreeError {
            origin: self.origin.to_string(),
            position: Some(Position::of_offset(self.text, offset)),
            message: message.into(),
        }
    }

    fn error(&self, node: Node<'_, '_>, message: impl Into<String>) -> TreeError {
        self.error_at(node.range().start, message)
    }

    fn read(mut self, doc: &'a Document<'input>) -> Result<Behavior<Leaf>, TreeError> {
        let root = doc.root_element();
        if root.tag_name().name() != "root" {
            return Err(self.error(
                root,
                format!(
                    "the top element is <{}>; a BehaviorTree.CPP file starts with \
                     <root BTCPP_format=\"4\">",
                    root.tag_name().name()
                ),
            ));
        }
        match root.attribute_node("BTCPP_format") {
            Some(a) if a.value() == "4" => {}
            Some(a) => {
                return Err(self.error_at(
                    a.range_value().start,
                    format!(
                        "BTCPP_format is \"{}\"; only format 4 is read (Groot2 and \
                         BehaviorTree.CPP 4 write it)",
                        a.value()
                    ),
                ));
            }
            None => {
                return Err(self.error(
                    root,
                    "<root> has no BTCPP_format attribute; write <root BTCPP_format=\"4\">",
                ));
            }
        }
        for child in root.children().filter(Node::is_element) {
            match child.tag_name().name() {
                "BehaviorTree" => {
                    let Some(id) = child.attribute("ID") else {
                        return Err(self.error(child, "<BehaviorTree> needs an ID attribute"));
                    };
                    if self.trees.insert(id, child).is_some() {
                        return Err(self.error(child, format!("a second BehaviorTree ID=\"{id}\"")));
                    }
                }
                "TreeNodesModel" => self.check_model(child)?,
                // Groot2 keeps its own layout and metadata there; nothing for the robot.
                "include" => {
                    return Err(self.error(
                        child,
                        "<include> is not supported: put every tree in this one file",
                    ));
                }
                other => {
                    return Err(self.error(
                        child,
                        format!(
                            "unexpected <{other}> under <root>; expected <BehaviorTree> or \
                             <TreeNodesModel>"
                        ),
                    ));
                }
            }
        }
        let main = match root.attribute_node("main_tree_to_execute") {
            Some(a) => match self.trees.get(a.value()) {
                Some(&tree) => tree,
                None => {
                    return Err(self.error_at(
                        a.range_value().start,
                        format!(
                            "main_tree_to_execute names \"{}\", but the file has no \
                             BehaviorTree with that ID ({})",
                            a.value(),
                            self.tree_ids()
                        ),
                    ));
                }
            },
            None => match self.trees.len() {
                1 => *self.trees.values().next().expect("one tree"),
                0 => return Err(self.error(root, "the file has no <BehaviorTree>")),
                _ => {
                    return Err(self.error(
                        root,
                        format!(
                            "the file has several trees ({}); say which one runs with \
                             main_tree_to_execute=\"ID\" on <root>",
                            self.tree_ids()
                        ),
                    ));
                }
            },
        };
        self.tree(main, &mut Vec::new(), 0)
    }

    fn tree_ids(&self) -> String {
        self.trees.keys().copied().collect::<Vec<_>>().join(", ")
    }

    /// A `<BehaviorTree>`: exactly one child, the tree's root node.
    fn tree(
        &self,
        tree: Node<'a, 'input>,
        stack: &mut Vec<&'a str>,
        depth: usize,
    ) -> Result<Behavior<Leaf>, TreeError> {
        let id = tree.attribute("ID").unwrap_or_default();
        stack.push(id);
        let mut children = tree.children().filter(Node::is_element);
        let (Some(first), None) = (children.next(), children.next()) else {
            return Err(self.error(
                tree,
                format!("BehaviorTree \"{id}\" must have exactly one root node"),
            ));
        };
        let behavior = self.node(first, stack, depth)?;
        stack.pop();
        Ok(behavior)
    }

    fn node(
        &self,
        node: Node<'a, 'input>,
        stack: &mut Vec<&'a str>,
        depth: usize,
    ) -> Result<Behavior<Leaf>, TreeError> {
        if depth > MAX_DEPTH {
            return Err(self.error(
                node,
                format!("the tree nests deeper than {MAX_DEPTH} levels"),
            ));
        }
        let tag = node.tag_name().name();
        let one_child = |stack: &mut Vec<&'a str>| -> Result<Box<Behavior<Leaf>>, TreeError> {
            let mut kids = node.children().filter(Node::is_element);
            match (kids.next(), kids.next()) {
                (Some(k), None) => Ok(Box::new(self.node(k, stack, depth + 1)?)),
                _ => Err(self.error(node, format!("<{tag}> takes exactly one child"))),
            }
        };
        match tag {
            "ReactiveFallback" | "ReactiveSequence" | "Fallback" | "Sequence" => {
                self.attributes(node, &[])?;
                let kids = self.children(node, stack, depth)?;
                if kids.is_empty() {
                    return Err(self.error(node, format!("<{tag}> needs at least one child")));
                }
                Ok(match tag {
                    "ReactiveFallback" => Behavior::MemorylessSelector(kids),
                    "ReactiveSequence" => Behavior::MemorylessSequence(kids),
                    "Fallback" => Behavior::Select(kids),
                    _ => Behavior::Sequence(kids),
                })
            }
            "Inverter" => {
                self.attributes(node, &[])?;
                Ok(Behavior::Invert(one_child(stack)?))
            }
            "ForceSuccess" => {
                self.attributes(node, &[])?;
                Ok(Behavior::AlwaysSucceed(one_child(stack)?))
            }
            "Timeout" => {
                let seconds = self.msec(node)?;
                Ok(Behavior::Timeout(seconds, one_child(stack)?))
            }
            "Sleep" => {
                let seconds = self.msec(node)?;
                if node.children().any(|c| c.is_element()) {
                    return Err(self.error(node, "<Sleep> takes no children"));
                }
                Ok(Behavior::Wait(seconds))
            }
            "IfThenElse" => {
                self.attributes(node, &[])?;
                let mut kids = self.children(node, stack, depth)?;
                if kids.len() != 3 {
                    return Err(self.error(
                        node,
                        format!(
                            "<IfThenElse> needs three children here (condition, then, else), \
                             not {}",
                            kids.len()
                        ),
                    ));
                }
                let otherwise = kids.pop().expect("three");
                let then = kids.pop().expect("three");
                let condition = kids.pop().expect("three");
                Ok(Behavior::If(
                    Box::new(condition),
                    Box::new(then),
                    Box::new(otherwise),
                ))
            }
            "SubTree" => self.subtree(node, stack, depth),
            "Action" | "Condition" => {
                let Some(id) = node.attribute_node("ID") else {
                    return Err(self.error(node, format!("<{tag}> needs an ID attribute")));
                };
                self.leaf(node, id.value(), Some(tag))
            }
            other => self.leaf(node, other, None),
        }
    }

    fn children(
        &self,
        node: Node<'a, 'input>,
        stack: &mut Vec<&'a str>,
        depth: usize,
    ) -> Result<Vec<Behavior<Leaf>>, TreeError> {
        node.children()
            .filter(Node::is_element)
            .map(|k| self.node(k, stack, depth + 1))
            .collect()
    }

    fn subtree(
        &self,
        node: Node<'a, 'input>,
        stack: &mut Vec<&'a str>,
        depth: usize,
    ) -> Result<Behavior<Leaf>, TreeError> {
        self.attributes(node, &["ID", "_autoremap"])?;
        let Some(id) = node.attribute_node("ID") else {
            return Err(self.error(node, "<SubTree> needs an ID attribute"));
        };
        let Some(&tree) = self.trees.get(id.value()) else {
            return Err(self.error_at(
                id.range_value().start,
                format!(
                    "SubTree ID=\"{}\" names no BehaviorTree of this file ({})",
                    id.value(),
                    self.tree_ids()
                ),
            ));
        };
        if stack.contains(&id.value()) {
            return Err(self.error(
                node,
                format!(
                    "SubTree \"{}\" includes itself ({} -> {})",
                    id.value(),
                    stack.join(" -> "),
                    id.value()
                ),
            ));
        }
        self.tree(tree, stack, depth + 1)
    }

    /// A leaf element: `<Pick task="{due_task}"/>` or `<Action ID="Pick" .../>`.
    fn leaf(
        &self,
        node: Node<'a, 'input>,
        name: &str,
        kind: Option<&str>,
    ) -> Result<Behavior<Leaf>, TreeError> {
        let Some(leaf) = Leaf::from_name(name) else {
            return Err(self.error(
                node,
                format!(
                    "unknown node `{name}`; the control nodes read are {NODES}, and the \
                     leaves are {}",
                    Leaf::names()
                ),
            ));
        };
        match (kind, leaf) {
            (Some("Condition"), Leaf::Action(_)) => {
                return Err(self.error(node, format!("`{name}` is an action, not a condition")));
            }
            (Some("Action"), Leaf::Condition(_)) => {
                return Err(self.error(node, format!("`{name}` is a condition, not an action")));
            }
            _ => {}
        }
        if node.children().any(|c| c.is_element()) {
            return Err(self.error(node, format!("the leaf `{name}` takes no children")));
        }
        for a in node.attributes() {
            let attr = a.name();
            let is_port = ports(leaf).iter().any(|p| p.name == attr);
            if is_port || attr == "name" || (attr == "ID" && kind.is_some()) {
                continue;
            }
            if attr.starts_with('_') {
                // Shares the message for scripting attributes.
                self.attributes(node, &[])?;
            }
            return Err(self.error_at(
                a.range().start,
                format!(
                    "`{name}` has no port or attribute `{attr}`; its ports: {}",
                    port_list(leaf)
                ),
            ));
        }
        for port in ports(leaf) {
            let Some(a) = node.attribute_node(port.name) else {
                // An unset port takes its default remapping, as in BehaviorTree.CPP.
                continue;
            };
            let wanted = format!("{{{}}}", port.entry);
            if a.value().trim() != wanted {
                return Err(self.error_at(
                    a.range_value().start,
                    format!(
                        "port `{}` of `{name}` is set to \"{}\"; the skill reads the blackboard \
                         entry `{}`, so write {}=\"{wanted}\" (or leave the port out)",
                        port.name,
                        a.value(),
                        port.entry,
                        port.name
                    ),
                ));
            }
        }
        Ok(Behavior::Action(leaf))
    }

    /// Rejects attributes other than `name` and `allowed`, with the reason.
    fn attributes(&self, node: Node<'_, '_>, allowed: &[&str]) -> Result<(), TreeError> {
        for a in node.attributes() {
            let name = a.name();
            if name == "name" || allowed.contains(&name) {
                continue;
            }
            let tag = node.tag_name().name();
            let message = if name.starts_with('_') {
                format!(
                    "`{name}` on <{tag}>: BehaviorTree.CPP's scripted pre- and post-conditions \
                     are not supported"
                )
            } else if allowed.is_empty() {
                format!("<{tag}> takes no attribute `{name}` (only `name`)")
            } else {
                format!(
                    "<{tag}> has no port or attribute `{name}`; it takes {}",
                    allowed.join(", ")
                )
            };
            return Err(TreeError {
                origin: self.origin.to_string(),
                position: Some(Position::of_offset(self.text, a.range().start)),
                message,
            });
        }
        Ok(())
    }

    /// The `msec` attribute of a `Timeout` or `Sleep`, in seconds.
    fn msec(&self, node: Node<'_, '_>) -> Result<f64, TreeError> {
        self.attributes(node, &["msec"])?;
        let tag = node.tag_name().name();
        let Some(a) = node.attribute_node("msec") else {
            return Err(self.error(node, format!("<{tag}> needs msec=\"MILLISECONDS\"")));
        };
        match a.value().trim().parse::<u64>() {
            Ok(ms) => Ok(ms as f64 / 1000.0),
            Err(_) => Err(self.error_at(
                a.range_value().start,
                format!(
                    "msec of <{tag}> is \"{}\"; it takes a whole number of milliseconds",
                    a.value()
                ),
            )),
        }
    }

    /// `<TreeNodesModel>`: every model must be one of our leaves, of the right kind, with the
    /// ports it really has, so that what Groot2 shows is what runs.
    fn check_model(&self, model: Node<'_, '_>) -> Result<(), TreeError> {
        for m in model.children().filter(Node::is_element) {
            let kind = m.tag_name().name();
            if !matches!(kind, "Action" | "Condition") {
                return Err(self.error(
                    m,
                    format!(
                        "<{kind}> in <TreeNodesModel>: only the leaves (<Action>, \
                         <Condition>) are modelled; the control nodes are built in"
                    ),
                ));
            }
            let Some(id) = m.attribute("ID") else {
                return Err(self.error(m, format!("<{kind}> in <TreeNodesModel> needs an ID")));
            };
            let leaf = match Leaf::from_name(id) {
                Some(leaf @ Leaf::Condition(_)) if kind == "Condition" => leaf,
                Some(leaf @ Leaf::Action(_)) if kind == "Action" => leaf,
                Some(_) => {
                    return Err(self.error(
                        m,
                        format!("`{id}` is modelled as {kind}, but it is not one"),
                    ));
                }
                None => {
                    return Err(self.error(
                        m,
                        format!(
                            "<TreeNodesModel> models `{id}`, which is not a leaf of the robot \
                             ({})",
                            Leaf::names()
                        ),
                    ));
                }
            };
            for p in m.children().filter(Node::is_element) {
                let name = p.attribute("name").unwrap_or_default();
                let known = ports(leaf).iter().find(|port| port.name == name);
                match known {
                    Some(port) if port.direction.element() == p.tag_name().name() => {}
                    Some(port) => {
                        return Err(self.error(
                            p,
                            format!("port `{name}` of `{id}` is an {}", port.direction.element()),
                        ));
                    }
                    None => {
                        return Err(self.error(
                            p,
                            format!(
                                "`{id}` has no port `{name}`; its ports: {}",
                                port_list(leaf)
                            ),
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}

fn port_list(leaf: Leaf) -> String {
    let names: Vec<&str> = ports(leaf).iter().map(|p| p.name).collect();
    if names.is_empty() {
        "none".to_string()
    } else {
        names.join(", ")
    }
}

/// The `<TreeNodesModel>` block for every leaf, as the robot's file carries it (a test checks
/// that `assets/bt/robot.xml` holds exactly this, so the file and the code cannot drift).
pub fn tree_nodes_model() -> String {
    let mut out = String::from("  <TreeNodesModel>\n");
    for leaf in Leaf::all() {
        let kind = match leaf {
            Leaf::Condition(_) => "Condition",
            Leaf::Action(_) => "Action",
        };
        let ports = ports(leaf);
        if ports.is_empty() {
            out.push_str(&format!("    <{kind} ID=\"{}\"/>\n", leaf.name()));
            continue;
        }
        out.push_str(&format!("    <{kind} ID=\"{}\">\n", leaf.name()));
        for p in ports {
            out.push_str(&format!(
                "      <{} name=\"{}\" type=\"{}\" default=\"{{{}}}\">{}</{}>\n",
                p.direction.element(),
                p.name,
                p.type_name,
                p.entry,
                p.description,
                p.direction.element()
            ));
        }
        out.push_str(&format!("    </{kind}>\n"));
    }
    out.push_str("  </TreeNodesModel>\n");
    out
}
