//! # aps-plan — the visiting order over flower waypoints
//!
//! The open travelling-salesman path of formulation §2: from a fixed start S, visit every waypoint once,
//! ending at a fixed end E or wherever the last waypoint is, at minimum total cost (Euclidean
//! from points, or any cost matrix, symmetric or not).
//!
//! | method | what | guarantees |
//! |---|---|---|
//! | [`Method::PaperGa`] | the paper's GA ([`ga::PaperGa`]) | reproducible from its seed |
//! | [`Method::Ga`] (default) | paper GA + iterated 2-opt/Or-opt ([`ga::Memetic`]) | never worse than the paper GA with the same seed and budget |
//! | [`Method::Mtz`] | the paper's MTZ MILP on microlp ([`exact::Mtz`]) | proven optimum or a limit status with bound |
//! | [`Method::Exact`] | Held–Karp branch and bound with cut branching ([`exact::HeldKarp`]) | proven optimum or a limit status with bound |
//! | [`Method::Dfj`] | DFJ with lazy subtour cuts on HiGHS (feature `highs`) | proven optimum or a limit status with bound |
//!
//! [`horizon::RecedingHorizon`] replans over the waypoints ahead of the drone (formulation §2.4).
//! [`fleet::plan_fleet`] shares the flowers among several drones from one launch point,
//! minimising the makespan, with a lower bound.
//!
//! ```
//! use aps_plan::prelude::*;
//!
//! // Start at the origin, visit three points on a line, free end.
//! let p = PathProblem::from_points_2d([0.0, 0.0], &[[3.0, 0.0], [1.0, 0.0], [2.0, 0.0]], None).unwrap();
//! let r = solve(&p, Method::Exact, &PlanSettings::default()).unwrap();
//! assert_eq!(r.status, Status::Optimal);
//! assert_eq!(r.order, vec![1, 2, 0]);
//! assert!((r.length - 3.0).abs() < 1e-12);
//! ```
#![warn(missing_docs)]

pub mod exact;
pub mod fleet;
pub mod ga;
pub mod horizon;
mod local;
pub mod problem;

use std::time::Duration;

use serde::{Deserialize, Serialize};

use aps_core::clock::{Clock, MonotonicClock};

pub use problem::{PathProblem, PathResult, PlanError, Stats, Status};

/// The names most users need first.
pub mod prelude {
    pub use crate::horizon::{HorizonSettings, Next, RecedingHorizon};
    pub use crate::problem::{PathProblem, PathResult, PlanError, Stats, Status};
    pub use crate::{Effort, Method, PlanSettings, solve};
}

/// A path-planning method.
///
/// The one place the methods are named: [`Method::name`] is the spelling of the CLI, of the
/// mission configuration (serde) and of JSON output; [`Method::ALL`] lists them, and the `clap`
/// feature makes `Method` a `clap::ValueEnum` from the same table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Method {
    /// The paper's GA, exactly.
    PaperGa,
    /// The default planner: paper GA + iterated local search.
    #[default]
    Ga,
    /// The MTZ mixed-integer program.
    Mtz,
    /// The Held–Karp branch and bound.
    Exact,
    /// Held–Karp for up to 1 s, then DFJ with lazy subtour cuts on HiGHS (`exact::HighsDfj`;
    /// needs the `highs` feature, without it an error that says so).
    Dfj,
}

impl Method {
    /// Every method, in the order they are listed to users.
    pub const ALL: [Method; 5] = [
        Method::Ga,
        Method::PaperGa,
        Method::Exact,
        Method::Mtz,
        Method::Dfj,
    ];

    /// The name users type (`ga`, `paper-ga`, `exact`, `mtz`, `dfj`).
    pub fn name(&self) -> &'static str {
        match self {
            Method::PaperGa => "paper-ga",
            Method::Ga => "ga",
            Method::Mtz => "mtz",
            Method::Exact => "exact",
            Method::Dfj => "dfj",
        }
    }

    /// One line on what the method does (CLI help).
    pub fn help(&self) -> &'static str {
        match self {
            Method::PaperGa => "the paper's genetic algorithm, exactly",
            Method::Ga => "the default planner: paper GA + iterated 2-opt/Or-opt local search",
            Method::Mtz => "the paper's MTZ mixed-integer program (slow beyond ~15 flowers)",
            Method::Exact => "the fast exact solver (Held–Karp branch and bound): a proven optimum",
            Method::Dfj => "DFJ with lazy subtour cuts on HiGHS (builds with `--features highs`)",
        }
    }

    /// Whether this build can run the method: `dfj` needs the `highs` feature; the error says
    /// how to get it.
    pub fn check_available(&self) -> Result<(), PlanError> {
        if *self == Method::Dfj && !cfg!(feature = "highs") {
            return Err(highs_missing());
        }
        Ok(())
    }

    /// Parses a name (see [`Method::name`]; `paper_ga` is accepted for `paper-ga`).
    pub fn from_name(s: &str) -> Result<Self, PlanError> {
        let wanted = s.trim().replace('_', "-");
        Self::ALL
            .into_iter()
            .find(|m| m.name() == wanted)
            .ok_or_else(|| PlanError::Setting {
                setting: "method",
                message: format!(
                    "unknown method `{s}`; use one of {}",
                    Self::ALL.map(|m| m.name()).join(", ")
                ),
            })
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Method {
    type Err = PlanError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_name(s)
    }
}

impl Serialize for Method {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Method {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Self::from_name(&s).map_err(serde::de::Error::custom)
    }
}

#[cfg(feature = "clap")]
impl clap::ValueEnum for Method {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()).help(self.help()))
    }
}

/// The error for `dfj` in a build without HiGHS.
fn highs_missing() -> PlanError {
    PlanError::Setting {
        setting: "method",
        message: "`dfj` runs on HiGHS, which this build leaves out; rebuild with \
                  `--features highs` (needs cmake, g++ and libclang-dev) or use `exact`"
            .into(),
    }
}

/// The settings every method shares.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlanSettings {
    /// Random seed (GA methods, and the incumbent heuristic of the exact solvers). Default 0.
    pub seed: u64,
    /// Time limit (s in a configuration). Default `None` (GA: its iteration budget; exact: until
    /// proven).
    #[serde(
        with = "aps_core::clock::optional_seconds",
        skip_serializing_if = "Option::is_none"
    )]
    pub time_limit: Option<Duration>,
    /// How hard `ga` searches: `thorough` or `quick` ([`Effort`]). Default `None`: the caller's
    /// choice, thorough for [`solve`] and `aps plan`, quick for the receding horizon (it replans
    /// onboard at every new detection).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub effort: Option<Effort>,
}

/// How hard the default planner ([`Method::Ga`]) searches after its GA.
///
/// Measured with `cargo run --release --example ga_tuning -- 150 --timing-set --effort E` on
/// the exact solver's 20 rows of 150 flowers (see the aps-plan README for the figures).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Effort {
    /// Two starts (the GA's path and a sweep), 6 kicks per waypoint each. The default.
    #[default]
    Thorough,
    /// One start (the GA's path), 2 kicks per waypoint: about a sixth of the local search.
    Quick,
}

impl Effort {
    /// Local-search kicks per waypoint per start.
    pub fn kicks_per_waypoint(self) -> u64 {
        match self {
            Effort::Thorough => 6,
            Effort::Quick => 2,
        }
    }
}

/// The one shape of every path solver: built from its settings (checked), then solving a
/// problem on the system clock or an injected one. Each solver also has these as inherent
/// methods; the trait is for code generic over solvers.
pub trait PathSolver: Sized {
    /// Its settings.
    type Settings;
    /// A solver with checked settings.
    fn new(settings: Self::Settings) -> Result<Self, PlanError>;
    /// Solves `p` on an injected clock (time limits and the reported time).
    fn solve_with(&mut self, p: &PathProblem, clock: &dyn Clock) -> Result<PathResult, PlanError>;
    /// Solves `p` on the system clock.
    fn solve(&mut self, p: &PathProblem) -> Result<PathResult, PlanError> {
        self.solve_with(p, &MonotonicClock::new())
    }
}

macro_rules! path_solver {
    ($t:ty, $s:ty) => {
        impl PathSolver for $t {
            type Settings = $s;
            fn new(settings: $s) -> Result<Self, PlanError> {
                <$t>::new(settings)
            }
            fn solve_with(
                &mut self,
                p: &PathProblem,
                clock: &dyn Clock,
            ) -> Result<PathResult, PlanError> {
                <$t>::solve_with(self, p, clock)
            }
        }
    };
}

path_solver!(ga::PaperGa, ga::PaperGaSettings);
path_solver!(ga::Memetic, ga::MemeticSettings);
path_solver!(exact::HeldKarp, exact::ExactSettings);
path_solver!(exact::Mtz, exact::MtzSettings);
#[cfg(feature = "highs")]
path_solver!(exact::HighsDfj, exact::HighsSettings);
#[cfg(feature = "highs")]
path_solver!(exact::HighsMtz, exact::HighsSettings);

/// Solves `p` with `method` on the system clock.
pub fn solve(
    p: &PathProblem,
    method: Method,
    settings: &PlanSettings,
) -> Result<PathResult, PlanError> {
    solve_with(p, method, settings, &MonotonicClock::new())
}

/// Solves `p` with `method` on an injected clock.
pub fn solve_with(
    p: &PathProblem,
    method: Method,
    s: &PlanSettings,
    clock: &dyn Clock,
) -> Result<PathResult, PlanError> {
    let ga = ga::PaperGaSettings {
        seed: s.seed,
        time_limit: s.time_limit,
        ..ga::PaperGaSettings::default()
    };
    match method {
        Method::PaperGa => ga::PaperGa::new(ga)?.solve_with(p, clock),
        Method::Ga => ga::Memetic::new(ga::MemeticSettings {
            ga,
            effort: s.effort.unwrap_or_default(),
            kicks: None,
            time_limit: s.time_limit,
        })?
        .solve_with(p, clock),
        Method::Mtz => exact::Mtz::new(exact::MtzSettings {
            time_limit: s.time_limit.or(exact::MtzSettings::default().time_limit),
            ..exact::MtzSettings::default()
        })?
        .solve_with(p, clock),
        Method::Exact => exact::HeldKarp::new(exact::ExactSettings {
            time_limit: s.time_limit,
            seed: s.seed,
            ..exact::ExactSettings::default()
        })?
        .solve_with(p, clock),
        #[cfg(feature = "highs")]
        Method::Dfj => {
            // Held–Karp first for up to a second (it proves most rows of up to ~100 flowers in
            // well under that), then DFJ on HiGHS with the time that is left.
            let t0 = clock.now();
            let limit = s.time_limit.or(exact::HighsSettings::default().time_limit);
            let first = Duration::from_secs(1).min(limit.unwrap_or(Duration::MAX));
            let hk = exact::HeldKarp::new(exact::ExactSettings {
                time_limit: Some(first),
                seed: s.seed,
                ..exact::ExactSettings::default()
            })?
            .solve_with(p, clock)?;
            if hk.status == Status::Optimal {
                return Ok(hk);
            }
            let left = limit.map(|l| l.saturating_sub(clock.now().saturating_sub(t0)));
            let settings = exact::HighsSettings {
                time_limit: left,
                ..exact::HighsSettings::default()
            };
            let mut r = if p.is_symmetric() {
                exact::HighsDfj::new(settings)?.solve_with(p, clock)?
            } else {
                exact::HighsMtz::new(settings)?.solve_with(p, clock)?
            };
            if r.status != Status::Optimal && hk.length < r.length {
                r.order = hk.order;
                r.ids = hk.ids;
                r.length = hk.length;
            }
            r.lower_bound = match (r.lower_bound, hk.lower_bound) {
                (Some(a), Some(b)) => Some(a.max(b).min(r.length)),
                (a, b) => a.or(b),
            };
            r.stats.seconds = problem::secs(clock.now().saturating_sub(t0));
            Ok(r)
        }
        #[cfg(not(feature = "highs"))]
        Method::Dfj => Err(highs_missing()),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Position of a method in a list written with an exhaustive match, so that a new variant
    /// fails to compile here until it is added to [`Method::ALL`] too.
    fn position(m: Method) -> usize {
        match m {
            Method::Ga => 0,
            Method::PaperGa => 1,
            Method::Exact => 2,
            Method::Mtz => 3,
            Method::Dfj => 4,
        }
    }

    #[test]
    fn r9_every_method_is_listed_once_and_its_name_parses_back() {
        let mut seen = [false; Method::ALL.len()];
        for m in Method::ALL {
            assert!(
                !std::mem::replace(&mut seen[position(m)], true),
                "{m} twice"
            );
            assert_eq!(Method::from_name(m.name()).unwrap(), m);
            assert_eq!(m.to_string().parse::<Method>().unwrap(), m);
        }
        assert!(seen.iter().all(|&s| s));
        assert_eq!(Method::from_name("paper_ga").unwrap(), Method::PaperGa);
        let e = Method::from_name("fastest").unwrap_err().to_string();
        assert!(e.contains("ga, paper-ga, exact, mtz, dfj"), "{e}");
    }
}
