//! The latency benchmark of issue 4 (docs/performance.md):
//!
//! ```sh
//! cargo run --release -p smiarc-bench --bin latency -- [--quick] [--json] [--out DIR]
//! ```
//!
//! The cases of `report::CASES` (nine: `stack-spin`, `iceoryx2-raw`, `uds`, `crossbeam`,
//! `stack-event`, `cacheline`, `iceoryx2-paced`, `stack-default`, `stack-spin-top`), run in
//! repeated rounds (each round runs every case once, in a rotated order, with a third of
//! its round trips; histograms merged), so that the machine's drift hits all alike. Then
//! the throughput of `simulate` and of a lock-step stack run (`--quick`'s 1 s runs are
//! reported, not judged against the ≥ 300× target: `report::throughput_verdict`). Results
//! go to `bench/results/` (or `--out`): `latency.md` (with the exact command line that was
//! run), `latency.json`, `latency.png` (each case its own colour and dash),
//! `hgrm/<case>.hgrm`, and each stack run's folder under `runs/`. `--json` prints the JSON
//! object on stdout (and nothing else); otherwise the markdown.
//!
//! This executable is also its own helper processes: `latency pong iox|uds …` (the far
//! side of a ping-pong), `latency top …` (the monitor of `stack-spin-top`) and `latency plant-sim|controller|identifier …` (the stack's
//! children, started by the launcher with the same code as `smiarc`'s subcommands).

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use hdrhistogram::Histogram;
use smiarc_bench::error::BenchError;
use smiarc_bench::hist::{curve, new_hist, percentile_table, Pcts};
use smiarc_bench::pingpong::{self, IoxVariant, Plan};
use smiarc_bench::report::{self, CaseResult, JsonCase, JsonThroughput, Machine, CASES};
use smiarc_bench::stack::{self, StackRun, Throughput};
use smiarc_ipc::WaitMode;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(name = "latency", about = "smiarc latency benchmark: the stack against its transport's floor (issue 4)")]
struct Cli {
    /// A few thousand round trips per case, a 1 s stack run, one round, 1 s throughput runs
    /// (reported, too short to judge against the ≥ 300× target) (for CI).
    #[arg(long)]
    quick: bool,
    /// Print one JSON object on stdout (nothing else).
    #[arg(long)]
    json: bool,
    /// Results folder.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/results"))]
    out: PathBuf,
    /// Rounds (default 3; 1 with --quick).
    #[arg(long)]
    rounds: Option<usize>,
    /// Recorded round trips per transport case, over all rounds (default 120000; 3000 with --quick).
    #[arg(long)]
    round_trips: Option<usize>,
    /// Seconds of real-time stack run per stack case, over all rounds (default 10.5; 1 with --quick).
    #[arg(long)]
    stack_seconds: Option<f64>,
    /// Cases to run (the help text is `report::cases_help()`, set in `cli_command`).
    #[arg(long, value_delimiter = ',')]
    cases: Vec<String>,
    /// iceoryx2 prefix base (each run adds a suffix); default bench<pid>.
    #[arg(long)]
    prefix: Option<String>,
    /// Skip the throughput runs.
    #[arg(long)]
    no_throughput: bool,
}

#[derive(Parser, Debug)]
#[command(name = "latency pong")]
struct PongCli {
    #[command(subcommand)]
    role: Pong,
}

#[derive(Subcommand, Debug)]
enum Pong {
    /// iceoryx2 pong.
    Iox {
        #[arg(long)]
        prefix: String,
        #[arg(long)]
        core: usize,
        #[arg(long)]
        copy: bool,
        #[arg(long)]
        buffer: Option<usize>,
        #[arg(long)]
        expired_buffer: Option<usize>,
    },
    /// Unix-socket pong.
    Uds {
        #[arg(long)]
        path: String,
        #[arg(long)]
        core: usize,
    },
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    /// The stack with this wait mode; `true`: the plant spins through the whole period;
    /// the controller's SCHED_FIFO priority; the controller's `--pace-margin-us`; `true`:
    /// `smiarc top` attached.
    Stack(WaitMode, bool, Option<i32>, Option<u64>, bool),
    Iox(IoxVariant),
    Uds,
    Crossbeam,
    Cacheline,
}

fn kind_of(name: &str) -> Option<Kind> {
    let paced = Some(100_000);
    Some(match name {
        "stack-spin" => Kind::Stack(WaitMode::Spin, false, None, None, false),
        // stack-spin with `smiarc top` attached (bench/src/monitor.rs)
        "stack-spin-top" => Kind::Stack(WaitMode::Spin, false, None, None, true),
        "stack-event" => Kind::Stack(WaitMode::Event, false, None, None, false),
        "stack-spin-plantspin" => Kind::Stack(WaitMode::Spin, true, None, None, false),
        // what `smiarc run` does by default (src/main.rs: --wait, --rt-priority)
        "stack-default" => Kind::Stack(WaitMode::Paced, false, Some(70), None, false),
        "stack-paced" => Kind::Stack(WaitMode::Paced, false, Some(70), None, false),
        // spinning at SCHED_FIFO 70 (the kernel's RT throttling applies)
        "stack-spin-fifo" => Kind::Stack(WaitMode::Spin, false, Some(70), None, false),
        "iceoryx2-raw" => Kind::Iox(IoxVariant::default()),
        "iceoryx2-paced" => Kind::Iox(IoxVariant { pace_ns: paced, ..Default::default() }),
        "iceoryx2-paced-spin" => Kind::Iox(IoxVariant { pace_ns: paced, pace_spin_all: true, ..Default::default() }),
        "iceoryx2-copy" => Kind::Iox(IoxVariant { copy: true, ..Default::default() }),
        "iceoryx2-buf2" => Kind::Iox(IoxVariant { buffer: Some(2), ..Default::default() }),
        "iceoryx2-2sub" => Kind::Iox(IoxVariant { second_subscriber: true, ..Default::default() }),
        "iceoryx2-paced-2sub" => {
            Kind::Iox(IoxVariant { pace_ns: paced, second_subscriber: true, ..Default::default() })
        }
        "iceoryx2-exp4" => Kind::Iox(IoxVariant { expired_buffer: Some(4), ..Default::default() }),
        "uds" => Kind::Uds,
        "crossbeam" => Kind::Crossbeam,
        "cacheline" => Kind::Cacheline,
        // the paced controller waking N µs (instead of 60) before the sample is due
        n if n.starts_with("stack-paced-m") => {
            let m = n["stack-paced-m".len()..].parse().ok()?;
            Kind::Stack(WaitMode::Paced, false, Some(70), Some(m), false)
        }
        _ => return None,
    })
}

/// One case's accumulated rounds.
struct Acc {
    name: String,
    kind: Kind,
    hist: Histogram<u64>,
    misses: u64,
    errors: Vec<String>,
}

/// The benchmark's command: [`Cli`] with the help of `--cases` made from the list of cases.
fn cli_command() -> clap::Command {
    Cli::command().mut_arg("cases", |a| a.help(report::cases_help()))
}

fn main() -> ExitCode {
    // lossy: an argument that is not UTF-8 reaches clap (which names it), never a panic here
    let args: Vec<String> = std::env::args_os().map(|a| a.to_string_lossy().into_owned()).collect();
    // the stack's children (started by run_stack with this executable) and the pongs
    match args.get(1).map(String::as_str) {
        Some("plant-sim") => {
            return smiarc_plant::process::run(smiarc_plant::process::PlantArgs::parse_from(&args[1..])).into()
        }
        Some("controller") => {
            return smiarc_controller::process::run(smiarc_controller::process::ControllerArgs::parse_from(&args[1..]))
                .into()
        }
        Some("identifier") => {
            return smiarc_identifier::process::run(smiarc_identifier::process::IdentifierArgs::parse_from(&args[1..]))
                .into()
        }
        Some("pong") => return pong(PongCli::parse_from(&args[1..])),
        Some("top") => return observer(TopCli::parse_from(&args[1..])),
        _ => {}
    }
    let cli = match cli_command().try_get_matches().and_then(|m| Cli::from_arg_matches(&m)) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    match run(&cli, &args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("latency: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `latency top`: the monitor of the `stack-spin-top` case.
#[derive(Parser, Debug)]
#[command(name = "latency top")]
struct TopCli {
    #[arg(long)]
    prefix: String,
    /// Longest watch, s (it ends when the stack is gone).
    #[arg(long)]
    seconds: f64,
}

fn observer(t: TopCli) -> ExitCode {
    match smiarc_bench::monitor::observer_main(&t.prefix, t.seconds) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("latency top: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn pong(p: PongCli) -> ExitCode {
    let r = match p.role {
        Pong::Iox { prefix, core, copy, buffer, expired_buffer } => {
            pingpong::iox_pong(&prefix, core, IoxVariant { copy, buffer, expired_buffer, ..Default::default() })
        }
        Pong::Uds { path, core } => pingpong::uds_pong(&path, core),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("latency pong: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The benchmark; `argv` is the command line that was run (for the report).
fn run(cli: &Cli, argv: &[String]) -> Result<(), BenchError> {
    let rounds = cli.rounds.unwrap_or(if cli.quick { 1 } else { 3 }).max(1);
    let total_rt = cli.round_trips.unwrap_or(if cli.quick { 3_000 } else { 120_000 }).max(rounds);
    let stack_s = cli.stack_seconds.unwrap_or(if cli.quick { 1.0 } else { 10.5 });
    let per_round = total_rt.div_ceil(rounds);
    let warmup = if cli.quick { 300 } else { 5_000 };
    let stack_round_s = ((stack_s / rounds as f64) * 1e4).round() / 1e4;
    let base = cli.prefix.clone().unwrap_or_else(|| format!("bench{}", std::process::id()));
    let names: Vec<String> =
        if cli.cases.is_empty() { CASES.iter().map(|s| s.to_string()).collect() } else { cli.cases.clone() };
    let mut accs = vec![];
    for n in &names {
        let kind = kind_of(n).ok_or_else(|| format!("unknown case `{n}`"))?;
        accs.push(Acc { name: n.clone(), kind, hist: new_hist(), misses: 0, errors: vec![] });
    }
    let out = cli.out.clone();
    let runs_dir = out.join("runs");
    std::fs::create_dir_all(&runs_dir).map_err(BenchError::io(format!("cannot create {}", runs_dir.display())))?;
    let mut machine = Machine::probe();
    eprintln!(
        "latency: {} rounds; {per_round} round trips per transport case and {stack_round_s} s per stack run per round; \
         load average {}; results in {}",
        rounds,
        machine.loadavg_start,
        out.display()
    );

    let mut stack_runs: Vec<StackRun> = vec![];
    for r in 0..rounds {
        let n = accs.len();
        for j in 0..n {
            let i = (j + r) % n; // rotate the order from round to round
            let a = &mut accs[i];
            let tag = format!("{}-r{}", a.name, r + 1);
            let t0 = std::time::Instant::now();
            let res: Result<Histogram<u64>, BenchError> = match a.kind {
                Kind::Stack(wait, spin_all, rt_priority, margin, top) => {
                    let prefix = format!("{base}-s{i}r{r}");
                    let plant_args: Vec<String> =
                        if spin_all { vec!["--spin-us".into(), "100".into()] } else { vec![] };
                    let controller_args: Vec<String> =
                        margin.map(|m| vec!["--pace-margin-us".into(), m.to_string()]).unwrap_or_default();
                    let how = stack::StackCase { wait, rt_priority, plant_args, controller_args, top };
                    let dir = runs_dir.join(&tag);
                    match stack::stack_round(&a.name, r + 1, &prefix, &how, stack_round_s, &dir) {
                        Ok(mut sr) => {
                            a.misses += sr.deadline_misses;
                            if let Some(e) = &sr.error {
                                a.errors.push(format!("round {}: {e}", r + 1));
                            }
                            let h = sr.hist.take().unwrap_or_else(new_hist);
                            stack_runs.push(sr);
                            Ok(h)
                        }
                        Err(e) => Err(e),
                    }
                }
                Kind::Iox(v) => pingpong::iox_case(&format!("{base}-i{i}r{r}"), Plan { warmup, n: per_round }, v),
                Kind::Uds => {
                    let path = std::env::temp_dir().join(format!("smiarc-{base}-{i}-{r}.sock"));
                    pingpong::uds_case(&path.display().to_string(), Plan { warmup, n: per_round })
                }
                Kind::Crossbeam => pingpong::crossbeam_case(Plan { warmup, n: per_round }),
                Kind::Cacheline => pingpong::cacheline_case(Plan { warmup, n: per_round }),
            };
            pingpong::allow_all_cores();
            match res {
                Ok(h) => {
                    let p = Pcts::of(&h);
                    eprintln!(
                        "latency: {tag}: n={} p50={} p99={} max={} ns ({:.1} s)",
                        p.count,
                        p.p50,
                        p.p99,
                        p.max,
                        t0.elapsed().as_secs_f64()
                    );
                    a.hist.add(&h).map_err(|e| format!("merging {tag}: {e:?}"))?;
                }
                Err(e) => {
                    eprintln!("latency: {tag}: error: {e}");
                    a.errors.push(format!("round {}: {e}", r + 1));
                }
            }
        }
    }

    let (throughput, throughput_errors) =
        if cli.no_throughput { (vec![], vec![]) } else { throughput_runs(cli.quick, &base, &runs_dir) };
    machine.loadavg_end = report::loadavg();

    let cases: Vec<CaseResult> = accs
        .iter()
        .map(|a| CaseResult {
            name: a.name.clone(),
            pcts: Pcts::of(&a.hist),
            deadline_misses: matches!(a.kind, Kind::Stack(..)).then_some(a.misses),
            errors: a.errors.clone(),
        })
        .collect();
    let outputs = Outputs {
        cli,
        argv,
        machine: &machine,
        rounds,
        accs: &accs,
        cases: &cases,
        stack_runs: &stack_runs,
        throughput: &throughput,
        throughput_errors: &throughput_errors,
    };
    outputs.write(&out)
}

/// The throughput runs: `simulate` per recording, and the lock-step stack (their errors as
/// the report's text).
fn throughput_runs(quick: bool, base: &str, runs_dir: &std::path::Path) -> (Vec<Throughput>, Vec<String>) {
    let mut throughput: Vec<Throughput> = vec![];
    let mut errors: Vec<String> = vec![];
    let (dur, reps) = if quick { (1.0, 1) } else { (20.0, 3) };
    for what in stack::simulate_recordings() {
        match stack::simulate_throughput(dur, what, reps, runs_dir) {
            Ok(t) => {
                eprintln!("latency: {}: {:.0}× real time", t.what, t.realtime_factor);
                throughput.push(t);
            }
            Err(e) => errors.push(e.to_string()),
        }
    }
    match stack::lockstep_throughput(&format!("{base}-lock"), dur, runs_dir) {
        Ok(t) => {
            eprintln!("latency: {}: {:.1}× real time", t.what, t.realtime_factor);
            throughput.push(t);
        }
        Err(e) => errors.push(format!("lock-step: {e}")),
    }
    (throughput, errors)
}

fn stack_runs_table(runs: &[StackRun]) -> String {
    let mut s = String::from(
        "| run | samples | round trips | deadline misses | safe stops | plant overruns | longest miss run | round trip p50 / p99 / p99.9 µs | controller compute p50 / p99 µs | plant wake-up late p50 / p99 / p99.9 µs | controller wake-up late p50 / p99 / p99.9 µs | error |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    use report::us;
    let wake = |p: &Pcts| {
        if p.count == 0 {
            "—".to_string()
        } else {
            format!("{} / {} / {}", us(p.p50), us(p.p99), us(p.p999))
        }
    };
    for r in runs {
        s.push_str(&format!(
            "| {} r{} | {} | {} | {} | {} | {} | {} | {} / {} / {} | {} / {} | {} | {} | {} |\n",
            r.case,
            r.round,
            r.samples_published,
            r.round_trips,
            r.deadline_misses,
            r.safe_stops,
            r.overruns,
            r.max_consecutive_misses,
            us(r.round_trip.p50),
            us(r.round_trip.p99),
            us(r.round_trip.p999),
            us(r.controller_compute.p50),
            us(r.controller_compute.p99),
            wake(&r.plant_wake_late),
            wake(&r.controller_wake_late),
            r.error.as_deref().unwrap_or("")
        ));
    }
    s
}

/// What the benchmark measured, and how it was run: the report's input.
struct Outputs<'a> {
    cli: &'a Cli,
    /// The command line that was run.
    argv: &'a [String],
    machine: &'a Machine,
    rounds: usize,
    accs: &'a [Acc],
    cases: &'a [CaseResult],
    stack_runs: &'a [StackRun],
    throughput: &'a [Throughput],
    throughput_errors: &'a [String],
}

impl Outputs<'_> {
    /// latency.md.
    fn markdown(&self, targets: &[report::Target]) -> String {
        let (m, cases) = (self.machine, self.cases);
        let mut md = String::from("# smiarc latency benchmark\n\n");
        md.push_str(&format!(
            "Machine: {} × {}, kernel {}, clocksource {}; load average {} at the start, {} at the end.\n\n",
            m.nproc, m.cpu_model, m.kernel, m.clocksource, m.loadavg_start, m.loadavg_end
        ));
        md.push_str(&format!(
            "Command: `{}`; {} round(s), cases interleaved.\n\n",
            report::command_line(self.argv),
            self.rounds
        ));
        md.push_str("## Round trips (sample published → command received)\n\n");
        md.push_str(&report::markdown_table(cases));
        md.push_str(
            "\nStack cases: the plant's own histogram (commands that arrived within the 90 µs deadline; \
             the misses are counted beside it), merged across rounds from each run's percentile table \
             (an upper bound within one table step).\n\n",
        );
        for c in cases.iter().filter(|c| !c.errors.is_empty()) {
            md.push_str(&format!("- {}: {}\n", c.name, c.errors.join("; ")));
        }
        md.push_str("\n## Targets\n\n");
        md.push_str(&report::targets_table(targets));
        if !self.stack_runs.is_empty() {
            md.push_str("\n## Stack runs\n\n");
            md.push_str(&stack_runs_table(self.stack_runs));
        }
        if !self.throughput.is_empty() || !self.throughput_errors.is_empty() {
            md.push_str("\n## Throughput (paper scenario, 10 kHz)\n\n");
            md.push_str(&report::throughput_table(self.throughput));
            for e in self.throughput_errors {
                md.push_str(&format!("- error: {e}\n"));
            }
        }
        md.push_str("\n![percentiles](latency.png)\n");
        md
    }

    /// latency.json (and `--json`'s line).
    fn json(&self, targets: &[report::Target], plot_err: Option<String>) -> serde_json::Value {
        let cases = self.cases;
        serde_json::json!({
            "command": self.argv,
            "cases": cases.iter().map(JsonCase::from).collect::<Vec<_>>(),
            "quick": self.cli.quick,
            "rounds": self.rounds,
            "machine": self.machine,
            "deadline_misses": cases.iter().filter_map(|c| c.deadline_misses.map(|m| (c.name.clone(), m))).collect::<std::collections::BTreeMap<_, _>>(),
            "errors": cases.iter().filter(|c| !c.errors.is_empty()).map(|c| (c.name.clone(), c.errors.clone())).collect::<std::collections::BTreeMap<_, _>>(),
            "targets": targets,
            "stack_runs": self.stack_runs,
            "throughput": self.throughput.iter().map(JsonThroughput::from).collect::<Vec<_>>(),
            "throughput_errors": self.throughput_errors,
            "plot_error": plot_err,
        })
    }

    /// latency.png (an error is reported, not fatal).
    fn plot(&self, out: &Path) -> Option<String> {
        let series: Vec<(String, Vec<smiarc_plots::HgrmPoint>)> =
            self.accs.iter().filter(|a| !a.hist.is_empty()).map(|a| (a.name.clone(), curve(&a.hist))).collect();
        let title = format!("smiarc round trips, {} cores, {} round(s)", self.machine.nproc, self.rounds);
        let err = smiarc_plots::latency(&series, &title, &out.join("latency.png")).err().map(|e| e.to_string());
        if let Some(e) = &err {
            eprintln!("latency: {e}");
        }
        err
    }

    /// Every output file into `out`, and the report on stdout.
    fn write(&self, out: &Path) -> Result<(), BenchError> {
        let w = |name: &str, text: &str| {
            std::fs::write(out.join(name), text)
                .map_err(BenchError::io(format!("cannot write {}", out.join(name).display())))
        };
        let hdir = out.join("hgrm");
        std::fs::create_dir_all(&hdir).map_err(BenchError::io("cannot create the histogram folder"))?;
        for a in self.accs {
            std::fs::write(hdir.join(format!("{}.hgrm", a.name)), percentile_table(&a.hist, None))
                .map_err(BenchError::io(format!("cannot write the histogram of {}", a.name)))?;
        }
        let targets = report::latency_targets(self.cases);
        let md = self.markdown(&targets);
        w("latency.md", &md)?;
        let json = self.json(&targets, self.plot(out));
        w("latency.json", &(serde_json::to_string_pretty(&json)? + "\n"))?;
        if self.cli.json {
            println!("{}", serde_json::to_string(&json)?);
        } else {
            print!("{md}");
        }
        eprintln!("latency: wrote {}", out.join("latency.md").display());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_case_and_variant_runs() {
        let variants = report::VARIANTS.iter().map(|(n, _)| n.replace("<N>", "40"));
        for n in CASES.iter().map(|s| s.to_string()).chain(variants) {
            assert!(kind_of(&n).is_some(), "`{n}` is listed but `--cases {n}` is refused");
        }
        assert!(kind_of("stack-paced-mx").is_none());
    }

    #[test]
    fn the_help_lists_every_case_that_runs_by_default() {
        let help = cli_command().render_long_help().to_string();
        for c in CASES {
            assert!(help.contains(c), "`{c}` missing from --help:\n{help}");
        }
        assert!(help.contains(&format!("all {}", CASES.len())), "{help}");
        assert!(!help.contains("the seven"), "{help}");
    }
}
