//! How a native call fails: the Python exception kind of each library error, a panic caught
//! at the boundary, a lock poisoned by one.

use std::panic::{AssertUnwindSafe, catch_unwind};

use pyo3::prelude::*;

use aps_plan::PlanError;

/// Which exception of the package's tree an error becomes.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Kind {
    /// Bad input: values, shapes, settings, files' contents (`aps.InvalidInputError`, also a
    /// `ValueError`).
    Invalid,
    /// A file could not be read or written (`aps.ApsIOError`, also an `OSError`).
    Io,
    /// A hop has no solution (`aps.InfeasibleError`).
    Infeasible,
    /// A solver failed (`aps.SolverError`).
    Solver,
    /// A mission failed in flight (`aps.MissionError`).
    Mission,
    /// A bug: a Rust panic (`aps.InternalError`).
    Internal,
}

impl Kind {
    fn class(self) -> &'static str {
        match self {
            Kind::Invalid => "InvalidInputError",
            Kind::Io => "ApsIOError",
            Kind::Infeasible => "InfeasibleError",
            Kind::Solver => "SolverError",
            Kind::Mission => "MissionError",
            Kind::Internal => "InternalError",
        }
    }
}

/// An error on its way to Python: which exception, and the Rust message intact.
#[derive(Debug)]
pub(crate) struct Failure {
    kind: Kind,
    message: String,
}

impl Failure {
    pub(crate) fn new(kind: Kind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }

    pub(crate) fn invalid(message: impl Into<String>) -> Self {
        Self::new(Kind::Invalid, message)
    }

    /// The Python exception (a class of `aps._errors`).
    pub(crate) fn into_py(self, py: Python<'_>) -> PyErr {
        match py
            .import("aps._errors")
            .and_then(|m| m.getattr(self.kind.class()))
        {
            Ok(class) => PyErr::from_type(
                class
                    .cast_into()
                    .unwrap_or_else(|e| e.into_inner().get_type()),
                self.message,
            ),
            Err(e) => e,
        }
    }
}

impl From<PlanError> for Failure {
    fn from(e: PlanError) -> Self {
        let kind = match e {
            PlanError::Backend(_) => Kind::Solver,
            _ => Kind::Invalid,
        };
        Self::new(kind, e.to_string())
    }
}

impl From<aps_core::MapError> for Failure {
    fn from(e: aps_core::MapError) -> Self {
        let kind = match &e {
            aps_core::MapError::Io { .. } => Kind::Io,
            _ => Kind::Invalid,
        };
        Self::new(kind, e.to_string())
    }
}

impl From<aps_core::VehicleError> for Failure {
    fn from(e: aps_core::VehicleError) -> Self {
        Self::invalid(e.to_string())
    }
}

impl From<aps_sim::config::ConfigError> for Failure {
    fn from(e: aps_sim::config::ConfigError) -> Self {
        let kind = match &e {
            aps_sim::config::ConfigError::Read { .. } => Kind::Io,
            _ => Kind::Invalid,
        };
        Self::new(kind, e.to_string())
    }
}

impl From<aps_sim::mission::MissionError> for Failure {
    fn from(e: aps_sim::mission::MissionError) -> Self {
        use aps_sim::mission::MissionError as M;
        let kind = match &e {
            M::CannotLift { .. } | M::Setting { .. } | M::Map(_) => Kind::Invalid,
            _ => Kind::Mission,
        };
        Self::new(kind, e.to_string())
    }
}

impl From<aps_sim::env::EnvError> for Failure {
    fn from(e: aps_sim::env::EnvError) -> Self {
        match e {
            aps_sim::env::EnvError::Mission(e) => e.into(),
            aps_sim::env::EnvError::Config(e) => e.into(),
        }
    }
}

impl From<aps_control::ControlError> for Failure {
    fn from(e: aps_control::ControlError) -> Self {
        use aps_control::ControlError as C;
        let kind = match &e {
            C::Solver(_) => Kind::Solver,
            _ => Kind::Invalid,
        };
        Self::new(kind, e.to_string())
    }
}

impl From<serde_json::Error> for Failure {
    fn from(e: serde_json::Error) -> Self {
        Self::new(Kind::Internal, format!("encoding a result failed: {e}"))
    }
}

impl From<Failure> for PyErr {
    fn from(f: Failure) -> Self {
        Python::attach(|py| f.into_py(py))
    }
}

/// Runs `f` on what `m` guards, as [`guarded`] runs it (GIL released, panics caught); a lock
/// poisoned by an earlier panic is an internal error.
pub(crate) fn locked<T: Send, U: Send>(
    py: Python<'_>,
    m: &std::sync::Mutex<T>,
    f: impl FnOnce(&mut T) -> Result<U, Failure> + Send,
) -> PyResult<U> {
    guarded(py, || {
        let mut g = m
            .lock()
            .map_err(|_| Failure::new(Kind::Internal, "poisoned by an earlier panic"))?;
        f(&mut g)
    })
}

/// Runs `f` with the GIL released, a panic turned into a [`Failure`], the failure into the
/// package's exception.
pub(crate) fn guarded<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> Result<T, Failure> + Send,
) -> PyResult<T> {
    let out = py.detach(|| catch_unwind(AssertUnwindSafe(f)));
    match out {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(e.into_py(py)),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".into());
            Err(Failure::new(
                Kind::Internal,
                format!("internal error (please report it): {what}"),
            )
            .into_py(py))
        }
    }
}
