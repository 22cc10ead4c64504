//! End-to-end: the basic contract of every command (help, exit codes, one-line errors).
use crate::common::*;

#[test]
fn help_lists_the_commands() {
    let s = Scratch::new("help");
    let out = run(s.path(), &["--help"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    for cmd in ["identify", "reduce", "convert", "bode", "show", "validate", "simulate", "theory", "design"] {
        assert!(text.contains(cmd), "--help does not list `{cmd}`:\n{text}");
    }
}

#[test]
fn an_unknown_flag_is_a_usage_error() {
    let s = Scratch::new("flag");
    let out = run(s.path(), &["show", "--no-such-flag"]);
    assert_eq!(out.status.code(), Some(2));
}
