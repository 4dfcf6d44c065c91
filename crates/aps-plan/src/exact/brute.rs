//! Exhaustive search: the reference every other solver is tested against.

use crate::problem::{PathProblem, PathResult, PlanError, Stats, Status};

/// Largest problem [`brute_force`] accepts (10! = 3.6 million orders).
pub const BRUTE_FORCE_MAX: usize = 10;

/// The optimum by trying every order (Heap's algorithm). For tests and tiny problems.
pub fn brute_force(p: &PathProblem) -> Result<PathResult, PlanError> {
    let n = p.len();
    if n > BRUTE_FORCE_MAX {
        return Err(PlanError::MethodLimit {
            method: "brute force",
            max: BRUTE_FORCE_MAX,
            n,
        });
    }
    let mut a: Vec<usize> = (0..n).collect();
    let mut best = a.clone();
    let mut best_len = p.length(&a);
    let mut c = vec![0usize; n];
    let mut count = 1u64;
    let mut i = 1;
    while i < n {
        if c[i] < i {
            if i % 2 == 0 {
                a.swap(0, i);
            } else {
                a.swap(c[i], i);
            }
            let l = p.length(&a);
            count += 1;
            if l < best_len {
                best_len = l;
                best.copy_from_slice(&a);
            }
            c[i] += 1;
            i = 1;
        } else {
            c[i] = 0;
            i += 1;
        }
    }
    let r = p.result(
        best,
        Status::Optimal,
        None,
        Stats {
            iterations: count,
            ..Stats::default()
        },
    );
    Ok(PathResult {
        lower_bound: Some(r.length),
        ..r
    })
}
