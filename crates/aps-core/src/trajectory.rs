//! Trajectories: states and controls at time nodes.

use std::fmt::Write as _;
use std::io::Write;

use crate::error::TrajectoryError;
use crate::state::{Control, State};

/// Column names of [`Trajectory::to_csv_string`], in order.
pub const CSV_COLUMNS: [&str; 17] = [
    "t", "x", "y", "z", "phi", "theta", "psi", "vx", "vy", "vz", "p", "q", "r", "u1", "u2", "u3",
    "u4",
];

/// States and controls at strictly increasing times; all finite, at least one node.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    times: Vec<f64>,
    states: Vec<State>,
    controls: Vec<Control>,
}

impl Trajectory {
    /// Builds a trajectory, checking lengths, ordering and finiteness.
    pub fn new(
        times: Vec<f64>,
        states: Vec<State>,
        controls: Vec<Control>,
    ) -> Result<Self, TrajectoryError> {
        if times.len() != states.len() || times.len() != controls.len() || times.is_empty() {
            return Err(TrajectoryError::LengthMismatch {
                times: times.len(),
                states: states.len(),
                controls: controls.len(),
            });
        }
        for k in 0..times.len() {
            if !times[k].is_finite() {
                return Err(TrajectoryError::NonFinite {
                    index: k,
                    what: "time",
                });
            }
            if k > 0 && times[k] <= times[k - 1] {
                return Err(TrajectoryError::NotIncreasing {
                    index: k,
                    value: times[k],
                });
            }
            if states[k].iter().any(|v| !v.is_finite()) {
                return Err(TrajectoryError::NonFinite {
                    index: k,
                    what: "state",
                });
            }
            if controls[k].iter().any(|v| !v.is_finite()) {
                return Err(TrajectoryError::NonFinite {
                    index: k,
                    what: "control",
                });
            }
        }
        Ok(Self {
            times,
            states,
            controls,
        })
    }

    /// Node times (s).
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// States at the nodes.
    pub fn states(&self) -> &[State] {
        &self.states
    }

    /// Controls at the nodes.
    pub fn controls(&self) -> &[Control] {
        &self.controls
    }

    /// Number of nodes (at least 1).
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Always false: a trajectory has at least one node.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Duration t_last − t_first (s).
    pub fn duration(&self) -> f64 {
        self.times[self.times.len() - 1] - self.times[0]
    }

    /// ∫ u1² dt by the trapezoidal rule (the paper's objective J, N²·s).
    pub fn thrust_energy(&self) -> f64 {
        self.times
            .windows(2)
            .zip(self.controls.windows(2))
            .map(|(t, u)| 0.5 * (t[1] - t[0]) * (u[0][0].powi(2) + u[1][0].powi(2)))
            .sum()
    }

    /// The trajectory as CSV with the header [`CSV_COLUMNS`]; numbers in shortest round-trip form.
    pub fn to_csv_string(&self) -> String {
        let mut s = String::with_capacity(self.len() * 200 + 100);
        s.push_str(&CSV_COLUMNS.join(","));
        s.push('\n');
        for k in 0..self.len() {
            let _ = write!(s, "{}", self.times[k]);
            for v in self.states[k].iter().chain(self.controls[k].iter()) {
                let _ = write!(s, ",{v}");
            }
            s.push('\n');
        }
        s
    }

    /// Writes [`Self::to_csv_string`] to a writer.
    pub fn write_csv<W: Write>(&self, mut w: W) -> Result<(), TrajectoryError> {
        w.write_all(self.to_csv_string().as_bytes())
            .and_then(|_| w.flush())
            .map_err(|e| TrajectoryError::Write(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn rejects_malformed_trajectories() {
        let s = State::zeros();
        let u = Control::zeros();
        assert!(matches!(
            Trajectory::new(vec![0.0, 1.0], vec![s], vec![u, u]),
            Err(TrajectoryError::LengthMismatch { .. })
        ));
        assert!(matches!(
            Trajectory::new(vec![0.0, 0.0], vec![s, s], vec![u, u]),
            Err(TrajectoryError::NotIncreasing { index: 1, .. })
        ));
        let mut nan = s;
        nan[4] = f64::NAN;
        assert!(matches!(
            Trajectory::new(vec![0.0, 1.0], vec![s, nan], vec![u, u]),
            Err(TrajectoryError::NonFinite {
                index: 1,
                what: "state"
            })
        ));
        assert!(Trajectory::new(vec![], vec![], vec![]).is_err());
    }

    #[test]
    fn csv_has_header_and_one_row_per_node() {
        let mut s = State::zeros();
        s[0] = 1.5;
        let t = Trajectory::new(
            vec![0.0, 0.5],
            vec![State::zeros(), s],
            vec![Control::zeros(); 2],
        )
        .unwrap();
        let text = t.to_csv_string();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[0], CSV_COLUMNS.join(","));
        assert!(lines[2].starts_with("0.5,1.5,0,"));
        assert_eq!(lines[2].split(',').count(), 17);
    }
}
