//! Seeded flower-map generators.
//!
//! Both use ChaCha8 seeded from a `u64`, so a seed gives the same map on every machine.

use nalgebra::Point3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{DEFAULT_FLOWER_HEIGHT, FieldBounds, Flower, FlowerMap};
use crate::error::MapError;
use crate::random::standard_normal;

/// Largest number of flowers a generator makes (a guard against a mistyped count).
pub const MAX_GENERATED: usize = 1_000_000;

/// Settings of the strawberry-bed generator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BedsSpec {
    /// Field rectangle. Default: the paper's 100 m × 10 m row.
    pub bounds: FieldBounds,
    /// Number of parallel beds along x, evenly spaced across y. Default 5.
    pub beds: usize,
    /// Bed width (m); flowers stay within it. Default 0.6.
    pub bed_width: f64,
    /// Mean spacing of flower clusters (plants) along a bed (m). Default 1.5.
    pub cluster_spacing: f64,
    /// Standard deviation of a flower's offset from its cluster centre (m). Default 0.15.
    pub cluster_sigma: f64,
    /// Mean flower height (m). Default [`DEFAULT_FLOWER_HEIGHT`].
    pub height: f64,
    /// Heights are uniform in `height ± height_jitter` (m). Default 0.05.
    pub height_jitter: f64,
}

impl Default for BedsSpec {
    fn default() -> Self {
        Self {
            bounds: FieldBounds::PAPER_ROW,
            beds: 5,
            bed_width: 0.6,
            cluster_spacing: 1.5,
            cluster_sigma: 0.15,
            height: DEFAULT_FLOWER_HEIGHT,
            height_jitter: 0.05,
        }
    }
}

impl BedsSpec {
    /// Checks every setting.
    pub fn validate(&self) -> Result<(), MapError> {
        self.bounds.validate()?;
        let bad =
            |setting: &'static str, message: String| Err(MapError::Generator { setting, message });
        if self.beds == 0 || self.beds > 10_000 {
            return bad("beds", format!("need 1 to 10000 beds, got {}", self.beds));
        }
        let pitch = self.bounds.width() / self.beds as f64;
        if !(self.bed_width.is_finite() && self.bed_width > 0.0 && self.bed_width <= pitch) {
            return bad(
                "bed_width",
                format!(
                    "bed width {} m must be positive and at most the bed pitch {pitch} m (field width / beds)",
                    self.bed_width
                ),
            );
        }
        if !(self.cluster_spacing.is_finite() && self.cluster_spacing > 0.0) {
            return bad(
                "cluster_spacing",
                format!("must be a positive length, got {}", self.cluster_spacing),
            );
        }
        if !(self.cluster_sigma.is_finite() && self.cluster_sigma >= 0.0) {
            return bad(
                "cluster_sigma",
                format!("must be ≥ 0, got {}", self.cluster_sigma),
            );
        }
        if !(self.height.is_finite() && self.height >= 0.0 && self.height < 100.0) {
            return bad(
                "height",
                format!("must be in [0, 100) m, got {}", self.height),
            );
        }
        if !(self.height_jitter.is_finite()
            && self.height_jitter >= 0.0
            && self.height_jitter <= self.height)
        {
            return bad(
                "height_jitter",
                format!(
                    "must be in [0, height = {}] m, got {}",
                    self.height, self.height_jitter
                ),
            );
        }
        Ok(())
    }
}

fn check_count(count: usize) -> Result<(), MapError> {
    if count == 0 || count > MAX_GENERATED {
        return Err(MapError::Generator {
            setting: "count",
            message: format!("need 1 to {MAX_GENERATED} flowers, got {count}"),
        });
    }
    Ok(())
}

impl FlowerMap {
    /// `count` flowers uniformly in `bounds` at height `height` — the paper's test instances
    /// (N points in the 100 m × 10 m row). Ids are 0..count in generation order.
    pub fn uniform(
        count: usize,
        bounds: FieldBounds,
        height: f64,
        seed: u64,
    ) -> Result<Self, MapError> {
        check_count(count)?;
        bounds.validate()?;
        if !(height.is_finite() && (0.0..100.0).contains(&height)) {
            return Err(MapError::Generator {
                setting: "height",
                message: format!("must be in [0, 100) m, got {height}"),
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let flowers = (0..count)
            .map(|i| Flower {
                id: i as u32,
                position: Point3::new(
                    bounds.x_min + bounds.length() * rng.random::<f64>(),
                    bounds.y_min + bounds.width() * rng.random::<f64>(),
                    height,
                ),
            })
            .collect();
        Self::new(flowers)
    }

    /// `count` flowers in strawberry-like beds: parallel beds along x, plants (clusters) spaced
    /// along each bed with jitter, flowers scattered normally about their plant and kept within
    /// the bed. Ids are 0..count in generation order.
    pub fn beds(count: usize, spec: &BedsSpec, seed: u64) -> Result<Self, MapError> {
        check_count(count)?;
        spec.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let b = spec.bounds;
        let pitch = b.width() / spec.beds as f64;
        let per_bed = ((b.length() / spec.cluster_spacing).floor() as usize).clamp(1, 100_000);
        let gap = b.length() / per_bed as f64;
        // Plant centres: evenly spaced with ±25% jitter, so rows look planted, not gridded.
        let mut plants = Vec::with_capacity(spec.beds * per_bed);
        for bed in 0..spec.beds {
            let yc = b.y_min + (bed as f64 + 0.5) * pitch;
            for c in 0..per_bed {
                let jitter = (rng.random::<f64>() - 0.5) * 0.5 * gap;
                let xc = (b.x_min + (c as f64 + 0.5) * gap + jitter).clamp(b.x_min, b.x_max);
                plants.push((xc, yc));
            }
        }
        let half = 0.5 * spec.bed_width;
        let flowers = (0..count)
            .map(|i| {
                let (xc, yc) = plants[rng.random_range(0..plants.len())];
                let x =
                    (xc + spec.cluster_sigma * standard_normal(&mut rng)).clamp(b.x_min, b.x_max);
                let y = (yc + spec.cluster_sigma * standard_normal(&mut rng))
                    .clamp(yc - half, yc + half);
                let z = spec.height + spec.height_jitter * (2.0 * rng.random::<f64>() - 1.0);
                Flower {
                    id: i as u32,
                    position: Point3::new(x, y, z),
                }
            })
            .collect();
        Self::new(flowers)
    }
}
