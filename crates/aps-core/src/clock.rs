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

/// Serde for an optional [`Duration`] written as seconds (`time_limit = 2.5`; absent: `None`),
/// rejecting negative, non-finite and out-of-range values (above [`MAX_SECONDS`]). Use with
/// `#[serde(default, with = "aps_core::clock::optional_seconds")]`.
pub mod optional_seconds {
    use std::time::Duration;

    use serde::{Deserialize, Deserializer, Serializer};

    use super::MAX_SECONDS;

    /// Writes `Some(d)` as seconds; `None` is left out by the caller's `skip_serializing_if`.
    pub fn serialize<S: Serializer>(d: &Option<Duration>, s: S) -> Result<S::Ok, S::Error> {
        match d {
            Some(d) => s.serialize_some(&d.as_secs_f64()),
            None => s.serialize_none(),
        }
    }

    /// Reads seconds into `Some(Duration)`.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Duration>, D::Error> {
        let v = Option::<f64>::deserialize(d)?;
        match v {
            None => Ok(None),
            Some(s) if s.is_finite() && (0.0..=MAX_SECONDS).contains(&s) => {
                Ok(Some(Duration::from_secs_f64(s)))
            }
            Some(s) => Err(serde::de::Error::custom(format!(
                "a duration must be from 0 to {MAX_SECONDS:e} seconds, got {s}"
            ))),
        }
    }
}
