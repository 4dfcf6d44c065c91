//! Wind: a steady vector plus gusts, a seeded first-order (Ornstein–Uhlenbeck) process per axis.

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use aps_core::random::standard_normal;

use crate::SimError;

/// The gusts of an overridden steady wind: their σ per axis is this times its speed.
pub const GUST_PER_WIND: f64 = 0.3;

/// Wind settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindSettings {
    /// Steady wind (m/s, world frame). Default a light breeze across the row, (0, 1, 0).
    pub steady: Vector3<f64>,
    /// Standard deviation of the gusts per axis (m/s). Default 0.3
    /// ([`GUST_PER_WIND`] × the steady speed).
    pub gust_std: f64,
    /// Correlation time of the gusts (s). Default 2.
    pub gust_time_constant: f64,
    /// Seed of the gust process. Default 0. (A mission derives it from its seed; it is not read
    /// from a configuration.)
    #[serde(skip)]
    pub seed: u64,
}

/// The default: the default mission's light breeze across the row, 1 m/s with 0.3 m/s gusts
/// (the one default wind: the mission's, the simulator's and the configuration file's).
impl Default for WindSettings {
    fn default() -> Self {
        Self {
            steady: Vector3::new(0.0, 1.0, 0.0),
            gust_std: 0.3,
            ..Self::calm()
        }
    }
}

impl WindSettings {
    /// No wind and no gusts (the default's correlation time and seed).
    pub fn calm() -> Self {
        Self {
            steady: Vector3::zeros(),
            gust_std: 0.0,
            gust_time_constant: 2.0,
            seed: 0,
        }
    }

    /// A steady wind of `speed` m/s across the row (+y) with gusts of
    /// [`GUST_PER_WIND`] × its speed, as `aps mission --wind` sets it.
    pub fn across_row(speed: f64) -> Self {
        Self {
            steady: Vector3::new(0.0, speed, 0.0),
            gust_std: GUST_PER_WIND * speed.abs(),
            ..Self::calm()
        }
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SimError> {
        if self
            .steady
            .iter()
            .any(|v| !v.is_finite() || v.abs() > 100.0)
        {
            return Err(SimError::Setting {
                setting: "wind.steady",
                message: format!("must be finite and within ±100 m/s, got {:?}", self.steady),
            });
        }
        if !(self.gust_std.is_finite() && (0.0..50.0).contains(&self.gust_std)) {
            return Err(SimError::Setting {
                setting: "wind.gust_std",
                message: format!("must be in [0, 50) m/s, got {}", self.gust_std),
            });
        }
        if !(self.gust_time_constant.is_finite() && self.gust_time_constant > 0.0) {
            return Err(SimError::Setting {
                setting: "wind.gust_time_constant",
                message: format!("must be a positive time, got {}", self.gust_time_constant),
            });
        }
        Ok(())
    }
}

/// The wind process.
#[derive(Debug, Clone)]
pub struct Wind {
    settings: WindSettings,
    gust: Vector3<f64>,
    rng: ChaCha8Rng,
}

impl Wind {
    /// A wind process (gusts start at zero).
    pub fn new(settings: WindSettings) -> Result<Self, SimError> {
        settings.validate()?;
        Ok(Self {
            rng: ChaCha8Rng::seed_from_u64(settings.seed),
            settings,
            gust: Vector3::zeros(),
        })
    }

    /// Advances the gusts by `dt` and returns the wind velocity (m/s).
    pub fn step(&mut self, dt: f64) -> Vector3<f64> {
        if self.settings.gust_std > 0.0 {
            // Exact discretisation of dg = −g/τ dt + σ√(2/τ) dW.
            let a = (-dt / self.settings.gust_time_constant).exp();
            let s = self.settings.gust_std * (1.0 - a * a).sqrt();
            for i in 0..3 {
                let n = standard_normal(&mut self.rng);
                self.gust[i] = a * self.gust[i] + s * n;
            }
        }
        self.settings.steady + self.gust
    }
}
