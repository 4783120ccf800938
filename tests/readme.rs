//! The README's commands, taken from README.md itself and run as written, each checked
//! against what the README says it does (issue 17's acceptance).
//!
//! A command is every code span and every line of a fenced block that starts with
//! `cargo run`, `cargo test`, `for c in` or `$ smiarc`. `cargo run --release [--]` stands
//! for this build's `smiarc` executable; `for c in A B; do …; done` runs its body once per
//! word. What the README leaves to the reader is filled in: `runs/<id>` is the newest run
//! folder that has the file named, `ADDR:PORT` a `smiarc drive-emu` started here, `"<command>"`
//! is `"smiarc plant-sim"`. Commands run in a fresh folder (so `runs/` is theirs) with
//! `SMIARC_PREFIX` set to a prefix of this test's (what `--prefix` defaults to, so the
//! stacks are isolated without changing the command line).
//!
//! A README command that no check here recognises fails
//! [`every_readme_command_is_checked`]: a new command must come with its check.
//! The one command not run here is the benchmark (`cargo run --release -p smiarc-bench
//! --bin latency`, minutes of release-build time): bench/tests/quick.rs runs that binary
//! in its `--quick` mode; this file checks that the README's command names it.

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

const README: &str = include_str!("../README.md");

/// What a README command is, for the check that runs it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    MainJob,
    TestCommand,
    Bench,
    Simulate,
    Compare,
    Run,
    Plot,
    Scenarios,
    Identify,
    Cleanup,
    Conformance,
    Doctor,
    Top,
}

/// Every command the README shows, in order, as written, each once.
fn readme_commands() -> Vec<String> {
    let starts = ["cargo run", "cargo test", "for c in", "$ smiarc"];
    let mut out = Vec::new();
    let mut fenced = false;
    for line in README.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        let candidates: Vec<String> = if fenced {
            vec![strip_comment(line).trim().to_string()]
        } else {
            line.split('`').skip(1).step_by(2).map(|s| s.trim().to_string()).collect()
        };
        for c in candidates.into_iter().filter(|c| starts.iter().any(|s| c.starts_with(s))) {
            if !out.contains(&c) {
                out.push(c);
            }
        }
    }
    out
}

/// `cmd   # comment` → `cmd` (no `#` appears inside the README's commands).
fn strip_comment(line: &str) -> &str {
    line.split("  #").next().unwrap_or(line)
}

/// A `for c in A B; do BODY; done` loop → BODY once per word, `$c` replaced.
fn expand(cmd: &str) -> Vec<String> {
    let Some(rest) = cmd.strip_prefix("for c in ") else { return vec![cmd.to_string()] };
    let (words, body) = rest.split_once("; do ").expect("for loop with `; do`");
    let body = body.strip_suffix("; done").expect("for loop ending in `; done`");
    words.split_whitespace().map(|w| body.replace("$c", w)).collect()
}

/// Words of a command line, with double quotes grouping (as the shell does here).
fn words(cmd: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let (mut quoted, mut any) = (false, false);
    for ch in cmd.chars() {
        match ch {
            '"' => (quoted, any) = (!quoted, true),
            c if c.is_whitespace() && !quoted => {
                if any {
                    out.push(std::mem::take(&mut cur));
                }
                any = false;
            }
            c => (cur, any) = (cur + &c.to_string(), true),
        }
    }
    if any {
        out.push(cur);
    }
    out
}

/// The `smiarc` arguments of a command (`cargo run --release --` and `$ smiarc` removed).
fn smiarc_args(cmd: &str) -> Vec<String> {
    let w = words(cmd);
    let skip = match w.as_slice() {
        [a, b, ..] if a == "$" && b == "smiarc" => 2,
        [a, b, c, d, ..] if a == "cargo" && b == "run" && c == "--release" && d == "--" => 4,
        [a, b, c, ..] if a == "cargo" && b == "run" && c == "--release" => 3,
        _ => panic!("not a smiarc command: `{cmd}`"),
    };
    w[skip..].to_vec()
}

fn kind(cmd: &str) -> Option<Kind> {
    if cmd == "cargo run --release" {
        return Some(Kind::MainJob);
    }
    if cmd == "cargo test --workspace" {
        return Some(Kind::TestCommand);
    }
    if cmd.starts_with("cargo run --release -p smiarc-bench") {
        return Some(Kind::Bench);
    }
    let first = expand(cmd).first().map(|c| smiarc_args(c)).and_then(|a| a.first().cloned())?;
    Some(match first.as_str() {
        "simulate" => Kind::Simulate,
        "compare" => Kind::Compare,
        "run" => Kind::Run,
        "plot" => Kind::Plot,
        "scenarios" => Kind::Scenarios,
        "identify" => Kind::Identify,
        "cleanup" => Kind::Cleanup,
        "conformance" => Kind::Conformance,
        "doctor" => Kind::Doctor,
        "top" => Kind::Top,
        _ => return None,
    })
}

fn commands_of(k: Kind) -> Vec<String> {
    readme_commands().into_iter().filter(|c| kind(c) == Some(k)).flat_map(|c| expand(&c)).collect()
}

/// A folder to run README commands in, with the environment they get.
struct Place {
    dir: TempDir,
    prefix: String,
    /// The run folders the commands made, in the order they appeared.
    made: std::cell::RefCell<Vec<PathBuf>>,
    /// The run folder the last command made (if it made one).
    last: std::cell::RefCell<Option<PathBuf>>,
}

impl Place {
    fn new(tag: &str) -> Place {
        Place {
            dir: TempDir::new(&format!("readme-{tag}")),
            prefix: prefix(&format!("readme_{tag}")),
            made: Default::default(),
            last: Default::default(),
        }
    }

    /// Runs `smiarc ARGS` here (bounded), the placeholders filled in.
    fn run(&self, args: &[String], subst: &[(&str, String)], timeout: Duration) -> Output {
        let child = self.spawn(args, subst);
        self.finish(child, args, timeout)
    }

    /// Starts `smiarc ARGS` here, the placeholders filled in.
    fn spawn(&self, args: &[String], subst: &[(&str, String)]) -> std::process::Child {
        let args: Vec<String> = args
            .iter()
            .map(|a| subst.iter().fold(a.clone(), |a, (from, to)| a.replace(from, to)))
            .map(|a| self.fill_run_id(&a))
            .collect();
        Command::new(smiarc())
            .args(&args)
            .current_dir(self.dir.path())
            .env("SMIARC_PREFIX", &self.prefix)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start smiarc")
    }

    /// Waits (bounded) for a command started by [`Place::spawn`]; notes its run folder.
    fn finish(&self, child: std::process::Child, args: &[String], timeout: Duration) -> Output {
        let what: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = wait_output(child, timeout, &what);
        let mut made = self.made.borrow_mut();
        let new: Vec<PathBuf> = self.run_dirs().into_iter().filter(|d| !made.contains(d)).collect();
        *self.last.borrow_mut() = new.last().cloned();
        made.extend(new);
        out
    }

    /// `runs/<id>/FILE` → the newest run folder that has FILE; `runs/<id>` → the newest.
    fn fill_run_id(&self, arg: &str) -> String {
        let Some(rest) = arg.strip_prefix("runs/<id>") else { return arg.to_string() };
        let file = rest.trim_start_matches('/');
        let dir = self.made.borrow().iter().rev().find(|d| file.is_empty() || d.join(file).exists()).cloned();
        let dir = dir.unwrap_or_else(|| panic!("no run folder here has `{file}` for `{arg}`"));
        format!("{}{rest}", dir.display())
    }

    /// The run folders under `runs/`.
    fn run_dirs(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(self.dir.join("runs"))
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.is_dir())
            .collect();
        v.sort();
        v
    }

    /// The run folder the last command made.
    fn newest_run(&self) -> PathBuf {
        self.last.borrow().clone().expect("the command made no run folder")
    }
}

fn ok(out: &Output, cmd: &str) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "`{cmd}` failed ({}):\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// The printed summary and summary.json say one thing (issue 32): the printed `verdict:`
/// line is the file's verdict and status, `healthy` is printed only for a healthy run, and
/// every event of the file is in the printed list.
fn assert_no_contradiction(cmd: &str, stdout: &str, s: &serde_json::Value) {
    let line = stdout.lines().find(|l| l.trim_start().starts_with("verdict:"));
    let line = line.unwrap_or_else(|| panic!("`{cmd}` printed no verdict:\n{stdout}")).trim();
    let (text, status) = (s["verdict"]["text"].as_str().unwrap(), s["status"].as_str().unwrap());
    assert_eq!(line, format!("verdict: {text} (status {status})"), "`{cmd}`");
    assert_eq!(stdout.contains("healthy"), s["verdict"]["kind"] == "healthy", "`{cmd}`:\n{stdout}");
    for e in s["events"].as_array().unwrap() {
        assert!(stdout.contains(e["text"].as_str().unwrap()), "`{cmd}`: event {e} not printed:\n{stdout}");
    }
}

fn summary_of(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// A README cell's number (`3.3e-6 m`, `0.20 %`, `20`) and half a unit of its last digit.
fn cell_value(cell: &str) -> Option<(f64, f64)> {
    let num = cell.split_whitespace().next()?;
    let v: f64 = num.parse().ok()?;
    let mantissa = num.split(['e', 'E']).next().unwrap_or(num);
    let exp: i32 = num.split(['e', 'E']).nth(1).map(|e| e.parse().unwrap_or(0)).unwrap_or(0);
    let decimals = mantissa.split('.').nth(1).map(str::len).unwrap_or(0) as i32;
    Some((v, 0.5 * 10f64.powi(exp - decimals) * (1.0 + 1e-9)))
}

/// `v` rounds to the README's cell.
fn agrees(cell: &str, v: f64) -> bool {
    match cell_value(cell) {
        Some((r, half)) => (v - r).abs() <= half,
        None => true, // "—": nothing to compare
    }
}

/// The README's "Results on the paper's example" table: label → cells.
fn results_table() -> Vec<(String, Vec<String>)> {
    let at = README.find("## Results on the paper's example").expect("results section");
    README[at..]
        .lines()
        .skip_while(|l| !l.starts_with("| controller"))
        .take_while(|l| l.starts_with('|'))
        .filter(|l| !l.starts_with("| controller") && !l.starts_with("|---"))
        .map(|l| {
            let cells: Vec<String> = l.trim_matches('|').split(" | ").map(|c| c.trim().to_string()).collect();
            (cells[0].clone(), cells[1..].to_vec())
        })
        .collect()
}

/// The README row of a run: its controller, and `, ε = 5` when the run sets that.
fn row_label(controller: &str, epsilon: f64) -> String {
    if epsilon == 20.0 {
        controller.to_string()
    } else {
        format!("{controller}, ε = {epsilon}")
    }
}

/// The summary agrees with the README's row, cell by cell, at the README's precision.
fn check_row(label: &str, cells: &[String], s: &serde_json::Value) {
    let f = |k: &str| s[k].as_f64().unwrap_or(f64::NAN);
    let checks = [
        ("max |e| last 2 s", &cells[0], f("max_abs_error_last2s")),
        ("RMS e last 2 s", &cells[1], f("rms_error_last2s")),
        ("max |u|", &cells[2], f("max_abs_u")),
        ("saturated", &cells[3], 100.0 * f("saturated_fraction")),
    ];
    for (what, cell, v) in checks {
        assert!(agrees(cell, v), "README row `{label}`, {what}: README says {cell}, the run gives {v}");
    }
    let widths: Vec<&str> = cells[4].split(" / ").collect();
    if let Some(ws) = s["width_ratio_final"].as_array() {
        for (cell, w) in widths.iter().zip(ws) {
            let w = w.as_f64().unwrap_or(f64::NAN);
            assert!(agrees(cell, w), "README row `{label}`, final width: README says {cell}, the run gives {w}");
        }
    }
}

fn epsilon_of(dir: &Path) -> f64 {
    let text = std::fs::read_to_string(dir.join("scenario.toml")).expect("scenario.toml");
    let sc: toml::Value = toml::from_str(&text).expect("scenario.toml is TOML");
    sc["controller"]["epsilon"]
        .as_float()
        .or_else(|| sc["controller"]["epsilon"].as_integer().map(|i| i as f64))
        .unwrap()
}

#[test]
fn every_readme_command_is_checked() {
    let cmds = readme_commands();
    assert!(cmds.len() >= 15, "the README's commands were not found: {cmds:?}");
    for c in &cmds {
        assert!(kind(c).is_some(), "README command `{c}` has no check in tests/readme.rs");
    }
    let first_block: Vec<&String> = cmds.iter().take(2).collect();
    assert_eq!(
        first_block,
        ["cargo run --release", "cargo test --workspace"],
        "the README starts with the two commands"
    );
}

#[test]
fn the_readme_test_command_is_what_ci_runs() {
    let ci = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/.ci/run")).unwrap();
    for c in readme_commands().iter().filter(|c| kind(c) == Some(Kind::TestCommand)) {
        assert!(ci.lines().any(|l| l.trim() == c), "`.ci/run` does not run the README's test command `{c}`");
    }
}

#[test]
fn the_readme_bench_command_names_the_latency_binary() {
    let cmds = commands_of(Kind::Bench);
    assert!(!cmds.is_empty());
    for c in cmds {
        let w = words(&c);
        let bin = w.iter().position(|x| x == "--bin").map(|i| w[i + 1].clone()).expect("--bin");
        let pkg = w.iter().position(|x| x == "-p").map(|i| w[i + 1].clone()).expect("-p");
        let manifest = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/bench/Cargo.toml")).unwrap();
        assert!(manifest.contains(&format!("name = \"{pkg}\"")), "`{c}`: no package {pkg}");
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("bench/src/bin/{bin}.rs"));
        assert!(src.exists(), "`{c}`: no binary {bin}");
        let quick = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/bench/tests/quick.rs")).unwrap();
        assert!(quick.contains(&format!("CARGO_BIN_EXE_{bin}")), "bench/tests/quick.rs does not run `{bin}`");
    }
}

/// Every `simulate` of the README (the reproduce loop included) gives the README's table
/// row, cell by cell; the invalid-field example prints exactly the README's error line.
#[test]
fn the_readme_simulate_commands_give_the_results_table() {
    let _g = spin_lock(); // not spinning, but the run tests beside it are: keep them alone
    let place = Place::new("simulate");
    let table = results_table();
    assert_eq!(table.len(), 6, "{table:?}");
    let mut rows_seen = std::collections::BTreeSet::new();
    for cmd in commands_of(Kind::Simulate) {
        let out = place.run(&smiarc_args(&cmd), &[], Duration::from_secs(120));
        if let Some(expected) = expected_output(&cmd) {
            assert!(!out.status.success(), "`{cmd}` succeeded; the README shows an error");
            assert_eq!(String::from_utf8_lossy(&out.stderr).trim(), expected, "`{cmd}`");
            continue;
        }
        let stdout = ok(&out, &cmd);
        let dir = place.newest_run();
        let s = summary_of(&dir);
        assert_no_contradiction(&cmd, &stdout, &s);
        let label = row_label(s["controller"].as_str().unwrap(), epsilon_of(&dir));
        if let Some((_, cells)) = table.iter().find(|(l, _)| *l == label) {
            check_row(&label, cells, &s);
            rows_seen.insert(label);
        }
    }
    assert_eq!(rows_seen.len(), 6, "the reproduce commands must give every row of the table: {rows_seen:?}");
}

/// The line printed after a `$ smiarc …` example in a fenced block.
fn expected_output(cmd: &str) -> Option<String> {
    if !cmd.starts_with("$ ") {
        return None;
    }
    let mut lines = README.lines().skip_while(|l| l.trim() != cmd);
    lines.next()?;
    lines.next().map(|l| l.trim().to_string())
}

/// `compare` prints the results table (the scenario's rows) and writes `compare.md` and
/// one folder per controller into `runs/<id>-compare/`.
#[test]
fn the_readme_compare_commands_give_the_table_and_the_folders() {
    let _g = spin_lock();
    let place = Place::new("compare");
    let table = results_table();
    let cmds = commands_of(Kind::Compare);
    assert!(cmds.len() >= 2);
    for cmd in cmds {
        let stdout = ok(&place.run(&smiarc_args(&cmd), &[], Duration::from_secs(300)), &cmd);
        let dir = place.newest_run();
        assert!(dir.to_string_lossy().ends_with("-compare"), "{}", dir.display());
        assert!(dir.join("compare.md").exists() && dir.join("overlay.png").exists(), "{}", dir.display());
        if cmd.contains("outside-bounds") {
            check_follow_smi_row(&cmd, &stdout, &dir);
            continue;
        }
        let eps = if cmd.contains("small-epsilon") { 5.0 } else { 20.0 };
        let mut matched = 0;
        for c in ["smi-arc", "fixed-arc", "drc", "pid"] {
            assert!(dir.join(c).join("summary.json").exists(), "`{cmd}`: no {c} run");
            let label = row_label(c, eps);
            let Some((_, cells)) = table.iter().find(|(l, _)| *l == label) else { continue };
            let line = stdout.lines().find(|l| l.starts_with(&format!("| {c} |"))).expect("a row per controller");
            let printed: Vec<&str> = line.trim_matches('|').split(" | ").map(str::trim).collect();
            for (p, r) in printed[1..5].iter().zip(cells) {
                let (v, _) = cell_value(p).expect("a number");
                assert!(agrees(r, v), "`{cmd}` row {c}: printed {p}, README {r}");
            }
            check_row(&label, cells, &summary_of(&dir.join(c)));
            matched += 1;
        }
        assert!(matched >= 2, "`{cmd}`: no README row to compare");
    }
}

/// The max |e| last 2 s cell of a printed compare row.
fn printed_error(stdout: &str, label: &str) -> f64 {
    let line =
        stdout.lines().find(|l| l.starts_with(&format!("| {label} |"))).unwrap_or_else(|| panic!("no `{label}` row"));
    cell_value(line.trim_matches('|').split(" | ").nth(1).unwrap()).unwrap().0
}

/// `compare --scenario outside-bounds`: the README promises a fifth row, follow_smi, that
/// moves ρ̂ onto the evidence: it beats the paper's rule and fixed bounds there.
fn check_follow_smi_row(cmd: &str, stdout: &str, dir: &Path) {
    assert!(dir.join("smi-arc-follow_smi").join("summary.json").exists(), "`{cmd}`: no follow_smi run");
    let follow = printed_error(stdout, "smi-arc follow_smi");
    let (shrink, fixed) = (printed_error(stdout, "smi-arc"), printed_error(stdout, "fixed-arc"));
    assert!(follow < shrink && follow <= fixed, "`{cmd}`: follow_smi {follow}, shrink {shrink}, fixed-arc {fixed}");
}

/// `cargo run --release`, then the commands that use its run folder: identify, plot.
/// The main job is the paper's scenario on the three processes, 20 s at 10 kHz in real
/// time, and leaves what the README lists; it tracks inside the paper's claim (0.1 % of
/// the 0.5 m amplitude) through the host's stalls the horizon covers, and says `degraded`
/// after one it does not (a safe stop).
#[test]
fn the_readme_main_job_and_what_reads_its_folder() {
    let _g = spin_lock();
    let place = Place::new("main");
    let _r = Reaper(place.prefix.clone());
    let main_job = place.spawn(&[], &[]);
    watch_with_top(&place);
    let stdout = ok(&place.finish(main_job, &[], Duration::from_secs(120)), "cargo run --release");
    let dir = place.newest_run();
    let s = summary_of(&dir);
    assert_eq!(
        (s["scenario"].as_str(), s["mode"].as_str(), s["status"].as_str()),
        (Some("paper"), Some("realtime"), Some("ok"))
    );
    assert_eq!((s["control_period_s"].as_f64(), s["duration_s"].as_f64().map(f64::round)), (Some(1e-4), Some(20.0)));
    // the paper's claim where the stack kept the run healthy; a host stall longer than the
    // budget is a safe stop (the designed answer), whose transient the verdict must own
    check_tracking_or_degraded("cargo run --release", &s, &stdout);
    assert_no_contradiction("cargo run --release", &stdout, &s);
    for f in ["summary.json", "fig1.png", "fig2.png", "latency.png", "plant_round_trip.hgrm"] {
        assert!(dir.join(f).exists(), "the main job left no {f}");
    }
    for role in ["plant", "controller", "identifier"] {
        assert!(dir.join(format!("{role}.log")).exists() && dir.join(format!("{role}.json")).exists(), "{role}");
    }
    for cmd in commands_of(Kind::Identify) {
        let stdout = ok(&place.run(&smiarc_args(&cmd), &[], Duration::from_secs(120)), &cmd);
        assert!(stdout.contains("final β:") && stdout.contains(" 0 divergences"), "`{cmd}`:\n{stdout}");
    }
    for cmd in commands_of(Kind::Plot) {
        for f in ["fig1.png", "fig2.png"] {
            std::fs::remove_file(dir.join(f)).unwrap();
        }
        ok(&place.run(&smiarc_args(&cmd), &[], Duration::from_secs(120)), &cmd);
        assert!(dir.join("fig1.png").exists() && dir.join("fig2.png").exists(), "`{cmd}` drew no figures");
    }
}

/// The README's `top` commands, run under tmux beside the main job: the screen shows its
/// processes, a rate and the bounds.
fn watch_with_top(place: &Place) {
    let up = run(&["top", "--prefix", &place.prefix, "--once", "--json", "--wait", "30"], Duration::from_secs(40));
    assert!(up.status.success(), "the main job did not come up: {}", String::from_utf8_lossy(&up.stderr));
    let cmds = commands_of(Kind::Top);
    assert!(!cmds.is_empty());
    for cmd in cmds {
        let args = smiarc_args(&cmd).join(" ");
        let line = format!("cd {} && SMIARC_PREFIX={} {} {args}", place.dir.path().display(), place.prefix, smiarc());
        let screen = tmux_screen(
            &line,
            |t| t.contains("identifier") && t.contains("running") && t.contains("d_bar") && t.contains("rate "),
            Duration::from_secs(20),
        );
        assert!(
            screen.contains("plant") && screen.contains("controller") && screen.contains("round trip"),
            "`{cmd}`:\n{screen}"
        );
    }
}

/// The other `run` commands: lock-step (its trace bit-identical to `simulate`'s), the
/// 1 kHz variant, the two other wait modes, the drive bridge to `smiarc drive-emu`.
#[test]
fn the_readme_run_commands_do_what_they_say() {
    let _g = spin_lock();
    let place = Place::new("run");
    let _r = Reaper(place.prefix.clone());
    let emu = DriveEmu::start(None, "127.0.0.1:0", &[], &place.dir.join("emu.json"));
    let subst = [("ADDR:PORT", emu.addr.clone())];
    let cmds = commands_of(Kind::Run);
    assert!(cmds.len() >= 5, "{cmds:?}");
    for cmd in cmds {
        // lock-step hands each period between four processes: on a loaded 2-core host it
        // can take minutes in a debug build (tens of seconds in release); bounded anyway
        let out = place.run(&smiarc_args(&cmd), &subst, Duration::from_secs(600));
        let stdout = ok(&out, &cmd);
        let dir = place.newest_run();
        let s = summary_of(&dir);
        assert_eq!(
            (s["status"].as_str(), s["theta_inside_bounds_always"].as_bool()),
            (Some("ok"), Some(true)),
            "`{cmd}`"
        );
        check_tracking_or_degraded(&cmd, &s, &stdout);
        assert_no_contradiction(&cmd, &stdout, &s);
        check_run_flags(&cmd, &dir, &s, &place);
    }
}

/// Whether this host lets a process take SCHED_FIFO (the default mode asks for it).
fn rt_allowed() -> bool {
    // SAFETY: plain getrlimit/geteuid calls with a valid out-pointer.
    unsafe {
        let mut r: libc::rlimit = std::mem::zeroed();
        libc::geteuid() == 0 || (libc::getrlimit(libc::RLIMIT_RTPRIO, &mut r) == 0 && r.rlim_cur > 0)
    }
}

/// A run the stack kept healthy (no safe stop, no sample lost) tracks inside the paper's
/// claim (5e-4 m); one it did not must say so: the printed verdict is `degraded`. The
/// README promises tracking for the default mode (`cargo run --release`) through the
/// stalls its horizon covers; `--wait spin --rt-priority 0` on a host whose other load shares the
/// controller's core does lose periods, and the summary must tell.
fn check_tracking_or_degraded(cmd: &str, s: &serde_json::Value, stdout: &str) {
    let e = s["max_abs_error_last2s"].as_f64().unwrap();
    let (stops, lost) = (s["safe_stops"].as_u64().unwrap(), s["samples_lost"].as_u64().unwrap());
    eprintln!(
        "`{cmd}`: max|e| last 2 s {e:.3e}, {stops} safe stops, {lost} samples lost, {} late periods",
        s["late_periods"]
    );
    if stops == 0 && lost == 0 {
        assert!(e <= 5e-4, "`{cmd}`: a healthy run with max |e| last 2 s = {e}");
    } else {
        assert!(stdout.contains("verdict: degraded"), "`{cmd}`: {stops} safe stops, {lost} lost, but:\n{stdout}");
    }
}

/// What each flag of a README `run` command promises, read back from the run folder.
fn check_run_flags(cmd: &str, dir: &Path, s: &serde_json::Value, place: &Place) {
    let ctl: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("controller.json")).unwrap()).unwrap();
    if cmd.contains("--mode lockstep") {
        let sim = place.run(&["simulate".into(), "--quiet".into()], &[], Duration::from_secs(120));
        ok(&sim, "simulate");
        let sim_sha = summary_of(&place.newest_run())["trace_sha256"].clone();
        assert_eq!(s["trace_sha256"], sim_sha, "`{cmd}`: the lock-step trace differs from simulate's");
    }
    if cmd.contains("paper-1khz") {
        assert_eq!(s["control_period_s"].as_f64(), Some(1e-3), "`{cmd}`");
        assert_eq!(epsilon_of(dir), 100.0, "`{cmd}`");
    }
    if cmd.contains("--wait spin") {
        assert_eq!(ctl["wait"], "spin", "`{cmd}`");
    } else if !cmd.contains("--mode lockstep") && !cmd.contains("--rt-priority 0") {
        // the default: SCHED_FIFO where the host allows it (CI runs as root)
        assert_eq!(ctl["realtime_priority"], rt_allowed(), "`{cmd}`");
    }
    if cmd.contains("--wait event") {
        assert_eq!(ctl["wait"], "event", "`{cmd}`");
    }
    if cmd.contains("--rt-priority 0") {
        assert_eq!(ctl["realtime_priority"], false, "`{cmd}`: the controller ran with a real-time priority");
    }
    if cmd.contains("drive-bridge") {
        let plant = std::fs::read_to_string(dir.join("plant.json")).unwrap();
        assert!(plant.contains("drive"), "`{cmd}`: the plant side was not the drive bridge: {plant}");
    }
}

/// `scenarios` lists every scenario of the README's table; `cleanup` runs at any time;
/// `conformance --plant "smiarc plant-sim"` passes; `doctor` ends with a horizon to use.
#[test]
fn the_readme_tool_commands_do_what_they_say() {
    let _g = spin_lock();
    let place = Place::new("tools");
    let _r = Reaper(place.prefix.clone());
    for cmd in commands_of(Kind::Scenarios) {
        let stdout = ok(&place.run(&smiarc_args(&cmd), &[], Duration::from_secs(30)), &cmd);
        for name in ["paper", "paper-1khz", "small-epsilon", "outliers"] {
            assert!(stdout.contains(name), "`{cmd}` does not list {name}:\n{stdout}");
        }
    }
    for cmd in commands_of(Kind::Cleanup) {
        let stdout = ok(&place.run(&smiarc_args(&cmd), &[], Duration::from_secs(60)), &cmd);
        assert!(stdout.contains("dead prefixes removed"), "`{cmd}`:\n{stdout}");
    }
    let subst = [("<command>", "smiarc plant-sim".to_string())];
    for cmd in commands_of(Kind::Conformance) {
        let stdout = ok(&place.run(&smiarc_args(&cmd), &subst, Duration::from_secs(300)), &cmd);
        assert!(stdout.contains("PASS") && !stdout.contains("FAIL"), "`{cmd}`:\n{stdout}");
    }
    for cmd in commands_of(Kind::Doctor) {
        let stdout = ok(&place.run(&smiarc_args(&cmd), &[], Duration::from_secs(120)), &cmd);
        assert!(stdout.contains("controller.horizon_s"), "`{cmd}`:\n{stdout}");
    }
}

#[test]
fn the_readme_command_parser() {
    assert_eq!(
        words(r#"run --plant-cmd "smiarc drive-bridge --drive A:1" -x"#),
        ["run", "--plant-cmd", "smiarc drive-bridge --drive A:1", "-x"]
    );
    assert_eq!(expand("for c in a b; do cargo run --release -- simulate --controller $c; done").len(), 2);
    assert_eq!(smiarc_args("cargo run --release -- plot runs/<id>"), ["plot", "runs/<id>"]);
    assert!(smiarc_args("cargo run --release").is_empty());
    assert_eq!(cell_value("3.3e-6 m"), Some((3.3e-6, 0.5e-7 * (1.0 + 1e-9))));
    assert!(agrees("0.20 %", 0.204) && !agrees("0.20 %", 0.21) && agrees("—", 1.0));
    assert_eq!(kind("cargo run --release -- doctor"), Some(Kind::Doctor));
}

#[test]
#[ignore = "prints the README's commands and their kinds"]
fn list_readme_commands() {
    for c in readme_commands() {
        println!("{:?}\t{c}", kind(&c));
    }
}
