//! The search state: edge states (free, forced, excluded), forced degrees and path ends, and
//! the trail that undoes them on backtracking.

use super::{EXCLUDED, FORCED, FREE, Search, Undo};

impl Search<'_> {
    #[inline(always)]
    pub(super) fn idx(&self, i: usize, j: usize) -> usize {
        i * self.n + j
    }

    #[inline(always)]
    pub(super) fn allowed(&self, i: usize, j: usize) -> bool {
        let s = self.state[self.idx(i, j)];
        s == FORCED
            || (s == FREE
                && self.w[self.idx(i, j)].is_finite()
                && self.fdeg[i] < 2
                && self.fdeg[j] < 2)
    }

    pub(super) fn set_state(&mut self, i: usize, j: usize, s: u8) {
        let (a, b) = (self.idx(i, j), self.idx(j, i));
        self.trail.push(Undo::State(a, self.state[a]));
        self.trail.push(Undo::State(b, self.state[b]));
        self.state[a] = s;
        self.state[b] = s;
    }

    /// Forces edge (a, b); false if that is impossible (degree 3 or a premature cycle).
    pub(super) fn force(&mut self, a: usize, b: usize) -> bool {
        if self.state[self.idx(a, b)] == FORCED {
            return true;
        }
        if self.state[self.idx(a, b)] == EXCLUDED
            || self.fdeg[a] >= 2
            || self.fdeg[b] >= 2
            || !self.w[self.idx(a, b)].is_finite()
        {
            return false;
        }
        let (ea, eb) = (self.end_of[a], self.end_of[b]);
        if ea == b && self.forced_edges + 1 < self.n {
            return false; // would close a cycle short of a tour
        }
        self.set_state(a, b, FORCED);
        self.trail.push(Undo::Forced {
            a,
            b,
            ea,
            eb,
            old_ea: self.end_of[ea],
            old_eb: self.end_of[eb],
        });
        self.fdeg[a] += 1;
        self.fdeg[b] += 1;
        self.end_of[ea] = eb;
        self.end_of[eb] = ea;
        self.forced_edges += 1;
        true
    }

    pub(super) fn undo_to(&mut self, mark: usize) {
        while self.trail.len() > mark {
            match self.trail.pop() {
                Some(Undo::State(k, s)) => self.state[k] = s,
                Some(Undo::Forced {
                    a,
                    b,
                    ea,
                    eb,
                    old_ea,
                    old_eb,
                }) => {
                    self.end_of[eb] = old_eb;
                    self.end_of[ea] = old_ea;
                    self.fdeg[a] -= 1;
                    self.fdeg[b] -= 1;
                    self.forced_edges -= 1;
                }
                None => break,
            }
        }
    }
}
