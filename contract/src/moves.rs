//! Jerk-limited point-to-point moves: the profile of `trajectory.kind = "moves"`.
//!
//! Each move goes from rest to rest (ẋ = ẍ = 0 at both ends) under |ẋ| ≤ v_max,
//! |ẍ| ≤ a_max, |x⃛| ≤ j_max, time-optimally; its profile is ruckig's (the `rsruckig`
//! port: up to seven phases of constant jerk). The whole list (repeated `repeat` times) is
//! planned once, when the trajectory is built, into a table of [`Segment`]s; sampling it
//! ([`MovesProfile::sample`]) is a binary search and one cubic, and allocates nothing.
//! x_d, ẋ_d and ẍ_d are continuous (ẍ_d is piecewise linear), x⃛_d piecewise constant.
//! Each dwell starts exactly at its target, at rest; after the last dwell x_d holds the
//! last target.

use rsruckig::prelude::*;

/// The kinematic limits of every move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoveLimits {
    pub v_max: f64,
    pub a_max: f64,
    pub j_max: f64,
}

/// One move of the plan: where it goes and how long it then rests there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedMove {
    pub target: f64,
    pub dwell_s: f64,
}

/// A piece of constant jerk from `t0` on, with the state (p, v, a) at `t0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub t0: f64,
    pub p: f64,
    pub v: f64,
    pub a: f64,
    pub j: f64,
    /// The index of the move (into the list, before repetition) this segment belongs to.
    pub move_index: usize,
}

/// A dwell: the axis rests at `target` over [`start`, `end`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dwell {
    pub move_index: usize,
    pub start: f64,
    pub end: f64,
    pub target: f64,
}

/// The planned profile of a list of moves.
#[derive(Debug, Clone, PartialEq)]
pub struct MovesProfile {
    segments: Vec<Segment>,
    dwells: Vec<Dwell>,
    end: f64,
}

/// Why a plan failed: ruckig refused move `move_index` (the limits are validated before,
/// so this is not expected).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanError {
    pub move_index: usize,
    pub why: String,
}

impl MovesProfile {
    /// Plans `moves` (`repeat` times over) from rest at `start`.
    pub fn plan(start: f64, moves: &[PlannedMove], repeat: u32, lim: MoveLimits) -> Result<Self, PlanError> {
        let mut otg = Ruckig::<1, ThrowErrorHandler>::new(None, 1e-3);
        let mut input = InputParameter::new(None);
        input.max_velocity[0] = lim.v_max;
        input.max_acceleration[0] = lim.a_max;
        input.max_jerk[0] = lim.j_max;
        let mut traj = Trajectory::new(None);
        let mut prof = MovesProfile { segments: Vec::new(), dwells: Vec::new(), end: 0.0 };
        let (mut t, mut at) = (0.0, start);
        for (move_index, m) in (0..repeat).flat_map(|_| moves.iter().enumerate()) {
            input.current_position[0] = at;
            input.target_position[0] = m.target;
            otg.calculate(&input, &mut traj).map_err(|e| PlanError { move_index, why: e.to_string() })?;
            t = prof.push_move(&traj, t, move_index);
            // the dwell (or the hold, for a zero dwell): exactly at the target, at rest
            let seg = Segment { t0: t, p: m.target, v: 0.0, a: 0.0, j: 0.0, move_index };
            prof.segments.push(seg);
            prof.dwells.push(Dwell { move_index, start: t, end: t + m.dwell_s, target: m.target });
            t += m.dwell_s;
            at = m.target;
        }
        if prof.segments.is_empty() {
            return Ok(MovesProfile::hold(start));
        }
        prof.end = t;
        Ok(prof)
    }

    /// A profile that only holds `x` (at rest).
    pub fn hold(x: f64) -> Self {
        let seg = Segment { t0: 0.0, p: x, v: 0.0, a: 0.0, j: 0.0, move_index: 0 };
        MovesProfile { segments: vec![seg], dwells: Vec::new(), end: 0.0 }
    }

    /// Appends the phases of one ruckig profile that start at `t`; returns its end time.
    fn push_move(&mut self, traj: &Trajectory<1>, t: f64, move_index: usize) -> f64 {
        let Some(p) = traj.get_profiles().first().map(|s| s[0]) else { return t };
        let mut t0 = t;
        for i in 0..7 {
            if p.t[i] > 0.0 {
                let seg = Segment { t0, p: p.p[i], v: p.v[i], a: p.a[i], j: p.j[i], move_index };
                self.segments.push(seg);
                t0 += p.t[i];
            }
        }
        t + traj.get_duration()
    }

    /// Writes [x_d, ẋ_d, ẍ_d, x⃛_d, 0, …] at time `t` into `out` (as many as it holds).
    /// Before t = 0 the start holds; after the end, the last target. Allocates nothing.
    #[inline]
    pub fn sample(&self, t: f64, out: &mut [f64]) {
        let s = self.segment_at(t);
        let d = (t - s.t0).max(0.0);
        let state =
            [s.p + d * (s.v + d * (s.a / 2.0 + d * s.j / 6.0)), s.v + d * (s.a + d * s.j / 2.0), s.a + d * s.j, s.j];
        for (i, o) in out.iter_mut().enumerate() {
            *o = state.get(i).copied().unwrap_or(0.0);
        }
    }

    /// The segment in force at `t` (the last one that starts at or before it).
    #[inline]
    pub fn segment_at(&self, t: f64) -> &Segment {
        let i = self.segments.partition_point(|s| s.t0 <= t);
        &self.segments[i.saturating_sub(1)]
    }

    /// x_d(t).
    pub fn position(&self, t: f64) -> f64 {
        let mut x = [0.0];
        self.sample(t, &mut x);
        x[0]
    }

    /// The dwells, in time order (one per move, a zero dwell included).
    pub fn dwells(&self) -> &[Dwell] {
        &self.dwells
    }

    /// The end of the last dwell, s (x_d holds from then on).
    pub fn end(&self) -> f64 {
        self.end
    }
}

#[cfg(test)]
#[path = "moves_tests.rs"]
mod tests;
