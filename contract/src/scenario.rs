//! The scenario format: every parameter of Table I and docs/paper-notes.md in one TOML document.
//!
//! Scenarios are loaded by name (embedded: `paper`, `paper-1khz`, …) or from a path, then
//! `--set a.b.c=value` overrides are applied to the TOML tree by dotted path, then the
//! document is deserialised (unknown keys and wrong types are errors naming the field),
//! then [`Scenario::validate`] checks the rules that types cannot express.

use crate::model::ModelStructure;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Scenarios embedded in the binary, so nothing needs a file: (name, TOML text).
pub const EMBEDDED: &[(&str, &str)] = &[
    ("paper", include_str!("../../scenarios/paper.toml")),
    ("paper-1khz", include_str!("../../scenarios/paper-1khz.toml")),
    ("small-epsilon", include_str!("../../scenarios/small-epsilon.toml")),
    ("outliers", include_str!("../../scenarios/outliers.toml")),
    ("outside-bounds", include_str!("../../scenarios/outside-bounds.toml")),
    ("moves", include_str!("../../scenarios/moves.toml")),
    ("excite", include_str!("../../scenarios/excite.toml")),
];

/// A configuration error: the offending field (dotted path) and the rule it breaks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    pub field: String,
    pub rule: String,
}

impl ConfigError {
    /// The rule is kept on one line (a parser's multi-line message is joined with `; `).
    pub fn new(field: impl Into<String>, rule: impl Into<String>) -> Self {
        let rule: String = rule.into();
        let rule = rule.lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join("; ");
        ConfigError { field: field.into(), rule }
    }

    /// A parser's message kept as it is: its lines, and the caret under the column.
    pub fn verbatim(field: impl Into<String>, rule: impl Into<String>) -> Self {
        ConfigError { field: field.into(), rule: rule.into().trim_end().to_string() }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "invalid scenario: {}", self.rule)
        } else {
            write!(f, "invalid scenario field `{}`: {}", self.field, self.rule)
        }
    }
}

impl std::error::Error for ConfigError {}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Simulated time, s.
    pub duration_s: f64,
    pub rates: Rates,
    pub model: ModelStructure,
    pub plant: PlantParams,
    pub trajectory: Trajectory,
    pub controller: ControllerParams,
    pub identifier: IdentifierParams,
    /// The plant side's supervision of the command stream (docs/plant-contract.md).
    #[serde(default)]
    pub supervision: Supervision,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rates {
    /// h: controller and plant sample period, s.
    pub control_period_s: f64,
    /// T: SMI period, s; a whole multiple of h.
    pub smi_period_s: f64,
    /// RK4 sub-steps per control period.
    pub plant_substeps: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantParams {
    /// True θ = [θ_xn, θ_φ…] (order as `model.parameter_names`).
    pub theta: Vec<f64>,
    /// Initial state x̄(0) (n entries).
    pub x0: Vec<f64>,
    /// F_r(x) = a·sin(2πx/pitch): cogging (part of Δ, unknown to the controller).
    pub cogging_amplitude: f64,
    pub cogging_pitch: f64,
    /// d(t) = a·sin(2πft): external disturbance (part of Δ).
    pub disturbance_amplitude: f64,
    pub disturbance_frequency_hz: f64,
    /// Measurement outliers for fault scenarios: every `outlier_every` samples, add
    /// `outlier_magnitude` to the measured x̄[`outlier_index`] (0 = off).
    #[serde(default)]
    pub outlier_every: u64,
    #[serde(default)]
    pub outlier_index: usize,
    #[serde(default)]
    pub outlier_magnitude: f64,
    /// [x_min, x_max], m: the axis's travel (a drive's software position limits, 0x607D).
    /// A trajectory that leaves it is refused; a measured x outside it safe-stops the plant
    /// side (a `travel` fault, docs/plant-contract.md). Absent: no limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub travel: Option<[f64; 2]>,
}

pub use crate::trajectory::{Move, Trajectory, TrajectoryKind};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Norm {
    Euclidean,
    /// |·|₁: a larger h than the Euclidean norm (still satisfies the inequality of (35)).
    L1,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShrinkProfile {
    /// f(x) = x (the paper's choice for a digital implementation).
    Linear,
    /// f(x) = 3x² − 2x³ (f'(0) = f'(1) = 0: ρ̂ differentiable, as (24) asks in theory).
    Smooth,
}

/// How ρ̂ follows the SMI bounds β (docs/unknown-bounds.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoundsRule {
    /// The paper's bound shrinking (28)–(29): ρ̂ only ever tightens inside ρ̂(0); a β that
    /// would cross ρ̂ freezes that parameter. A ρ̂(0) that misses θ stays wrong.
    #[default]
    Shrink,
    /// `shrink` while the identifier's evidence is consistent with ρ̂; when a β from a
    /// consistent SMI update (the identifier's `consistent` flag: no divergence, reset or
    /// outlier within `identifier.evidence_holdoff_s`) shows that θ is not in ρ̂ (the
    /// running intersection of the consistent β's is disjoint from ρ̂ on a coordinate),
    /// ρ̂(0) is refuted: all of ρ̂ moves, once, to that intersection, and from then on
    /// tightens with every consistent β only. With θ inside ρ̂(0) it never fires and gives
    /// the same run as `shrink`, bit for bit.
    FollowSmi,
}

impl BoundsRule {
    pub fn as_str(&self) -> &'static str {
        match self {
            BoundsRule::Shrink => "shrink",
            BoundsRule::FollowSmi => "follow_smi",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerParams {
    pub lambda: f64,
    pub ks1: f64,
    pub ks2: f64,
    pub epsilon: f64,
    pub u_max: f64,
    pub gamma: Vec<f64>,
    pub theta_hat0: Vec<f64>,
    pub rho_lower0: Vec<f64>,
    pub rho_upper0: Vec<f64>,
    pub norm: Norm,
    pub shrink_profile: ShrinkProfile,
    /// How ρ̂ follows β: `shrink` (the paper's (28)–(29), the default) or `follow_smi`
    /// (relocates a ρ̂(0) that the identifier's consistent evidence refutes).
    #[serde(default)]
    pub bounds_rule: BoundsRule,
    pub pid: PidParams,
    /// Command horizon, s: with each command the controller publishes its predicted inputs
    /// for the next `horizon_s / control_period_s` periods (at most
    /// [`crate::messages::MAX_HORIZON`]); a plant applies them on missed deadlines. 0 = no
    /// horizon (the plant holds the last command).
    #[serde(default = "default_horizon_s")]
    pub horizon_s: f64,
    /// How the horizon is predicted.
    #[serde(default)]
    pub horizon_predictor: HorizonPredictor,
}

/// The default command horizon, s (docs/faults.md has the measurements behind it).
pub const DEFAULT_HORIZON_S: f64 = 0.015;

fn default_horizon_s() -> f64 {
    DEFAULT_HORIZON_S
}

/// How the controller predicts the inputs of its command horizon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HorizonPredictor {
    /// The ARC law (33) on the desired trajectory (e = 0, so φ_c = φ_c(x̄_d)) with θ̂ and
    /// the last robust feedback u_s held: u(k+j) = sat(−φ_c(x̄_d(t_{k+j}))ᵀθ̂ + sign·u_s(k)).
    #[default]
    Desired,
    /// The ARC law on the states predicted by the nominal model with θ̂ (one explicit step
    /// of θ̂_xn x⁽ⁿ⁾ = φᵀθ̂_φ + u per period from x̄(t_k)).
    Model,
}

/// The plant side's supervision of the command stream, as a drive's: a time budget and a
/// leaky miss counter. Either one running out is a safe stop (u = 0, re-arm by handshake).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Supervision {
    /// Longest open-loop stretch, s: periods since the last fresh command, run on the
    /// horizon (or on the held command where there is none), before the safe stop.
    pub budget_s: f64,
    /// Limit of the leaky miss counter (+`miss_increment` per missed command,
    /// −`miss_decrement` per fresh one; EtherCAT's sync error counter, object 0x10F1:02);
    /// above it: safe stop. 0 = automatic: 4 × the budget in periods (so one stall within
    /// the budget never trips it; a sustained miss rate above 1/4 does).
    pub miss_limit: u64,
    pub miss_increment: u64,
    pub miss_decrement: u64,
}

impl Default for Supervision {
    fn default() -> Self {
        Supervision { budget_s: DEFAULT_HORIZON_S, miss_limit: 0, miss_increment: 3, miss_decrement: 1 }
    }
}

impl Supervision {
    /// The budget in whole periods of `h` (at least 1).
    pub fn budget_periods(&self, h: f64) -> u64 {
        ((self.budget_s / h).round() as u64).max(1)
    }
    /// The counter limit in effect (the automatic one where `miss_limit` = 0).
    pub fn limit(&self, h: f64) -> u64 {
        if self.miss_limit == 0 {
            (4 * self.budget_periods(h)).max(4 * self.miss_increment)
        } else {
            self.miss_limit
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidParams {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DivergencePolicy {
    /// Keep the last good ellipsoid; the offending sample is dropped.
    Freeze,
    /// Restart the OBE from P(0) = p0·I around θc(0).
    Reset,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifierParams {
    /// w of H_f(s) = w/(s + w), rad/s.
    pub w: f64,
    /// P(0) = p0·I.
    pub p0: f64,
    /// θc(0).
    pub theta_c0: Vec<f64>,
    /// δ used by the SMI = δ·(1 + delta_inflation): margin for discretisation error.
    pub delta_inflation: f64,
    pub divergence_policy: DivergencePolicy,
    /// G = φ'ᵀPφ' below this carries no information: ω = 0.
    pub min_gain: f64,
    /// Measurement gate: a sample whose state moved faster than this since the last
    /// accepted one (|Δx̄_i|/Δt > max_rate[i], per state; e.g. [m/s, m/s²]) is an outlier:
    /// it is not filtered, and the filters restart at the next good sample (so (4) stays
    /// exact). Empty: no gate.
    #[serde(default)]
    pub max_rate: Vec<f64>,
    /// An SMI step's β is flagged *consistent* (the only ones `follow_smi` acts on) when
    /// its update was committed or skipped (not diverged, reset or without data) and no
    /// such inconsistency, nor a measurement-gate outlier, happened within this many
    /// seconds before it (the filters' memory of a spike: a few 1/w). s, ≥ 0.
    #[serde(default = "default_evidence_holdoff_s")]
    pub evidence_holdoff_s: f64,
}

/// The default `identifier.evidence_holdoff_s`: 0.1 s = 5/w at w = 50 rad/s.
pub const DEFAULT_EVIDENCE_HOLDOFF_S: f64 = 0.1;

fn default_evidence_holdoff_s() -> f64 {
    DEFAULT_EVIDENCE_HOLDOFF_S
}

/// Finds an embedded scenario by name.
pub fn embedded(name: &str) -> Option<&'static str> {
    EMBEDDED.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// Loads a scenario by embedded name or path, applies `key=value` overrides, validates.
pub fn load_scenario(name_or_path: &str, overrides: &[String]) -> Result<Scenario, ConfigError> {
    let text = match embedded(name_or_path) {
        Some(t) => t.to_string(),
        None => std::fs::read_to_string(name_or_path).map_err(|e| {
            let names: Vec<&str> = EMBEDDED.iter().map(|(n, _)| *n).collect();
            ConfigError::new(
                "",
                format!(
                    "`{name_or_path}` is neither an embedded scenario ({}) nor a readable file: {e}",
                    names.join(", ")
                ),
            )
        })?,
    };
    let source = if embedded(name_or_path).is_some() {
        format!("the embedded scenario `{name_or_path}`")
    } else {
        name_or_path.to_string()
    };
    parse_scenario_from(&text, &source, overrides)
}

/// Parses scenario TOML text, applies overrides, deserialises and validates.
pub fn parse_scenario(text: &str, overrides: &[String]) -> Result<Scenario, ConfigError> {
    parse_scenario_from(text, "the scenario text", overrides)
}

/// [`parse_scenario`] of the text of `source` (a path; a syntax error names it).
pub fn parse_scenario_from(text: &str, source: &str, overrides: &[String]) -> Result<Scenario, ConfigError> {
    let mut doc = resolve_base(text, source, 0)?;
    for ov in overrides {
        apply_override(&mut doc, ov)?;
    }
    let sc: Scenario = serde_path_to_error::deserialize(doc).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner().to_string();
        ConfigError::new(if path == "." { String::new() } else { path }, inner.trim().to_string())
    })?;
    sc.validate()?;
    Ok(sc)
}

/// Applies one `a.b.c=value` override. The value is read as a TOML value
/// (`5`, `1e-3`, `[1, 2]`, `"text"`, `true`); anything that does not parse is a string.
/// The key must already exist in the document (so a typo is an error, not a new field),
/// except that a missing *optional* leaf (one with a default) may be added.
pub fn apply_override(doc: &mut toml::Value, ov: &str) -> Result<(), ConfigError> {
    let (key, raw) = ov
        .split_once('=')
        .ok_or_else(|| ConfigError::new(ov, "an override is written key=value (e.g. controller.epsilon=5)"))?;
    let key = key.trim();
    let raw = raw.trim();
    if key.is_empty() {
        return Err(ConfigError::new(ov, "empty key"));
    }
    let value = parse_value(raw);
    let parts: Vec<&str> = key.split('.').collect();
    let mut node = doc;
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        let path_so_far = parts[..=i].join(".");
        match node {
            toml::Value::Table(t) => {
                if last {
                    if let Some(old) = t.get(*part) {
                        let value = coerce_like(old, value, &path_so_far)?;
                        t.insert(part.to_string(), value);
                    } else {
                        // Unknown keys are caught by deserialisation with their full path.
                        t.insert(part.to_string(), value);
                    }
                    return Ok(());
                }
                node = t.get_mut(*part).ok_or_else(|| ConfigError::new(path_so_far.clone(), "no such section"))?;
            }
            toml::Value::Array(a) => {
                let idx: usize =
                    part.parse().map_err(|_| ConfigError::new(path_so_far.clone(), "expected an array index"))?;
                let len = a.len();
                let slot = a.get_mut(idx).ok_or_else(|| {
                    ConfigError::new(path_so_far.clone(), format!("index out of range (length {len})"))
                })?;
                if last {
                    let v = coerce_like(slot, value, &path_so_far)?;
                    *slot = v;
                    return Ok(());
                }
                node = slot;
            }
            _ => return Err(ConfigError::new(parts[..i].join("."), "is a value, not a section: cannot go deeper")),
        }
    }
    Ok(())
}

/// A scenario may start from another: `base = "paper"` (an embedded name or a path); its
/// own tables are merged over the base's, key by key (a `[trajectory]` of another kind
/// replaces the base's).
fn resolve_base(text: &str, source: &str, depth: usize) -> Result<toml::Value, ConfigError> {
    // toml's message shows the line with a caret under the column: kept as it is
    let mut doc: toml::Value =
        toml::from_str(text).map_err(|e| ConfigError::verbatim("", format!("{source} is not valid TOML:\n{e}")))?;
    let base = match doc.as_table_mut().and_then(|t| t.remove("base")) {
        None => return Ok(doc),
        Some(toml::Value::String(b)) => b,
        Some(_) => return Err(ConfigError::new("base", "must be a scenario name or path")),
    };
    if depth > 8 {
        return Err(ConfigError::new("base", "scenarios nest more than 8 levels deep"));
    }
    let base_text = match embedded(&base) {
        Some(t) => t.to_string(),
        None => std::fs::read_to_string(&base)
            .map_err(|e| ConfigError::new("base", format!("cannot read `{base}`: {e}")))?,
    };
    let base_source = if embedded(&base).is_some() { format!("the embedded scenario `{base}`") } else { base.clone() };
    let mut merged = resolve_base(&base_text, &base_source, depth + 1)?;
    drop_other_trajectory_kind(&mut merged, &doc);
    merge(&mut merged, doc);
    Ok(merged)
}

/// A `[trajectory]` of another kind than the base's replaces the base's table whole (its
/// fields belong to its kind), instead of being merged over it key by key.
fn drop_other_trajectory_kind(base: &mut toml::Value, doc: &toml::Value) {
    let kind = |v: &toml::Value| v.get("trajectory").and_then(|t| t.get("kind")).cloned();
    if let (Some(own), Some(table)) = (kind(doc), base.as_table_mut()) {
        if table.get("trajectory").and_then(|t| t.get("kind")) != Some(&own) {
            table.remove("trajectory");
        }
    }
}

fn merge(into: &mut toml::Value, from: toml::Value) {
    match (into, from) {
        (toml::Value::Table(a), toml::Value::Table(b)) => {
            for (k, v) in b {
                match a.get_mut(&k) {
                    Some(slot) if slot.is_table() && v.is_table() => merge(slot, v),
                    _ => {
                        a.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

fn parse_value(raw: &str) -> toml::Value {
    let wrapped = format!("v = {raw}");
    match toml::from_str::<toml::Table>(&wrapped) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

/// Integers given where floats are expected are widened (`--set controller.epsilon=5`).
fn coerce_like(old: &toml::Value, new: toml::Value, field: &str) -> Result<toml::Value, ConfigError> {
    Ok(match (old, &new) {
        (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(*i as f64),
        (toml::Value::Array(oa), toml::Value::Array(na)) if oa.first().is_some_and(|v| v.is_float()) => {
            let mut out = Vec::with_capacity(na.len());
            for v in na {
                out.push(match v {
                    toml::Value::Integer(i) => toml::Value::Float(*i as f64),
                    other => other.clone(),
                });
            }
            toml::Value::Array(out)
        }
        (toml::Value::Table(_), v) if !v.is_table() => {
            return Err(ConfigError::new(field, "is a section; set one of its fields instead"))
        }
        _ => new,
    })
}

/// The longest run a scenario may ask for, s: one week (a generous limit; a run that
/// long at 10 kHz is 6·10⁹ periods).
pub const MAX_DURATION_S: f64 = 604_800.0;

pub(crate) fn positive(field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(field, format!("must be a finite number > 0 (got {v})")))
    }
}

pub(crate) fn non_negative(field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(field, format!("must be a finite number ≥ 0 (got {v})")))
    }
}

fn finite_vec(field: &str, v: &[f64], len: usize) -> Result<(), ConfigError> {
    if v.len() != len {
        return Err(ConfigError::new(
            field,
            format!("must have {len} entries (one per parameter / state), got {}", v.len()),
        ));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(ConfigError::new(format!("{field}[{i}]"), "must be finite"));
    }
    Ok(())
}

/// Largest number of unknown parameters p a scenario may have (fixed-size messages).
pub const MAX_PARAMS: usize = 32;
/// Largest system order n.
pub const MAX_ORDER: usize = 4;

impl Scenario {
    /// p: the number of unknown parameters.
    pub fn n_params(&self) -> usize {
        self.model.n_params()
    }

    /// Number of control periods per SMI period (T / h, exact after validation).
    pub fn smi_ratio(&self) -> u64 {
        (self.rates.smi_period_s / self.rates.control_period_s).round() as u64
    }
}

/// Whether sample `k` is an SMI instant with bounds: k = jT/h with j ≥ 1 (`ratio` =
/// [`Scenario::smi_ratio`]). The identifier publishes β there, and a lock-step controller
/// waits for that β before it answers sample k; at k = 0 there is no SMI step yet.
pub fn is_smi_instant(k: u64, ratio: u64) -> bool {
    k > 0 && k.is_multiple_of(ratio)
}

impl Scenario {
    /// Entries of the command horizon (`controller.horizon_s` in periods).
    pub fn horizon_len(&self) -> usize {
        (self.controller.horizon_s / self.rates.control_period_s).round() as usize
    }

    /// Number of control periods in the run.
    pub fn steps(&self) -> u64 {
        (self.duration_s / self.rates.control_period_s).round() as u64
    }

    /// The command horizon and the plant side's supervision (part of [`Scenario::validate`]).
    fn validate_horizon(&self) -> Result<(), ConfigError> {
        let (c, r) = (&self.controller, &self.rates);
        non_negative("controller.horizon_s", c.horizon_s)?;
        if self.horizon_len() > crate::messages::MAX_HORIZON {
            return Err(ConfigError::new(
                "controller.horizon_s",
                format!(
                    "{} s is {} periods, more than a horizon message holds ({} at this rate: {} s)",
                    c.horizon_s,
                    self.horizon_len(),
                    crate::messages::MAX_HORIZON,
                    crate::text::secs(crate::messages::MAX_HORIZON as f64 * r.control_period_s)
                ),
            ));
        }
        let sv = &self.supervision;
        positive("supervision.budget_s", sv.budget_s)?;
        if sv.budget_s < r.control_period_s * (1.0 - 1e-9) {
            return Err(ConfigError::new("supervision.budget_s", "must be at least one control period"));
        }
        if sv.miss_increment == 0 {
            return Err(ConfigError::new("supervision.miss_increment", "must be ≥ 1"));
        }
        Ok(())
    }

    /// Checks every rule that the types cannot express. The first broken rule is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("duration_s", self.duration_s)?;
        if self.duration_s > MAX_DURATION_S {
            return Err(ConfigError::new(
                "duration_s",
                format!("must be at most {MAX_DURATION_S} s (one week; got {})", self.duration_s),
            ));
        }
        self.validate_rates()?;
        // shorter than one SMI period, a run has no SMI step and no figure worth its name
        if self.duration_s < self.rates.smi_period_s * (1.0 - 1e-9) {
            return Err(ConfigError::new(
                "duration_s",
                format!(
                    "must be at least one SMI period (rates.smi_period_s = {} s): a shorter run identifies nothing (got {} s)",
                    self.rates.smi_period_s, self.duration_s
                ),
            ));
        }
        self.validate_model()?;
        self.validate_plant()?;
        self.validate_trajectory()?;
        self.validate_controller()?;
        self.validate_identifier()
    }

    /// `[rates]`: positive periods, T a whole multiple of h, at least one sub-step.
    fn validate_rates(&self) -> Result<(), ConfigError> {
        let r = &self.rates;
        positive("rates.control_period_s", r.control_period_s)?;
        positive("rates.smi_period_s", r.smi_period_s)?;
        let ratio = r.smi_period_s / r.control_period_s;
        if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-6 * ratio.max(1.0) {
            return Err(ConfigError::new(
                "rates.smi_period_s",
                format!("must be a whole multiple (≥ 1) of rates.control_period_s (ratio {ratio})"),
            ));
        }
        if r.plant_substeps == 0 {
            return Err(ConfigError::new("rates.plant_substeps", "must be ≥ 1"));
        }
        Ok(())
    }

    /// `[model]`: the order, the sign of θ_xn, δ, the basis and the parameter names.
    fn validate_model(&self) -> Result<(), ConfigError> {
        let m = &self.model;
        if m.order == 0 || m.order > MAX_ORDER {
            return Err(ConfigError::new("model.order", format!("must be 1..={MAX_ORDER}")));
        }
        if m.sign_theta_xn != 1.0 && m.sign_theta_xn != -1.0 {
            return Err(ConfigError::new("model.sign_theta_xn", "must be 1.0 or -1.0"));
        }
        positive("model.delta", m.delta)?;
        if m.basis.is_empty() {
            return Err(ConfigError::new("model.basis", "needs at least one basis function"));
        }
        let p = m.n_params();
        if p > MAX_PARAMS {
            return Err(ConfigError::new(
                "model.basis",
                format!("at most {} basis functions (p ≤ {MAX_PARAMS})", MAX_PARAMS - 1),
            ));
        }
        for (j, b) in m.basis.iter().enumerate() {
            if let Some(i) = b.state_index() {
                if i >= m.order {
                    return Err(ConfigError::new(
                        format!("model.basis[{j}].index"),
                        format!("must be < model.order = {} (x̄ has n entries)", m.order),
                    ));
                }
            }
            match *b {
                crate::Basis::NegFriction { sigma, .. } => positive(&format!("model.basis[{j}].sigma"), sigma)?,
                crate::Basis::NegSinPosition { pitch } => positive(&format!("model.basis[{j}].pitch"), pitch)?,
                _ => {}
            }
        }
        if m.parameter_names.len() != p {
            return Err(ConfigError::new(
                "model.parameter_names",
                format!("must name all {p} parameters [θ_xn, θ_φ…]"),
            ));
        }
        if !m.parameter_units.is_empty() && m.parameter_units.len() != p {
            return Err(ConfigError::new(
                "model.parameter_units",
                format!("must give the unit of all {p} parameters [θ_xn, θ_φ…], or be left out (derived from the basis for x in m, u in N)"),
            ));
        }
        Ok(())
    }

    /// `[plant]`: the true θ (θ_xn with its sign), x̄(0), the disturbances and outliers.
    fn validate_plant(&self) -> Result<(), ConfigError> {
        let m = &self.model;
        let p = m.n_params();
        let pl = &self.plant;
        finite_vec("plant.theta", &pl.theta, p)?;
        if pl.theta[0] * m.sign_theta_xn <= 0.0 {
            return Err(ConfigError::new(
                "plant.theta[0]",
                "θ_xn must be non-zero with the sign given by model.sign_theta_xn",
            ));
        }
        finite_vec("plant.x0", &pl.x0, m.order)?;
        non_negative("plant.cogging_amplitude", pl.cogging_amplitude)?;
        positive("plant.cogging_pitch", pl.cogging_pitch)?;
        non_negative("plant.disturbance_amplitude", pl.disturbance_amplitude)?;
        non_negative("plant.disturbance_frequency_hz", pl.disturbance_frequency_hz)?;
        if pl.outlier_every > 0 && pl.outlier_index >= m.order {
            return Err(ConfigError::new("plant.outlier_index", "must be < model.order"));
        }
        if !pl.outlier_magnitude.is_finite() {
            return Err(ConfigError::new("plant.outlier_magnitude", "must be finite"));
        }
        if let Some([lo, hi]) = pl.travel {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(ConfigError::new(
                    "plant.travel",
                    format!("must be [x_min, x_max], finite, with x_min < x_max, m (got [{lo}, {hi}])"),
                ));
            }
            if !(lo..=hi).contains(&pl.x0[0]) {
                return Err(ConfigError::new(
                    "plant.x0[0]",
                    format!("the axis starts outside plant.travel = [{lo}, {hi}] m (got {})", pl.x0[0]),
                ));
            }
        }
        Ok(())
    }

    /// `[trajectory]`: the fields of its kind (crate::trajectory), then, with
    /// `plant.travel`, x_d inside the travel over the whole run.
    fn validate_trajectory(&self) -> Result<(), ConfigError> {
        let t = &self.trajectory;
        t.validate(self.model.order)?;
        let start = self.plant.x0.first().copied().unwrap_or(0.0);
        match self.plant.travel {
            Some(travel) => t.check_travel(start, travel, self.rates.control_period_s, self.duration_s),
            // a plan that fails is refused even without a travel
            None if t.kind == TrajectoryKind::Moves => t.plan_moves(start).map(|_| ()),
            None => Ok(()),
        }
    }

    /// `[controller]`: gains, u_max, Γ, θ̂(0) inside ρ̂(0), the horizon, the PID gains.
    fn validate_controller(&self) -> Result<(), ConfigError> {
        let p = self.model.n_params();
        let c = &self.controller;
        positive("controller.lambda", c.lambda)?;
        non_negative("controller.ks1", c.ks1)?;
        positive("controller.ks2", c.ks2)?;
        positive("controller.epsilon", c.epsilon)?;
        positive("controller.u_max", c.u_max)?;
        finite_vec("controller.gamma", &c.gamma, p)?;
        if let Some(i) = c.gamma.iter().position(|g| *g < 0.0) {
            return Err(ConfigError::new(format!("controller.gamma[{i}]"), "must be ≥ 0"));
        }
        finite_vec("controller.theta_hat0", &c.theta_hat0, p)?;
        finite_vec("controller.rho_lower0", &c.rho_lower0, p)?;
        finite_vec("controller.rho_upper0", &c.rho_upper0, p)?;
        for i in 0..p {
            if c.rho_lower0[i] > c.rho_upper0[i] {
                return Err(ConfigError::new(
                    format!("controller.rho_lower0[{i}]"),
                    format!("ρ̂_l(0) must be ≤ ρ̂_u(0) (got {} > {})", c.rho_lower0[i], c.rho_upper0[i]),
                ));
            }
            if c.theta_hat0[i] < c.rho_lower0[i] || c.theta_hat0[i] > c.rho_upper0[i] {
                return Err(ConfigError::new(
                    format!("controller.theta_hat0[{i}]"),
                    format!(
                        "θ̂(0) must lie inside [ρ̂_l(0), ρ̂_u(0)] = [{}, {}] (got {})",
                        c.rho_lower0[i], c.rho_upper0[i], c.theta_hat0[i]
                    ),
                ));
            }
        }
        self.validate_horizon()?;
        non_negative("controller.pid.kp", c.pid.kp)?;
        non_negative("controller.pid.ki", c.pid.ki)?;
        non_negative("controller.pid.kd", c.pid.kd)?;
        Ok(())
    }

    /// `[identifier]`: w, P(0), θc(0), the inflation, the gates.
    fn validate_identifier(&self) -> Result<(), ConfigError> {
        let m = &self.model;
        let p = m.n_params();
        let id = &self.identifier;
        positive("identifier.w", id.w)?;
        positive("identifier.p0", id.p0)?;
        finite_vec("identifier.theta_c0", &id.theta_c0, p)?;
        non_negative("identifier.delta_inflation", id.delta_inflation)?;
        non_negative("identifier.min_gain", id.min_gain)?;
        non_negative("identifier.evidence_holdoff_s", id.evidence_holdoff_s)?;
        if !id.max_rate.is_empty() {
            if id.max_rate.len() != m.order {
                return Err(ConfigError::new(
                    "identifier.max_rate",
                    format!("must have {} entries (one per state) or none", m.order),
                ));
            }
            if let Some(i) = id.max_rate.iter().position(|r| r.is_nan() || *r <= 0.0) {
                return Err(ConfigError::new(
                    format!("identifier.max_rate[{i}]"),
                    "must be > 0 (use a large value for no limit)",
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Scenario {
        load_scenario("paper", &[]).expect("paper scenario is valid")
    }

    #[test]
    fn embedded_scenarios_are_valid() {
        for (name, _) in EMBEDDED {
            load_scenario(name, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        let p = paper();
        assert_eq!(p.controller.epsilon, 20.0);
        assert_eq!(p.rates.control_period_s, 1e-4);
        assert_eq!(p.duration_s, 20.0);
        assert_eq!(p.smi_ratio(), 200);
    }

    #[test]
    fn a_toml_syntax_error_names_the_file_and_keeps_the_caret() {
        let e = parse_scenario_from("name = \"x\"\nduration_s = = 3\n", "my.toml", &[]).unwrap_err();
        let text = e.to_string();
        assert!(text.starts_with("invalid scenario: my.toml is not valid TOML:\nTOML parse error at line 2"), "{text}");
        // the line, and the caret under its column, each on a line of its own
        let lines: Vec<&str> = text.lines().collect();
        let at = lines.iter().position(|l| l.ends_with("| duration_s = = 3")).expect("the line");
        assert_eq!(lines[at + 1].find('^'), lines[at].find("= 3"), "{text}");
        // a base that is not valid TOML is named too
        let e = parse_scenario_from("base = \"no/such/base.toml\"\n", "top.toml", &[]).unwrap_err();
        assert!(e.to_string().contains("no/such/base.toml"), "{e}");
    }

    #[test]
    fn parameter_units_are_given_or_derived_from_the_basis() {
        let p = paper();
        assert_eq!(p.model.units(), ["kg", "N·s/m", "N", "N"]);
        // left out: the paper's basis gives the same for x in m and u in N
        let s = load_scenario("paper", &["model.parameter_units=[]".into()]).unwrap();
        assert_eq!(s.model.units(), ["kg", "N·s/m", "N", "N"]);
        let e = load_scenario("paper", &["model.parameter_units=[\"kg\"]".into()]).unwrap_err();
        assert_eq!(e.field, "model.parameter_units", "{e}");
    }

    #[test]
    fn a_run_shorter_than_one_smi_period_is_refused() {
        let e = load_scenario("paper", &["duration_s=0.00005".into()]).unwrap_err();
        assert_eq!(e.field, "duration_s", "{e}");
        assert!(e.to_string().contains("at least one SMI period (rates.smi_period_s = 0.02 s)"), "{e}");
        assert!(load_scenario("paper", &["duration_s=0.02".into()]).is_ok());
    }

    #[test]
    fn override_sets_dotted_field_and_widens_integers() {
        let s = load_scenario("paper", &["controller.epsilon=5".into()]).unwrap();
        assert_eq!(s.controller.epsilon, 5.0);
        let s = load_scenario("paper", &["controller.gamma=[1, 2, 3, 4]".into()]).unwrap();
        assert_eq!(s.controller.gamma, vec![1.0, 2.0, 3.0, 4.0]);
        let s = load_scenario("paper", &["controller.rho_upper0.0=0.3".into()]).unwrap();
        assert_eq!(s.controller.rho_upper0[0], 0.3);
    }

    #[test]
    fn unknown_key_names_the_field() {
        let e = load_scenario("paper", &["controller.epsilom=5".into()]).unwrap_err();
        assert!(e.field.contains("controller"), "{e}");
        assert!(e.to_string().contains("epsilom"), "{e}");
    }

    #[test]
    fn wrong_type_names_the_field() {
        let e = load_scenario("paper", &["controller.epsilon=\"big\"".into()]).unwrap_err();
        assert_eq!(e.field, "controller.epsilon", "{e}");
    }

    #[test]
    fn crossing_initial_bounds_are_rejected() {
        let e = load_scenario("paper", &["controller.rho_lower0=[0.3, 0, 0, -0.5]".into()]).unwrap_err();
        assert_eq!(e.field, "controller.rho_lower0[0]", "{e}");
        assert!(e.rule.contains("ρ̂_l(0) must be ≤ ρ̂_u(0)"));
    }

    #[test]
    fn theta_hat_outside_bounds_is_rejected() {
        let e = load_scenario("paper", &["controller.theta_hat0=[0.5, 0, 0, 0]".into()]).unwrap_err();
        assert_eq!(e.field, "controller.theta_hat0[0]", "{e}");
    }

    #[test]
    fn horizon_and_supervision_are_checked() {
        let e = load_scenario("paper", &["controller.horizon_s=0.03".into()]).unwrap_err();
        assert_eq!(e.field, "controller.horizon_s", "{e}");
        assert!(e.rule.contains("300 periods"), "{e}");
        let e = load_scenario("paper", &["supervision.budget_s=0.00005".into()]).unwrap_err();
        assert_eq!(e.field, "supervision.budget_s", "{e}");
        let e = load_scenario("paper", &["supervision.miss_increment=0".into()]).unwrap_err();
        assert_eq!(e.field, "supervision.miss_increment", "{e}");
        let sc = load_scenario("paper-1khz", &[]).unwrap();
        assert_eq!(sc.horizon_len(), 15);
        assert_eq!(sc.supervision.budget_periods(sc.rates.control_period_s), 15);
        assert_eq!(sc.supervision.limit(sc.rates.control_period_s), 60, "auto: 4 × budget");
    }

    #[test]
    fn non_positive_periods_are_rejected() {
        let e = load_scenario("paper", &["rates.control_period_s=0".into()]).unwrap_err();
        assert_eq!(e.field, "rates.control_period_s");
        let e = load_scenario("paper", &["rates.smi_period_s=-1".into()]).unwrap_err();
        assert_eq!(e.field, "rates.smi_period_s");
        let e = load_scenario("paper", &["rates.smi_period_s=0.00015".into()]).unwrap_err();
        assert!(e.rule.contains("whole multiple"), "{e}");
    }

    #[test]
    fn bad_override_syntax_and_paths() {
        assert!(load_scenario("paper", &["controller.epsilon".into()]).is_err());
        let e = load_scenario("paper", &["nosuch.x=1".into()]).unwrap_err();
        assert_eq!(e.field, "nosuch");
        let e = load_scenario("paper", &["controller.gamma.9=1".into()]).unwrap_err();
        assert!(e.rule.contains("out of range"));
        let e = load_scenario("nonexistent-scenario", &[]).unwrap_err();
        assert!(e.rule.contains("neither an embedded scenario"));
    }

    #[test]
    fn bounds_rule_defaults_to_shrink_and_names_its_field() {
        assert_eq!(paper().controller.bounds_rule, BoundsRule::Shrink);
        let s = load_scenario("paper", &["controller.bounds_rule=follow_smi".into()]).unwrap();
        assert_eq!(s.controller.bounds_rule, BoundsRule::FollowSmi);
        let e = load_scenario("paper", &["controller.bounds_rule=grow".into()]).unwrap_err();
        assert_eq!(e.field, "controller.bounds_rule", "{e}");
        let e = load_scenario("paper", &["identifier.evidence_holdoff_s=-1".into()]).unwrap_err();
        assert_eq!(e.field, "identifier.evidence_holdoff_s", "{e}");
        assert_eq!(paper().identifier.evidence_holdoff_s, DEFAULT_EVIDENCE_HOLDOFF_S);
    }

    #[test]
    fn length_mismatch_is_rejected() {
        let e = load_scenario("paper", &["controller.gamma=[1, 2]".into()]).unwrap_err();
        assert_eq!(e.field, "controller.gamma");
    }
}
