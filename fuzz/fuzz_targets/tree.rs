//! The behavior tree loader: any text loads as a validated tree or gives a `TreeError`; a tree
//! that loads writes back (`to_ron`) to one that loads the same.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tandem_agents::bt::RobotTree;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(tree) = RobotTree::from_str(text, "fuzz.ron") else {
        return;
    };
    let written = tree.to_ron();
    let again = RobotTree::from_str(&written, "written.ron")
        .unwrap_or_else(|e| panic!("to_ron wrote a tree that does not load: {e}\n{written}"));
    assert_eq!(again.behavior(), tree.behavior());
});
