//! Helpers shared by the system tests.

use std::path::PathBuf;
use std::process::{Command, Output};

/// The `aps` binary under test (with the calling test's isolated bus, if it made one).
pub fn aps() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_aps"));
    BUS.with(|b| {
        if let Some((prefix, root)) = &*b.borrow() {
            c.env("APS_BUS_PREFIX", prefix)
                .env("APS_BUS_ROOT", root.path());
        }
    });
    c
}

thread_local! {
    /// The iceoryx2 prefix and root directory of the test running on this thread.
    static BUS: std::cell::RefCell<Option<(String, tempfile::TempDir)>> =
        const { std::cell::RefCell::new(None) };
}

/// An isolated iceoryx2 configuration for the calling test: every `aps` it starts (and their
/// children, `aps launch`'s nodes) use its own prefix and root directory, so that tests run in
/// parallel without meeting; on drop, its shared-memory objects and records are removed.
pub struct IsolatedBus {
    prefix: String,
    root: PathBuf,
}

/// Gives the calling test (its thread) an isolated bus until the guard is dropped.
pub fn isolated_bus(tag: &str) -> IsolatedBus {
    let prefix = format!("apst_{tag}_{}_", std::process::id());
    let dir = tempfile::tempdir().expect("a temporary directory");
    let root = dir.path().to_path_buf();
    BUS.with(|b| *b.borrow_mut() = Some((prefix.clone(), dir)));
    IsolatedBus { prefix, root }
}

impl IsolatedBus {
    /// The directory of this test's node and service records.
    pub fn root(&self) -> &std::path::Path {
        &self.root
    }
}

impl Drop for IsolatedBus {
    fn drop(&mut self) {
        BUS.with(|b| b.borrow_mut().take());
        if let Ok(entries) = std::fs::read_dir("/dev/shm") {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(&self.prefix) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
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
