//! End-to-end tests of the `hankel` binary.
use std::process::Command;

fn hankel() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hankel"))
}

#[test]
fn help_lists_commands() {
    let out = hankel().arg("--help").output().unwrap();
    assert!(out.status.success());
}
