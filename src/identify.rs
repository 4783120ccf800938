//! `smiarc identify TRACE`: the identifier's filters (4) and OBE (8)–(17) run offline on a
//! recorded trace, printing the SMI bounds β over time and at the end (and, with `--plot`,
//! drawing them Fig. 2-style: one panel per parameter). What an engineer
//! does first with a real drive: log a run, then ask which parameters are consistent with
//! it.
//!
//! Input formats:
//!
//! * **a run's `run.mcap`** (or its run folder): the same columns as the stack's trace
//!   below, read from the recording's telemetry channel ([`crate::record::read`]);
//! * **the stack's own trace** (`trace.csv` of `smiarc simulate --csv` / `smiarc run --csv`: columns
//!   `t, x, xdot[, x2 …], x_d, e, u, …`, detected from the header). Its column `u` of row k
//!   is the command applied over [t_k, t_{k+1}]; [`SmiCore`] wants the input held over
//!   the interval *ending* at the sample, so the held input of row k is `u` of row k − 1
//!   (0 for row 0). Floats are written in shortest round-trip form, so a full-rate trace
//!   of a `simulate` run gives back that run's final β exactly.
//! * **a plain CSV** with a column map `--columns t=time,x=pos,xdot=vel,u=force` (a header
//!   line names the columns). Position, velocity or both may be given (second-order
//!   models):
//!   - position only: the velocity is derived by the **central difference**
//!     ẋ_k = (x_{k+1} − x_{k−1}) / (t_{k+1} − t_{k−1}) (second-order accurate, no phase lag;
//!     one-sided first differences at the two ends, and next to a gap in the time column);
//!   - velocity only: the position is its **trapezoidal integral** from x(t_0) = `--x0`
//!     (default 0; it only matters for position-dependent basis functions such as the
//!     cogging term).
//!
//!   By default `u` of a row is the force applied *from* that sample on (as in the stack's
//!   trace: a logged command); `--u-timing held` says it is the force held over the
//!   interval ending at the sample (a logged measured force).
//!
//! Samples are placed on the scenario's grid h (index = round((t − t_0)/h)); a time that
//! is off the grid by more than h/100 is an error (give the scenario's rate with `--set
//! rates.control_period_s=…`), and so is a recording whose rows are as a rule several
//! periods apart (a `--trace-every N` recording, or a run at a slower rate than the
//! scenario's: every sample would be a gap, and β would stay the initial ellipsoid).
//! Missing samples (gaps) restart the filters, as in the
//! identifier process; they are counted. A row with a non-finite value (NaN, ±inf) in a
//! column the identifier uses is a gap too, as in the live identifier (which rejects such
//! a sample on receipt): it is left out before any derivative or integral, counted
//! (`non_finite_rows`) and reported; it never reaches the filters.

mod error;

pub use error::{CsvError, IdentifyError, OptionError};
use serde::Serialize;
use smiarc_contract::Scenario;
use smiarc_identifier::smi::{SmiCounters, SmiStatus};
use smiarc_identifier::SmiCore;
use std::path::Path;

/// How the `u` column is timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UTiming {
    /// u of row k is applied over [t_k, t_{k+1}] (a logged command; the stack's trace).
    Forward,
    /// u of row k was held over [t_{k−1}, t_k] (what `PlantSample::u_applied` carries).
    Held,
}

impl std::str::FromStr for UTiming {
    type Err = OptionError;
    fn from_str(s: &str) -> Result<Self, OptionError> {
        match s {
            "forward" => Ok(UTiming::Forward),
            "held" => Ok(UTiming::Held),
            _ => Err(OptionError::UTiming(s.into())),
        }
    }
}

/// Which CSV columns hold t, x, ẋ and u.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ColumnMap {
    pub t: String,
    pub x: Option<String>,
    pub xdot: Option<String>,
    pub u: String,
}

impl ColumnMap {
    /// Parses `t=time,x=pos,xdot=vel,u=force` (x or xdot may be left out, not both).
    pub fn parse(s: &str) -> Result<Self, OptionError> {
        let (mut t, mut x, mut xdot, mut u) = (None, None, None, None);
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, v) = part.split_once('=').ok_or_else(|| OptionError::NotKeyValue(part.into()))?;
            let v = v.trim().to_string();
            match k.trim() {
                "t" => t = Some(v),
                "x" => x = Some(v),
                "xdot" => xdot = Some(v),
                "u" => u = Some(v),
                other => return Err(OptionError::UnknownKey(other.into())),
            }
        }
        let t = t.ok_or(OptionError::Required("t"))?;
        let u = u.ok_or(OptionError::Required("u"))?;
        if x.is_none() && xdot.is_none() {
            return Err(OptionError::NoState);
        }
        Ok(ColumnMap { t, x, xdot, u })
    }
}

/// Options of an identification.
#[derive(Debug, Clone)]
pub struct IdentifyOptions {
    /// Plain CSV column map; `None` = the stack's own trace format.
    pub columns: Option<ColumnMap>,
    pub u_timing: UTiming,
    /// Initial position when only velocity is given.
    pub x0: f64,
    /// Keep every N-th SMI step in the history (1 = all; the last one is always kept).
    pub every: u64,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        IdentifyOptions { columns: None, u_timing: UTiming::Forward, x0: 0.0, every: 1 }
    }
}

/// β at one SMI step.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BetaAt {
    pub smi_k: u64,
    pub sample_k: u64,
    pub t: f64,
    pub status: String,
    pub beta_l: Vec<f64>,
    pub beta_u: Vec<f64>,
}

/// What an identification reports.
#[derive(Debug, Clone, Serialize)]
pub struct IdentifyReport {
    pub trace: String,
    /// `stack-trace` or `csv`.
    pub format: String,
    pub scenario: String,
    pub parameter_names: Vec<String>,
    pub control_period_s: f64,
    pub smi_period_s: f64,
    pub rows: u64,
    /// Rows left out because a used column was not finite (each is a gap).
    pub non_finite_rows: u64,
    /// Samples missing from the grid (each gap restarts the filters).
    pub samples_missing: u64,
    pub filter_restarts: u64,
    /// How the velocity or position was obtained (`measured`, `central difference of x`,
    /// `trapezoidal integral of xdot`).
    pub velocity_source: String,
    pub position_source: String,
    pub u_timing: String,
    pub smi_steps: u64,
    pub obe_updates: u64,
    pub obe_skipped: u64,
    pub obe_divergences: u64,
    pub obe_resets: u64,
    pub obe_no_data: u64,
    pub outliers_rejected: u64,
    pub beta_initial: crate::summary::Bounds,
    pub beta_final: crate::summary::Bounds,
    pub history: Vec<BetaAt>,
    /// Every SMI step (for the plot).
    #[serde(skip)]
    pub full_history: Vec<BetaAt>,
    /// θ of the scenario (the true one in a simulation; a reference line for a recording).
    pub theta_scenario: Vec<f64>,
}

fn status_name(s: SmiStatus) -> String {
    match s {
        SmiStatus::Updated => "updated".into(),
        SmiStatus::Skipped => "skipped".into(),
        SmiStatus::Diverged(r) => format!("diverged ({r:?})"),
        SmiStatus::Reset(r) => format!("reset ({r:?})"),
        SmiStatus::NoData => "no data".into(),
    }
}

/// A CSV read into columns of floats.
struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

fn read_csv(text: &str) -> Result<Csv, CsvError> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let (_, head) = lines.next().ok_or(CsvError::Empty)?;
    let header: Vec<String> = head.split(',').map(|s| s.trim().trim_matches('"').to_string()).collect();
    let mut rows = Vec::new();
    for (i, l) in lines {
        let mut row = Vec::with_capacity(header.len());
        for (j, f) in l.split(',').enumerate() {
            let v: f64 = f.trim().parse().map_err(|_| CsvError::NotANumber {
                line: i + 1,
                column: header.get(j).map_or("?", |s| s).into(),
                text: f.trim().into(),
            })?;
            row.push(v);
        }
        if row.len() != header.len() {
            return Err(CsvError::FieldCount { line: i + 1, got: row.len(), want: header.len() });
        }
        rows.push(row);
    }
    Ok(Csv { header, rows })
}

impl Csv {
    fn col(&self, name: &str) -> Result<usize, CsvError> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| CsvError::NoColumn { name: name.into(), header: self.header.join(", ") })
    }
}

/// Whether a header is the stack's own trace format.
fn is_stack_trace(header: &[String], order: usize) -> bool {
    let names = crate::trace::state_names(order);
    header.len() > order + 3
        && header[0] == "t"
        && header[1..=order] == names[..]
        && header[order + 1..order + 4] == ["x_d", "e", "u"]
}

/// The `u_applied` column of a stack trace (traces before it had only the command `u`).
fn stack_u_applied(header: &[String]) -> Option<usize> {
    header.iter().position(|h| h == "u_applied")
}

/// Central difference of `x` over `t`; one-sided at the ends and at gaps (`gap[i]`: a
/// sample is missing between i − 1 and i).
fn central_difference(t: &[f64], x: &[f64], gap: &[bool]) -> Vec<f64> {
    let n = x.len();
    let mut v = vec![0.0; n];
    for i in 0..n {
        let back = i > 0 && !gap[i];
        let fwd = i + 1 < n && !gap[i + 1];
        v[i] = match (back, fwd) {
            (true, true) => (x[i + 1] - x[i - 1]) / (t[i + 1] - t[i - 1]),
            (false, true) => (x[i + 1] - x[i]) / (t[i + 1] - t[i]),
            (true, false) => (x[i] - x[i - 1]) / (t[i] - t[i - 1]),
            (false, false) => 0.0,
        };
    }
    v
}

/// Trapezoidal integral of `v` over `t` from `x0`.
fn trapezoid(t: &[f64], v: &[f64], x0: f64) -> Vec<f64> {
    let mut x = Vec::with_capacity(v.len());
    let mut acc = x0;
    for i in 0..v.len() {
        if i > 0 {
            acc += 0.5 * (v[i] + v[i - 1]) * (t[i] - t[i - 1]);
        }
        x.push(acc);
    }
    x
}

/// The recording to read for `path`: the file itself, or in a run folder its `run.mcap`
/// (else its `trace.csv`).
pub fn input_of(path: &Path) -> std::path::PathBuf {
    if !path.is_dir() {
        return path.to_path_buf();
    }
    let mcap = path.join(crate::record::mcap::FILE);
    if mcap.is_file() {
        mcap
    } else {
        path.join("trace.csv")
    }
}

/// Runs the identifier on a recorded trace: a CSV, a run's `run.mcap`, or a run folder.
pub fn identify(path: &Path, sc: &Scenario, opts: &IdentifyOptions) -> Result<IdentifyReport, IdentifyError> {
    let path = input_of(path);
    let name = path.display().to_string();
    if crate::record::read::is_mcap(&path) {
        if opts.columns.is_some() {
            return Err(IdentifyError::ColumnsOnMcap { name });
        }
        let c = crate::record::read::read_trace(&path, sc.model.order, &sc.model.parameter_names)?;
        let csv = Csv { rows: c.to_rows(), header: c.names };
        return identify_csv(csv, &name, sc, opts);
    }
    let text = std::fs::read_to_string(&path).map_err(|source| IdentifyError::Read { name: name.clone(), source })?;
    identify_text(&text, &name, sc, opts)
}

/// [`identify`] on the text of a trace.
pub fn identify_text(
    text: &str,
    name: &str,
    sc: &Scenario,
    opts: &IdentifyOptions,
) -> Result<IdentifyReport, IdentifyError> {
    let csv = read_csv(text).map_err(|source| IdentifyError::Csv { name: name.into(), source })?;
    identify_csv(csv, name, sc, opts)
}

/// [`identify`] on a trace read into columns: its signals, the SMI replayed over them,
/// the report.
fn identify_csv(
    mut csv: Csv,
    name: &str,
    sc: &Scenario,
    opts: &IdentifyOptions,
) -> Result<IdentifyReport, IdentifyError> {
    let order = sc.model.order;
    let rows_read = csv.rows.len();
    if rows_read == 0 {
        return Err(IdentifyError::NoRows { name: name.into() });
    }
    let used = used_columns(&csv, opts, order).map_err(|source| IdentifyError::Csv { name: name.into(), source })?;
    let non_finite = drop_non_finite_rows(&mut csv, &used);
    if csv.rows.is_empty() {
        return Err(IdentifyError::NoFiniteRows { name: name.into(), rows: rows_read });
    }
    let sig = match &opts.columns {
        None => stack_signals(&csv, name, order)?,
        Some(map) => plain_signals(&csv, map, opts, order, sc.rates.control_period_s)?,
    };
    let mut smi = SmiCore::from_scenario(sc);
    let (bl0, bu0) = smi.bounds();
    let beta_initial = crate::summary::Bounds::new(bl0, bu0);
    let replayed = replay(&sig, &mut smi, sc.rates.control_period_s, opts.every.max(1), name)?;
    let (bl, bu) = smi.bounds();
    let c: SmiCounters = smi.counters();
    Ok(IdentifyReport {
        trace: name.to_string(),
        format: sig.format.into(),
        scenario: sc.name.clone(),
        parameter_names: sc.model.parameter_names.clone(),
        control_period_s: sc.rates.control_period_s,
        smi_period_s: sc.rates.smi_period_s,
        rows: rows_read as u64,
        non_finite_rows: non_finite,
        samples_missing: replayed.missing,
        filter_restarts: smi.filter_restarts(),
        velocity_source: sig.velocity_source.into(),
        position_source: sig.position_source.into(),
        u_timing: match sig.u_timing {
            UTiming::Forward => "forward".into(),
            UTiming::Held => "held".into(),
        },
        smi_steps: replayed.smi_steps,
        obe_updates: c.updates,
        obe_skipped: c.skipped,
        obe_divergences: c.divergences,
        obe_resets: c.resets,
        obe_no_data: c.no_data,
        outliers_rejected: smi.outliers(),
        beta_initial,
        beta_final: crate::summary::Bounds::new(bl, bu),
        history: replayed.history,
        full_history: replayed.full_history,
        theta_scenario: sc.plant.theta.clone(),
    })
}

/// What the identification reads from a trace: time, the states, the input, how the
/// input is timed and where the states came from.
struct Signals {
    format: &'static str,
    t: Vec<f64>,
    states: Vec<Vec<f64>>,
    u: Vec<f64>,
    u_timing: UTiming,
    velocity_source: &'static str,
    position_source: &'static str,
}

/// The signals of a smiarc trace (its own header).
fn stack_signals(csv: &Csv, name: &str, order: usize) -> Result<Signals, IdentifyError> {
    if !is_stack_trace(&csv.header, order) {
        return Err(IdentifyError::NotStackTrace { name: name.into(), order, header: csv.header.join(",") });
    }
    // the input the plant applied, where the trace has it (it differs from the command
    // during safe stops and on horizon entries); older traces: the command
    let (ui, u_timing) = match stack_u_applied(&csv.header) {
        Some(i) => (i, UTiming::Held),
        None => (order + 3, UTiming::Forward),
    };
    Ok(Signals {
        format: "stack-trace",
        t: csv.rows.iter().map(|r| r[0]).collect(),
        states: csv.rows.iter().map(|r| r[1..=order].to_vec()).collect(),
        u: csv.rows.iter().map(|r| r[ui]).collect(),
        u_timing,
        velocity_source: "measured",
        position_source: "measured",
    })
}

/// The signals of a plain CSV (`--columns`): x and ẋ measured, or one of them derived
/// (central difference of x; trapezoidal integral of ẋ from `--x0`).
fn plain_signals(
    csv: &Csv,
    map: &ColumnMap,
    opts: &IdentifyOptions,
    order: usize,
    h: f64,
) -> Result<Signals, IdentifyError> {
    if order != 2 {
        return Err(IdentifyError::PlainOrder(order));
    }
    let column = |i: usize| csv.rows.iter().map(|r| r[i]).collect::<Vec<f64>>();
    let col = |name: &str| csv.col(name).map_err(IdentifyError::Column);
    let t = column(col(&map.t)?);
    let u = column(col(&map.u)?);
    let xi = map.x.as_deref().map(col).transpose()?;
    let vi = map.xdot.as_deref().map(col).transpose()?;
    let gaps = gap_flags(&t, t[0], h);
    let (x, v, velocity_source, position_source) = match (xi, vi) {
        (Some(xi), Some(vi)) => (column(xi), column(vi), "measured", "measured"),
        (Some(xi), None) => {
            let x = column(xi);
            let v = central_difference(&t, &x, &gaps);
            (x, v, "central difference of x", "measured")
        }
        (None, Some(vi)) => {
            let v = column(vi);
            (trapezoid(&t, &v, opts.x0), v, "measured", "trapezoidal integral of xdot")
        }
        (None, None) => return Err(OptionError::NoState.into()),
    };
    let states = x.iter().zip(&v).map(|(a, b)| vec![*a, *b]).collect();
    Ok(Signals { format: "csv", t, states, u, u_timing: opts.u_timing, velocity_source, position_source })
}

/// The SMI's β over a replay: every `every`-th step (and the last), and every step.
struct Replayed {
    history: Vec<BetaAt>,
    full_history: Vec<BetaAt>,
    missing: u64,
    smi_steps: u64,
}

/// Feeds the samples of `sig` to `smi` on the scenario's grid h (missing samples are gaps:
/// the SMI restarts its filters).
fn replay(sig: &Signals, smi: &mut SmiCore, h: f64, every: u64, name: &str) -> Result<Replayed, IdentifyError> {
    let indices = grid_indices(&sig.t, h, name)?;
    check_every_period(&indices, h, name)?;
    let mut r = Replayed { history: vec![], full_history: vec![], missing: 0, smi_steps: 0 };
    let mut prev_index: Option<u64> = None;
    for (i, (&t, &index)) in sig.t.iter().zip(&indices).enumerate() {
        if let Some(p) = prev_index {
            r.missing += index - p - 1;
        }
        let u_held = match sig.u_timing {
            UTiming::Held => sig.u[i],
            // the command of the previous row, if that row is the previous sample
            UTiming::Forward => match prev_index {
                Some(p) if p + 1 == index => sig.u[i - 1],
                _ => 0.0,
            },
        };
        prev_index = Some(index);
        // the stack's trace carries t = k·h exactly; a plain recording is re-based on t_0
        let ts = if sig.format == "stack-trace" { t } else { index as f64 * h };
        if let Some(step) = smi.push_sample_at(index, &sig.states[i], u_held, ts) {
            r.smi_steps += 1;
            let (bl, bu) = smi.bounds();
            let b = BetaAt {
                smi_k: step.k,
                sample_k: index,
                t,
                status: status_name(step.status),
                beta_l: bl.to_vec(),
                beta_u: bu.to_vec(),
            };
            if (step.k - 1).is_multiple_of(every) {
                r.history.push(b.clone());
            }
            r.full_history.push(b);
        }
    }
    if let Some(l) = r.full_history.last() {
        if r.history.last() != Some(l) {
            r.history.push(l.clone());
        }
    }
    Ok(r)
}

/// The index on the scenario's grid h of every row (round((t − t_0)/h)): an error for a
/// time off the grid by more than h/100, or one that does not increase.
fn grid_indices(t: &[f64], h: f64, name: &str) -> Result<Vec<u64>, IdentifyError> {
    let t0 = t.first().copied().unwrap_or(0.0);
    let mut out: Vec<u64> = Vec::with_capacity(t.len());
    for (i, &ti) in t.iter().enumerate() {
        let rel = ti - t0;
        let idx_f = (rel / h).round();
        if !rel.is_finite() || idx_f < 0.0 || (rel - idx_f * h).abs() > h / 100.0 {
            return Err(IdentifyError::OffGrid { name: name.into(), row: i + 1, t: ti, h });
        }
        let index = idx_f as u64;
        if out.last().is_some_and(|p| index <= *p) {
            return Err(IdentifyError::TimeNotIncreasing { name: name.into(), row: i + 1, t: ti });
        }
        out.push(index);
    }
    Ok(out)
}

/// The identifier needs one sample per period h: a recording whose rows are, as a rule
/// (the median step), several periods apart is not on the scenario's grid — a
/// `--trace-every N` recording, or a run at a slower rate than the scenario's. Replayed,
/// every sample would be a gap and the result the initial ellipsoid; it is an error.
/// Occasional gaps (lost samples, non-finite rows) leave the median at one period.
fn check_every_period(indices: &[u64], h: f64, name: &str) -> Result<(), IdentifyError> {
    let mut steps: Vec<u64> = indices.windows(2).map(|w| w[1] - w[0]).collect();
    if steps.is_empty() {
        return Ok(());
    }
    let mid = steps.len() / 2;
    let step = *steps.select_nth_unstable(mid).1;
    if step <= 1 {
        return Ok(());
    }
    let spacing = short_decimal(step as f64 * h);
    Err(IdentifyError::NotEveryPeriod { name: name.into(), step, spacing, h })
}

/// `x` to 10 significant digits, printed in shortest form (0.001, not 0.0010000000000000002).
fn short_decimal(x: f64) -> f64 {
    format!("{x:.9e}").parse().unwrap_or(x)
}

/// The columns the identification reads (t, the states, u), for the finiteness check.
/// A header that does not fit is reported later, with its own message: here it gives
/// no columns.
fn used_columns(csv: &Csv, opts: &IdentifyOptions, order: usize) -> Result<Vec<usize>, CsvError> {
    match &opts.columns {
        None if is_stack_trace(&csv.header, order) => {
            let u = stack_u_applied(&csv.header).unwrap_or(order + 3);
            Ok((0..=order).chain([u]).collect())
        }
        None => Ok(vec![]),
        Some(map) => {
            let mut v = vec![csv.col(&map.t)?, csv.col(&map.u)?];
            for c in [&map.x, &map.xdot].into_iter().flatten() {
                v.push(csv.col(c)?);
            }
            Ok(v)
        }
    }
}

/// Leaves out the rows with a non-finite value in a used column; returns how many.
fn drop_non_finite_rows(csv: &mut Csv, used: &[usize]) -> u64 {
    let before = csv.rows.len();
    csv.rows.retain(|r| used.iter().all(|&c| r[c].is_finite()));
    (before - csv.rows.len()) as u64
}

/// `gap[i]`: samples are missing between row i − 1 and row i.
fn gap_flags(t: &[f64], t0: f64, h: f64) -> Vec<bool> {
    let mut g = vec![false; t.len()];
    for i in 1..t.len() {
        let a = ((t[i - 1] - t0) / h).round();
        let b = ((t[i] - t0) / h).round();
        g[i] = b - a > 1.5;
    }
    g
}

impl IdentifyReport {
    /// A Fig. 2-style PNG of β over the SMI steps (drawn by smiarc-plots).
    pub fn plot(&self, path: &Path) -> Result<(), IdentifyError> {
        let h = &self.full_history;
        let history = smiarc_plots::BetaHistory {
            title: format!("SMI bounds β from {}", self.trace),
            parameter_names: self.parameter_names.clone(),
            t: h.iter().map(|b| b.t).collect(),
            lower: h.iter().map(|b| b.beta_l.clone()).collect(),
            upper: h.iter().map(|b| b.beta_u.clone()).collect(),
            theta: self.theta_scenario.clone(),
        };
        smiarc_plots::beta_history(&history, path).map_err(|source| IdentifyError::Plot { path: path.into(), source })
    }

    /// The human table: β at the kept SMI steps, then the final bounds.
    pub fn human(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "identify {} ({}, scenario {}, h = {} s, T = {} s): {} rows ({} non-finite, left out as gaps), {} SMI steps ({} updates, {} skipped, {} divergences, {} no data), {} samples missing, {} filter restarts",
            self.trace,
            self.format,
            self.scenario,
            self.control_period_s,
            self.smi_period_s,
            self.rows,
            self.non_finite_rows,
            self.smi_steps,
            self.obe_updates,
            self.obe_skipped,
            self.obe_divergences,
            self.obe_no_data,
            self.samples_missing,
            self.filter_restarts
        );
        let _ = writeln!(
            s,
            "position: {}; velocity: {}; u timing: {}",
            self.position_source, self.velocity_source, self.u_timing
        );
        let mut head = format!("{:>8} {:>10} {:<10}", "smi_k", "t [s]", "status");
        for p in &self.parameter_names {
            let _ = write!(head, " {:>12} {:>12}", format!("βl_{p}"), format!("βu_{p}"));
        }
        let _ = writeln!(s, "{head}");
        for b in &self.history {
            let _ = write!(s, "{:>8} {:>10.4} {:<10}", b.smi_k, b.t, b.status);
            for (l, u) in b.beta_l.iter().zip(&b.beta_u) {
                let _ = write!(s, " {l:>12.6} {u:>12.6}");
            }
            s.push('\n');
        }
        let _ = writeln!(s, "final β:");
        for (i, p) in self.parameter_names.iter().enumerate() {
            let (l, u) = (self.beta_final.lower[i], self.beta_final.upper[i]);
            let w0 = self.beta_initial.upper[i] - self.beta_initial.lower[i];
            let _ = writeln!(
                s,
                "  {p:<6} [{l:.9}, {u:.9}]  width {:.3e} ({:.3e} of initial)",
                u - l,
                if w0 > 0.0 { (u - l) / w0 } else { 1.0 }
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_map_parses_and_checks() {
        let m = ColumnMap::parse("t=time, x=pos,u=force").unwrap();
        assert_eq!(m.t, "time");
        assert_eq!(m.x.as_deref(), Some("pos"));
        assert_eq!(m.xdot, None);
        assert_eq!(ColumnMap::parse("t=time,u=force"), Err(OptionError::NoState));
        assert_eq!(ColumnMap::parse("t=time,x=a,u=b,q=c"), Err(OptionError::UnknownKey("q".into())));
        assert_eq!(ColumnMap::parse("x=a,u=b"), Err(OptionError::Required("t")));
        assert_eq!(ColumnMap::parse("t=a,x"), Err(OptionError::NotKeyValue("x".into())));
        assert_eq!("fwd".parse::<UTiming>(), Err(OptionError::UTiming("fwd".into())));
    }

    #[test]
    fn rows_several_periods_apart_are_not_on_the_grid() {
        let h = 1e-4;
        let every_10: Vec<f64> = (0..50).map(|k| (10 * k) as f64 * h).collect();
        let idx = grid_indices(&every_10, h, "a").unwrap();
        assert_eq!(idx[..3], [0, 10, 20]);
        let e = check_every_period(&idx, h, "a").unwrap_err();
        assert!(matches!(e, IdentifyError::NotEveryPeriod { step: 10, .. }), "{e:?}");
        let text = e.to_string();
        assert!(text.contains("(0.001 s)") && text.contains("not on the scenario's grid h = 0.0001 s"), "{text}");
        // occasional gaps leave the median at one period
        let gapped: Vec<u64> = (0..100).filter(|k| k % 7 != 3).collect();
        assert!(check_every_period(&gapped, h, "a").is_ok());
        assert!(check_every_period(&[5], h, "a").is_ok());
        // off the grid and not increasing are still their own errors
        assert!(matches!(grid_indices(&[0.0, 1.5e-4], h, "a"), Err(IdentifyError::OffGrid { row: 2, .. })));
        assert!(matches!(grid_indices(&[0.0, 0.0], h, "a"), Err(IdentifyError::TimeNotIncreasing { row: 2, .. })));
    }

    #[test]
    fn central_difference_is_exact_on_a_parabola_inside() {
        let t: Vec<f64> = (0..10).map(|i| i as f64 * 0.1).collect();
        let x: Vec<f64> = t.iter().map(|t| 3.0 * t * t).collect();
        let v = central_difference(&t, &x, &[false; 10]);
        for i in 1..9 {
            assert!((v[i] - 6.0 * t[i]).abs() < 1e-12, "{i}: {}", v[i]);
        }
        let xi = trapezoid(&t, &v, 0.0);
        assert!((xi[9] - x[9]).abs() < 0.05);
    }
}
