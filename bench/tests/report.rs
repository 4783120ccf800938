//! Issue 32 item 13, through the `latency` binary: its report names the command line that
//! was run (its argv), `--quick`'s 1 s throughput runs are reported as not judged against
//! the ≥ 300× target (not as missed), and `--help` lists every case a default run runs.
//! The run is one transport case and the quick throughput runs (a few seconds); no timing
//! is asserted.

use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs `latency ARGS` with a bound (killed and failed after `timeout`).
fn latency(args: &[&str], timeout: Duration) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_latency"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the latency binary");
    let until = Instant::now() + timeout;
    while child.try_wait().expect("wait for latency").is_none() {
        if Instant::now() > until {
            let _ = child.kill();
            let out = child.wait_with_output().expect("latency's output");
            panic!("latency {args:?} did not finish within {timeout:?}: {}", String::from_utf8_lossy(&out.stderr));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().expect("latency's output")
}

/// A fresh folder, removed on drop.
struct TempDir(std::path::PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn item_13_latency_report_names_the_real_command_and_does_not_judge_quick_throughput() {
    let pid = std::process::id();
    let dir = TempDir(std::env::temp_dir().join(format!("smiarc-bench-report-{pid}")));
    let _ = std::fs::remove_dir_all(&dir.0);
    let out_dir = dir.0.join("out dir"); // a space: the command line must quote it
    let prefix = format!("benchrep{pid}");
    let out_s = out_dir.to_str().expect("a UTF-8 temp dir");
    let args = ["--quick", "--cases", "crossbeam", "--prefix", &prefix, "--out", out_s];
    let out = latency(&args, Duration::from_secs(240));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "latency failed: {stderr}");

    let md = std::fs::read_to_string(out_dir.join("latency.md")).expect("latency.md");
    let exe = env!("CARGO_BIN_EXE_latency");
    let want = format!("Command: `{exe} --quick --cases crossbeam --prefix {prefix} --out '{out_s}'`");
    assert!(md.contains(&want), "latency.md does not name the command that ran ({want}):\n{md}");
    assert!(!md.contains("cargo run"), "{md}");

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("latency.json")).expect("latency.json")).unwrap();
    let mut argv = vec![exe];
    argv.extend(args);
    assert_eq!(json["command"], serde_json::json!(argv));
    let runs = json["throughput"].as_array().expect("throughput");
    let simulate: Vec<&serde_json::Value> =
        runs.iter().filter(|r| r["what"].as_str().is_some_and(|w| w.starts_with("simulate"))).collect();
    assert_eq!(simulate.len(), 3, "{}\n{stderr}", json["throughput_errors"]);
    for r in simulate {
        assert_eq!(r["simulated_s"], 1.0, "{r}");
        assert_eq!(r["target"], "not_judged", "{r}");
    }
    let table: Vec<&str> = md.lines().filter(|l| l.starts_with("| simulate")).collect();
    assert_eq!(table.len(), 3, "{md}");
    for row in table {
        assert!(row.contains("not judged: too short a run") && !row.contains("missed"), "{row}");
    }
    assert!(out_dir.join("latency.png").is_file());
}

#[test]
fn item_13_latency_help_lists_the_cases_a_default_run_runs() {
    let out = latency(&["--help"], Duration::from_secs(30));
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    let cases = [
        "stack-spin",
        "iceoryx2-raw",
        "uds",
        "crossbeam",
        "stack-event",
        "cacheline",
        "iceoryx2-paced",
        "stack-default",
        "stack-spin-top",
    ];
    let line = help.lines().find(|l| l.trim_start().starts_with("--cases")).unwrap_or_else(|| panic!("{help}"));
    let default = line.split("Analysis variants").next().unwrap_or(line);
    assert!(default.contains(&format!("all {} of a default run", cases.len())), "{line}");
    for c in cases {
        assert!(default.split([' ', ',', ')', ':']).any(|w| w == c), "`{c}` missing from the default cases: {line}");
    }
    assert!(!help.contains("the seven"), "{help}");
}
