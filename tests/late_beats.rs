//! Runs of processes on a loaded machine: a heartbeat later than the world's deadline is
//! taken for a hang, by design; the tests that compare a launched run with its in-process
//! reference fly it again when that alone made them differ (`undisturbed`).

/// How many times a run of processes is flown before a loaded machine is blamed.
const ATTEMPTS: usize = 3;

/// The value of the first of [`ATTEMPTS`] runs of `attempt` (which returns its value and the
/// run's standard error) that the failsafe did not take over for a late heartbeat alone.
///
/// A heartbeat later than the world's 40 ms deadline is taken for a hang, by design (a lost
/// autopilot must be noticed within 50 ms, SPEC "Runtime"); on a loaded 2-core machine the
/// heartbeat thread is now and then not scheduled that long, CI saw it. Such a run flies a
/// hold and a resume its reference does not: it says nothing of what these tests compare.
/// Any other difference is not retried. `tests/faults.rs` (`assert_takeovers`) accepts late
/// beats by the same rule.
pub(crate) fn undisturbed<T>(what: &str, mut attempt: impl FnMut() -> (T, String)) -> T {
    let mut seen = Vec::new();
    for n in 1..=ATTEMPTS {
        let (value, err) = attempt();
        let takeovers = failsafe_lines(&err);
        if takeovers.is_empty() || !takeovers.iter().all(|l| is_late_beat(l)) {
            return value;
        }
        eprintln!(
            "{what}, attempt {n} of {ATTEMPTS}: a late heartbeat taken for a hang, flown again: {takeovers:?}"
        );
        seen.extend(takeovers);
    }
    panic!(
        "{what}: every one of {ATTEMPTS} runs had a late heartbeat taken for a hang (is the machine overloaded?): {seen:?}"
    );
}

/// The failsafe's takeover lines of a run's standard error ("failsafe: <reason>; noticed ..."),
/// not its other lines: the hand-back that follows a late beat ("failsafe: an autopilot
/// answered ...; it has the vehicle again") and the landing say nothing of why it took over.
/// (Until 2026-12-24 every "failsafe: " line counted, so a late beat followed by its hand-back
/// was never flown again: the fresh-clone CI of 8b178ef failed two launch tests so.)
pub(crate) fn failsafe_lines(err: &str) -> Vec<String> {
    err.lines()
        .filter(|l| l.contains("failsafe: ") && l.contains("; noticed "))
        .map(str::to_string)
        .collect()
}

/// Whether a takeover line is for a heartbeat late by less than 0.25 s (a loaded machine),
/// not for a dead, silent or long-hung autopilot.
fn is_late_beat(line: &str) -> bool {
    let Some(rest) = line.split("stopped beating").nth(1) else {
        return false;
    };
    let Some(quiet) = rest.split("no heartbeat for ").nth(1) else {
        return false;
    };
    let quiet = quiet.split(')').next().unwrap_or("");
    debug_duration_seconds(quiet).is_some_and(|s| s < 0.25)
}

/// A `Duration`'s `{:?}` text ("41.2ms", "1.5s", "900µs", "12ns") in seconds.
fn debug_duration_seconds(text: &str) -> Option<f64> {
    let split = text.find(|c: char| !(c.is_ascii_digit() || c == '.'))?;
    let (number, unit) = text.split_at(split);
    let scale = match unit {
        "s" => 1.0,
        "ms" => 1e-3,
        "µs" | "us" => 1e-6,
        "ns" => 1e-9,
        _ => return None,
    };
    Some(number.parse::<f64>().ok()? * scale)
}

#[test]
fn late_beats_are_told_from_other_takeovers() {
    let line = |reason: &str| {
        format!("failsafe: {reason}; noticed 0.1 ms after; holding (1.00, 2.00, 1.50)")
    };
    let hung = |quiet: &str| {
        line(&format!(
            "the autopilot stopped beating (tick 7, t = 0.070 s, no heartbeat for {quiet}): hung or stopped"
        ))
    };
    assert!(is_late_beat(&hung("41.203ms")));
    assert!(is_late_beat(&hung("249ms")));
    assert!(!is_late_beat(&hung("250.1ms")));
    assert!(!is_late_beat(&hung("1.2s")));
    assert!(!is_late_beat(&line(
        "the autopilot died (tick 7, t = 0.070 s, noticed 3ms after)"
    )));
    let back = "failsafe: an autopilot answered tick 9 (t = 0.090 s); it has the vehicle again";
    let landing = "failsafe: hold over, landing";
    let err = format!(
        "warning: x\n{}\n{back}\n{}\n{landing}\n",
        hung("45ms"),
        hung("60ms")
    );
    assert_eq!(failsafe_lines(&err), [hung("45ms"), hung("60ms")]);
    let mut runs = 0;
    let v = undisturbed("test", || {
        runs += 1;
        (
            runs,
            if runs < 2 {
                format!("{}\n{back}\n", hung("45ms"))
            } else {
                String::new()
            },
        )
    });
    assert_eq!((v, runs), (2, 2));
    assert_eq!(undisturbed("test", || (9, line("the autopilot died"))), 9);
}

/// Asserts that the summaries in `a` and `b` are the same, byte for byte, naming the fields
/// that differ when they are not.
pub(crate) fn assert_same_summary(a: &std::path::Path, b: &std::path::Path, what: &str) {
    let (x, y) = (
        std::fs::read(a.join("summary.json")).unwrap(),
        std::fs::read(b.join("summary.json")).unwrap(),
    );
    if x != y {
        let parse = |b: &[u8]| serde_json::from_slice::<serde_json::Value>(b).unwrap();
        let (x, y) = (parse(&x), parse(&y));
        let differ: Vec<String> = x
            .as_object()
            .unwrap()
            .iter()
            .filter(|(k, v)| y.get(k.as_str()) != Some(v))
            .map(|(k, v)| {
                format!(
                    "{k}: {v} vs {}",
                    y.get(k.as_str()).unwrap_or(&serde_json::Value::Null)
                )
            })
            .collect();
        panic!("{what}: {differ:?}");
    }
}
