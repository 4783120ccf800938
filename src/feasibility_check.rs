//! Item 2 of docs/unknown-bounds.md off the loop's thread: with every new consistent β,
//! the input the task needs for the identified parameters
//! ([`smiarc_controller::feasibility::Feasibility::requirement`]); the first time it
//! exceeds u_max, a warning.
//!
//! One requirement is ~290 000 instructions for the paper scenario (2 000 trajectory
//! points × p = 4): run on the loop's thread at each of the 1 000 SMI updates of the 20 s
//! scenario it was 16 % of `simulate` (issue 11, callgrind). The loop now only hands the
//! β over a bounded channel (fixed-size arrays: nothing allocates per message) to a thread
//! of its own, which computes the requirements in order; the results (first infeasible,
//! last required) are the same as on the loop's thread, whatever the timing.

use crate::summary::InputNeed;
use crossbeam_channel::{bounded, Sender};
use smiarc_contract::messages::MAX_PARAMS;
use smiarc_contract::Scenario;
use smiarc_controller::feasibility::Feasibility;
use std::thread::JoinHandle;

/// A β to check: at plant time `t`, `p` entries of each bound.
#[derive(Debug, Clone, Copy)]
struct Job {
    t: f64,
    p: usize,
    lo: [f64; MAX_PARAMS],
    hi: [f64; MAX_PARAMS],
}

/// What the checks found: the first infeasible β and the last requirement.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Found {
    pub infeasible: Option<InputNeed>,
    pub required: Option<InputNeed>,
}

/// The checking thread and the loop's end of its channel.
pub struct FeasibilityCheck {
    tx: Option<Sender<Job>>,
    worker: Option<JoinHandle<Found>>,
}

/// β's that may wait for the thread before the loop waits for it.
const QUEUE: usize = 256;

impl FeasibilityCheck {
    /// Starts the thread for the scenario's trajectory, model and u_max.
    pub fn start(sc: &Scenario) -> Self {
        let f = Feasibility::from_scenario(sc);
        let u_max = sc.controller.u_max;
        let (tx, rx) = bounded::<Job>(QUEUE);
        let worker = std::thread::Builder::new()
            .name("feasibility".into())
            .spawn(move || {
                let mut found = Found::default();
                for j in rx.iter() {
                    let req = f.requirement(&j.lo[..j.p], &j.hi[..j.p]);
                    let need =
                        InputNeed { t_s: j.t, at_least_n: req.at_least, at_center_n: req.at_center, u_max_n: u_max };
                    found.required = Some(need);
                    if req.at_least > u_max && found.infeasible.is_none() {
                        found.infeasible = Some(need);
                        eprintln!("smiarc: warning: {}", need.infeasible_line());
                    }
                }
                found
            })
            .ok();
        FeasibilityCheck { tx: worker.as_ref().map(|_| tx), worker }
    }

    /// Hands β = [lo, hi] at time `t` to the thread (waits only if [`QUEUE`] β's are
    /// waiting). `p` ≤ MAX_PARAMS (validated scenarios).
    pub fn check(&self, t: f64, lo: &[f64], hi: &[f64]) {
        let Some(tx) = &self.tx else { return };
        let p = lo.len().min(MAX_PARAMS);
        let mut j = Job { t, p, lo: [0.0; MAX_PARAMS], hi: [0.0; MAX_PARAMS] };
        j.lo[..p].copy_from_slice(&lo[..p]);
        j.hi[..p].copy_from_slice(&hi[..p]);
        let _ = tx.send(j);
    }

    /// Every β handed over checked: what was found (nothing if the thread could not start).
    pub fn finish(mut self) -> Found {
        self.tx = None;
        self.worker.take().and_then(|w| w.join().ok()).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thread_finds_what_the_loop_would() {
        let sc = smiarc_contract::load_scenario("paper", &[]).unwrap();
        let f = Feasibility::from_scenario(&sc);
        let c = FeasibilityCheck::start(&sc);
        let fits = ([0.1, 0.1, 0.1, 0.0], [0.1, 0.1, 0.1, 0.0]);
        let heavy = ([0.3, 0.1, 0.1, 0.0], [0.3, 0.1, 0.1, 0.0]);
        let heavier = ([0.5, 0.1, 0.1, 0.0], [0.5, 0.1, 0.1, 0.0]);
        c.check(1.0, &fits.0, &fits.1);
        c.check(2.0, &heavy.0, &heavy.1);
        c.check(3.0, &heavier.0, &heavier.1);
        c.check(4.0, &fits.0, &fits.1);
        let found = c.finish();
        let first = found.infeasible.expect("M = 0.3 needs more than u_max = 20 N");
        assert_eq!(first.t_s, 2.0);
        assert_eq!(first.at_least_n, f.requirement(&heavy.0, &heavy.1).at_least);
        let last = found.required.expect("four checks");
        assert_eq!(last.t_s, 4.0);
        assert_eq!(last.at_least_n, f.requirement(&fits.0, &fits.1).at_least);
    }
}
