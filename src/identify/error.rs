//! Why `smiarc identify` could not run on a trace. `Display` gives the line the user
//! reads; the trace's name comes first where the error is about its content.

use crate::record::RecordError;
use smiarc_contract::text::secs;
use std::path::PathBuf;

/// A bad `--u-timing` or `--columns` option.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OptionError {
    #[error("--u-timing must be `forward` or `held`, got `{0}`")]
    UTiming(String),
    #[error("--columns: `{0}` is not KEY=COLUMN")]
    NotKeyValue(String),
    #[error("--columns: unknown key `{0}` (t, x, xdot, u)")]
    UnknownKey(String),
    /// `t=` or `u=` is missing (the key).
    #[error("--columns: `{0}=COLUMN` is required")]
    Required(&'static str),
    #[error("--columns: give `x=COLUMN`, `xdot=COLUMN` or both")]
    NoState,
}

/// A CSV that cannot be read as a trace.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CsvError {
    #[error("the file is empty")]
    Empty,
    #[error("line {line}: column `{column}`: `{text}` is not a number")]
    NotANumber { line: usize, column: String, text: String },
    #[error("line {line}: {got} fields, the header has {want}")]
    FieldCount { line: usize, got: usize, want: usize },
    /// No column of that name (`header`: the columns there are, comma-separated).
    #[error("no column `{name}` (the header has: {header})")]
    NoColumn { name: String, header: String },
}

/// Why an identification failed.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    #[error(transparent)]
    Option(#[from] OptionError),
    /// The trace file could not be read.
    #[error("cannot read {name}: {source}")]
    Read { name: String, source: std::io::Error },
    /// `run.mcap` could not be read back.
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error("{name}: --columns is for a plain CSV, not for run.mcap")]
    ColumnsOnMcap { name: String },
    /// The trace `name` is not a readable CSV.
    #[error("{name}: {source}")]
    Csv { name: String, source: CsvError },
    /// A `--columns` column the plain CSV does not have.
    #[error(transparent)]
    Column(CsvError),
    #[error("{name}: no data rows")]
    NoRows { name: String },
    #[error("{name}: no row has finite values in the columns used ({rows} rows read)")]
    NoFiniteRows { name: String, rows: usize },
    /// No `--columns`, and the header is not smiarc's.
    #[error("{name}: not a smiarc trace for a model of order {order} (header `{header}`); for a plain CSV give --columns t=…,x=…,xdot=…,u=…")]
    NotStackTrace { name: String, order: usize, header: String },
    #[error("a plain CSV is supported for second-order models (x, xdot); the model has order {0}")]
    PlainOrder(usize),
    /// Row `row` (1-based) is not a multiple of h after the first row's time.
    #[error("{name}: row {row} (t = {} s) is not on the scenario's grid h = {} s; give the recording's period with --set rates.control_period_s=…", secs(*t), secs(*h))]
    OffGrid { name: String, row: usize, t: f64, h: f64 },
    /// The rows are as a rule (the median) `step` periods h apart (`spacing` s), not one.
    #[error("{name}: the rows are {step} periods apart ({} s): the recording is not on the scenario's grid h = {} s, which needs one row per period; for a run at another rate give its period with --set rates.control_period_s=…, for a --trace-every {step} recording record every period (--trace-every 1)", secs(*spacing), secs(*h))]
    NotEveryPeriod { name: String, step: u64, spacing: f64, h: f64 },
    #[error("{name}: row {row}: time does not increase (t = {} s)", secs(*t))]
    TimeNotIncreasing { name: String, row: usize, t: f64 },
    /// `--plot`: the figure could not be drawn.
    #[error("plot {}: {source}", path.display())]
    Plot { path: PathBuf, source: smiarc_plots::PlotError },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_trace_and_the_option() {
        assert_eq!(OptionError::Required("t").to_string(), "--columns: `t=COLUMN` is required");
        let e = IdentifyError::Csv { name: "a.csv".into(), source: CsvError::FieldCount { line: 3, got: 2, want: 4 } };
        assert_eq!(e.to_string(), "a.csv: line 3: 2 fields, the header has 4");
        let e = IdentifyError::TimeNotIncreasing { name: "a.csv".into(), row: 7, t: 0.5 };
        assert_eq!(e.to_string(), "a.csv: row 7: time does not increase (t = 0.5 s)");
        let e = IdentifyError::OffGrid { name: "a.csv".into(), row: 3, t: 29672.0 * 1e-4, h: 3.0 * 1e-4 };
        assert!(
            e.to_string().starts_with("a.csv: row 3 (t = 2.9672 s) is not on the scenario's grid h = 0.0003 s;"),
            "{e}"
        );
    }
}
