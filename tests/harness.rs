//! Helpers shared by the system tests.

use std::path::PathBuf;
use std::process::{Command, Output};

/// The `aps` binary under test (with the calling test's isolated bus, if it made one), in a
/// process group of its own: a timeout ([`output_within`]) kills it with every process it
/// started (`aps launch`'s nodes).
pub fn aps() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_aps"));
    #[cfg(unix)]
    std::os::unix::process::CommandExt::process_group(&mut c, 0);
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

/// The longest any `aps` process of a test may run: far above what every test needs on a
/// loaded 2-core machine (the slowest, a 40-flower mission, takes a few seconds), so that a
/// hang fails the test with what it waited for instead of stalling the suite.
pub const PROCESS_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(300);

/// Runs `aps` with arguments and returns its output (at most [`PROCESS_TIMEOUT`]).
pub fn run(args: &[&str]) -> Output {
    let child = aps()
        .args(args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the aps binary runs");
    output_within(child, PROCESS_TIMEOUT, &format!("aps {}", args.join(" ")))
}

/// Runs `aps` with the words of `line` as arguments, each `{}` among them replaced by the next
/// of `files` (paths stay whole, spaces and all), as [`run`] does.
pub fn run_line(line: &str, files: &[&str]) -> Output {
    let mut files = files.iter();
    let args: Vec<&str> = line
        .split_whitespace()
        .map(|w| match w {
            "{}" => files
                .next()
                .copied()
                .expect("a file for every {} of the line"),
            w => w,
        })
        .collect();
    assert!(files.next().is_none(), "more files than {{}} in `{line}`");
    run(&args)
}

/// Waits for `child` (its standard output and error piped, or not) at most `timeout`, and
/// returns its output; past the timeout it kills it and fails the test, naming `what` and
/// showing its standard error so far.
pub fn output_within(
    mut child: std::process::Child,
    timeout: std::time::Duration,
    what: &str,
) -> Output {
    use std::io::Read;
    let reader = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut buf);
            }
            buf
        })
    };
    let out = reader(
        child
            .stdout
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    let err = reader(
        child
            .stderr
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("waiting for a child process") {
            break s;
        }
        if t0.elapsed() >= timeout {
            // The whole group (a process of `aps()` leads its own): no node left orphaned,
            // holding the pipes open.
            #[cfg(unix)]
            if let Ok(pid) = i32::try_from(child.id()) {
                let _ = nix::sys::signal::killpg(
                    nix::unistd::Pid::from_raw(pid),
                    nix::sys::signal::Signal::SIGKILL,
                );
            }
            let _ = child.kill();
            let _ = child.wait();
            // A grandchild outside the group may still hold the pipe: wait a little, no more.
            let t1 = std::time::Instant::now();
            while !err.is_finished() && t1.elapsed() < std::time::Duration::from_secs(5) {
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
            let err = if err.is_finished() {
                err.join().unwrap_or_default()
            } else {
                b"(its standard error is still held open by another process)".to_vec()
            };
            panic!(
                "`{what}` did not finish within {timeout:?} (killed); its standard error:\n{}",
                String::from_utf8_lossy(&err)
            );
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    // Its pipes close when every process holding them is gone: one it left running (an
    // orphaned node) would hold them for good.
    while !(out.is_finished() && err.is_finished()) {
        assert!(
            t0.elapsed() < timeout,
            "`{what}` exited ({status}) but a process it left running still holds its output open"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    Output {
        status,
        stdout: out.join().unwrap_or_default(),
        stderr: err.join().unwrap_or_default(),
    }
}

/// [`output_within`] with [`PROCESS_TIMEOUT`].
pub fn finish(child: std::process::Child, what: &str) -> Output {
    output_within(child, PROCESS_TIMEOUT, what)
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

/// The candidates a summary's `visit_order` names, each once (a candidate flown to twice fails
/// the test, with `what`).
pub fn assert_visited_once(summary: &serde_json::Value, what: &str) {
    let order: Vec<u64> = summary["visit_order"]
        .as_array()
        .unwrap_or_else(|| panic!("{what}: the summary has no visit_order: {summary}"))
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    let mut unique = order.clone();
    unique.sort_unstable();
    unique.dedup();
    assert_eq!(
        unique.len(),
        order.len(),
        "{what}: a candidate visited twice: {order:?}"
    );
}

/// Writes `text` to `path` (a test's input file) and returns the path.
pub fn write_file(path: PathBuf, text: &str) -> PathBuf {
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
    path
}

/// Waits (at most 120 s) until the autopilot checkpoint at `checkpoint` has a visited flower.
pub fn wait_for_a_visited_flower(checkpoint: &std::path::Path) {
    let t0 = std::time::Instant::now();
    let visited = || {
        std::fs::read(checkpoint)
            .ok()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
            .is_some_and(|c| c["visited"].as_array().is_some_and(|v| !v.is_empty()))
    };
    while !visited() {
        assert!(t0.elapsed().as_secs() < 120, "no flower handled in 120 s");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}
