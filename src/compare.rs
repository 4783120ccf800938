//! `smiarc compare`: the four controllers (smi-arc, fixed-arc, drc, pid) on one scenario
//! with `simulate`, each in its own sub-folder of the comparison folder (with its figures),
//! then a markdown table (`compare.md`, also printed) and the |e|(t) overlay (`overlay.png`).
//!
//! The `smi-arc` row uses the paper's bounds rule (`shrink`). A scenario that asks for
//! `controller.bounds_rule = "follow_smi"` gets a fifth row, `smi-arc follow_smi`
//! (folder `smi-arc-follow_smi/`), so that both rules are side by side.

use crate::progress::Progress;
use crate::record::Recording;
use crate::simulate::simulate_with_progress;
use crate::summary::Summary;
use crate::{figures, run_dir};
use smiarc_contract::scenario::BoundsRule;
use smiarc_contract::Scenario;
use smiarc_controller::ControllerKind;
use std::path::{Path, PathBuf};

/// The table file of a comparison folder.
pub const TABLE_FILE: &str = "compare.md";

/// One run of a comparison.
#[derive(Debug, Clone)]
pub struct CompareRun {
    /// The row's name (the controller, and the bounds rule where it is not the paper's).
    pub label: String,
    pub kind: ControllerKind,
    pub dir: PathBuf,
    pub summary: Summary,
}

/// The label of the fifth row (and its folder name: `smi-arc-follow_smi`).
pub const FOLLOW_SMI_LABEL: &str = "smi-arc follow_smi";

/// The runs of a comparison of `sc`: (label, folder name, controller, scenario). The four
/// controllers, smi-arc with the paper's `shrink`; a fifth, smi-arc with `follow_smi`, when
/// the scenario asks for that rule.
pub fn plan(sc: &Scenario) -> Vec<(String, String, ControllerKind, Scenario)> {
    let mut paper = sc.clone();
    paper.controller.bounds_rule = BoundsRule::Shrink;
    let mut out: Vec<_> =
        ControllerKind::ALL.into_iter().map(|k| (k.to_string(), k.as_str().to_string(), k, paper.clone())).collect();
    if sc.controller.bounds_rule == BoundsRule::FollowSmi {
        out.push((
            FOLLOW_SMI_LABEL.to_string(),
            FOLLOW_SMI_LABEL.replace(' ', "-"),
            ControllerKind::SmiArc,
            sc.clone(),
        ));
    }
    out
}

/// The comparison folder: `out`, or `runs/<UTC date>-<time>-<scenario>-<pid>-compare/`.
pub fn folder(out: Option<&Path>, scenario: &str) -> std::io::Result<PathBuf> {
    let dir = match out {
        Some(p) => p.to_path_buf(),
        None => {
            PathBuf::from("runs").join(format!("{}-{}-{}-compare", run_dir::utc_stamp(), scenario, std::process::id()))
        }
    };
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}

/// Runs the comparison's runs ([`plan`]) on `sc` into `dir/<folder>/` and draws each run's
/// figures.
pub fn run_all(
    sc: &Scenario,
    dir: &Path,
    rec: &Recording,
    bar: &mut Progress,
) -> Result<Vec<CompareRun>, crate::Error> {
    let steps = sc.steps();
    let plan = plan(sc);
    let mut runs = Vec::with_capacity(plan.len());
    for (i, (label, folder, kind, run_sc)) in plan.into_iter().enumerate() {
        let d = dir.join(&folder);
        std::fs::create_dir_all(&d).map_err(crate::Error::io(format!("cannot create {}", d.display())))?;
        bar.stage(&label, i as u64 * steps);
        tracing::info!(controller = label.as_str(), dir = %d.display(), "compare: simulating");
        let summary = simulate_with_progress(&run_sc, kind, &d, rec, &mut |k, _| bar.update(k))
            .map_err(crate::Error::io(format!("simulate ({label}) failed")))?;
        figures::after_run(&d, &run_sc);
        runs.push(CompareRun { label, kind, dir: d, summary });
    }
    bar.finish();
    Ok(runs)
}

/// `x` with `n` significant digits, without trailing zeros: 0.0051, 0.11, 1, 20.
pub fn sig(x: f64, n: i32) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let d = (n - 1 - x.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.d$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The markdown table of a comparison (one row per run).
pub fn table(runs: &[CompareRun]) -> String {
    let names = runs.first().map(|r| r.summary.parameter_names.join(" / ")).unwrap_or_default();
    let mut s = format!(
        "| controller | max \\|e\\| last 2 s | RMS e last 2 s | max \\|u\\| | saturated | final width {names} (of initial) | θ inside ρ̂ always |\n"
    );
    s.push_str("|---|---|---|---|---|---|---|\n");
    for r in runs {
        let m = &r.summary;
        // PID has no parameter bounds: its ρ̂ columns would only repeat ρ̂(0)
        let (widths, inside) = if r.kind == ControllerKind::Pid {
            ("—".to_string(), "—".to_string())
        } else {
            (
                m.width_ratio_final.iter().map(|w| sig(*w, 2)).collect::<Vec<_>>().join(" / "),
                match (m.theta_inside_bounds_always, m.first_relocation_s, m.theta_inside_bounds_since_relocation) {
                    (true, _, _) => "yes".to_string(),
                    (false, Some(tr), Some(true)) => format!("from the relocation at {tr:.2} s"),
                    _ => "**no**".to_string(),
                },
            )
        };
        s.push_str(&format!(
            "| {} | {:.1e} m | {:.1e} m | {} | {:.2} % | {} | {} |\n",
            r.label,
            m.max_abs_error_last2s.unwrap_or(f64::NAN),
            m.rms_error_last2s.unwrap_or(f64::NAN),
            sig(m.max_abs_u.unwrap_or(f64::NAN), 3),
            100.0 * m.saturated_fraction.unwrap_or(f64::NAN),
            widths,
            inside
        ));
    }
    s
}

/// The heading line of a comparison of `sc`.
fn heading(sc: &Scenario, sets: &[String]) -> String {
    let mut h = format!(
        "smiarc compare: scenario `{}`, {} s at {} Hz (SMI every {} s)",
        sc.name,
        sc.duration_s,
        (1.0 / sc.rates.control_period_s).round(),
        sc.rates.smi_period_s
    );
    if !sets.is_empty() {
        h.push_str(&format!(", with {}", sets.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(" ")));
    }
    h
}

/// Writes `compare.md` and `overlay.png` into `dir`; returns the table's text (heading +
/// table). An overlay that cannot be drawn is a warning; runs without trace rows
/// (`--trace-every 0`) get none.
pub fn write(dir: &Path, sc: &Scenario, sets: &[String], runs: &[CompareRun]) -> Result<String, crate::Error> {
    let text = format!("{}\n\n{}", heading(sc, sets), table(runs));
    let md = format!(
        "# {}\n\n{}\nEach controller's run folder is beside this file ({}), with `run.mcap` \
         (and `trace.csv` with `--csv`), `summary.json`, `fig1.png` and `fig2.png`; `overlay.png` shows |e|(t) of all of them.\n",
        heading(sc, sets),
        table(runs),
        runs.iter()
            .map(|r| format!("`{}/`", r.dir.file_name().unwrap_or_default().to_string_lossy()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let f = dir.join(TABLE_FILE);
    std::fs::write(&f, md).map_err(crate::Error::io(format!("cannot write {}", f.display())))?;
    let labelled: Vec<(String, PathBuf)> = runs.iter().map(|r| (r.label.clone(), r.dir.clone())).collect();
    if runs.iter().any(|r| r.summary.trace_rows == 0) {
        // --trace-every 0: no trace, so no overlay (as a run gets no figures)
        tracing::info!(dir = %dir.display(), "no trace rows: no overlay");
    } else if let Err(e) =
        figures::render_overlay(&labelled, &overlay_title(dir), &dir.join(smiarc_plots::OVERLAY_FILE))
    {
        eprintln!("smiarc: warning: no overlay plot in {}: {e}", dir.display());
    }
    Ok(text)
}

/// The runs of a comparison folder (label, folder), in the order of `ControllerKind::ALL`
/// and then any other sub-folder holding a `summary.json`.
pub fn runs_in(dir: &Path) -> Vec<(String, PathBuf)> {
    let mut out: Vec<(String, PathBuf)> = ControllerKind::ALL
        .iter()
        .map(|k| (k.to_string(), dir.join(k.as_str())))
        .filter(|(_, d)| d.join("summary.json").exists())
        .collect();
    let mut others: Vec<(String, PathBuf)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join("summary.json").exists() && !out.iter().any(|(_, d)| d == p))
        .map(|p| (p.file_name().unwrap_or_default().to_string_lossy().into_owned(), p))
        .collect();
    others.sort();
    out.extend(others);
    out
}

/// The overlay's title: the scenario of the comparison's runs.
pub fn overlay_title(dir: &Path) -> String {
    let scenario = runs_in(dir)
        .first()
        .and_then(|(_, d)| std::fs::read_to_string(d.join("summary.json")).ok())
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["scenario"].as_str().map(str::to_string))
        .unwrap_or_default();
    format!("Tracking error |e|(t), log scale · {scenario}")
}

#[cfg(test)]
mod tests {
    use super::{plan, sig, FOLLOW_SMI_LABEL};
    use smiarc_contract::scenario::BoundsRule;

    #[test]
    fn a_fifth_row_when_the_scenario_asks_for_follow_smi() {
        let sc = smiarc_contract::load_scenario("paper", &[]).unwrap();
        let rows = plan(&sc);
        assert_eq!(rows.len(), 4);
        let sc = smiarc_contract::load_scenario("outside-bounds", &[]).unwrap();
        let rows = plan(&sc);
        let labels: Vec<&str> = rows.iter().map(|r| r.0.as_str()).collect();
        assert_eq!(labels, ["smi-arc", "fixed-arc", "drc", "pid", FOLLOW_SMI_LABEL]);
        assert_eq!(rows[0].3.controller.bounds_rule, BoundsRule::Shrink, "the smi-arc row is the paper's rule");
        assert_eq!(rows[4].3.controller.bounds_rule, BoundsRule::FollowSmi);
        assert_eq!(rows[4].1, "smi-arc-follow_smi");
        assert_eq!(rows[4].3.plant, sc.plant, "same plant");
    }

    #[test]
    fn significant_digits() {
        assert_eq!(sig(0.0051, 2), "0.0051");
        assert_eq!(sig(0.1145, 2), "0.11");
        assert_eq!(sig(1.0, 2), "1");
        assert_eq!(sig(20.0, 3), "20");
        assert_eq!(sig(19.987, 3), "20");
        assert_eq!(sig(0.0929, 2), "0.093");
    }
}
