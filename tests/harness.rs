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

/// A file under the repository's `data/` folder (the repository stands alone: no test reads
/// anything outside it).
pub fn repo_data(name: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("data")
        .join(name);
    assert!(p.exists(), "test data {} is missing", p.display());
    p
}
