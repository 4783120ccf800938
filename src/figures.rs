//! The figures of a run folder (crate `smiarc-plots`): Fig. 1 and Fig. 2 of every run, the
//! latency plot of stack runs, the |e| overlay of a comparison. Written at the end of
//! every `simulate` and `run`, re-rendered by `smiarc plot RUN_DIR`; drawn from the run's
//! `run.mcap`, or its `trace.csv` when it has no run.mcap.

use smiarc_contract::scenario::parse_scenario;
use smiarc_contract::Scenario;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The resolved scenario of a run, kept in its folder (stack runs write it at start).
pub const SCENARIO_FILE: &str = "scenario.toml";

/// Writes `<dir>/scenario.toml` unless it is there (so `smiarc plot` finds u_max, and the
/// run folder says what ran).
pub fn keep_scenario(dir: &Path, sc: &Scenario) -> Result<(), crate::Error> {
    let f = dir.join(SCENARIO_FILE);
    if f.exists() {
        return Ok(());
    }
    let text = toml::to_string(sc)?;
    std::fs::write(&f, text).map_err(crate::Error::io(format!("cannot write {}", f.display())))
}

/// The run's u_max, from its `scenario.toml`; for a folder written before runs kept it,
/// from the embedded scenario of the same name when the run's max |u| agrees with it.
fn u_max_of(dir: &Path) -> Option<f64> {
    if let Ok(text) = std::fs::read_to_string(dir.join(SCENARIO_FILE)) {
        return parse_scenario(&text, &[]).ok().map(|sc| sc.controller.u_max);
    }
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).ok()?).ok()?;
    let sc = parse_scenario(smiarc_contract::scenario::embedded(v["scenario"].as_str()?)?, &[]).ok()?;
    let u_max = sc.controller.u_max;
    (v["max_abs_u"].as_f64()? <= u_max * (1.0 + 1e-9)).then_some(u_max)
}

/// The trace of a run folder, the columns `keep` accepts: from `run.mcap` where there is
/// one (its model order and parameter names from the folder's `scenario.toml`), else from
/// `trace.csv`.
pub fn load_trace(dir: &Path, keep: impl Fn(&str) -> bool) -> Result<smiarc_plots::Trace, crate::Error> {
    let mcap = dir.join(crate::record::mcap::FILE);
    if !mcap.is_file() {
        return Ok(smiarc_plots::Trace::read_columns(&dir.join("trace.csv"), keep)?);
    }
    let f = dir.join(SCENARIO_FILE);
    let text = std::fs::read_to_string(&f)
        .map_err(crate::Error::io(format!("cannot read {} (to read run.mcap)", f.display())))?;
    let sc = parse_scenario(&text, &[]).map_err(|source| crate::Error::ScenarioFile { path: f.clone(), source })?;
    let c = crate::record::read::read_trace(&mcap, sc.model.order, &sc.model.parameter_names)?;
    let cols = c.names.into_iter().zip(c.cols).filter(|(n, _)| keep(n)).collect();
    Ok(smiarc_plots::Trace::from_columns(cols))
}

/// Draws every figure of a run folder; returns the files written.
pub fn render(dir: &Path) -> Result<Vec<PathBuf>, crate::Error> {
    let started = Instant::now();
    let trace = load_trace(dir, smiarc_plots::figure_column)?;
    let files = smiarc_plots::render_run_from(dir, trace, u_max_of(dir))?;
    tracing::debug!(dir = %dir.display(), files = files.len(), secs = started.elapsed().as_secs_f64(), "figures drawn");
    Ok(files)
}

/// Whether the run recorded no periods (`--trace-every 0`: nothing to draw), as its
/// summary says.
fn trace_is_empty(dir: &Path) -> bool {
    let v: Option<serde_json::Value> =
        std::fs::read_to_string(dir.join("summary.json")).ok().and_then(|t| serde_json::from_str(&t).ok());
    v.is_some_and(|v| v["trace_rows"].as_u64() == Some(0))
}

/// The end of a run: keeps the scenario and draws the figures. A failure is a warning on
/// stderr (the run's results stand); a run without trace rows (`--trace-every 0`) gets no
/// figures, and a warning saying so. Returns the files written.
pub fn after_run(dir: &Path, sc: &Scenario) -> Vec<PathBuf> {
    if let Err(e) = keep_scenario(dir, sc) {
        eprintln!("smiarc: warning: {e}");
    }
    if trace_is_empty(dir) {
        eprintln!(
            "smiarc: warning: no figures for {}: the trace has no rows (--trace-every 0); --trace-every N (N ≥ 1) draws them",
            dir.display()
        );
        return vec![];
    }
    match render(dir) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("smiarc: warning: no figures for {}: {e}", dir.display());
            vec![]
        }
    }
}

/// The |e|(t) overlay of the runs in `runs` (label, run folder) into `out`.
pub fn render_overlay(runs: &[(String, PathBuf)], title: &str, out: &Path) -> Result<(), crate::Error> {
    let mut traces = Vec::with_capacity(runs.len());
    for (label, dir) in runs {
        let tr = load_trace(dir, |c| c == "t" || c == "e")?;
        traces.push((label.clone(), tr));
    }
    Ok(smiarc_plots::overlay(&traces, title, out)?)
}

/// `smiarc plot DIR`: re-renders a run folder (it has `summary.json`), or a comparison
/// folder (it has `compare.md`: its runs and the overlay). Any other folder is refused,
/// also one that merely holds run folders (e.g. `runs/`): it is not a comparison.
/// Returns the files written.
pub fn plot_dir(dir: &Path) -> Result<Vec<PathBuf>, crate::Error> {
    if !dir.is_dir() {
        return Err(format!("{} is not a folder", dir.display()).into());
    }
    if dir.join("summary.json").exists() {
        return render(dir);
    }
    if !dir.join(crate::compare::TABLE_FILE).is_file() {
        return Err(format!(
            "{} is neither a run folder (no summary.json) nor a comparison folder (no {}); give one run's folder, e.g. {}",
            dir.display(),
            crate::compare::TABLE_FILE,
            dir.join("<id>").display()
        )
        .into());
    }
    let runs = crate::compare::runs_in(dir);
    if runs.is_empty() {
        return Err(
            format!("{}: a comparison folder without any run (no sub-folder has summary.json)", dir.display()).into()
        );
    }
    let mut files = vec![];
    for (_, d) in &runs {
        files.extend(render(d)?);
    }
    let out = dir.join(smiarc_plots::OVERLAY_FILE);
    render_overlay(&runs, &crate::compare::overlay_title(dir), &out)?;
    files.push(out);
    Ok(files)
}
