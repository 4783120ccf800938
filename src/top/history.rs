//! What the monitor remembers between health messages: |e| and u over the last minute,
//! for the sparklines.

use smiarc_contract::health::StackHealth;
use std::collections::VecDeque;

/// Points kept (one per health message, ~10 per second).
pub const KEEP: usize = 600;

#[derive(Debug, Default)]
pub struct History {
    pub e_abs: VecDeque<f64>,
    pub u: VecDeque<f64>,
    run_id: u64,
}

impl History {
    pub fn push(&mut self, h: &StackHealth) {
        if h.header.run_id != self.run_id {
            self.e_abs.clear();
            self.u.clear();
            self.run_id = h.header.run_id;
        }
        for (q, v) in [(&mut self.e_abs, h.e_abs_max), (&mut self.u, h.u_last)] {
            if q.len() == KEEP {
                q.pop_front();
            }
            q.push_back(v);
        }
    }

    /// The last `width` points of `q` as sparkline bars: |e| on a log scale (1e-8 m .. the
    /// largest value shown), u linear on [−u_max, u_max].
    pub fn bars(q: &VecDeque<f64>, width: usize, log: bool, u_max: f64) -> Vec<u64> {
        let skip = q.len().saturating_sub(width);
        let tail: Vec<f64> = q.iter().skip(skip).copied().collect();
        if log {
            let top = tail.iter().copied().fold(1e-7_f64, f64::max).log10();
            let floor = -8.0;
            tail.iter().map(|v| (((v.max(1e-8).log10() - floor) / (top - floor).max(1e-9)) * 100.0) as u64).collect()
        } else {
            tail.iter().map(|v| (((v / u_max.max(1e-12)).clamp(-1.0, 1.0) + 1.0) * 50.0) as u64).collect()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_last_minute_and_restarts_with_a_new_run() {
        let mut hist = History::default();
        let mut h = StackHealth::default();
        h.header.run_id = 1;
        for i in 0..(KEEP + 5) {
            h.e_abs_max = i as f64;
            hist.push(&h);
        }
        assert_eq!(hist.e_abs.len(), KEEP);
        assert_eq!(hist.e_abs[0], 5.0);
        h.header.run_id = 2;
        hist.push(&h);
        assert_eq!(hist.e_abs.len(), 1);
        let b = History::bars(&[-20.0, 0.0, 20.0].into_iter().collect(), 10, false, 20.0);
        assert_eq!(b, [0, 50, 100]);
    }
}
