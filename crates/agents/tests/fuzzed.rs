//! Inputs the fuzzer (`fuzz/`, see its README) found that once panicked, each reproduced as it
//! was found (minimised), with what must happen instead.

use tandem_agents::bt::RobotTree;

/// The `tree` target: a multi-byte character inside a block comment, before a node the
/// validator refuses. Finding the refused node's position for the message sliced the text
/// inside that character and panicked; now the message names the node.
#[test]
fn a_multibyte_character_in_a_comment_before_a_refused_node() {
    let text = "/*\u{672}*/Race([])";
    assert_eq!(
        text.as_bytes(),
        b"/*\xd9\xb2*/Race([])",
        "the fuzzer's input"
    );
    let e = RobotTree::from_str(text, "fuzzed.ron").expect_err("an empty Race is refused");
    assert_eq!(e.position.map(|p| (p.line, p.column)), Some((1, 6)), "{e}");
    assert!(e.to_string().starts_with("fuzzed.ron:1:6: "), "{e}");
}
