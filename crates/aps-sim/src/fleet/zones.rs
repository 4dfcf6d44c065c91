//! The boundary zones of a perception fleet and their tokens (see the [module docs](super)).

use aps_autopilot::Autopilot;

use super::{FleetPilot, Order};
use crate::settings::MissionError;
use crate::step::Drone;

/// The zones' tokens: who holds each boundary's zone, and since when each drone has asked.
#[derive(Debug, Clone, Default)]
pub(super) struct Tokens {
    /// Boundary k's zone (between drone k and k + 1): its holder.
    holder: Vec<Option<usize>>,
    /// Each drone: the step it began to wait for a zone, while it waits.
    asked: Vec<Option<u64>>,
    /// Steps so far.
    steps: u64,
    /// Scratch: the drones waiting, in the order they asked.
    queue: Vec<(u64, usize)>,
}

/// The zone of boundary `k` (m): `bound` ± 2d, d = separation/2 + margin.
pub(super) fn zone(bound: f64, d: f64) -> (f64, f64) {
    (bound - 2.0 * d, bound + 2.0 * d)
}

/// Gives drone `i` the zones of the boundaries at its strip's sides (`bounds`: every
/// boundary's x, the K − 1 inner ones).
pub(super) fn keep_to(
    a: &mut Autopilot,
    i: usize,
    bounds: &[f64],
    d: f64,
) -> Result<(), MissionError> {
    for (k, &b) in bounds.iter().enumerate() {
        if k + 1 == i || k == i {
            let (from, to) = zone(b, d);
            a.add_zone(k as u32, from, to)?;
        }
    }
    Ok(())
}

impl Tokens {
    /// Tokens for `drones` drones, `drones` − 1 boundaries, none held.
    pub(super) fn new(drones: usize) -> Self {
        Self {
            holder: vec![None; drones.saturating_sub(1)],
            asked: vec![None; drones],
            steps: 0,
            queue: Vec::with_capacity(drones),
        }
    }

    /// One step's passing of the tokens: a zone its holder gave back (or whose holder was lost
    /// and has landed: `over`) is free; a drone waiting for zones gets them all at once when
    /// all are free, the one that asked first first (ties: the lower drone). Every drone
    /// hears who holds what (the broadcast).
    pub(super) fn pass<P: FleetPilot>(
        &mut self,
        drones: &mut [Drone<P>],
        over: &dyn Fn(usize) -> bool,
    ) -> Result<(), MissionError> {
        self.steps += 1;
        for (k, h) in self.holder.iter_mut().enumerate() {
            let Some(i) = *h else { continue };
            let still = match drones.get(i).map(|d| d.answerer().crew()) {
                // (A crashed drone's autopilot holds nothing: its flight is over.)
                Some(Some(a)) => !over(i) && a.zones().iter().any(|z| z.id == k as u32 && z.held),
                // A lost drone's vehicle holds its zones until the failsafe has landed it.
                Some(None) => !over(i),
                None => false,
            };
            if !still {
                *h = None;
            }
        }
        self.queue.clear();
        for (i, d) in drones.iter().enumerate() {
            let waits = d
                .answerer()
                .crew()
                .is_some_and(|a| a.zones().iter().any(|z| z.wanted));
            let asked = &mut self.asked[i];
            match (waits, *asked) {
                (true, None) => *asked = Some(self.steps),
                (false, _) => *asked = None,
                _ => {}
            }
            if let Some(t) = *asked {
                self.queue.push((t, i));
            }
        }
        self.queue.sort_unstable();
        for &(_, i) in &self.queue {
            let Some(a) = drones[i].answerer_mut().crew_mut() else {
                continue;
            };
            let wanted: Vec<u32> = a
                .zones()
                .iter()
                .filter(|z| z.wanted)
                .map(|z| z.id)
                .collect();
            let free = wanted
                .iter()
                .all(|&k| self.holder.get(k as usize).is_some_and(|h| h.is_none()));
            if free {
                for k in wanted {
                    self.holder[k as usize] = Some(i);
                    a.order(Order::GrantZone(k))?;
                }
            }
        }
        Ok(())
    }

    /// Who holds boundary `k`'s zone.
    pub(super) fn holder(&self, k: usize) -> Option<usize> {
        self.holder.get(k).copied().flatten()
    }
}
