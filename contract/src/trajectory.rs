//! `[trajectory]`: the desired trajectory's kind and its fields, their validation (errors
//! name the field), the moves' profile (planned once) and the travel check.

use crate::moves::{MoveLimits, MovesProfile, PlannedMove};
use crate::scenario::{non_negative, positive, ConfigError};
use crate::signals::{Chirp, Multisine};
use crate::signals_check;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// At most this many moves in all (`moves` × `repeat`): the profile is a table.
pub const MAX_MOVES: usize = 100_000;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryKind {
    /// x_d = offset + amplitude·sin(2π·frequency_hz·t + phase).
    #[default]
    Sine,
    /// Jerk-limited point-to-point moves (ruckig), each followed by a dwell.
    Moves,
    /// x_d = offset + Σ amplitudesᵢ·sin(2π·frequencies_hzᵢ·t + phasesᵢ), for identification.
    Multisine,
    /// x_d = offset + amplitude·sin φ(t), the frequency sweeping f0_hz → f1_hz over sweep_s
    /// and back (crate::signals::Chirp).
    Chirp,
}

impl TrajectoryKind {
    pub fn as_str(self) -> &'static str {
        match self {
            TrajectoryKind::Sine => "sine",
            TrajectoryKind::Moves => "moves",
            TrajectoryKind::Multisine => "multisine",
            TrajectoryKind::Chirp => "chirp",
        }
    }

    /// The fields of this kind.
    pub fn fields(self) -> &'static [&'static str] {
        match self {
            TrajectoryKind::Sine => &["amplitude", "frequency_hz", "phase", "offset"],
            TrajectoryKind::Moves => &["moves", "repeat", "v_max", "a_max", "j_max"],
            TrajectoryKind::Multisine => &["frequencies_hz", "amplitudes", "phases", "offset"],
            TrajectoryKind::Chirp => &["amplitude", "f0_hz", "f1_hz", "sweep_s", "offset"],
        }
    }
}

/// One move: to `target` (m), then rest there `dwell_s` (s, default 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Move {
    pub target: f64,
    #[serde(default)]
    pub dwell_s: f64,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trajectory {
    pub kind: TrajectoryKind,
    /// `sine`: A, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<f64>,
    /// `sine`: f, Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequency_hz: Option<f64>,
    /// `sine`: rad.
    #[serde(default)]
    pub phase: f64,
    /// `sine`: m.
    #[serde(default)]
    pub offset: f64,
    /// `moves`: the targets, in order, from rest at plant.x0[0].
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub moves: Vec<Move>,
    /// `moves`: how many times the list runs (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repeat: Option<u32>,
    /// `moves`: |ẋ_d| ≤ v_max, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v_max: Option<f64>,
    /// `moves`: |ẍ_d| ≤ a_max, m/s².
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a_max: Option<f64>,
    /// `moves`: |x⃛_d| ≤ j_max, m/s³.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub j_max: Option<f64>,
    /// `multisine`: the components' frequencies, Hz.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frequencies_hz: Vec<f64>,
    /// `multisine`: their amplitudes, m.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub amplitudes: Vec<f64>,
    /// `multisine`: their phases, rad (default 0).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub phases: Vec<f64>,
    /// `chirp`: the start frequency, Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f0_hz: Option<f64>,
    /// `chirp`: the frequency at the end of a sweep, Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f1_hz: Option<f64>,
    /// `chirp`: one sweep's duration, s (f0 → f1; the next sweeps back).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep_s: Option<f64>,
}

impl Trajectory {
    /// A sine (the fields of `kind = "sine"`).
    pub fn sine(amplitude: f64, frequency_hz: f64, phase: f64, offset: f64) -> Self {
        Trajectory {
            kind: TrajectoryKind::Sine,
            amplitude: Some(amplitude),
            frequency_hz: Some(frequency_hz),
            phase,
            offset,
            ..Default::default()
        }
    }

    /// `sine`: A (0 for another kind).
    pub fn amplitude(&self) -> f64 {
        self.amplitude.unwrap_or(0.0)
    }

    /// `sine`: f (0 for another kind).
    pub fn frequency_hz(&self) -> f64 {
        self.frequency_hz.unwrap_or(0.0)
    }

    /// The moves' limits (0 where not given: validation refuses that).
    pub fn move_limits(&self) -> MoveLimits {
        MoveLimits {
            v_max: self.v_max.unwrap_or(0.0),
            a_max: self.a_max.unwrap_or(0.0),
            j_max: self.j_max.unwrap_or(0.0),
        }
    }

    /// `moves`: the profile from rest at `start` (validated fields: it plans).
    pub fn plan_moves(&self, start: f64) -> Result<MovesProfile, ConfigError> {
        let moves: Vec<PlannedMove> =
            self.moves.iter().map(|m| PlannedMove { target: m.target, dwell_s: m.dwell_s }).collect();
        MovesProfile::plan(start, &moves, self.repeat.unwrap_or(1), self.move_limits())
            .map_err(|e| ConfigError::new(format!("trajectory.moves[{}]", e.move_index), format!("ruckig: {}", e.why)))
    }

    /// `multisine`: its components (validated fields).
    pub fn multisine(&self) -> Multisine {
        Multisine::new(self.offset, &self.frequencies_hz, &self.amplitudes, &self.phases)
    }

    /// `chirp`: the sweep (validated fields).
    pub fn chirp(&self) -> Chirp {
        Chirp {
            amplitude: self.amplitude(),
            offset: self.offset,
            f0_hz: self.f0_hz.unwrap_or(0.0),
            f1_hz: self.f1_hz.unwrap_or(0.0),
            sweep_s: self.sweep_s.unwrap_or(1.0),
        }
    }

    /// Which fields are set.
    fn set_fields(&self) -> [(&'static str, bool); 15] {
        [
            ("amplitude", self.amplitude.is_some()),
            ("frequency_hz", self.frequency_hz.is_some()),
            ("phase", self.phase != 0.0),
            ("offset", self.offset != 0.0),
            ("moves", !self.moves.is_empty()),
            ("repeat", self.repeat.is_some()),
            ("v_max", self.v_max.is_some()),
            ("a_max", self.a_max.is_some()),
            ("j_max", self.j_max.is_some()),
            ("frequencies_hz", !self.frequencies_hz.is_empty()),
            ("amplitudes", !self.amplitudes.is_empty()),
            ("phases", !self.phases.is_empty()),
            ("f0_hz", self.f0_hz.is_some()),
            ("f1_hz", self.f1_hz.is_some()),
            ("sweep_s", self.sweep_s.is_some()),
        ]
    }

    /// Checks the fields of the kind and refuses those of another.
    pub fn validate(&self, order: usize) -> Result<(), ConfigError> {
        let own = self.kind.fields();
        if let Some((name, _)) = self.set_fields().iter().find(|(n, set)| *set && !own.contains(n)) {
            return Err(ConfigError::new(
                format!("trajectory.{name}"),
                format!("does not apply to kind = \"{}\" (its fields: {})", self.kind.as_str(), own.join(", ")),
            ));
        }
        if !self.phase.is_finite() || !self.offset.is_finite() {
            return Err(ConfigError::new("trajectory", "phase and offset must be finite"));
        }
        match self.kind {
            TrajectoryKind::Sine => self.validate_sine(),
            TrajectoryKind::Moves => self.validate_moves(order),
            TrajectoryKind::Multisine => signals_check::multisine(self),
            TrajectoryKind::Chirp => signals_check::chirp(self, order),
        }
    }

    fn validate_sine(&self) -> Result<(), ConfigError> {
        let a = required("trajectory.amplitude", self.amplitude, "sine")?;
        let f = required("trajectory.frequency_hz", self.frequency_hz, "sine")?;
        non_negative("trajectory.amplitude", a)?;
        non_negative("trajectory.frequency_hz", f)
    }

    fn validate_moves(&self, order: usize) -> Result<(), ConfigError> {
        if order > 2 {
            return Err(ConfigError::new(
                "trajectory.kind",
                format!(
                    "\"moves\" gives x_d, ẋ_d, ẍ_d continuous (x⃛_d steps): model.order must be 1 or 2 (got {order})"
                ),
            ));
        }
        for (name, v) in [("v_max", self.v_max), ("a_max", self.a_max), ("j_max", self.j_max)] {
            let field = format!("trajectory.{name}");
            positive(&field, required(&field, v, "moves")?)?;
        }
        if self.moves.is_empty() {
            return Err(ConfigError::new("trajectory.moves", "needs at least one move ({ target = …, dwell_s = … })"));
        }
        let repeat = self.repeat.unwrap_or(1);
        if repeat == 0 || self.moves.len().saturating_mul(repeat as usize) > MAX_MOVES {
            return Err(ConfigError::new(
                "trajectory.repeat",
                format!("must be ≥ 1, with at most {MAX_MOVES} moves in all (moves × repeat; got {repeat})"),
            ));
        }
        for (i, m) in self.moves.iter().enumerate() {
            if !m.target.is_finite() {
                return Err(ConfigError::new(format!("trajectory.moves[{i}].target"), "must be finite, m"));
            }
            non_negative(&format!("trajectory.moves[{i}].dwell_s"), m.dwell_s)?;
        }
        Ok(())
    }

    /// The field that sets x_d at `t` (for the travel check's error).
    fn field_at(&self, prof: Option<&MovesProfile>, t: f64) -> String {
        match prof {
            Some(p) => format!("trajectory.moves[{}].target", p.segment_at(t).move_index),
            None if self.kind == TrajectoryKind::Multisine => "trajectory.amplitudes".into(),
            None => "trajectory.amplitude".into(),
        }
    }

    /// x_d sampled every `h` over [0, `duration`] stays inside `travel` (start: plant.x0[0]).
    pub fn check_travel(&self, start: f64, travel: [f64; 2], h: f64, duration: f64) -> Result<(), ConfigError> {
        let prof = match self.kind {
            TrajectoryKind::Moves => Some(self.plan_moves(start)?),
            _ => None,
        };
        let (w, a) = (TAU * self.frequency_hz(), self.amplitude());
        let (multi, chirp) = (self.multisine(), self.chirp());
        let steps = (duration / h).round() as u64;
        for k in 0..=steps {
            let t = k as f64 * h;
            let x = match (&prof, self.kind) {
                (Some(p), _) => p.position(t),
                (None, TrajectoryKind::Multisine) => multi.position(t),
                (None, TrajectoryKind::Chirp) => chirp.position(t),
                (None, _) => self.offset + a * (w * t + self.phase).sin(),
            };
            if !(travel[0]..=travel[1]).contains(&x) {
                let side = if x > travel[1] { "> x_max" } else { "< x_min" };
                return Err(ConfigError::new(
                    self.field_at(prof.as_ref(), t),
                    format!(
                        "the trajectory leaves plant.travel = [{}, {}] m: x_d = {x} m {side} at t = {t:.4} s",
                        travel[0], travel[1]
                    ),
                ));
            }
        }
        Ok(())
    }
}

pub(crate) fn required(field: &str, v: Option<f64>, kind: &str) -> Result<f64, ConfigError> {
    v.ok_or_else(|| ConfigError::new(field, format!("is required for kind = \"{kind}\"")))
}

#[cfg(test)]
#[path = "trajectory_tests.rs"]
mod tests;
