//! The trace: one CSV row per control period (or every `every`-th), columns
//!
//! `t, x, xdot[, x2, …], x_d, e, u, theta_hat_<name>…, rho_l_<name>…, rho_u_<name>…,
//! beta_l_<name>…, beta_u_<name>…, u_applied`
//!
//! `u` is the command computed at t_k (for [t_k, t_{k+1}]); `u_applied` is the input the
//! plant reports it applied over [t_{k−1}, t_k] (`PlantSample::u_applied`): during safe
//! stops and on horizon entries the two differ, and the identifier must filter the applied
//! one (`smiarc identify` does).
//!
//! Floats are written in Rust's shortest round-trip form, so a trace read back gives the
//! exact values, and two identical runs give identical bytes. The CSV is opt-in (`--csv`):
//! by default a run records `run.mcap` ([`crate::record`]), which holds the same values.
//! `trace_sha256` is a hash of the rows' values, whichever files are written
//! ([`crate::record`] says how).

use std::fmt::Write as _;
use std::io::{self, Write};

/// One trace row, borrowed from the run's state.
#[derive(Debug, Clone, Copy)]
pub struct TraceRow<'a> {
    pub t: f64,
    pub xbar: &'a [f64],
    pub x_d: f64,
    pub e: f64,
    pub u: f64,
    /// The input applied over [t_{k−1}, t_k].
    pub u_applied: f64,
    pub theta_hat: &'a [f64],
    pub rho_l: &'a [f64],
    pub rho_u: &'a [f64],
    pub beta_l: &'a [f64],
    pub beta_u: &'a [f64],
}

/// The state column names for order n: x, xdot, x2, x3, …
pub fn state_names(order: usize) -> Vec<String> {
    (0..order)
        .map(|i| match i {
            0 => "x".to_string(),
            1 => "xdot".to_string(),
            i => format!("x{i}"),
        })
        .collect()
}

/// The header line (without newline).
pub fn header(order: usize, names: &[String]) -> String {
    let mut cols = vec!["t".to_string()];
    cols.extend(state_names(order));
    cols.extend(["x_d", "e", "u"].map(String::from));
    for prefix in ["theta_hat", "rho_l", "rho_u", "beta_l", "beta_u"] {
        cols.extend(names.iter().map(|n| format!("{prefix}_{n}")));
    }
    cols.push("u_applied".into());
    cols.join(",")
}

/// Writes trace rows to any sink.
pub struct TraceWriter<W: Write> {
    out: W,
    line: String,
    every: u64,
    count: u64,
    rows: u64,
}

impl<W: Write> TraceWriter<W> {
    /// `every` = 0 writes only the header (no rows); 1 writes every row.
    pub fn new(mut out: W, order: usize, names: &[String], every: u64) -> io::Result<Self> {
        let mut h = header(order, names);
        h.push('\n');
        out.write_all(h.as_bytes())?;
        Ok(TraceWriter { out, line: String::with_capacity(1024), every, count: 0, rows: 0 })
    }

    /// Offers one row; written if it falls on the decimation grid.
    pub fn row(&mut self, r: &TraceRow<'_>) -> io::Result<()> {
        let take = self.every > 0 && self.count.is_multiple_of(self.every);
        self.count += 1;
        if !take {
            return Ok(());
        }
        self.line.clear();
        let l = &mut self.line;
        let _ = write!(l, "{}", r.t);
        for v in r.xbar {
            let _ = write!(l, ",{v}");
        }
        let _ = write!(l, ",{},{},{}", r.x_d, r.e, r.u);
        for group in [r.theta_hat, r.rho_l, r.rho_u, r.beta_l, r.beta_u] {
            for v in group {
                let _ = write!(l, ",{v}");
            }
        }
        let _ = write!(l, ",{}", r.u_applied);
        l.push('\n');
        self.out.write_all(l.as_bytes())?;
        self.rows += 1;
        Ok(())
    }

    /// Flushes and returns the row count.
    pub fn finish(mut self) -> io::Result<u64> {
        self.out.flush()?;
        Ok(self.rows)
    }
}
