//! Helpers for tests that start the stack's processes: unique prefixes, bounded waits,
//! and cleanup of everything started. Tests that spin take a global lock so that they
//! never run concurrently with each other on a 2-core machine.
#![allow(dead_code)]

pub mod attempts;
pub mod ecat_emu;
pub mod netns;
#[allow(unused_imports)]
pub use attempts::{attempts, plant_stale_stall, supervision_stall, watchdog_stall, Attempt};
#[allow(unused_imports)]
pub use ecat_emu::EcatEmu;
#[allow(unused_imports)]
pub use netns::Netns;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

static SPIN_LOCK: Mutex<()> = Mutex::new(());

/// Serialises the tests that run the stack (they spin on a core each).
pub fn spin_lock() -> MutexGuard<'static, ()> {
    SPIN_LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

pub fn smiarc() -> &'static str {
    env!("CARGO_BIN_EXE_smiarc")
}

/// A prefix unique to this test process and test.
pub fn prefix(test: &str) -> String {
    format!("t{}_{}", std::process::id(), test)
}

/// A fresh folder under the system temp dir, removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> Self {
        let d = std::env::temp_dir().join(format!("smiarc-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        TempDir(d)
    }
    pub fn path(&self) -> &Path {
        &self.0
    }
    pub fn join(&self, p: &str) -> PathBuf {
        self.0.join(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs `smiarc ARGS`, killing it after `timeout` (then panicking).
pub fn run(args: &[&str], timeout: Duration) -> Output {
    let child = Command::new(smiarc())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start smiarc");
    wait_output(child, timeout, args)
}

pub fn wait_output(mut child: Child, timeout: Duration, what: &[&str]) -> Output {
    let until = Instant::now() + timeout;
    loop {
        if let Ok(Some(_)) = child.try_wait() {
            return child.wait_with_output().unwrap();
        }
        if Instant::now() > until {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "`smiarc {}` did not finish within {timeout:?}\nstderr: {}",
                what.join(" "),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Spawns `smiarc ARGS` in the background.
pub fn spawn(args: &[&str]) -> Child {
    Command::new(smiarc())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start smiarc")
}

pub fn json(out: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.trim()).unwrap_or_else(|e| {
        panic!("stdout is not one JSON object ({e}):\n{text}\nstderr: {}", String::from_utf8_lossy(&out.stderr))
    })
}

/// The row of a `smiarc conformance --json` report whose name starts with `name`.
pub fn conformance_row<'a>(v: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    v["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"].as_str().unwrap().starts_with(name))
        .unwrap_or_else(|| panic!("no row `{name}` in {v}"))
}

/// The rows of a `smiarc conformance --json` report that failed, each as its JSON.
pub fn failed_rows(v: &serde_json::Value) -> Vec<String> {
    v["checks"]
        .as_array()
        .map(|a| a.iter().filter(|c| c["pass"] != true).map(|c| c.to_string()).collect())
        .unwrap_or_default()
}

/// More than [`smiarc::conformance::HELD_UP_PERIODS`] periods of the report's rate.
fn beyond_held_up_limit(v: &serde_json::Value, ns: f64) -> bool {
    let period_ns = 1e9 / v["rate_hz"].as_f64().unwrap_or(f64::INFINITY);
    ns > smiarc::conformance::HELD_UP_PERIODS * period_ns
}

/// A `smiarc conformance --json` report whose suite the host held up for more than
/// [`smiarc::conformance::HELD_UP_PERIODS`] periods (its `held_up_max_ns`): the rows that
/// time the plant's answers measured the host.
pub fn suite_held_up(v: &serde_json::Value) -> bool {
    v["held_up_max_ns"].as_f64().is_some_and(|ns| beyond_held_up_limit(v, ns))
}

/// A `smiarc conformance --json` report that measured the host, not the plant, and the
/// evidence: the suite was held up ([`suite_held_up`]), or the plant was, once: its
/// samples on time at the median (within a period), one burst more than 10 periods late,
/// and only the rows that time the samples failed (the rate, consecutive k). A plant late
/// all the time, or any other row failing, is the plant's (`None`).
pub fn conformance_host_stall(v: &serde_json::Value) -> Option<String> {
    let period_ns = 1e9 / v["rate_hz"].as_f64().unwrap_or(f64::INFINITY);
    let ns = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let timing = ["samples at the declared rate", "consecutive k, t = k·h"];
    let only_timing = v["checks"]
        .as_array()
        .is_some_and(|c| c.iter().filter(|r| r["pass"] != true).all(|r| timing.iter().any(|t| r["name"] == *t)));
    let plant_held_up =
        ns("lateness_p50_ns") < period_ns && beyond_held_up_limit(v, ns("lateness_max_ns")) && only_timing;
    (suite_held_up(v) || plant_held_up).then(|| {
        format!(
            "the host held the suite up for {} ns (held_up_max_ns) or the plant for {} ns (lateness_max_ns, p50 {} ns), {:.0} ns a period",
            v["held_up_max_ns"], v["lateness_max_ns"], v["lateness_p50_ns"], period_ns
        )
    })
}

/// Why a drive bridge's failed conformance run (`v`, the bridge's plant.json `rep`) was
/// spoiled by the host, if it was: a `cycle` (datagram, frame) answered too late, a gap in
/// k the bridge counted (`samples_skipped_feedback_lost`) and nothing else failed; or a
/// host stall ([`conformance_host_stall`]). `None`: the failure is the bridge's.
pub fn bridge_conformance_retry(v: &serde_json::Value, rep: &serde_json::Value, cycle: &str) -> Option<String> {
    let failed = failed_rows(v);
    let skipped = rep["samples_skipped_feedback_lost"].as_u64().unwrap_or(0);
    let only_gaps = failed.len() == 1 && failed[0].contains("consecutive k") && skipped > 0;
    conformance_host_stall(v).or_else(|| {
        only_gaps.then(|| format!("a late {cycle}: {skipped} samples skipped for lost feedback (counted by the bridge), the only failed row consecutive k"))
    })
}

pub fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).unwrap()
}

/// Pids of processes whose command line holds `--prefix <prefix>`.
pub fn pids_with_prefix(prefix: &str) -> Vec<i32> {
    let needle = format!("--prefix\0{prefix}\0");
    let mut pids = vec![];
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else { continue };
        if pid == std::process::id() as i32 {
            continue;
        }
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline")) {
            if String::from_utf8_lossy(&cmd).contains(&needle) {
                pids.push(pid);
            }
        }
    }
    pids
}

/// Waits (bounded) until no process with the prefix is left; returns how long it took.
pub fn wait_no_processes(prefix: &str, timeout: Duration) -> Option<Duration> {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if pids_with_prefix(prefix).is_empty() {
            return Some(t0.elapsed());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    None
}

/// Kills (SIGKILL) every process of a prefix: the last resort of a failing test.
pub fn kill_prefix(prefix: &str) {
    for pid in pids_with_prefix(prefix) {
        // SAFETY: plain kill(2).
        unsafe {
            libc::kill(pid, libc::SIGKILL);
        }
    }
}

/// Kills everything of the prefix when dropped (so a failing test leaves nothing behind).
pub struct Reaper(pub String);

impl Drop for Reaper {
    fn drop(&mut self) {
        kill_prefix(&self.0);
        let _ = Command::new(smiarc()).args(["cleanup", "--prefix", &self.0]).output();
    }
}

/// The prefix's iceoryx2 files: its root folder and its shared-memory segments.
pub fn leftovers_of(prefix: &str) -> Vec<String> {
    let mut v = vec![];
    let root = format!("/tmp/smiarc-iceoryx2/{prefix}");
    if std::path::Path::new(&root).exists() {
        v.push(root);
    }
    let tag = format!("smiarc_{prefix}_");
    for e in std::fs::read_dir("/dev/shm").into_iter().flatten().flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        // the prefix is followed by iceoryx2's 40-hex-digit hash
        if n.strip_prefix(&tag).is_some_and(|r| r.len() > 40 && r.as_bytes()[40] == b'_') {
            v.push(n);
        }
    }
    v
}

/// Waits (bounded) until a file exists.
pub fn wait_for_file(p: &Path, timeout: Duration) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if p.exists() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}

/// Pids of the prefix's processes running a given subcommand (`identifier`, `controller`,
/// `plant-sim`).
pub fn pids_of(prefix: &str, sub: &str) -> Vec<i32> {
    pids_with_prefix(prefix)
        .into_iter()
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .map(|c| c.split(|b| *b == 0).nth(1).is_some_and(|a| a == sub.as_bytes()))
                .unwrap_or(false)
        })
        .collect()
}

/// A drive emulator child (optionally inside a network namespace); killed on drop.
pub struct DriveEmu {
    pub child: Child,
    /// The UDP address it listens on.
    pub addr: String,
}

impl DriveEmu {
    /// Starts `smiarc drive-emu --listen LISTEN EXTRA…` (in `netns` if given), writing its
    /// report to `report`; waits (bounded) for its address.
    pub fn start(netns: Option<&str>, listen: &str, extra: &[&str], report: &std::path::Path) -> DriveEmu {
        let mut cmd = match netns {
            Some(ns) => {
                let mut c = Command::new("ip");
                c.args(["netns", "exec", ns, smiarc()]);
                c
            }
            None => Command::new(smiarc()),
        };
        cmd.args(["drive-emu", "--listen", listen, "--max-runtime", "120", "--report", report.to_str().unwrap()])
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null());
        let mut child = cmd.spawn().expect("start drive-emu");
        let out = child.stdout.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut l = String::new();
            let _ = std::io::BufRead::read_line(&mut std::io::BufReader::new(out), &mut l);
            let _ = tx.send(l);
        });
        let line = rx.recv_timeout(Duration::from_secs(10)).unwrap_or_default();
        let addr = line.trim().strip_prefix("drive-emu: listening on ").unwrap_or("").to_string();
        if addr.is_empty() {
            let _ = child.kill();
            panic!("drive-emu did not start: `{line}`");
        }
        DriveEmu { child, addr }
    }

    /// SIGTERM (the emulator writes its report), bounded wait, then SIGKILL.
    pub fn stop(&mut self) {
        terminate(&mut self.child);
    }
}

impl Drop for DriveEmu {
    fn drop(&mut self) {
        kill_if_running(&mut self.child);
    }
}

/// SIGTERM to `child` (an emulator then writes its report), at most 3 s to exit, then
/// SIGKILL.
pub fn terminate(child: &mut Child) {
    // SAFETY: plain kill(2) of our own child (`ip netns exec` execs the program).
    unsafe {
        libc::kill(child.id() as i32, libc::SIGTERM);
    }
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(3) {
        if let Ok(Some(_)) = child.try_wait() {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
}

/// SIGKILL to `child` if it still runs, and reaped.
pub fn kill_if_running(child: &mut Child) {
    if matches!(child.try_wait(), Ok(None)) {
        let _ = child.kill();
        let _ = child.wait();
    }
}

/// Runs `cmd` in a detached tmux session of 140×40 and returns the screen once `ready`
/// says so (bounded by `timeout`), then quits it with `q` and checks that it exits.
pub fn tmux_screen(cmd: &str, ready: impl Fn(&str) -> bool, timeout: Duration) -> String {
    let tmux = |args: &[&str]| Command::new("tmux").args(args).output().expect("tmux (apt-get install tmux)");
    let session = format!("smiarc-test-{}-{}", std::process::id(), Instant::now().elapsed().as_nanos());
    let st = tmux(&["new-session", "-d", "-s", &session, "-x", "140", "-y", "40", cmd]);
    assert!(st.status.success(), "tmux: {}", String::from_utf8_lossy(&st.stderr));
    let until = Instant::now() + timeout;
    let screen = loop {
        let text = String::from_utf8_lossy(&tmux(&["capture-pane", "-t", &session, "-p"]).stdout).to_string();
        if ready(&text) {
            break text;
        }
        if Instant::now() > until {
            let _ = tmux(&["kill-session", "-t", &session]);
            panic!("`{cmd}` never showed what was waited for:\n{text}");
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let _ = tmux(&["send-keys", "-t", &session, "q"]);
    let gone = Instant::now() + Duration::from_secs(5);
    while tmux(&["has-session", "-t", &session]).status.success() {
        if Instant::now() > gone {
            let _ = tmux(&["kill-session", "-t", &session]);
            panic!("q did not end `{cmd}`");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    screen
}

static PIP: Mutex<()> = Mutex::new(());

/// Makes sure python3 imports `modules`, installing `packages` from PyPI with pip once if
/// it does not (the README's test command works on a fresh machine); panics with what is
/// missing otherwise. Never skips.
pub fn python_with(modules: &str, packages: &[&str]) {
    let _g = PIP.lock().unwrap_or_else(|e| e.into_inner());
    let probe = || Command::new("python3").args(["-c", &format!("import {modules}")]).output();
    match probe() {
        Ok(o) if o.status.success() => return,
        Ok(_) => {}
        Err(e) => panic!("python3 is needed by this test: {e}"),
    }
    let mut pip = Command::new("python3");
    pip.args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check"]).args(packages);
    let out = pip.output().expect("python3 -m pip");
    let ok = probe().is_ok_and(|o| o.status.success());
    assert!(
        ok,
        "python3 cannot import {modules}, and `pip install {}` did not help: {}",
        packages.join(" "),
        String::from_utf8_lossy(&out.stderr).trim()
    );
}

/// A 1 kHz real-time stack for `secs` s on its own prefix.
pub fn stack_1khz(tag: &str, secs: &str) -> (String, Child, TempDir) {
    let p = prefix(tag);
    let d = TempDir::new(tag);
    let out = d.join("run");
    let o = out.to_str().unwrap().to_string();
    let child = spawn(&[
        "run",
        "--scenario",
        "paper-1khz",
        "--duration",
        secs,
        "--prefix",
        &p,
        "--trace-every",
        "0",
        "--quiet",
        "--out",
        &o,
    ]);
    (p, child, d)
}

/// Waits (bounded, 40 s) until the stack on `p` has run `t` s of its own time, as its
/// launcher's health message says (`smiarc top --once`); fails with what top last said.
pub fn wait_until_run_time(p: &str, t: f64) {
    let until = Instant::now() + Duration::from_secs(40);
    loop {
        let o = run(&["top", "--prefix", p, "--once", "--json", "--wait", "2"], Duration::from_secs(10));
        if o.status.success() && json(&o)["t_s"].as_f64().unwrap_or(0.0) >= t {
            return;
        }
        assert!(
            Instant::now() < until,
            "the run on {p} did not reach t = {t} s; the last `top --once`: {}, stdout {} stderr {}",
            o.status,
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Columns of a `trace.csv`, by name.
pub fn trace_columns(path: &Path, names: &[&str]) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let idx: Vec<usize> =
        names.iter().map(|n| header.iter().position(|h| h == n).unwrap_or_else(|| panic!("no column {n}"))).collect();
    let mut cols = vec![vec![]; names.len()];
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        for (c, i) in cols.iter_mut().zip(&idx) {
            c.push(f[*i].parse().unwrap());
        }
    }
    cols
}

/// The tracking error once the loop settled after its last disturbance, from `trace.csv`:
/// the time of the last safe stop (a row with `u_applied` = 0 after the first command) or
/// of the last gap in `t` (periods without a row: the stack did not run them), and the
/// max |e| from `settle_s` after it to the end; `None` when less than `min_s` of trace
/// remains after the settling (the disturbance was too close to the end to judge).
pub fn settled_error(trace: &Path, settle_s: f64, min_s: f64) -> (f64, Option<f64>) {
    let c = trace_columns(trace, &["t", "e", "u_applied"]);
    let (t, e, u) = (&c[0], &c[1], &c[2]);
    let h = t.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
    let first_cmd = u.iter().position(|u| *u != 0.0).unwrap_or(0);
    let mut last = t.get(first_cmd).copied().unwrap_or(0.0);
    for i in first_cmd + 1..t.len() {
        if u[i] == 0.0 || t[i] - t[i - 1] > 1.5 * h {
            last = t[i];
        }
    }
    let end = t.last().copied().unwrap_or(0.0);
    let from = last + settle_s;
    if end - from < min_s {
        return (last, None);
    }
    let max = t.iter().zip(e).filter(|(t, _)| **t >= from).map(|(_, e)| e.abs()).fold(0.0, f64::max);
    (last, Some(max))
}

/// A run's tracking: max |e| over the last 2 s below `bound` when the run had no safe stop;
/// after a safe stop that a host stall explains ([`supervision_stall`]: its transient is
/// the host's), below `bound` again from 1 s after the last one ([`settled_error`]). A
/// stop too close to the end to judge the recovery spoils the attempt; a stop the host does
/// not explain, or an error beyond the bound, fails.
pub fn tracks_or_recovers(s: &serde_json::Value, trace: &Path, bound: f64) -> Attempt<()> {
    let last2 = s["max_abs_error_last2s"].as_f64().unwrap_or(f64::NAN);
    if s["safe_stops"] == 0 {
        assert!(last2 < bound, "tracking lost: max |e| last 2 s = {last2} m (bound {bound})");
        return Attempt::Proven(());
    }
    let stall = supervision_stall(s)
        .unwrap_or_else(|| panic!("a safe stop that no host stall explains (the plant's counters): {s}"));
    match settled_error(trace, 1.0, 0.5) {
        (t, Some(e)) => {
            assert!(
                e < bound,
                "not recovered 1 s after the last safe stop (t = {t:.3} s): max |e| {e} m (bound {bound})"
            );
            eprintln!("HOST STALL: {stall}; the last stop at t = {t:.3} s; max |e| from 1 s after it {e:.3e} m");
            Attempt::Proven(())
        }
        (t, None) => {
            Attempt::Spoiled(format!("{stall}; the last at t = {t:.3} s, too close to the end to judge the recovery"))
        }
    }
}

/// [`tracks_or_recovers`] on a run made once: a spoiled judgement is a claim not proven
/// (listed; it fails unless `SMIARC_NOT_PROVEN_OK=1`).
pub fn assert_tracks_or_recovers(claim: &str, s: &serde_json::Value, trace: &Path, bound: f64) {
    let mut once = Some(tracks_or_recovers(s, trace, bound));
    attempts(claim, 1, |_| once.take().expect("one attempt"));
}
