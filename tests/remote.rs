//! Issue 13: the identifier on another host, over Zenoh; the 10 kHz loop never on the
//! network. Plant and controller run here (the host's network namespace); the identifier
//! runs in a network namespace of its own, joined by a veth pair, on another iceoryx2
//! prefix, so that nothing can reach it through /dev/shm (which namespaces share): the
//! bounds can only come back over Zenoh. Where a namespace cannot be made the tests fail
//! ([`Netns::required`]; outside CI, `SMIARC_ALLOW_NO_NETNS=1` makes them NOT RUN, listed).
//!
//! Each remote run is judged against a run with a local identifier made in the same test
//! under the same conditions (the host is noisy: ~3 % of each core lost in 50 µs..ms gaps).
//! A run the host spoiled is made again by tests/common/attempts.rs, on the stack's own
//! counters (a supervision stop after a silence beyond the budget; a plant taken for dead
//! that itself woke that late); a failure is never caught.

mod common;
use common::*;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Where the far side runs: a namespace with its veth pair.
struct Far {
    netns: Netns,
    /// The address the stack's bridge listens on (the far side connects to it).
    listen_ip: String,
}

impl Far {
    /// The far side of `test` ([`Netns::required`]: without a namespace the test fails, or
    /// outside CI with `SMIARC_ALLOW_NO_NETNS=1` is NOT RUN and listed).
    fn make(test: &str) -> Option<Far> {
        let n = Netns::required(&format!("{test} (tests/remote.rs)"))?;
        Some(Far { listen_ip: n.host_ip.clone(), netns: n })
    }

    fn command(&self) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.netns.ns, smiarc()]);
        c
    }
}

/// A TCP port for this test process's zenoh listener (free now; unique per call).
fn port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

/// The identifier side: `smiarc zenoh-bridge --side identifier --spawn-identifier` on the
/// far prefix, its folder `out`; killed on drop.
struct FarSide {
    child: Child,
    prefix: String,
}

impl FarSide {
    fn start(far: &Far, stack_prefix: &str, endpoint: &str, out: &std::path::Path) -> FarSide {
        let prefix = format!("{stack_prefix}f");
        let child = far
            .command()
            .args(["zenoh-bridge", "--side", "identifier", "--spawn-identifier", "--prefix", &prefix])
            // the far side stands for another host: here it shares the stack's two cores,
            // where a SCHED_FIFO identifier (and a debug build's cost) took the plant's
            // core past its real-time budget (RT throttling: the plant woke 118 ms late at
            // p99, the launcher lost 73 % of the telemetry)
            .args(["--identifier-rt-priority", "0"])
            .args(["--stack-prefix", stack_prefix, "--zenoh-connect", endpoint, "--wait-s", "30"])
            .args(["--out", out.to_str().unwrap()])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(out.with_extension("log")).unwrap())
            .spawn()
            .expect("start the identifier side");
        FarSide { child, prefix }
    }

    /// Waits (bounded) for its end; its exit status.
    fn wait(&mut self) -> Option<std::process::ExitStatus> {
        let until = Instant::now() + Duration::from_secs(15);
        while Instant::now() < until {
            if let Ok(Some(st)) = self.child.try_wait() {
                return Some(st);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }
}

impl Drop for FarSide {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        kill_prefix(&self.prefix);
        let _ = Command::new(smiarc()).args(["cleanup", "--prefix", &self.prefix]).output();
    }
}

/// `smiarc run` of the paper scenario for `secs` (realtime unless `mode` says otherwise),
/// with `extra` arguments; started, not waited for.
fn start_run(p: &str, out: &std::path::Path, secs: &str, mode: &str, extra: &[&str]) -> Child {
    let mut a = vec!["run", "--duration", secs, "--mode", mode, "--prefix", p, "--out", out.to_str().unwrap()];
    a.extend(["--json", "--trace-every", "10", "--quiet"]);
    a.extend(extra);
    spawn(&a)
}

/// The run's summary, and whether it ended with exit 0 (a failed run still writes one).
fn finish_run(child: Child, what: &str) -> (bool, serde_json::Value) {
    let o = wait_output(child, Duration::from_secs(80), &["run", what]);
    if !o.status.success() {
        eprintln!("{what}: the run failed: {}", String::from_utf8_lossy(&o.stderr));
    }
    let j = serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null);
    (o.status.success(), j)
}

/// A run with a local identifier (the baseline).
fn local_run(tag: &str, secs: &str, mode: &str) -> (bool, serde_json::Value) {
    let p = prefix(tag);
    let _r = Reaper(p.clone());
    let d = TempDir::new(tag);
    finish_run(start_run(&p, &d.join("run"), secs, mode, &[]), tag)
}

/// A run with the identifier on the far side; `during` runs while it goes (fault
/// injection). Returns the summary and the identifier side's report.
fn remote_run(
    far: &Far,
    tag: &str,
    secs: &str,
    mode: &str,
    during: impl FnOnce(&str, &str, &mut FarSide),
) -> (bool, serde_json::Value, serde_json::Value) {
    let p = prefix(tag);
    let _r = Reaper(p.clone());
    let d = TempDir::new(tag);
    let endpoint = format!("tcp/{}:{}", far.listen_ip, port());
    let child = start_run(&p, &d.join("run"), secs, mode, &["--remote", "--zenoh-listen", &endpoint]);
    let mut fs = FarSide::start(far, &p, &endpoint, &d.join("far"));
    // the stack has no identifier process of its own: its bounds can only come over zenoh
    assert!(wait_for_file(&d.join("run").join("run.mcap"), Duration::from_secs(40)), "{tag}: the run did not start");
    assert!(pids_of(&p, "identifier").is_empty(), "{tag}: a local identifier runs on the stack's prefix");
    assert_eq!(pids_of(&p, "zenoh-bridge").len(), 1, "{tag}: no stack-side bridge");
    // a panic here (the fault could not be injected) fails the test: never caught
    during(&p, &endpoint, &mut fs);
    let (ok, s) = finish_run(child, tag);
    let st = fs.wait();
    assert!(st.is_some_and(|s| s.success()), "{tag}: the identifier side ended with {st:?}");
    let far_rep = read_json(&d.join("far").join("bridge-identifier.json"));
    (ok, s, far_rep)
}

/// The controller's `--dead-s` in these runs (its default): a plant silent that long is
/// taken for dead.
const DEAD_S: f64 = 2.0;

/// A failed run that the host spoiled: the controller took the plant for dead and the plant
/// itself woke that late ([`plant_stale_stall`]). Any other failure is the stack's.
fn spoiled_by_a_stale_plant(ok: bool, s: &serde_json::Value) -> Option<String> {
    (!ok).then(|| plant_stale_stall(s, DEAD_S)).flatten()
}

fn f(s: &serde_json::Value, k: &str) -> f64 {
    s[k].as_f64().unwrap_or_else(|| panic!("no {k} in {s}"))
}

fn n(s: &serde_json::Value, k: &str) -> u64 {
    s[k].as_u64().unwrap_or_else(|| panic!("no {k} in {s}"))
}

/// What every remote run must show: the bounds came over zenoh, in step with the samples.
fn assert_over_zenoh(s: &serde_json::Value, far: &serde_json::Value) {
    let r = &s["remote"];
    assert_eq!(r["side"], "stack", "no bridge report in the summary: {s}");
    assert_eq!(r["peer_seen"], true, "{r}");
    assert_eq!(r["identifier_report_received"], true, "{r}");
    let c = &r["counters"];
    let published = n(s, "samples_published");
    // every sample accounted for: sent over zenoh, or counted lost before the bridge (its
    // iceoryx2 input overflowed) or dropped by it (its send queue full); none silently
    let (lost, dropped) = (n(c, "samples_lost"), n(c, "samples_dropped"));
    assert_eq!(n(c, "samples_out") + lost + dropped, published, "samples sent over zenoh: {c}");
    assert!(n(c, "batches") >= published / 200, "fewer batches than SMI instants: {c}");
    // every β accounted for: forwarded to the controller, or a gap in their sequence
    // numbers counted (a β lost in an outage is superseded by the next: they only shrink)
    if lost + dropped == 0 && n(s, "samples_lost_identifier") == 0 {
        assert!(n(c, "bounds_out") + n(c, "bounds_lost") >= published / 200 - 5, "bounds from the far side: {c}");
    }
    assert!(n(c, "bounds_out") >= 1, "no bounds came back over zenoh: {c}");
    assert_eq!(n(c, "foreign_run"), 0, "{c}");
    assert_eq!(n(&far["counters"], "identifier_starts"), 1, "{far}");
    assert!(far["prefix"].as_str().unwrap().ends_with('f'), "the far side is not on a prefix of its own: {far}");
    assert_eq!(s["exit_codes"]["identifier"], serde_json::Value::Null, "a local identifier ran: {s}");
    // the latency figure, on the stack host's clock alone
    let lat = &s["latency_ns"]["bounds"];
    // every β forwarded reached the controller (timed, or too old to time) or was
    // overwritten in its buffer by newer ones (a burst after a Zenoh delay; counted)
    let got = n(lat, "count") + n(s, "bounds_untimed") + n(s, "bounds_seq_gaps");
    assert!(
        got >= n(c, "bounds_out") / 2,
        "bounds timed: {lat}, untimed {}, gaps {}: {c}",
        s["bounds_untimed"],
        s["bounds_seq_gaps"]
    );
    assert!(n(lat, "p50") > 0 && n(lat, "p99") >= n(lat, "p50"), "{lat}");
}

/// Remote watching: from the far side, `smiarc top --zenoh-connect … --once --json` lists
/// the stack and gives its snapshot. `Err`: top saw no stack (its stderr), judged once the
/// run's summary is there ([`starved_launcher`]); anything else it shows wrong fails.
fn watch_over_zenoh(far: &Far, p: &str, endpoint: &str) -> Result<(), String> {
    let mut c = far.command();
    c.args(["top", "--zenoh-connect", endpoint, "--once", "--json", "--wait", "5"]);
    let o = wait_output(
        c.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap(),
        Duration::from_secs(20),
        &["top"],
    );
    if !o.status.success() {
        return Err(String::from_utf8_lossy(&o.stderr).trim().to_string());
    }
    let v = json(&o);
    assert_eq!(v["transport"], "zenoh", "{v}");
    assert!(v["stacks"].as_array().unwrap().iter().any(|x| x == p), "{p} not listed: {v}");
    assert_eq!(v["snapshots"][p]["prefix"], p, "{v}");
    eprintln!("top over zenoh lists {}", v["stacks"]);
    Ok(())
}

fn ms(lat: &serde_json::Value, k: &str) -> f64 {
    n(lat, k) as f64 / 1e6
}

/// A run whose launcher the host starved, by its own counters: more than a tenth of the
/// telemetry lost (`telemetry_lost` of `samples_published`), so it could not tell a
/// monitor where the run was.
fn starved_launcher(s: &serde_json::Value) -> Option<String> {
    let (lost, published) = (n(s, "telemetry_lost"), n(s, "samples_published"));
    (lost * 10 > published).then(|| format!("the launcher lost {lost} of {published} telemetry messages (> 1/10)"))
}

#[test]
fn a_remote_identifier_tracks_as_a_local_one() {
    let _g = spin_lock();
    let claim = "a remote identifier tracks as a local one, ≤ 1.5× (tests/remote.rs)";
    let Some(far) = Far::make(claim) else { return };
    // a pair with a run the host spoiled (a supervision stop after a silence beyond the
    // budget, or a plant stale because it woke that late) measured the host, not the link;
    // at most three pairs; any other failure of either run fails the test
    attempts(claim, 3, |attempt| {
        let (ok0, base) = local_run(&format!("rmb{attempt}"), "10", "realtime");
        let mut watched = Ok(());
        let (ok, s, far_rep) = remote_run(&far, &format!("rmr{attempt}"), "10", "realtime", |p, endpoint, _| {
            watched = watch_over_zenoh(&far, p, endpoint)
        });
        print_pair(attempt, ok, &s, ok0, &base);
        if let Err(top) = watched {
            let why = starved_launcher(&s).unwrap_or_else(|| panic!("top over zenoh: {top}\nthe run: {s}"));
            return Attempt::Spoiled(format!("top over zenoh saw no stack ({top}): {why}"));
        }
        for (run, ok, r) in [("remote", ok, &s), ("local", ok0, &base)] {
            if let Some(why) = spoiled_by_a_stale_plant(ok, r) {
                return Attempt::Spoiled(format!("the {run} run: {why}"));
            }
            assert!(ok && r["status"] == "ok", "the {run} run failed: {r}");
            if let Some(why) = supervision_stall(r) {
                return Attempt::Spoiled(format!("the {run} run: {why}"));
            }
            assert_eq!(r["safe_stops"], 0, "the {run} run: a safe stop no host stall explains: {r}");
        }
        // the bounds came over zenoh, every sample accounted for, and θ never left ρ̂
        assert_over_zenoh(&s, &far_rep);
        assert_eq!(s["theta_inside_bounds_always"], true, "θ left ρ̂: {s}");
        // in real time a batch closes after 5 ms (50 samples) at the latest
        let c = &s["remote"]["counters"];
        assert!(n(c, "batches") * 60 >= n(c, "samples_out"), "batches of more than 60 samples: {c}");
        let (e, e0) = (f(&s, "max_abs_error_last2s"), f(&base, "max_abs_error_last2s"));
        assert!(e <= 1.5 * e0, "remote tracking (max |e| last 2 s) {e:.3e} m > 1.5× the local run's {e0:.3e} m");
        Attempt::Proven(())
    });
}

/// What a pair of runs measured, on stderr.
fn print_pair(attempt: u32, ok: bool, s: &serde_json::Value, ok0: bool, base: &serde_json::Value) {
    let c = &s["remote"]["counters"];
    let lat = |r: &serde_json::Value, k: &str| r["latency_ns"]["bounds"][k].as_u64().unwrap_or(0) as f64 / 1e6;
    eprintln!(
        "veth attempt {attempt}: remote {} (max |e| last 2 s {} m, {} safe stops), local {} ({} m, {} safe stops); bounds latency p50/p99 remote {:.2}/{:.2} ms, local {:.2}/{:.2} ms; samples lost {} (bridge input {}, dropped {}); bridge: longest pass {} ms ({} slow passes, preempted {} / blocked {} times in them), longest zenoh put {} ms",
        if ok { "ok" } else { "FAILED" },
        s["max_abs_error_last2s"],
        s["safe_stops"],
        if ok0 { "ok" } else { "FAILED" },
        base["max_abs_error_last2s"],
        base["safe_stops"],
        lat(s, "p50"),
        lat(s, "p99"),
        lat(base, "p50"),
        lat(base, "p99"),
        s["samples_lost_identifier"],
        c["samples_lost"],
        c["samples_dropped"],
        c["longest_pass_ms"],
        c["slow_passes"],
        c["slow_pass_preempted"],
        c["slow_pass_blocked"],
        c["longest_put_ms"],
    );
}

/// In lock-step mode the controller waits for each β at its SMI instant, so a run is
/// deterministic: over zenoh the run must be the local run, bounds and all, to the bit.
#[test]
fn remote_bounds_equal_the_local_runs_when_no_sample_is_lost() {
    let _g = spin_lock();
    let Some(far) = Far::make("remote bounds equal the local run's in lock-step") else { return };
    let (ok0, base) = local_run("rml", "10", "lockstep");
    assert!(ok0, "the local lock-step run failed: {base}");
    let (ok, s, far_rep) = remote_run(&far, "rmlr", "10", "lockstep", |_, _, _| {});
    assert!(ok, "the remote lock-step run failed: {s}");
    assert_over_zenoh(&s, &far_rep);
    assert_eq!(n(&s, "samples_lost"), 0, "{s}");
    assert_eq!(n(&s["remote"]["counters"], "bounds_lost"), 0, "lock-step waits for every β: {s}");
    assert_eq!(s["beta_final"], base["beta_final"], "final β over zenoh differs from the local run's");
    assert_eq!(s["bounds_final"], base["bounds_final"], "final ρ̂ differs");
    assert_eq!(s["max_abs_error"], base["max_abs_error"], "the trajectory differs");
    let lat = &s["latency_ns"]["bounds"];
    eprintln!(
        "lock-step over zenoh: β_final equal to the local run's; bounds latency p50/p99 {:.2}/{:.2} ms (local {:.2}/{:.2} ms)",
        n(lat, "p50") as f64 / 1e6,
        n(lat, "p99") as f64 / 1e6,
        n(&base["latency_ns"]["bounds"], "p50") as f64 / 1e6,
        n(&base["latency_ns"]["bounds"], "p99") as f64 / 1e6,
    );
}

#[test]
fn a_link_down_for_a_second_is_held_reported_and_rejoined() {
    let _g = spin_lock();
    let claim = "a link down for a second is held, reported and rejoined (tests/remote.rs)";
    let Some(far) = Far::make(claim) else { return };
    // a run the host spoiled (the plant stale because it woke that late) measured the host,
    // not the link: at most two runs
    attempts(claim, 2, |attempt| {
        let (ok, s, far_rep) = link_down_run(&far, &format!("rmd{attempt}"));
        if let Some(why) = spoiled_by_a_stale_plant(ok, &s) {
            return Attempt::Spoiled(why);
        }
        assert_link_down_run(ok, &s, &far_rep);
        Attempt::Proven(())
    });
}

/// A 10 s real-time run with the link down for 1 s from t = 4 s.
fn link_down_run(far: &Far, tag: &str) -> (bool, serde_json::Value, serde_json::Value) {
    remote_run(far, tag, "10", "realtime", |p, _, _| {
        wait_until_run_time(p, 4.0);
        netns::ip(&["link", "set", &far.netns.veth, "down"]).unwrap();
        std::thread::sleep(Duration::from_secs(1));
        netns::ip(&["link", "set", &far.netns.veth, "up"]).unwrap();
    })
}

/// What the link-down run must show: completed, outage reported, ρ̂ held, losses counted,
/// the identifier back.
fn assert_link_down_run(ok: bool, s: &serde_json::Value, far_rep: &serde_json::Value) {
    assert!(ok, "the run with the link down for 1 s did not complete with exit 0: {s}");
    assert_eq!(s["status"], "ok", "{s}");
    assert_over_zenoh(s, far_rep);
    let events = s["events"].to_string();
    assert!(events.contains("link down"), "the outage is not in events: {events}");
    assert!(events.contains("link up after"), "the link's return is not in events: {events}");
    // ρ̂ held: the controller saw the bounds go stale, and θ stayed inside ρ̂
    assert!(n(s, "identifier_lost_events") >= 1, "the controller never held ρ̂: {s}");
    assert_eq!(s["theta_inside_bounds_always"], true, "{s}");
    // samples lost on the way are counted, and each gap restarted the identifier's filters
    let lost = n(s, "samples_lost_identifier");
    let lost_link = n(&s["remote"]["far"]["counters"], "samples_lost");
    assert!(lost >= lost_link, "the identifier counted {lost}, the link {lost_link}: {s}");
    if lost > 0 {
        assert!(n(s, "filter_restarts") >= 1, "{lost} samples lost without a filter restart: {s}");
    }
    // the identifier rejoined: its bounds reached the controller up to the end of the run
    let c = &s["remote"]["counters"];
    let steps = n(s, "samples_published");
    assert!(n(c, "last_bounds_k") + 2 * 200 >= steps, "no bounds after the outage: {c}");
    assert!(n(c, "link_outages") >= 1 && f(c, "longest_outage_ms") >= 700.0, "{c}");
    eprintln!(
        "veth: link down 1 s: outage {:.0} ms seen, {lost} samples lost ({lost_link} on the link), {} filter restarts, {} bounds lost, max |e| last 2 s {:.3e} m; bounds latency p50/p99 {:.2}/{:.2} ms",
        f(c, "longest_outage_ms"),
        n(s, "filter_restarts"),
        n(c, "bounds_lost"),
        f(s, "max_abs_error_last2s"),
        ms(&s["latency_ns"]["bounds"], "p50"),
        ms(&s["latency_ns"]["bounds"], "p99"),
    );
}

/// The link's other two faults in one real-time run: a peer of a foreign run on the same
/// keys (a second identifier-side bridge told another run id), and the remote identifier
/// killed at t ≈ 4 s. Each is reported in `events`, the foreign peer's messages are
/// counted and ignored, the identifier is started again by its bridge and its bounds
/// reach the controller again, and the run completes.
#[test]
fn a_foreign_peer_and_a_killed_remote_identifier_are_reported() {
    let _g = spin_lock();
    let claim = "a foreign peer and a killed remote identifier are reported (tests/remote.rs)";
    let Some(far) = Far::make(claim) else { return };
    let Some((ok, s, far_rep)) = foreign_and_kill_run(&far, claim) else { return };
    assert!(ok, "the run did not complete with exit 0: {s}");
    let events = s["events"].to_string();
    assert!(events.contains("a peer with a foreign run id 4242"), "the foreign peer is not in events: {events}");
    assert!(n(&s["remote"]["counters"], "foreign_run") > 0, "{}", s["remote"]);
    assert!(events.contains("identifier exited") && events.contains("started again"), "no restart in events: {events}");
    assert_eq!(n(&far_rep["counters"], "identifier_starts"), 2, "{far_rep}");
    assert_eq!(s["theta_inside_bounds_always"], true, "{s}");
    let c = &s["remote"]["counters"];
    // the restarted identifier's bounds reached the stack: β of a sample after t = 6 s (the
    // kill was at ~4 s); how close to the end depends on the far side's share of the cores
    assert!(n(c, "last_bounds_k") > 60_000, "no bounds after the restart: {c}");
    eprintln!(
        "veth: foreign peer: {} messages ignored; identifier killed and restarted ({} starts); {} filter restarts, max |e| last 2 s {:.3e} m",
        n(c, "foreign_run"),
        n(&far_rep["counters"], "identifier_starts"),
        n(&s, "filter_restarts"),
        f(&s, "max_abs_error_last2s"),
    );
}

/// The run of the test above: a foreign peer from the start, the remote identifier killed
/// at t ≈ 4 s. A run the host spoiled (a stale plant that woke that late) is made once more.
fn foreign_and_kill_run(far: &Far, claim: &str) -> Option<(bool, serde_json::Value, serde_json::Value)> {
    attempts(claim, 2, |attempt| {
        let r = remote_run(far, &format!("rmk{attempt}"), "10", "realtime", |p, endpoint, fs| {
            let foreign = foreign_peer(far, p, endpoint);
            wait_until_run_time(p, 4.0);
            let pids = pids_of(&fs.prefix, "identifier");
            assert_eq!(pids.len(), 1, "no remote identifier on {}", fs.prefix);
            // SAFETY: plain kill(2) of a process this test's far side started.
            unsafe { libc::kill(pids[0], libc::SIGKILL) };
            wait_until_run_time(p, 6.0);
            drop(foreign);
            let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("{p}g-foreign")));
        });
        match spoiled_by_a_stale_plant(r.0, &r.1) {
            Some(why) => Attempt::Spoiled(why),
            None => Attempt::Proven(r),
        }
    })
}

/// A second identifier-side bridge on the stack's keys that serves another run (id 4242),
/// without an identifier; killed on drop.
fn foreign_peer(far: &Far, stack_prefix: &str, endpoint: &str) -> FarSide {
    let prefix = format!("{stack_prefix}g");
    let out = std::env::temp_dir().join(format!("{prefix}-foreign"));
    let child = far
        .command()
        .args(["zenoh-bridge", "--side", "identifier", "--prefix", &prefix, "--run-id", "4242"])
        .args(["--stack-prefix", stack_prefix, "--zenoh-connect", endpoint, "--wait-s", "10"])
        .args(["--out", out.to_str().unwrap()])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start the foreign peer");
    FarSide { child, prefix }
}

/// Issue 32, item 12: `--remote` with no identifier on the far side says what it waited
/// for (the identifier over Zenoh), the endpoint the bridge used, and what to start there.
#[test]
fn item_12_remote_without_identifier_says_what_it_waited_for() {
    let _g = spin_lock();
    let p = prefix("i32_12r");
    let _r = Reaper(p.clone());
    let d = TempDir::new("i32-12r");
    let endpoint = format!("tcp/127.0.0.1:{}", port());
    let args = ["run", "--remote", "--zenoh-listen", &endpoint, "--peer-timeout", "3", "--duration", "1", "--quiet"];
    let out = run(
        &[&args[..], &["--prefix", &p, "--out", d.join("run").to_str().unwrap()]].concat(),
        Duration::from_secs(60),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("identifier not ready within 3 s: no identifier answered over Zenoh"), "{err}");
    assert!(err.contains(&format!("the stack-side bridge listened on {endpoint}")), "{err}");
    let far = format!("smiarc zenoh-bridge --side identifier --spawn-identifier --stack-prefix {p} --prefix {p}-id --zenoh-connect {endpoint}");
    assert!(err.contains(&far), "{err}");
}

/// Item 14: `run --remote` with no identifier on the far side fails at its start (the
/// identifier never ready) and leaves nothing of the prefix in shared memory.
#[test]
fn item_14_a_remote_run_without_an_identifier_leaves_no_shared_memory() {
    let _g = spin_lock();
    let p = prefix("item14_noid");
    let _r = Reaper(p.clone());
    let d = TempDir::new("item14_noid");
    let endpoint = format!("tcp/127.0.0.1:{}", port());
    let o = d.join("run");
    let args = ["run", "--remote", "--zenoh-listen", &endpoint, "--peer-timeout", "3", "--prefix", &p, "--quiet"];
    let out = run(&[&args[..], &["--out", o.to_str().unwrap()]].concat(), Duration::from_secs(60));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("identifier"), "{err}");
    assert!(wait_no_processes(&p, Duration::from_secs(10)).is_some(), "processes of {p} left");
    assert_eq!(leftovers_of(&p), Vec::<String>::new(), "{err}");
}

/// Item 14: the identifier host (`zenoh-bridge --side identifier --spawn-identifier`)
/// removes its local prefix after a normal run.
#[test]
fn item_14_the_identifier_host_removes_its_prefix_after_a_run() {
    let _g = spin_lock();
    let Some(far) = Far::make("the identifier host removes its prefix after a run") else { return };
    let p = prefix("item14_host");
    let _r = Reaper(p.clone());
    let d = TempDir::new("item14_host");
    let endpoint = format!("tcp/{}:{}", far.listen_ip, port());
    let child = start_run(&p, &d.join("run"), "2", "lockstep", &["--remote", "--zenoh-listen", &endpoint]);
    let mut fs = FarSide::start(&far, &p, &endpoint, &d.join("far"));
    let (ok, s) = finish_run(child, "item14_host");
    assert!(ok, "the remote run failed: {s}");
    let st = fs.wait();
    assert!(st.is_some_and(|s| s.success()), "the identifier side ended with {st:?}");
    // before FarSide's drop, which cleans up after a failed test
    assert_eq!(leftovers_of(&fs.prefix), Vec::<String>::new(), "the identifier host's prefix {}", fs.prefix);
    assert_eq!(leftovers_of(&p), Vec::<String>::new(), "the stack's prefix");
}
