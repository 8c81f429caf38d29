//! Shrinking a failing sequence: drop runs of inputs (delta debugging),
//! then shorten streams and waits, keeping every change after which the
//! same promise still breaks.

use super::{run, Input, Sequence};
use crate::sim::invariants::Invariant;

/// The smallest sequence found that still breaks `inv`, within `budget`
/// replays.
pub fn shrink(seq: &Sequence, inv: Invariant, budget: usize) -> Sequence {
    let mut best = seq.clone();
    let mut tries = 0usize;
    let fails = |s: &Sequence, tries: &mut usize| {
        *tries += 1;
        run(s).map(|o| o.broke(inv)).unwrap_or(false)
    };
    // drop chunks, halving their size
    let mut chunk = best.steps.len().div_ceil(2).max(1);
    loop {
        let mut i = 0;
        let mut changed = false;
        while i < best.steps.len() && tries < budget {
            let mut cand = best.clone();
            let end = (i + chunk).min(cand.steps.len());
            cand.steps.drain(i..end);
            if fails(&cand, &mut tries) {
                best = cand;
                changed = true;
            } else {
                i += chunk;
            }
        }
        if tries >= budget || (chunk == 1 && !changed) {
            break;
        }
        if !changed {
            chunk = (chunk / 2).max(1);
        }
    }
    // shorten what lasts: halve, while it still fails
    for i in 0..best.steps.len() {
        loop {
            if tries >= budget {
                return best;
            }
            let mut cand = best.clone();
            let shorter = match &mut cand.steps[i] {
                Input::Setpoint { secs, .. }
                | Input::Sticks { secs, .. }
                | Input::Silence { secs }
                | Input::Wait { secs } => {
                    if *secs < 0.5 {
                        false
                    } else {
                        *secs = (*secs * 0.5 * 10.0).round() / 10.0;
                        true
                    }
                }
                _ => false,
            };
            if !shorter || !fails(&cand, &mut tries) {
                break;
            }
            best = cand;
        }
    }
    best
}
