//! Injected time: algorithms read time through [`Clock`], never from the OS directly, so tests
//! and simulations can control it and results stay reproducible.

use std::cell::Cell;
use std::time::{Duration, Instant};

/// A monotonic time source.
pub trait Clock {
    /// Time elapsed since an arbitrary fixed origin.
    fn now(&self) -> Duration;
}

/// The operating system's monotonic clock, measured from the moment of creation.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    origin: Instant,
}

impl MonotonicClock {
    /// A clock whose origin is now.
    pub fn new() -> Self {
        Self {
            origin: Instant::now(),
        }
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MonotonicClock {
    fn now(&self) -> Duration {
        self.origin.elapsed()
    }
}

/// A clock that advances by a fixed step each time it is read: deterministic time for tests of
/// time limits.
#[derive(Debug, Default)]
pub struct SteppingClock {
    t: Cell<Duration>,
    step: Duration,
}

impl SteppingClock {
    /// A clock starting at zero that advances `step` per read.
    pub fn new(step: Duration) -> Self {
        Self {
            t: Cell::new(Duration::ZERO),
            step,
        }
    }
}

impl Clock for SteppingClock {
    fn now(&self) -> Duration {
        let t = self.t.get();
        self.t.set(t + self.step);
        t
    }
}

/// A deadline against a clock; `None` means no limit.
#[derive(Debug, Clone, Copy)]
pub struct Deadline {
    end: Option<Duration>,
}

impl Deadline {
    /// A deadline `limit` after the clock's current time.
    pub fn after(clock: &dyn Clock, limit: Option<Duration>) -> Self {
        Self {
            end: limit.map(|l| clock.now().saturating_add(l)),
        }
    }

    /// Whether the deadline has passed.
    pub fn passed(&self, clock: &dyn Clock) -> bool {
        self.end.is_some_and(|e| clock.now() >= e)
    }
}

/// The longest duration any APS setting or option accepts (s): 10⁶ s, about 11.6 days. Longer
/// values are almost surely typos, and converting them to [`Duration`] can overflow.
pub const MAX_SECONDS: f64 = 1.0e6;
