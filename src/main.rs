//! The `smiarc` command line.

use clap::{Parser, Subcommand};
use smiarc::progress::{self, Progress};
use smiarc::stack_run::{run_stack_with_progress, StackOptions};
use smiarc::{compare, figures, run_dir, simulate, Error};
use smiarc_contract::{load_scenario, Scenario};
use smiarc_controller::ControllerKind;
use smiarc_ipc::{Mode, WaitMode};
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
    /// Scenario: an embedded name (`smiarc scenarios` lists them) or a TOML path.
    #[arg(long, default_value = "paper")]
    scenario: String,
    /// Override a scenario field by dotted path, e.g. --set controller.epsilon=5 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Simulated duration in seconds (overrides duration_s).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Run folder (default: runs/<id>/). A folder that is not empty must be a run folder
    /// of the same kind (written again), unless --force.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write into --out even if it holds something else.
    #[arg(long)]
    force: bool,
    /// Print the summary as one JSON object on stdout (nothing else on stdout).
    #[arg(long)]
    json: bool,
    /// Record every N-th control period (1 = all, 0 = none: run.mcap then holds only the
    /// bounds, status and events, trace.csv only its header).
    #[arg(long, default_value_t = 1)]
    trace_every: u64,
    /// Also write the trace as CSV (trace.csv, one row per recorded period, ~100 MB for the
    /// 20 s paper scenario). By default a run records run.mcap only (docs/recording.md).
    #[arg(long)]
    csv: bool,
    /// Do not write run.mcap (the run then records only summary.json, and trace.csv with
    /// --csv; figures need one of the two).
    #[arg(long)]
    no_mcap: bool,
    /// Message encoding of run.mcap: protobuf (compact, fast: the default) or json.
    #[arg(long, value_enum, default_value_t = smiarc::record::Encoding::Protobuf)]
    mcap_encoding: smiarc::record::Encoding,
    /// No progress bar (it is also hidden with --json or when stdout is not a terminal).
    #[arg(long, short)]
    quiet: bool,
}

/// Options of the three-process stack.
#[derive(clap::Args, Clone, Debug)]
struct StackRunArgs {
    /// lockstep (bit-identical to simulate) or realtime (wall clock, deadlines).
    #[arg(long, value_enum, default_value_t = Mode::Realtime)]
    mode: Mode,
    /// smi-arc, fixed-arc, drc or pid.
    #[arg(long, default_value = "smi-arc")]
    controller: String,
    /// Service-name prefix (isolates stacks from each other; one `run` per prefix at a time).
    #[arg(long, env = "SMIARC_PREFIX", default_value = "smiarc")]
    prefix: String,
    /// How the controller waits for samples: paced (sleep until just before the next
    /// sample is due, then spin: the default, with SCHED_FIFO), spin (busy-poll all the
    /// time) or event (block on the plant's sample-ready event).
    #[arg(long, value_enum, default_value_t = WaitMode::Paced)]
    wait: WaitMode,
    /// Controller core, one of this machine's online cores 0..=N-1 (default: the last
    /// core); any other is refused before the run starts.
    #[arg(long, value_parser = smiarc_ipc::rt::parse_core)]
    core: Option<usize>,
    /// Controller SCHED_FIFO priority (with mlockall), in the range sched_get_priority_min/max
    /// give (1..=99 on Linux); 0 = default scheduler; any other value is refused before the
    /// run starts. Where not permitted it warns once and goes on. Do not combine with --wait
    /// spin unless the host disables RT throttling (a spinning SCHED_FIFO task is stopped
    /// 50 ms a second).
    #[arg(long, default_value_t = 70, value_parser = smiarc_ipc::rt::parse_rt_priority, allow_negative_numbers = true)]
    rt_priority: i32,
    /// Run id (default: a fresh one); messages of other runs are rejected.
    #[arg(long)]
    run_id: Option<u64>,
    /// Keep running when the controller exits early (the plant safe-stops; a restarted
    /// controller may rejoin). Default: a lost controller ends the run.
    #[arg(long)]
    keep_going: bool,
    /// End the run when the identifier exits early. Default: the run goes on with ρ̂ held
    /// (it only shrinks, so holding it is safe), the loss is reported in `events`, and a
    /// restarted identifier rejoins.
    #[arg(long)]
    stop_on_identifier_loss: bool,
    /// Seconds to wait for each process to become ready.
    #[arg(long, default_value_t = 10.0)]
    peer_timeout: f64,
    /// Plant-side process instead of `smiarc plant-sim`, e.g. "smiarc drive-bridge --drive
    /// 127.0.0.1:7402" (words separated by spaces; the contract's arguments are appended;
    /// a leading `smiarc` is this executable, any other program is a path or on PATH).
    #[arg(long)]
    plant_cmd: Option<String>,
    /// The identifier runs on another host, over Zenoh: start `smiarc zenoh-bridge --side
    /// stack` with the --zenoh-* options in place of a local identifier; on the other host
    /// run `smiarc zenoh-bridge --side identifier --spawn-identifier` (docs/distributed.md).
    #[arg(long)]
    remote: bool,
    #[command(flatten)]
    zenoh: smiarc_remote::ZenohArgs,
    /// Serve the run live over the Foxglove WebSocket protocol on ADDR:PORT (default
    /// 127.0.0.1:8765; port 0 picks a free one), decimated to at most 1 kHz; open it in
    /// Foxglove as a Foxglove WebSocket connection. Needs a build with `--features live`.
    #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1, default_missing_value = smiarc::live::DEFAULT_ADDR)]
    live: Option<String>,
}

/// Options of `smiarc identify`.
#[derive(clap::Args, Clone, Debug)]
struct IdentifyArgs {
    /// The recording: a run folder, its run.mcap, its trace.csv, or a plain CSV.
    trace: PathBuf,
    /// Scenario (model, identifier settings, rates). Default: `scenario.toml` next to the
    /// trace if there is one (a `smiarc run` folder), else `paper`.
    #[arg(long)]
    scenario: Option<String>,
    /// Override a scenario field, e.g. --set rates.control_period_s=0.001 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Plain CSV column map, e.g. t=time,x=pos,xdot=vel,u=force (x or xdot may be left
    /// out: velocity by central difference of x, position by trapezoidal integration).
    /// Without it the file must be a smiarc trace.
    #[arg(long)]
    columns: Option<String>,
    /// Plain CSV: `forward` (u of a row is applied from that sample on, a logged command)
    /// or `held` (u of a row was held over the interval ending at that sample).
    #[arg(long, default_value = "forward")]
    u_timing: String,
    /// Plain CSV with velocity only: the initial position (m).
    #[arg(long, default_value_t = 0.0)]
    x0: f64,
    /// Print every N-th SMI step (1 = all; the last is always printed).
    #[arg(long, default_value_t = 50)]
    every: u64,
    /// Print the report as one JSON object on stdout (with the kept history).
    #[arg(long)]
    json: bool,
    /// Also draw β over time (every SMI step), one panel per parameter, into this PNG.
    #[arg(long)]
    plot: Option<PathBuf>,
}

/// Options of `smiarc conformance`.
#[derive(clap::Args, Clone, Debug)]
struct ConformanceArgs {
    /// The plant-side command line, e.g. "smiarc plant-sim" or "smiarc drive-bridge --drive
    /// 127.0.0.1:7402" (words separated by spaces; the contract's arguments are appended;
    /// a leading `smiarc` is this executable, any other program is a path or on PATH).
    #[arg(long)]
    plant: String,
    /// Scenario given to the plant (its duration is extended to cover the suite).
    #[arg(long, default_value = "paper-1khz")]
    scenario: String,
    /// Override a scenario field by dotted path (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Service-name prefix (default: one unique to this process).
    #[arg(long)]
    prefix: Option<String>,
    /// Tolerance of the u_applied echo, N (a drive quantises: half its force step).
    #[arg(long, default_value_t = 0.021)]
    u_tolerance: f64,
    /// Core of the test controller, 0..=N-1 of this machine (default: the last core).
    #[arg(long, value_parser = smiarc_ipc::rt::parse_core)]
    core: Option<usize>,
    /// Seconds to wait for READY.
    #[arg(long, default_value_t = 10.0)]
    peer_timeout: f64,
    /// Folder for the plant's log and report (default: runs/<id>-conformance-<pid>/). A
    /// folder that is not empty must be a conformance folder, unless --force.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write into --out even if it holds something else.
    #[arg(long)]
    force: bool,
    /// Print the result as one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum Command {
    /// The three-process stack (plant-sim, controller, identifier over iceoryx2).
    #[command(mut_arg("duration", |a| a.help(
        "Duration in seconds (overrides duration_s): of simulated time in lockstep mode, of wall-clock time in realtime mode"
    )))]
    Run {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        stack: StackRunArgs,
    },
    /// Remove the iceoryx2 leftovers of a prefix (dead nodes; and, when no process of the
    /// prefix lives, its management segment and root folder), or, without --prefix, of
    /// every smiarc prefix no live process uses. Safe to run at any time.
    Cleanup {
        /// The stack's service-name prefix (default: every dead smiarc prefix).
        #[arg(long)]
        prefix: Option<String>,
        /// List what would be removed (each file, each stale launcher lock), remove nothing.
        #[arg(long)]
        dry_run: bool,
    },
    /// A live terminal monitor of a running stack: processes, late periods, safe stops and
    /// horizon use, round-trip percentiles, each parameter's ρ̂ and β, |e| and u. It reads
    /// only the launcher's health message (~10 Hz), so watching does not change the loop.
    /// The live view needs a terminal; --once does not.
    Top {
        /// The stack's prefix (default: the one running stack, or a list to pick from). The
        /// live view waits for a stack to start there; --once needs one running.
        #[arg(long, env = "SMIARC_PREFIX")]
        prefix: Option<String>,
        /// Print one snapshot as text (with --json: as JSON) and exit.
        #[arg(long)]
        once: bool,
        /// With --once: the snapshot as one JSON object.
        #[arg(long)]
        json: bool,
        /// With --once: how long to wait for the stack's health message, s.
        #[arg(long, default_value_t = 5.0)]
        wait: f64,
        /// Watch over Zenoh (stacks whose `smiarc run --remote` bridge forwards their
        /// health): with --once, every stack seen, or the one --prefix names.
        #[command(flatten)]
        zenoh: smiarc_remote::ZenohArgs,
    },
    /// Test tool: publish deliberately bad messages into a running stack.
    Inject {
        /// The running stack's service-name prefix.
        #[arg(long)]
        prefix: String,
        /// The running stack's run id (its summary's `stack.run_id`).
        #[arg(long)]
        run_id: u64,
        /// The running stack's scenario (for the services' sizes).
        #[arg(long, default_value = "paper")]
        scenario: String,
        /// Override a scenario field by dotted path, as the stack was started (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// The service to publish on.
        #[arg(long, value_enum)]
        target: smiarc::inject::Target,
        /// What is wrong with each message.
        #[arg(long, value_enum)]
        fault: smiarc::inject::Fault,
        /// Messages to publish.
        #[arg(long, default_value_t = 10)]
        count: u64,
        /// Pause between messages, µs.
        #[arg(long, default_value_t = 1000)]
        interval_us: u64,
    },
    /// The plant process alone (normally started by `smiarc run`).
    #[command(name = "plant-sim")]
    PlantSim(smiarc_plant::process::PlantArgs),
    /// The controller process alone (normally started by `smiarc run`).
    Controller(smiarc_controller::process::ControllerArgs),
    /// The drive bridge (plant side for a CiA 402 drive over UDP or EtherCAT), normally
    /// started by `smiarc run --plant-cmd "smiarc drive-bridge --drive ADDR:PORT"` or
    /// `--plant-cmd "smiarc drive-bridge --ethercat IFACE"`.
    #[command(name = "drive-bridge")]
    DriveBridge(smiarc_drive::bridge::BridgeArgs),
    /// The CiA 402 drive emulator (the paper's linear motor behind UDP).
    #[command(name = "drive-emu")]
    DriveEmu(smiarc_drive::emu_process::EmuArgs),
    /// Forward a stack's identifier traffic between iceoryx2 and Zenoh (docs/distributed.md):
    /// `--side stack` next to the plant (started by `smiarc run --remote`), `--side
    /// identifier` on the identifier's host.
    #[command(name = "zenoh-bridge")]
    ZenohBridge(smiarc_remote::BridgeArgs),
    /// An emulated EtherCAT CiA 402 drive on a raw socket (the far end of a veth pair):
    /// `smiarc drive-bridge --ethercat IFACE` is its master.
    #[command(name = "ecat-emu")]
    EcatEmu(smiarc_drive::ecat_emu::process::EcatEmuArgs),
    /// The identifier process alone (normally started by `smiarc run`).
    Identifier(smiarc_identifier::process::IdentifierArgs),
    /// Run the identifier (filters, OBE, bounds β) on a recorded trace: a run folder, its
    /// run.mcap or trace.csv, or a plain CSV with --columns. Prints β over time and at the end.
    Identify(IdentifyArgs),
    /// Check a plant-side process (plant-sim, a drive bridge, …) against the plant contract:
    /// handshake, rate, echo of commands, deadline and safe stop, re-arm, rejection of bad
    /// commands, shutdown. Prints a pass/fail table; exit code 1 on any failure.
    Conformance(ConformanceArgs),
    /// Plant, controller and identifier in one deterministic process.
    Simulate {
        #[command(flatten)]
        run: RunArgs,
        /// smi-arc, fixed-arc, drc or pid.
        #[arg(long, default_value = "smi-arc")]
        controller: String,
    },
    /// smi-arc, fixed-arc, drc and pid on one scenario (with `simulate`): a markdown table
    /// (printed, and compare.md) and the |e|(t) overlay, in runs/<id>-compare/ or --out.
    #[command(mut_arg("out", |a| a.help(
        "Comparison folder (default: runs/<id>-compare/). A folder that is not empty must be a comparison folder, unless --force"
    )))]
    Compare {
        #[command(flatten)]
        run: RunArgs,
    },
    /// Re-render the figures of a run folder (or of a comparison folder).
    Plot {
        /// A run folder (with summary.json and run.mcap or trace.csv) or a comparison folder
        /// of `smiarc compare` (with compare.md); any other folder is refused.
        dir: PathBuf,
    },
    /// List the embedded scenarios and what each shows.
    Scenarios,
    /// Measure this machine for real-time work (per-core stalls, RT limits, isolation,
    /// clocksource, governor) and say which loop rates and horizons it supports.
    Doctor(smiarc::doctor::DoctorArgs),
}

/// The `--set` overrides of a run, `--duration` last.
fn sets_of(a: &RunArgs) -> Result<Vec<String>, Error> {
    let mut sets = a.set.clone();
    if let Some(d) = a.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(format!("--duration: must be a finite number of seconds > 0 (got {d})").into());
        }
        sets.push(format!("duration_s={d:?}"));
    }
    Ok(sets)
}

/// What a run records, from its flags.
fn recording_of(a: &RunArgs) -> smiarc::record::Recording {
    smiarc::record::Recording { every: a.trace_every, mcap: !a.no_mcap, csv: a.csv, encoding: a.mcap_encoding }
}

fn scenario_of(a: &RunArgs) -> Result<Scenario, Error> {
    Ok(load_scenario(&a.scenario, &sets_of(a)?)?)
}

fn print_summary(s: &smiarc::summary::Summary, json: bool) -> Result<(), Error> {
    if json {
        println!("{}", serde_json::to_string(s)?);
    } else {
        print!("{}", s.human());
    }
    Ok(())
}

/// `smiarc simulate`; `Ok(false)` when SIGINT or SIGTERM stopped it (partial results).
fn cmd_simulate(run: &RunArgs, controller: &str) -> Result<bool, Error> {
    let kind: ControllerKind = controller.parse()?;
    let sc = scenario_of(run)?;
    let default = run_dir::default_dir(&sc.name, kind.as_str());
    smiarc::space::check_trace(run.out.as_deref().unwrap_or(&default), &sc, &recording_of(run))?;
    let dir = run_dir::prepare(run.out.as_deref(), default, run_dir::Kind::Simulate, run.force)?;
    smiarc_ipc::signals::install();
    let mut bar = Progress::new(kind.as_str(), sc.steps(), progress::wanted(run.json, run.quiet));
    let stop = smiarc_ipc::signals::stop_requested;
    let (s, stopped) = simulate::simulate_until(&sc, kind, &dir, &recording_of(run), &mut |k, _| bar.update(k), &stop)
        .map_err(Error::io(format!("simulate failed ({})", dir.display())))?;
    bar.finish();
    let figs = figures::after_run(&dir, &sc);
    // interrupted: the partial summary (status `interrupted`) as `run` prints it, so a
    // script reading --json gets what was recorded
    print_summary(&s, run.json)?;
    print_figures(&figs, run.json);
    if stopped {
        eprintln!("smiarc: interrupted; partial results in {}", dir.display());
    }
    Ok(!stopped)
}

/// Names the figures written, after the human summary.
fn print_figures(files: &[PathBuf], json: bool) {
    if !json && !files.is_empty() {
        let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
        println!("  figures {}", names.join(" "));
    }
}

fn cmd_compare(run: &RunArgs) -> Result<(), Error> {
    let sc = scenario_of(run)?;
    if let Some(o) = run.out.as_deref() {
        run_dir::check_out(o, run_dir::Kind::Compare, run.force)?;
    }
    smiarc::space::check_trace(run.out.as_deref().unwrap_or(std::path::Path::new("runs")), &sc, &recording_of(run))?;
    let dir = compare::folder(run.out.as_deref(), &sc.name).map_err(|e| {
        format!(
            "cannot create the comparison folder {}: {e}",
            run.out.as_deref().unwrap_or(std::path::Path::new("runs")).display()
        )
    })?;
    let n = compare::plan(&sc).len() as u64;
    let mut bar = Progress::new("compare", n * sc.steps(), progress::wanted(run.json, run.quiet));
    let runs = compare::run_all(&sc, &dir, &recording_of(run), &mut bar)?;
    let text = compare::write(&dir, &sc, &sets_of(run)?, &runs)?;
    if run.json {
        let all: Vec<&smiarc::summary::Summary> = runs.iter().map(|r| &r.summary).collect();
        let v = serde_json::json!({ "dir": dir.display().to_string(), "runs": all });
        println!("{v}");
    } else {
        print!("{text}");
        let overlay = dir.join(smiarc_plots::OVERLAY_FILE);
        let files = if overlay.exists() {
            format!("{}, {}", compare::TABLE_FILE, smiarc_plots::OVERLAY_FILE)
        } else {
            compare::TABLE_FILE.to_string()
        };
        println!("\n{} ({files} and the runs' folders)", dir.display());
    }
    Ok(())
}

/// `smiarc run`; the exit code of its verdict (0 ok, 1 failed, 3 faulted, 130 interrupted).
fn cmd_run(run: &RunArgs, st: &StackRunArgs) -> Result<u8, Error> {
    let kind: ControllerKind = st.controller.parse()?;
    let sc = scenario_of(run)?;
    if let Some(cmd) = &st.plant_cmd {
        smiarc::plant_cmd::resolve(cmd, "--plant-cmd")?; // before anything is written
    }
    let default = run_dir::default_dir(&sc.name, kind.as_str());
    smiarc::space::check_trace(run.out.as_deref().unwrap_or(&default), &sc, &recording_of(run))?;
    // a busy prefix is refused before the run folder is made (the run claims it again)
    drop(smiarc_ipc::prefix_lock::claim(&st.prefix).map_err(Error::claim)?);
    let made = !run.out.as_deref().unwrap_or(&default).exists();
    let dir = run_dir::prepare(run.out.as_deref(), default, run_dir::Kind::Run, run.force)?;
    let mut opts = StackOptions::new(st.mode, &st.prefix, kind);
    opts.wait = st.wait;
    opts.core = st.core;
    opts.rt_priority = (st.rt_priority > 0 && st.mode == Mode::Realtime).then_some(st.rt_priority);
    opts.record = recording_of(run);
    opts.peer_timeout = st.peer_timeout;
    opts.run_id = st.run_id;
    opts.keep_going = st.keep_going;
    opts.stop_on_identifier_loss = st.stop_on_identifier_loss;
    opts.plant_cmd = st.plant_cmd.clone();
    opts.remote = st.remote.then(|| st.zenoh.to_args());
    opts.live = st.live.clone();
    let mut bar = Progress::new(kind.as_str(), sc.steps(), progress::wanted(run.json, run.quiet));
    let result = run_stack_with_progress(&sc, &opts, &dir, &mut |k, _| bar.update(k));
    bar.finish();
    // figures also for a failed run that left a summary (partial results)
    let figs = if dir.join("summary.json").exists() { figures::after_run(&dir, &sc) } else { vec![] };
    match result {
        Ok(s) => {
            print_summary(&s, run.json)?;
            print_figures(&figs, run.json);
            Ok(s.verdict.exit_code())
        }
        Err(f) => {
            if made && matches!(f.error, Error::PrefixTaken(_)) {
                let _ = std::fs::remove_dir(&dir); // lost the prefix to a launcher since: empty
            }
            // --json always prints a summary, so scripts can read what was recorded
            match (&f.summary, run.json) {
                (Some(s), _) => print_summary(s, run.json)?,
                (None, true) => println!(
                    "{}",
                    serde_json::json!({ "status": "failed", "error": f.error.to_string(), "run_dir": dir.display().to_string() })
                ),
                (None, false) => {}
            }
            print_figures(&figs, run.json);
            let Some(s) = f.summary else { return Err(f.error) };
            eprintln!("smiarc: error: {}", f.error);
            Ok(s.verdict.exit_code())
        }
    }
}

fn cmd_identify(a: &IdentifyArgs) -> Result<(), Error> {
    let name = match &a.scenario {
        Some(s) => s.clone(),
        None => {
            let folder = if a.trace.is_dir() { Some(a.trace.as_path()) } else { a.trace.parent() };
            let next = folder.map(|d| d.join("scenario.toml"));
            match next {
                Some(p) if p.is_file() => p.display().to_string(),
                _ => "paper".into(),
            }
        }
    };
    let sc = load_scenario(&name, &a.set)?;
    let opts = smiarc::identify::IdentifyOptions {
        columns: a.columns.as_deref().map(smiarc::identify::ColumnMap::parse).transpose()?,
        u_timing: a.u_timing.parse()?,
        x0: a.x0,
        every: a.every,
    };
    let rep = smiarc::identify::identify(&a.trace, &sc, &opts)?;
    if rep.non_finite_rows > 0 {
        eprintln!(
            "smiarc: warning: {}: {} rows with a non-finite value left out (gaps: the filters restart after each)",
            a.trace.display(),
            rep.non_finite_rows
        );
    }
    if let Some(p) = &a.plot {
        rep.plot(p)?;
    }
    if a.json {
        println!("{}", serde_json::to_string(&rep)?);
    } else {
        print!("{}", rep.human());
    }
    Ok(())
}

fn cmd_conformance(a: &ConformanceArgs) -> Result<bool, Error> {
    let mut sc = load_scenario(&a.scenario, &a.set)?;
    smiarc::conformance::prepare_scenario(&mut sc);
    smiarc::plant_cmd::resolve(&a.plant, "--plant")?; // before anything is written
    if let Some(o) = a.out.as_deref() {
        run_dir::check_out(o, run_dir::Kind::Conformance, a.force)?;
    }
    let dir = smiarc::conformance::out_dir(a.out.as_deref()).map_err(|e| {
        format!(
            "cannot create the run folder {}: {e}",
            a.out.as_deref().unwrap_or(std::path::Path::new("runs")).display()
        )
    })?;
    let opts = smiarc::conformance::ConformanceOptions {
        plant: a.plant.clone(),
        prefix: a.prefix.clone().unwrap_or_else(|| format!("conf{}", std::process::id())),
        u_tolerance: a.u_tolerance,
        core: a.core,
        peer_timeout: a.peer_timeout,
    };
    let rep = smiarc::conformance::run(&sc, &opts, &dir)?;
    let json = serde_json::to_string_pretty(&rep)?;
    let file = dir.join(run_dir::files::CONFORMANCE);
    std::fs::write(&file, json + "\n").map_err(Error::io(format!("cannot write {}", file.display())))?;
    if a.json {
        println!("{}", serde_json::to_string(&rep)?);
    } else {
        print!("{}", rep.table());
    }
    Ok(rep.passed)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    progress::init_logging();
    let result = match cli.command {
        Some(Command::Simulate { run, controller }) => match cmd_simulate(&run, &controller) {
            Ok(true) => Ok(()),
            Ok(false) => return ExitCode::from(130),
            Err(e) => Err(e),
        },
        Some(Command::Compare { run }) => cmd_compare(&run),
        Some(Command::Plot { dir }) => figures::plot_dir(&dir).map(|files| {
            for f in files {
                println!("{}", f.display());
            }
        }),
        Some(Command::Scenarios) => {
            print!("{}", smiarc::catalog::listing());
            Ok(())
        }
        Some(Command::Run { run, stack }) => match cmd_run(&run, &stack) {
            Ok(code) => return ExitCode::from(code),
            Err(e) => Err(e),
        },
        Some(Command::Identify(a)) => cmd_identify(&a),
        Some(Command::Doctor(a)) => smiarc::doctor::run(&a),
        Some(Command::Conformance(a)) => match cmd_conformance(&a) {
            Ok(true) => Ok(()),
            Ok(false) => return ExitCode::FAILURE,
            Err(e) => Err(e),
        },
        Some(Command::Inject { prefix, run_id, scenario, set, target, fault, count, interval_us }) => {
            load_scenario(&scenario, &set)
                .map_err(Error::from)
                .and_then(|sc| smiarc::inject::inject(&prefix, &sc, run_id, target, fault, count, interval_us))
                .map(|n| println!("{n}"))
        }
        Some(Command::Cleanup { prefix, dry_run }) => smiarc::cleanup::run(prefix.as_deref(), dry_run),
        Some(Command::Top { prefix, once, json, wait, zenoh }) => {
            let remote = !zenoh.connect.is_empty() || !zenoh.listen.is_empty() || zenoh.scout;
            smiarc::top::run(&smiarc::top::TopOptions {
                prefix,
                once,
                json,
                wait_s: wait,
                zenoh: remote.then_some(zenoh),
            })
            .map_err(Error::from)
        }
        Some(Command::PlantSim(a)) => return smiarc_plant::process::run(a).into(),
        Some(Command::Controller(a)) => return smiarc_controller::process::run(a).into(),
        Some(Command::ZenohBridge(a)) => return smiarc_remote::run(&a).into(),
        Some(Command::Identifier(a)) => return smiarc_identifier::process::run(a).into(),
        Some(Command::DriveBridge(a)) => return smiarc_drive::bridge::run(a).into(),
        Some(Command::DriveEmu(a)) => return smiarc_drive::emu_process::run(a).into(),
        Some(Command::EcatEmu(a)) => return smiarc_drive::ecat_emu::process::run(a).into(),
        None => {
            // no arguments: `smiarc run` with its defaults (the paper scenario on the
            // three-process stack, in real time; SMIARC_PREFIX as for `run`)
            match Cli::parse_from(["smiarc", "run"]).command {
                Some(Command::Run { run, stack }) => match cmd_run(&run, &stack) {
                    Ok(code) => return ExitCode::from(code),
                    Err(e) => Err(e),
                },
                _ => unreachable!("`smiarc run` parses as Run"),
            }
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("smiarc: error: {e}");
            ExitCode::FAILURE
        }
    }
}
