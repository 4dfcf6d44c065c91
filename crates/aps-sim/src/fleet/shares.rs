//! How a fleet shares the field: strips across its length, their interiors and boundary bands
//! (see the [module docs](super)).

use nalgebra::Point3;

use aps_core::flowers::{FieldBounds, Flower, FlowerMap};

use super::FleetSettings;
use crate::settings::MissionError;

/// One drone's share of the field ([`strips`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Share {
    /// Its strip: x from, x to (m).
    pub strip: (f64, f64),
    /// Where it flies in wave 1 (x from, x to; m): the strip less the buffers at its
    /// boundaries (the whole strip with perception).
    pub interior: (f64, f64),
    /// Its flowers of wave 1 (ids as in the map).
    pub flowers: Vec<Flower>,
    /// The band at its strip's right boundary it flies in wave 2 (x from, x to; m), if any.
    pub band: Option<(f64, f64)>,
    /// The band's flowers.
    pub border: Vec<Flower>,
    /// Its launch pad (m).
    pub pad: Point3<f64>,
}

/// The field of `map` cut across its length into `fleet.drones` strips of as near equal flower
/// counts as can be, with a pad each at `launch`'s y and height, in the middle of its strip,
/// and each strip's flowers shared between its interior (wave 1) and the bands at its
/// boundaries (wave 2; see the module docs). Refused: more drones than flowers, pads closer
/// than `pad_spacing`, and strips too narrow for the rule.
pub fn strips(
    map: &FlowerMap,
    field: &FieldBounds,
    launch: Point3<f64>,
    fleet: &FleetSettings,
) -> Result<Vec<Share>, MissionError> {
    let (n, drones) = (map.len(), fleet.drones);
    if drones > n {
        return Err(MissionError::Setting {
            setting: "drones",
            message: format!(
                "{drones} drones for {n} flowers: give each drone one flower at least (fewer drones)"
            ),
        });
    }
    let mut order: Vec<&Flower> = map.flowers().iter().collect();
    order.sort_by(|a, b| {
        a.position
            .x
            .total_cmp(&b.position.x)
            .then(a.position.y.total_cmp(&b.position.y))
            .then(a.id.cmp(&b.id))
    });
    let (base, extra) = (n / drones, n % drones);
    let mut runs = Vec::with_capacity(drones);
    let mut from = 0;
    for k in 0..drones {
        let len = base + usize::from(k < extra);
        runs.push(&order[from..from + len]);
        from += len;
    }
    // The boundaries: halfway between two runs.
    let mut bounds = vec![field.x_min];
    for w in runs.windows(2) {
        bounds.push(0.5 * (w[0][w[0].len() - 1].position.x + w[1][0].position.x));
    }
    bounds.push(field.x_max);
    let mut shares = ranges(&bounds, launch, fleet.buffer());
    for run in &runs {
        for f in run.iter() {
            // Its boundary band, if it lies in one (the boundary k between strips k and k + 1
            // is flown by drone k), else the interior of its strip.
            let x = f.position.x;
            let k = bounds[1..drones]
                .iter()
                .position(|b| (x - b).abs() < fleet.buffer());
            match k {
                Some(k) => shares[k].border.push(**f),
                None => {
                    let s = bounds[1..]
                        .iter()
                        .position(|b| x <= *b)
                        .unwrap_or(drones - 1);
                    shares[s].flowers.push(**f);
                }
            }
        }
    }
    check_pads(&shares, fleet.pad_spacing)?;
    check_rule(&shares, fleet)?;
    Ok(shares)
}

/// The shares of the strips between `bounds` (K + 1 of them, increasing), no flower yet.
fn ranges(bounds: &[f64], launch: Point3<f64>, d: f64) -> Vec<Share> {
    let k = bounds.len() - 1;
    (0..k)
        .map(|i| {
            let (left, right) = (bounds[i], bounds[i + 1]);
            let lo = if i == 0 { left } else { left + d };
            let hi = if i + 1 == k { right } else { right - d };
            Share {
                strip: (left, right),
                interior: (lo, hi),
                flowers: Vec::new(),
                band: (i + 1 < k).then_some((right - d, right + d)),
                border: Vec::new(),
                pad: Point3::new(0.5 * (left + right), launch.y, launch.z),
            }
        })
        .collect()
}

/// The field cut across its length into `drones` strips of equal width, with a pad each at
/// `launch`'s y and height, in the middle of its strip, and no flower known: a perception
/// fleet's shares (each drone finds the flowers of its strip, in one wave). Refused: pads
/// closer than `pad_spacing`.
pub fn equal_strips(
    field: &FieldBounds,
    launch: Point3<f64>,
    drones: usize,
    pad_spacing: f64,
) -> Result<Vec<Share>, MissionError> {
    let width = field.length() / drones as f64;
    let mut bounds: Vec<f64> = (0..drones)
        .map(|k| field.x_min + width * k as f64)
        .collect();
    bounds.push(field.x_max);
    let mut shares = ranges(&bounds, launch, 0.0);
    for s in &mut shares {
        s.band = None;
    }
    check_pads(&shares, pad_spacing)?;
    Ok(shares)
}

fn check_pads(shares: &[Share], pad_spacing: f64) -> Result<(), MissionError> {
    match shares
        .windows(2)
        .find(|w| w[1].pad.x - w[0].pad.x < pad_spacing)
    {
        Some(w) => Err(MissionError::Setting {
            setting: "pad_spacing",
            message: format!(
                "the pads of two neighbouring strips, at x = {:.2} and {:.2} m, are closer than pad_spacing = {pad_spacing} m; use fewer drones or a smaller pad_spacing",
                w[0].pad.x, w[1].pad.x
            ),
        }),
        None => Ok(()),
    }
}

/// Each strip wide enough for the rule (see the module docs).
fn check_rule(shares: &[Share], fleet: &FleetSettings) -> Result<(), MissionError> {
    if shares.len() < 2 {
        return Ok(());
    }
    let need = 2.0 * (fleet.buffer() + fleet.separation + 2.0 * fleet.margin);
    match shares.iter().find(|s| s.strip.1 - s.strip.0 < need) {
        Some(s) => Err(MissionError::Setting {
            setting: "drones",
            message: format!(
                "the strip x ∈ [{:.2}, {:.2}] m is narrower than the {need:.2} m the separation rule needs (separation {} m, margin {} m); use fewer drones",
                s.strip.0, s.strip.1, fleet.separation, fleet.margin
            ),
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The strips share out every flower once, the interiors' between the drones' wave-1
        /// ranges and the bands' in wave 2; every range is `separation` + 2 `margin` from its
        /// neighbours'; the strips tile the field and hold their pads.
        #[test]
        fn strips_share_every_flower_once_and_keep_the_ranges_apart(
            n in 1usize..60,
            drones in 1usize..6,
            seed in 0u64..1000,
        ) {
            prop_assume!(drones <= n);
            let field = FieldBounds::new(40.0, 20.0);
            let map = FlowerMap::uniform(n, field, 0.2, seed).unwrap();
            let launch = Point3::new(0.0, 10.0, 0.0);
            let fleet = FleetSettings { drones, separation: 0.4, margin: 0.1, pad_spacing: 0.1, lose: None };
            let shares = match strips(&map, &field, launch, &fleet) {
                Ok(s) => s,
                // Strips of few flowers can be narrower than the rule allows: refused, said so.
                Err(e) => {
                    prop_assert!(e.to_string().contains("narrower than"), "{}", e);
                    return Ok(());
                }
            };
            prop_assert_eq!(shares.len(), drones);
            let mut ids: Vec<u32> = shares
                .iter()
                .flat_map(|s| s.flowers.iter().chain(&s.border).map(|f| f.id))
                .collect();
            ids.sort_unstable();
            prop_assert_eq!(ids, (0..n as u32).collect::<Vec<_>>());
            prop_assert_eq!(shares[0].strip.0, field.x_min);
            prop_assert_eq!(shares[drones - 1].strip.1, field.x_max);
            let gap = fleet.separation + 2.0 * fleet.margin - 1e-9;
            for w in shares.windows(2) {
                prop_assert_eq!(w[0].strip.1, w[1].strip.0);
                // Wave 1: the interiors apart.
                prop_assert!(w[1].interior.0 - w[0].interior.1 >= gap);
                // Wave 2: drone k's band apart from where drone k + 1 flies (its pad onwards).
                let band = w[0].band.unwrap();
                prop_assert!(w[1].pad.x - band.1 >= gap);
            }
            for s in &shares {
                prop_assert!(s.interior.0 <= s.pad.x && s.pad.x <= s.interior.1);
                prop_assert_eq!(s.pad.y, launch.y);
                for f in &s.flowers {
                    prop_assert!(s.interior.0 <= f.position.x && f.position.x <= s.interior.1);
                }
                for f in &s.border {
                    let (lo, hi) = s.band.unwrap();
                    prop_assert!(lo <= f.position.x && f.position.x <= hi);
                }
            }
        }
    }
}
