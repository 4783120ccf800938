//! The `smiarc` command line.

use clap::{Parser, Subcommand};
use smiarc::{run_dir, simulate};
use smiarc_contract::{load_scenario, Scenario};
use smiarc_controller::ControllerKind;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "smiarc",
    version,
    about = "SMI-based adaptive robust control: simulator and shared-memory control stack"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

/// Options every run takes.
#[derive(clap::Args, Clone, Debug)]
struct RunArgs {
    /// Scenario: an embedded name (paper, paper-1khz, small-epsilon) or a TOML path.
    #[arg(long, default_value = "paper")]
    scenario: String,
    /// Override a scenario field by dotted path, e.g. --set controller.epsilon=5 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Simulated duration in seconds (overrides duration_s).
    #[arg(long)]
    duration: Option<f64>,
    /// Run folder (default: runs/<id>/).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as one JSON object on stdout (nothing else on stdout).
    #[arg(long)]
    json: bool,
    /// Write every N-th control period to the trace (1 = all, 0 = header only).
    #[arg(long, default_value_t = 1)]
    trace_every: u64,
}

#[derive(Subcommand)]
enum Command {
    /// Plant, controller and identifier in one deterministic process.
    Simulate {
        #[command(flatten)]
        run: RunArgs,
        /// smi-arc, fixed-arc, drc or pid.
        #[arg(long, default_value = "smi-arc")]
        controller: String,
    },
}

fn scenario_of(a: &RunArgs) -> Result<Scenario, String> {
    let mut sets = a.set.clone();
    if let Some(d) = a.duration {
        sets.push(format!("duration_s={d}"));
    }
    load_scenario(&a.scenario, &sets).map_err(|e| e.to_string())
}

fn print_summary(s: &smiarc::summary::Summary, json: bool) -> Result<(), String> {
    if json {
        println!("{}", serde_json::to_string(s).map_err(|e| e.to_string())?);
    } else {
        print!("{}", s.human());
    }
    Ok(())
}

fn cmd_simulate(run: &RunArgs, controller: &str) -> Result<(), String> {
    let kind: ControllerKind = controller.parse()?;
    let sc = scenario_of(run)?;
    let dir = run_dir::create(run.out.as_deref(), &sc.name, kind.as_str())
        .map_err(|e| format!("cannot create the run folder: {e}"))?;
    let s = simulate::simulate(&sc, kind, &dir, run.trace_every).map_err(|e| format!("simulate failed: {e}"))?;
    print_summary(&s, run.json)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Simulate { run, controller }) => cmd_simulate(&run, &controller),
        None => cmd_simulate(
            &RunArgs { scenario: "paper".into(), set: vec![], duration: None, out: None, json: false, trace_every: 1 },
            "smi-arc",
        ),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("smiarc: error: {e}");
            ExitCode::FAILURE
        }
    }
}
