//! Issue 17, "Every output tells the truth": one test per item, each through the CLI.

mod common;
use common::*;
use std::time::Duration;

/// `smiarc simulate --csv` of `duration` s of the paper scenario into `dir` (JSON summary).
fn simulate_into(dir: &std::path::Path, duration: &str) -> serde_json::Value {
    let out = run(
        &["simulate", "--duration", duration, "--out", dir.to_str().unwrap(), "--json", "--quiet", "--csv"],
        Duration::from_secs(120),
    );
    assert!(out.status.success(), "simulate failed: {}", String::from_utf8_lossy(&out.stderr));
    json(&out)
}

/// Item 3: rows with NaN are gaps (the filters restart after them), counted and reported;
/// they do not poison every later SMI step.
#[test]
fn identify_takes_non_finite_rows_as_gaps() {
    let _g = spin_lock(); // a busy core each: not next to a stack test
    let d = TempDir::new("truth-nan");
    let run_dir = d.join("sim");
    simulate_into(&run_dir, "2");
    let trace = run_dir.join("trace.csv");
    let text = std::fs::read_to_string(&trace).unwrap();
    // 10 rows from t = 0.5 s on: x becomes NaN
    let mut poisoned = 0;
    let lines: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let mut f: Vec<&str> = l.split(',').collect();
            let t: f64 = if i == 0 { -1.0 } else { f[0].parse().unwrap() };
            if t >= 0.5 && poisoned < 10 {
                poisoned += 1;
                f[1] = "NaN";
            }
            f.join(",")
        })
        .collect();
    assert_eq!(poisoned, 10);
    std::fs::write(&trace, lines.join("\n") + "\n").unwrap();
    let out = run(
        &["identify", trace.to_str().unwrap(), "--set", "duration_s=2", "--every", "1", "--json"],
        Duration::from_secs(60),
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = json(&out);
    assert_eq!(v["non_finite_rows"], 10, "{v:#}");
    assert!(v["filter_restarts"].as_u64().unwrap() >= 1, "{v:#}");
    assert_eq!(v["obe_divergences"], 0, "{v:#}");
    let diverged =
        v["history"].as_array().unwrap().iter().filter(|b| b["status"].as_str().unwrap().contains("diverged"));
    assert_eq!(diverged.count(), 0, "{v:#}");
    assert!(v["obe_updates"].as_u64().unwrap() > 20, "{v:#}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("smiarc: warning:") && err.contains("10 rows with a non-finite value"), "{err}");
}

/// `smiarc run` through the drive bridge to `emu` (realtime, `duration` s, no trace).
fn run_through_bridge(emu: &DriveEmu, scenario: &str, tag: &str, dir: &std::path::Path) -> std::process::Output {
    let prefix = prefix(tag);
    let _reaper = Reaper(prefix.clone());
    let plant = format!("smiarc drive-bridge --drive {} --bind 127.0.0.1:0", emu.addr);
    let args = [
        "run",
        "--scenario",
        scenario,
        "--duration",
        "1",
        "--prefix",
        &prefix,
        "--trace-every",
        "0",
        "--quiet",
        "--out",
        dir.to_str().unwrap(),
        "--plant-cmd",
        &plant,
    ];
    run(&args, Duration::from_secs(60))
}

/// Item 5: a bridge at 10 kHz and a drive at 1 kHz do not run together: the bridge
/// refuses before enabling, naming both cycle times, and the run fails.
#[test]
fn the_drive_bridge_refuses_a_drive_with_another_cycle_time() {
    let _g = spin_lock();
    let d = TempDir::new("truth-cycle");
    let emu = DriveEmu::start(None, "127.0.0.1:0", &[], &d.join("emu.json"));
    let out = run_through_bridge(&emu, "paper", "truth_cycle", &d.join("run"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a 10 kHz stack ran against a 1 kHz drive: {err}");
    assert!(err.contains("drive cycle time 1 ms ≠ stack period 0.1 ms"), "{err}");
    let plant = read_json(&d.join("run").join("plant.json"));
    assert_eq!(plant["cycles_enabled"], 0, "{plant:#}");
}

/// Item 6: one emulator serves one master after another (a run, then another run).
#[test]
fn the_drive_emulator_serves_a_second_session() {
    let _g = spin_lock();
    let d = TempDir::new("truth-sessions");
    let emu = DriveEmu::start(None, "127.0.0.1:0", &[], &d.join("emu.json"));
    for i in 1..=2 {
        let dir = d.join(&format!("run{i}"));
        let out = run_through_bridge(&emu, "paper-1khz", &format!("truth_sess{i}"), &dir);
        let log = std::fs::read_to_string(dir.join("plant.log")).unwrap_or_default();
        assert!(out.status.success(), "session {i}: {}\n{log}", String::from_utf8_lossy(&out.stderr));
        let plant = read_json(&dir.join("plant.json"));
        assert!(plant["samples_published"].as_u64().unwrap() > 900, "session {i}: {plant:#}");
    }
}

/// Item 7: a failed conformance run leaves nothing in shared memory, and `smiarc cleanup`
/// without a prefix removes a killed process's prefix.
#[test]
fn failed_conformance_and_dead_prefixes_leave_no_shared_memory() {
    let _g = spin_lock();
    let d = TempDir::new("truth-shm");
    let p1 = prefix("truth_conf_fail");
    let _r1 = Reaper(p1.clone());
    let out = run(
        &[
            "conformance",
            "--plant",
            "smiarc plant-sim --no-such-flag",
            "--prefix",
            &p1,
            "--out",
            d.join("c").to_str().unwrap(),
        ],
        Duration::from_secs(30),
    );
    assert!(!out.status.success());
    assert_eq!(leftovers_of(&p1), Vec::<String>::new(), "after a failed conformance run");
    // a plant waiting for START, killed: its prefix is dead
    let p2 = prefix("truth_killed");
    let _r2 = Reaper(p2.clone());
    let mut plant = spawn(&[
        "plant-sim",
        "--prefix",
        &p2,
        "--scenario",
        "paper-1khz",
        "--peer-timeout",
        "20",
        "--out",
        d.path().to_str().unwrap(),
    ]);
    let root = std::path::PathBuf::from(format!("/tmp/smiarc-iceoryx2/{p2}/nodes"));
    assert!(wait_for_file(&root, Duration::from_secs(10)), "the plant made no node");
    std::thread::sleep(Duration::from_millis(300));
    let _ = plant.kill();
    let _ = plant.wait();
    assert!(!leftovers_of(&p2).is_empty(), "a SIGKILL leaves files behind");
    std::thread::sleep(Duration::from_millis(2200)); // a prefix that just changed is left alone
    let out = run(&["cleanup"], Duration::from_secs(30));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains(&format!("removed dead prefix {p2}")), "{text}");
    assert_eq!(leftovers_of(&p2), Vec::<String>::new(), "after `smiarc cleanup`");
}

fn stderr_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Item 8: `--out` refuses a folder that holds something else (another kind of run, or
/// not a run), unless `--force`; a run folder of the same kind is written again.
#[test]
fn out_refuses_a_folder_of_another_kind_unless_forced() {
    let d = TempDir::new("truth-out");
    let sim = d.join("sim");
    simulate_into(&sim, "0.05");
    let out = run(
        &["run", "--mode", "lockstep", "--duration", "0.05", "--out", sim.to_str().unwrap()],
        Duration::from_secs(30),
    );
    let err = stderr_of(&out);
    assert!(!out.status.success(), "run wrote into a simulate folder");
    assert!(err.contains(&format!("--out {}", sim.display())) && err.contains("`simulate` run"), "{err}");
    // the same kind: written again
    simulate_into(&sim, "0.05");
    // not a run folder at all
    let other = d.join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    let args = ["simulate", "--duration", "0.05", "--quiet", "--out", other.to_str().unwrap()];
    let out = run(&args, Duration::from_secs(30));
    assert!(!out.status.success() && stderr_of(&out).contains("is not a run folder"), "{}", stderr_of(&out));
    assert!(!other.join("run.mcap").exists() && !other.join("trace.csv").exists());
    let out = run(&[&args[..], &["--force"]].concat(), Duration::from_secs(30));
    assert!(out.status.success(), "{}", stderr_of(&out));
    assert!(other.join("notes.txt").exists() && other.join("summary.json").exists());
}

/// Item 9: an absurd duration is refused at once, naming the field; so is a trace that
/// cannot fit on the disk.
#[test]
fn absurd_durations_are_refused_before_the_run() {
    let d = TempDir::new("truth-duration");
    let out_dir = d.join("r");
    let o = out_dir.to_str().unwrap();
    let out = run(&["simulate", "--set", "duration_s=1e12", "--out", o], Duration::from_secs(10));
    let err = stderr_of(&out);
    assert!(!out.status.success() && err.contains("`duration_s`") && err.contains("at most"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    // under the limit, but a full-rate trace of 5·10⁹ rows fits on no test disk
    let out = run(&["simulate", "--duration", "500000", "--out", o], Duration::from_secs(10));
    let err = stderr_of(&out);
    assert!(!out.status.success() && err.contains("would need at least"), "{err}");
    assert!(!out_dir.exists(), "nothing is written for a refused run");
}

/// Item 10: `--trace-every 0` draws no figures, and says so.
#[test]
fn trace_every_0_warns_that_no_figures_are_drawn() {
    let d = TempDir::new("truth-figs");
    let args = [
        "simulate",
        "--duration",
        "0.05",
        "--trace-every",
        "0",
        "--quiet",
        "--out",
        d.join("r").to_string_lossy().into_owned().leak(),
    ];
    let out = run(&args, Duration::from_secs(30));
    let err = stderr_of(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("smiarc: warning: no figures") && err.contains("--trace-every 0"), "{err}");
    assert!(!d.join("r").join("fig1.png").exists());
}

/// `smiarc simulate` of a long run into `dir` (every 100th period, with trace.csv, and
/// `extra`), interrupted by SIGINT once its trace.csv has 100 kB; its output.
fn interrupted_simulate(dir: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mut args =
        vec!["simulate", "--duration", "5000", "--trace-every", "100", "--csv", "--out", dir.to_str().unwrap()];
    args.extend_from_slice(extra);
    let mut child = spawn(&args);
    // wait until rows are being written, then interrupt
    let trace = dir.join("trace.csv");
    let t0 = std::time::Instant::now();
    while std::fs::metadata(&trace).map(|m| m.len()).unwrap_or(0) < 100_000 && t0.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: plain kill(2) of our own child.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let _ = child.stdin.take();
    wait_output(child, Duration::from_secs(10), &["simulate (SIGINT)"])
}

/// Item 11: SIGINT stops `simulate` as it stops `run`: a message, exit 130, the trace and
/// a summary of what ran.
#[test]
fn simulate_stops_on_sigint_with_partial_results() {
    let _g = spin_lock(); // a busy core each: not next to a stack test
    let d = TempDir::new("truth-sigint");
    let dir = d.join("r");
    let trace = dir.join("trace.csv");
    let out = interrupted_simulate(&dir, &["--quiet"]);
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains(&format!("smiarc: interrupted; partial results in {}", dir.display())), "{err}");
    let s = read_json(&dir.join("summary.json"));
    let steps = s["steps"].as_u64().unwrap();
    assert!(steps > 0 && steps < 50_000_000, "{s:#}");
    let rows = std::fs::read_to_string(&trace).unwrap().lines().count() as u64;
    assert_eq!(rows, s["trace_rows"].as_u64().unwrap() + 1, "the trace holds what the summary says");
    assert_eq!(s["status"], "interrupted", "{s:#}");
    assert_eq!(s["partial"], true);
}

/// Item 12: a leading `smiarc` in `--plant-cmd` is this executable, on PATH or not. (The
/// plant is given a flag it does not know: it starts, and exits with its own usage error,
/// which is all this needs; a whole stack run would add nothing but load.)
#[test]
fn a_leading_smiarc_word_is_this_executable() {
    let d = TempDir::new("truth-exe");
    let prefix = prefix("truth_exe");
    let _r = Reaper(prefix.clone());
    let child = std::process::Command::new(smiarc())
        .args(["run", "--mode", "lockstep", "--duration", "0.05", "--prefix", &prefix, "--quiet"])
        .args(["--out", d.join("r").to_str().unwrap(), "--plant-cmd", "smiarc plant-sim --no-such-flag"])
        .env("PATH", "/usr/bin:/bin")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let out = wait_output(child, Duration::from_secs(60), &["run --plant-cmd smiarc plant-sim"]);
    let err = stderr_of(&out);
    assert!(err.contains("plant exited during start-up"), "{err}");
    let log = std::fs::read_to_string(d.join("r").join("plant.log")).unwrap_or_default();
    assert!(log.contains("--no-such-flag") && log.contains("Usage: smiarc plant-sim"), "{log}");
    let help = run(&["run", "--help"], Duration::from_secs(10));
    assert!(String::from_utf8_lossy(&help.stdout).contains("a leading `smiarc` is this executable"));
}

/// Item 15: errors are one line naming the field or the path, and a plant command that
/// does not exist leaves no run folder.
#[test]
fn errors_are_one_line_and_name_what_is_wrong() {
    let d = TempDir::new("truth-errors");
    std::fs::write(d.join("file"), "x").unwrap();
    let file = d.join("file").to_string_lossy().into_owned();
    let cases: [(&[&str], &str); 4] = [
        (&["simulate", "--duration", "-1"], "--duration"),
        (&["simulate", "--duration", "nan"], "--duration"),
        (&["simulate", "--set", "controller.epsilon=abc"], "controller.epsilon"),
        (&["simulate", "--out", &file], &file),
    ];
    for (args, names) in cases {
        let out = run(args, Duration::from_secs(10));
        let err = stderr_of(&out);
        assert!(!out.status.success(), "{args:?}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("smiarc: error: ") && err.contains(names), "{args:?}: {err}");
    }
    let dir = d.join("r");
    let out =
        run(&["run", "--plant-cmd", "nonexistent-binary", "--out", dir.to_str().unwrap()], Duration::from_secs(10));
    let err = stderr_of(&out);
    assert!(!out.status.success() && err.contains("nonexistent-binary") && err.lines().count() == 1, "{err}");
    assert!(!dir.exists(), "a run folder of empty logs");
}

/// Item 16: every flag of every subcommand has a description; the defaults said are the
/// real ones.
#[test]
fn every_flag_has_a_description() {
    let subs = [
        "run",
        "simulate",
        "compare",
        "plot",
        "identify",
        "conformance",
        "inject",
        "cleanup",
        "plant-sim",
        "controller",
        "identifier",
        "drive-bridge",
        "drive-emu",
    ];
    let mut bare = vec![];
    for sub in subs {
        let out = run(&[sub, "--help"], Duration::from_secs(10));
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        let lines: Vec<&str> = text.lines().collect();
        for (i, l) in lines.iter().enumerate() {
            let t = l.trim_start();
            let flag = t.starts_with("--") || t.chars().nth(1).is_some_and(|c| c.is_ascii_alphabetic());
            if !t.starts_with('-') || !flag || l.len() == t.len() {
                continue;
            }
            // `--flag <V>   description` on one line, or the description on the next
            let inline = t.split_once("  ").is_some_and(|(_, d)| !d.trim().is_empty());
            let next = lines.get(i + 1).map(|n| n.trim()).unwrap_or("");
            let below = !next.is_empty() && !next.starts_with('-');
            if !inline && !below {
                bare.push(format!("{sub} {t}"));
            }
        }
    }
    assert!(bare.is_empty(), "flags without a description: {bare:#?}");
    let help = |sub: &str| String::from_utf8_lossy(&run(&[sub, "--help"], Duration::from_secs(10)).stdout).into_owned();
    assert!(help("compare").contains("runs/<id>-compare/"));
    assert!(help("run").contains("wall-clock time in realtime mode"));
}

/// Item 13: the printed summary of `run` shows the stack's health and a verdict.
#[test]
fn the_run_summary_shows_the_stacks_health_and_a_verdict() {
    let _g = spin_lock();
    let p = prefix("health");
    let _r = Reaper(p.clone());
    let d = TempDir::new("health");
    let o = run(
        &[
            "run",
            "--scenario",
            "paper-1khz",
            "--duration",
            "1",
            "--prefix",
            &p,
            "--out",
            d.join("run").to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    for want in ["late periods", "on the horizon", "safe stops", "samples lost", "verdict: "] {
        assert!(text.contains(want), "no `{want}` in the summary:\n{text}");
    }
}

// Issue 32, "Every failure is named where the user looks": items 10 and 12 (the text of
// messages), each through the CLI.

/// This machine's online cores (as `smiarc` counts them) and SCHED_FIFO's range.
fn cores_and_fifo_range() -> (usize, i32, i32) {
    // SAFETY: plain queries without preconditions.
    unsafe {
        let n = libc::sysconf(libc::_SC_NPROCESSORS_ONLN).max(1) as usize;
        (n, libc::sched_get_priority_min(libc::SCHED_FIFO), libc::sched_get_priority_max(libc::SCHED_FIFO))
    }
}

/// Item 10: a `--core` this machine does not have and a `--rt-priority` outside SCHED_FIFO's
/// range are refused before the run starts (no run folder, no process), naming the option
/// and the valid range; so are the controller's own options; a core and priority in range
/// run.
#[test]
fn item_10_a_core_or_priority_out_of_range_is_refused_before_the_run() {
    let (n, lo, hi) = cores_and_fifo_range();
    let d = TempDir::new("i32-10");
    let dir = d.join("r");
    let o = dir.to_str().unwrap();
    let p = prefix("i32_10");
    let (core, prio) = (n.to_string(), (hi + 1).to_string());
    let cores = format!("(valid: 0..={}, its {n} online cores)", n - 1);
    let prios = format!("(valid: 0 for the default scheduler, or a SCHED_FIFO priority {lo}..={hi})");
    let cases: [(Vec<&str>, &str, &str); 6] = [
        (vec!["run", "--core", &core, "--out", o, "--prefix", &p], "'--core <CORE>'", &cores),
        (vec!["run", "--rt-priority", &prio, "--out", o, "--prefix", &p], "'--rt-priority <RT_PRIORITY>'", &prios),
        (vec!["run", "--rt-priority", "-1", "--out", o, "--prefix", &p], "'--rt-priority <RT_PRIORITY>'", &prios),
        (vec!["controller", "--core", &core, "--prefix", &p], "'--core <CORE>'", &cores),
        (vec!["controller", "--rt-priority", &prio, "--prefix", &p], "'--rt-priority <RT_PRIORITY>'", &prios),
        (vec!["conformance", "--plant", "smiarc plant-sim", "--core", &core, "--out", o], "'--core <CORE>'", &cores),
    ];
    for (args, option, range) in cases {
        let out = run(&args, Duration::from_secs(10));
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(option) && err.contains(range), "{args:?}: {err}");
        assert!(!dir.exists(), "{args:?} made its run folder");
        assert!(pids_with_prefix(&p).is_empty(), "{args:?} started a process");
    }
    // the last core and 0 (the default scheduler) are valid, and run
    let _g = spin_lock();
    let _reaper = Reaper(p.clone());
    let last = (n - 1).to_string();
    let args = ["run", "--mode", "lockstep", "--duration", "0.05", "--core", &last, "--rt-priority", "0"];
    let out = run(&[&args[..], &["--quiet", "--out", o, "--prefix", &p]].concat(), Duration::from_secs(60));
    assert!(out.status.success(), "{}", stderr_of(&out));
    assert_eq!(read_json(&dir.join("summary.json"))["controller_core"], n - 1);
}

/// Item 12: an `--out` that cannot be written is said to be not writable (not "0.0 MB
/// free"), and nothing is made.
#[test]
fn item_12_an_unwritable_out_is_named_not_writable() {
    let out = run(&["simulate", "--duration", "1", "--out", "/proc/smiarc-i32/run"], Duration::from_secs(10));
    let err = stderr_of(&out);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("--out /proc/smiarc-i32/run: /proc is not writable ("), "{err}");
    assert!(!err.contains("MB free"), "{err}");
    assert!(!std::path::Path::new("/proc/smiarc-i32").exists());
}

/// Item 12: a TOML syntax error names the file and keeps toml's message as it is: the
/// line, and the caret under the column.
#[test]
fn item_12_a_toml_syntax_error_names_the_file_and_keeps_the_caret() {
    let d = TempDir::new("i32-12toml");
    let f = d.join("bad.toml");
    std::fs::write(&f, "name = \"bad\"\nduration_s = = 3\n").unwrap();
    let out = run(
        &["simulate", "--scenario", f.to_str().unwrap(), "--out", d.join("r").to_str().unwrap()],
        Duration::from_secs(10),
    );
    let err = stderr_of(&out);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.starts_with(&format!("smiarc: error: invalid scenario: {} is not valid TOML:\n", f.display())),
        "{err}"
    );
    let lines: Vec<&str> = err.lines().collect();
    let at = lines.iter().position(|l| l.ends_with("| duration_s = = 3")).unwrap_or_else(|| panic!("{err}"));
    assert_eq!(lines[at + 1].find('^'), lines[at].find("= 3"), "the caret is not under the column: {err}");
    assert!(!d.join("r").exists());
}

/// Item 12: times computed from periods print without float noise (a plain CSV on a grid
/// of 1.5·h: its second row, t = 1.5 · 1e-4 = 0.00015000000000000001, is named as 0.00015 s).
#[test]
fn item_12_times_in_messages_print_without_float_noise() {
    let d = TempDir::new("i32-12noise");
    let f = d.join("coarse.csv");
    let rows: String = (0..50).map(|k| format!("{:?},0,0,0\n", k as f64 * 1.5 * 1e-4)).collect();
    assert!(rows.contains("\n0.00015000000000000001,"), "the grid has its noise");
    std::fs::write(&f, format!("t,x,v,u\n{rows}")).unwrap();
    let out = run(&["identify", f.to_str().unwrap(), "--columns", "t=t,x=x,xdot=v,u=u"], Duration::from_secs(10));
    let err = stderr_of(&out);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("row 2 (t = 0.00015 s) is not on the scenario's grid h = 0.0001 s"), "{err}");
}

/// Item 12: the scenario files and docs/unknown-bounds.md point at the project's notes on
/// the paper (docs/paper-notes.md), and every document they name exists.
#[test]
fn item_12_scenario_comments_name_documents_that_exist() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for f in ["scenarios/paper.toml", "scenarios/paper-1khz.toml", "docs/unknown-bounds.md"] {
        let text = std::fs::read_to_string(root.join(f)).unwrap();
        let named: Vec<&str> =
            text.split(|c: char| c.is_whitespace() || "()[]`,:;".contains(c)).filter(|w| w.ends_with(".md")).collect();
        assert!(named.contains(&"docs/paper-notes.md"), "{f} does not cite docs/paper-notes.md");
        for w in named {
            assert!(root.join(w).is_file(), "{f} names {w}, which does not exist");
        }
    }
}

/// Item 12: the bridge's refusal of a drive with another cycle time says what to set on
/// the drive (its cycle time object 0x60C2), in a finished sentence.
#[test]
fn item_12_the_cycle_time_refusal_says_what_to_set_on_the_drive() {
    let _g = spin_lock();
    let d = TempDir::new("i32-12cycle");
    let emu = DriveEmu::start(None, "127.0.0.1:0", &[], &d.join("emu.json"));
    let out = run_through_bridge(&emu, "paper", "i32_12cycle", &d.join("run"));
    let err = stderr_of(&out);
    assert!(!out.status.success(), "{err}");
    let log = std::fs::read_to_string(d.join("run").join("plant.log")).unwrap_or_default();
    let all = format!("{err}\n{log}");
    assert!(
        all.contains(
            "or set the drive's cycle time (its object 0x60C2, interpolation time period) to the stack's period"
        ),
        "{all}"
    );
}

/// Issue 32, item 8: `simulate --json` stopped by SIGINT prints the partial summary as one
/// JSON object on stdout (as `run --json` does), `status` `interrupted`, exit 130, and it
/// is the summary.json of the run folder.
#[test]
fn item_8_simulate_json_interrupted_prints_the_partial_summary() {
    let _g = spin_lock(); // a busy core each: not next to a stack test
    let d = TempDir::new("truth-item8");
    let dir = d.join("r");
    let out = interrupted_simulate(&dir, &["--json"]);
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(130), "{err}");
    let v = json(&out);
    assert_eq!(v["status"], "interrupted", "{v:#}");
    assert_eq!(v["partial"], true, "{v:#}");
    let steps = v["steps"].as_u64().unwrap();
    assert!(steps > 0 && steps < 50_000_000, "{v:#}");
    let s = read_json(&dir.join("summary.json"));
    assert_eq!((&s["steps"], &s["status"], &s["trace_sha256"]), (&v["steps"], &v["status"], &v["trace_sha256"]));
    assert!(err.contains("smiarc: interrupted; partial results in"), "{err}");
}
