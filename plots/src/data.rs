//! What the figures are drawn from: the trace CSV, `summary.json` and the `.hgrm`
//! percentile tables of a run folder.

use crate::PlotError;
use std::fmt;
use std::io::{BufRead, BufReader};
use std::path::Path;

/// Trace columns, by name (`t, x, xdot, x_d, e, u, theta_hat_<name>…, rho_l_<name>…`, …).
#[derive(Debug, Clone, Default)]
pub struct Trace {
    names: Vec<String>,
    cols: Vec<Vec<f64>>,
}

impl Trace {
    /// Reads every column of a trace CSV.
    pub fn read(path: &Path) -> Result<Trace, PlotError> {
        Self::read_columns(path, |_| true)
    }

    /// Reads the columns whose name `keep` accepts (the others are skipped unparsed).
    pub fn read_columns(path: &Path, keep: impl Fn(&str) -> bool) -> Result<Trace, PlotError> {
        let f =
            std::fs::File::open(path).map_err(|e| PlotError::new(format!("cannot read {}: {e}", path.display())))?;
        let mut lines = BufReader::with_capacity(1 << 20, f).lines();
        let header = match lines.next() {
            Some(h) => h.map_err(|e| PlotError::new(format!("cannot read {}: {e}", path.display())))?,
            None => return Err(PlotError::new(format!("{} is empty (no header)", path.display()))),
        };
        let all: Vec<&str> = header.trim_end().split(',').collect();
        let picked: Vec<usize> = (0..all.len()).filter(|i| keep(all[*i])).collect();
        let names: Vec<String> = picked.iter().map(|i| all[*i].to_string()).collect();
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
        let mut want = vec![usize::MAX; all.len()];
        for (slot, i) in picked.iter().enumerate() {
            want[*i] = slot;
        }
        for (row, line) in lines.enumerate() {
            let line = line.map_err(|e| PlotError::new(format!("cannot read {}: {e}", path.display())))?;
            if line.is_empty() {
                continue;
            }
            let mut n = 0;
            for (i, field) in line.split(',').enumerate() {
                n = i + 1;
                if i >= want.len() {
                    break;
                }
                let slot = want[i];
                if slot == usize::MAX {
                    continue;
                }
                let v: f64 = field.trim().parse().map_err(|_| {
                    PlotError::new(format!("{} row {}: `{field}` is not a number", path.display(), row + 2))
                })?;
                cols[slot].push(v);
            }
            if n != all.len() {
                return Err(PlotError::new(format!(
                    "{} row {}: {n} fields, the header has {}",
                    path.display(),
                    row + 2,
                    all.len()
                )));
            }
        }
        Ok(Trace { names, cols })
    }

    /// Builds a trace from columns (tests, synthetic data).
    pub fn from_columns(cols: Vec<(String, Vec<f64>)>) -> Trace {
        let (names, cols) = cols.into_iter().unzip();
        Trace { names, cols }
    }

    pub fn rows(&self) -> usize {
        self.cols.first().map_or(0, |c| c.len())
    }

    pub fn names(&self) -> &[String] {
        &self.names
    }

    pub fn col(&self, name: &str) -> Option<&[f64]> {
        self.names.iter().position(|n| n == name).map(|i| self.cols[i].as_slice())
    }

    /// A column that must exist.
    pub fn need(&self, name: &str) -> Result<&[f64], PlotError> {
        self.col(name).ok_or_else(|| PlotError::new(format!("the trace has no column `{name}`")))
    }
}

/// What the figures need from `summary.json`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    pub scenario: String,
    pub controller: String,
    pub duration_s: f64,
    pub parameter_names: Vec<String>,
    /// θ's units (`parameter_units`; empty strings where the summary has none).
    pub parameter_units: Vec<String>,
    pub theta_true: Vec<f64>,
    pub bounds_initial: (Vec<f64>, Vec<f64>),
    /// Final width of ρ̂ over its initial width, per parameter.
    pub width_ratio_final: Option<Vec<f64>>,
    /// `lockstep` / `realtime` for stack runs.
    pub mode: Option<String>,
    /// The control period h, s (`control_period_s`).
    pub control_period_s: Option<f64>,
}

impl RunInfo {
    pub fn read(path: &Path) -> Result<RunInfo, PlotError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| PlotError::new(format!("cannot read {}: {e}", path.display())))?;
        let v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| PlotError::new(format!("{} is not valid JSON: {e}", path.display())))?;
        Self::from_json(&v).map_err(|e| PlotError::new(format!("{}: {e}", path.display())))
    }

    pub fn from_json(v: &serde_json::Value) -> Result<RunInfo, DataError> {
        let s =
            |k: &'static str| v[k].as_str().map(str::to_string).ok_or(DataError::Missing { field: k, kind: "string" });
        let floats = |x: &serde_json::Value, k: &'static str| -> Result<Vec<f64>, DataError> {
            x.as_array()
                .ok_or(DataError::Missing { field: k, kind: "array" })?
                .iter()
                .map(|e| e.as_f64().ok_or(DataError::Element { field: k, kind: "number" }))
                .collect()
        };
        let names: Vec<String> = v["parameter_names"]
            .as_array()
            .ok_or(DataError::Missing { field: "parameter_names", kind: "array" })?
            .iter()
            .map(|n| {
                n.as_str().map(str::to_string).ok_or(DataError::Element { field: "parameter_names", kind: "string" })
            })
            .collect::<Result<_, _>>()?;
        let theta = floats(&v["theta_true"], "theta_true")?;
        let lo = floats(&v["bounds_initial"]["lower"], "bounds_initial.lower")?;
        let hi = floats(&v["bounds_initial"]["upper"], "bounds_initial.upper")?;
        if theta.len() != names.len() || lo.len() != names.len() || hi.len() != names.len() {
            return Err(DataError::Lengths);
        }
        let width_ratio_final =
            floats(&v["width_ratio_final"], "width_ratio_final").ok().filter(|w| w.len() == names.len());
        let units = v["parameter_units"].as_array().filter(|u| u.len() == names.len());
        let parameter_units = match units {
            Some(u) => u.iter().map(|x| x.as_str().unwrap_or("").to_string()).collect(),
            None => vec![String::new(); names.len()],
        };
        Ok(RunInfo {
            parameter_units,
            scenario: s("scenario")?,
            controller: s("controller")?,
            duration_s: v["duration_s"].as_f64().ok_or(DataError::Missing { field: "duration_s", kind: "number" })?,
            parameter_names: names,
            theta_true: theta,
            bounds_initial: (lo, hi),
            width_ratio_final,
            mode: v["mode"].as_str().map(str::to_string),
            control_period_s: v["control_period_s"].as_f64().filter(|h| h.is_finite() && *h > 0.0),
        })
    }
}

/// What is wrong with a summary.json or a `.hgrm` table the figures read.
#[derive(Debug, Clone, PartialEq)]
pub enum DataError {
    /// A field is absent or of another JSON type.
    Missing { field: &'static str, kind: &'static str },
    /// An element of an array field is of another JSON type.
    Element { field: &'static str, kind: &'static str },
    /// theta_true and bounds_initial do not have one entry per parameter name.
    Lengths,
    /// A `.hgrm` line (1-based) is not `value quantile count [1/(1-q)]`.
    HgrmLine { line: usize, what: String },
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DataError::Missing { field, kind } => write!(f, "no {kind} field `{field}`"),
            DataError::Element { field, kind } => write!(f, "`{field}` holds a non-{kind}"),
            DataError::Lengths => f.write_str("theta_true / bounds_initial do not match parameter_names"),
            DataError::HgrmLine { line, what } => write!(f, "line {line}: {what}"),
        }
    }
}

impl std::error::Error for DataError {}

/// One row of a `.hgrm` percentile table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HgrmPoint {
    pub value_ns: f64,
    pub quantile: f64,
    pub total: u64,
}

/// Parses HdrHistogram's percentile table (`Value Percentile TotalCount 1/(1-Percentile)`,
/// as `smiarc_ipc::latency::Latency::percentile_table` writes it). Header, blank and `#`
/// lines are skipped.
pub fn parse_hgrm(text: &str) -> Result<Vec<HgrmPoint>, DataError> {
    let mut out = vec![];
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') || l.starts_with("Value") {
            continue;
        }
        let f: Vec<&str> = l.split_whitespace().collect();
        if f.len() < 3 {
            return Err(bad(i, "expected `value quantile count [1/(1-q)]`".into()));
        }
        let value_ns: f64 = f[0].parse().map_err(|_| bad(i, format!("`{}` is not a value", f[0])))?;
        let quantile: f64 = f[1].parse().map_err(|_| bad(i, format!("`{}` is not a quantile", f[1])))?;
        let total: u64 = f[2].parse().map_err(|_| bad(i, format!("`{}` is not a count", f[2])))?;
        if !(0.0..=1.0).contains(&quantile) {
            return Err(bad(i, format!("quantile {quantile} outside [0, 1]")));
        }
        out.push(HgrmPoint { value_ns, quantile, total });
    }
    Ok(out)
}

/// The error of line index `i` (0-based) of a `.hgrm` table.
fn bad(i: usize, what: String) -> DataError {
    DataError::HgrmLine { line: i + 1, what }
}

/// Reads and parses a `.hgrm` file.
pub fn read_hgrm(path: &Path) -> Result<Vec<HgrmPoint>, PlotError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| PlotError::new(format!("cannot read {}: {e}", path.display())))?;
    parse_hgrm(&text).map_err(|e| PlotError::new(format!("{}: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hgrm_table_parses() {
        let t = "       Value     Percentile TotalCount 1/(1-Percentile)\n\n\
                 \x20       1000 0.000000000000          1           1.00\n\
                 \x20       2000 0.500000000000         50           2.00\n\
                 \x20       9000 1.000000000000        100            inf\n\
                 #[Mean = 1.0, Max = 9000, Total count = 100, Overflow = 0]\n";
        let p = parse_hgrm(t).unwrap();
        assert_eq!(p.len(), 3);
        assert_eq!(p[1], HgrmPoint { value_ns: 2000.0, quantile: 0.5, total: 50 });
        assert!(parse_hgrm("1 2 x\n").is_err());
    }
}
