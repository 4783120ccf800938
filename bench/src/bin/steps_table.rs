//! The step-cost table from criterion's estimates (run `cargo bench -p smiarc-bench
//! --bench steps` first):
//!
//! ```sh
//! cargo run --release -p smiarc-bench --bin steps-table -- [--criterion DIR] [--out DIR] [--json]
//! ```
//!
//! ns per step (criterion's median) for p = 4, 8, 16, 32, and the growth exponent: the
//! log-log slope between p = 4 and p = 32, ln(t₃₂/t₄)/ln 8. Writes `steps.md` into the
//! results folder and prints it (or the JSON object with `--json`).

use clap::Parser;
use serde::Serialize;
use smiarc_bench::fixtures::{OBE_BATCH, PS};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(name = "steps-table", about = "Step-cost table from criterion's estimates (cargo bench --bench steps)")]
struct Cli {
    /// criterion's output folder (default: $CARGO_TARGET_DIR/criterion or <workspace>/target/criterion).
    #[arg(long)]
    criterion: Option<PathBuf>,
    /// Results folder.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/results"))]
    out: PathBuf,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Serialize)]
struct Row {
    step: &'static str,
    group: &'static str,
    /// ns per step for each p of [`PS`] (None: no estimate found).
    ns: Vec<Option<f64>>,
    exponent: Option<f64>,
    target: String,
    met: Option<bool>,
}

const STEPS: [(&str, &str, usize); 4] = [
    ("OBE update + bounds", "obe_update_bounds", OBE_BATCH),
    ("controller step", "controller_step", 1),
    ("filter step", "filter_push", 1),
    ("plant RK4 step (4 sub-steps)", "plant_rk4_step", 1),
];

fn median_ns(dir: &Path, group: &str, p: usize) -> Option<f64> {
    let f = dir.join(group).join(p.to_string()).join("new").join("estimates.json");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(f).ok()?).ok()?;
    v["median"]["point_estimate"].as_f64()
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let dir = cli.criterion.clone().unwrap_or_else(|| {
        std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("target"))
            .join("criterion")
    });
    let mut rows = vec![];
    for (step, group, per_iter) in STEPS {
        let ns: Vec<Option<f64>> = PS.iter().map(|p| median_ns(&dir, group, *p).map(|t| t / per_iter as f64)).collect();
        let exponent = match (ns[0], ns[PS.len() - 1]) {
            (Some(a), Some(b)) if a > 0.0 => Some((b / a).ln() / (PS[PS.len() - 1] as f64 / PS[0] as f64).ln()),
            _ => None,
        };
        let (target, met) = match group {
            "obe_update_bounds" => {
                ("≤ 500 ns at p = 4, growth ≤ p²".to_string(), ns[0].zip(exponent).map(|(t, e)| t <= 500.0 && e <= 2.0))
            }
            "controller_step" => ("≤ 200 ns at p = 4".to_string(), ns[0].map(|t| t <= 200.0)),
            _ => ("—".to_string(), None),
        };
        rows.push(Row { step, group, ns, exponent, target, met });
    }
    if rows.iter().all(|r| r.ns.iter().all(Option::is_none)) {
        eprintln!(
            "steps-table: no criterion estimates in {} — run `cargo bench -p smiarc-bench --bench steps` first",
            dir.display()
        );
        return ExitCode::FAILURE;
    }
    let mut md = String::from("| step | p = 4 | p = 8 | p = 16 | p = 32 | growth exponent (p = 4 → 32) | target | |\n");
    md.push_str("|---|---|---|---|---|---|---|---|\n");
    for r in &rows {
        let cells: Vec<String> = r.ns.iter().map(|t| t.map(|t| format!("{t:.0} ns")).unwrap_or("—".into())).collect();
        let met = match r.met {
            Some(true) => "met",
            Some(false) => "**missed**",
            None => "",
        };
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.step,
            cells[0],
            cells[1],
            cells[2],
            cells[3],
            r.exponent.map(|e| format!("p^{e:.2}")).unwrap_or("—".into()),
            r.target,
            met
        ));
    }
    md.push_str(&format!(
        "\ncriterion medians from {}; OBE: per update (one iteration = {OBE_BATCH} updates with bounds).\n",
        dir.display()
    ));
    if let Err(e) = std::fs::create_dir_all(&cli.out).and_then(|_| std::fs::write(cli.out.join("steps.md"), &md)) {
        eprintln!("steps-table: cannot write {}: {e}", cli.out.join("steps.md").display());
    }
    if cli.json {
        println!("{}", serde_json::json!({ "steps": rows, "p": PS }));
    } else {
        print!("{md}");
    }
    ExitCode::SUCCESS
}
