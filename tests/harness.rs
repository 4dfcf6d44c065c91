//! Helpers shared by the system tests.

use std::path::PathBuf;
use std::process::{Command, Output};

/// The `aps` binary under test.
pub fn aps() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aps"))
}

/// Runs `aps` with arguments and returns its output.
pub fn run(args: &[&str]) -> Output {
    aps().args(args).output().expect("the aps binary runs")
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A file in the shared test data (`../shared/data` beside the repository).
pub fn shared_data(name: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(name);
    assert!(
        p.exists(),
        "shared test data {} is missing: the tests expect the project's shared/ folder beside the repository",
        p.display()
    );
    p
}
