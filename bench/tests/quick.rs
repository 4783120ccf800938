//! CI check that the latency benchmark works: `latency --quick --json` runs the nine cases
//! (four short real-time stack runs included) and the throughput runs, and prints one JSON
//! object with sane percentiles. No timing is asserted. One test function: it spins on
//! both cores and must not overlap other spinning tests.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn quick_mode_reports_the_nine_cases() {
    let pid = std::process::id();
    let out = std::env::temp_dir().join(format!("smiarc-bench-quick-{pid}"));
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    let stderr = std::fs::File::create(out.join("stderr.log")).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_latency"))
        .args(["--quick", "--json", "--prefix", &format!("bench{pid}"), "--out"])
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(stderr)
        .spawn()
        .expect("start the latency binary");
    let mut stdout = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut s).map(|_| s)
    });
    let until = Instant::now() + Duration::from_secs(300);
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        if Instant::now() > until {
            let _ = child.kill();
            let _ = child.wait();
            panic!("latency --quick did not finish within 300 s; see {}", out.join("stderr.log").display());
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let text = reader.join().unwrap().unwrap();
    let log = std::fs::read_to_string(out.join("stderr.log")).unwrap_or_default();
    assert!(status.success(), "latency --quick failed ({status}):\n{log}");
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "stdout must be one JSON object:\n{text}");
    let v: serde_json::Value = serde_json::from_str(lines[0]).expect("stdout is JSON");
    let cases = v["cases"].as_array().expect("cases");
    let names: Vec<&str> = cases.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "stack-spin",
            "iceoryx2-raw",
            "uds",
            "crossbeam",
            "stack-event",
            "cacheline",
            "iceoryx2-paced",
            "stack-default",
            "stack-spin-top"
        ],
        "{log}"
    );
    for c in cases {
        let g = |k: &str| c[k].as_u64().unwrap_or_else(|| panic!("{k} in {c}"));
        assert!(g("round_trips") > 0, "{c}\n{log}");
        assert!(g("p50_ns") <= g("p90_ns") && g("p90_ns") <= g("p99_ns"), "{c}");
        assert!(g("p99_ns") <= g("p999_ns") && g("p999_ns") <= g("p9999_ns") && g("p9999_ns") <= g("max_ns"), "{c}");
        assert!(g("p50_ns") > 0, "{c}");
    }
    // stack-spin-top really had `smiarc top` attached: its monitor read the stack's health
    let runs = v["stack_runs"].as_array().expect("stack_runs");
    let top = runs.iter().find(|r| r["case"] == "stack-spin-top").expect("a stack-spin-top run");
    assert!(top["monitor_received"].as_u64().unwrap_or(0) > 0, "{top}\n{log}");
    assert!(runs.iter().filter(|r| r["case"] == "stack-spin").all(|r| r["monitor_received"].is_null()));
    // simulate recording run.mcap, run.mcap + trace.csv, nothing; the lock-step stack
    assert_eq!(v["throughput"].as_array().map(|a| a.len()), Some(4), "{}", v["throughput_errors"]);
    for f in ["latency.md", "latency.json", "latency.png", "hgrm/stack-spin.hgrm"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let _ = std::fs::remove_dir_all(&out);
}
