//! run.mcap (issue 12) and the disk use of a default run (issue 17, item 17), through the
//! CLI. The MCAP file is read back by an independent reader, the `mcap` package from PyPI
//! with its protobuf support (`.ci/run` installs both): a missing package is a failure,
//! never a skip.

mod common;
use common::*;
use std::path::Path;
use std::time::Duration;

/// Bytes under `dir`, recursively.
fn folder_bytes(dir: &Path) -> u64 {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| {
            let m = e.metadata().unwrap();
            if m.is_dir() {
                folder_bytes(&e.path())
            } else {
                m.len()
            }
        })
        .sum()
}

/// Runs tests/python/check_mcap.py on a run folder; panics with its message on failure.
fn check_with_python(dir: &Path, kind: &str) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/check_mcap.py");
    python_with("mcap, mcap_protobuf", &["mcap", "mcap-protobuf-support"]);
    let out = std::process::Command::new("python3").arg(&script).arg(dir).arg(kind).output().unwrap();
    assert!(out.status.success(), "{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    eprint!("{}", String::from_utf8_lossy(&out.stdout));
}

#[test]
fn simulate_mcap_reads_back_with_the_python_mcap_package_row_by_row() {
    let d = TempDir::new("mcap-py-sim");
    let dir = d.join("sim");
    let out = run(
        &["simulate", "--duration", "2", "--csv", "--quiet", "--json", "--out", dir.to_str().unwrap()],
        Duration::from_secs(120),
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(json(&out)["trace_rows"], 20_000);
    check_with_python(&dir, "simulate");
}

/// A real-time stack run (the launcher records; samples and commands rebuilt from the
/// telemetry), with its process status channel. (Lock-step equals `simulate` bit for bit:
/// tests/stack.rs.)
#[test]
fn stack_run_mcap_reads_back_with_the_python_mcap_package_row_by_row() {
    let _g = spin_lock();
    let p = prefix("mcappy");
    let _r = Reaper(p.clone());
    let d = TempDir::new("mcap-py-run");
    let dir = d.join("rt");
    let args = ["run", "--duration", "2", "--csv", "--quiet", "--json", "--prefix", &p];
    let out = run(&[&args[..], &["--out", dir.to_str().unwrap()]].concat(), Duration::from_secs(120));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(json(&out)["trace_rows"].as_u64().unwrap() > 10_000, "{}", json(&out));
    check_with_python(&dir, "run");
}

/// Item 17: a default `simulate` of the paper scenario (20 s at 10 kHz) wrote 96 MB (a
/// full-rate trace.csv) and `compare` 287 MB; by default they now record run.mcap (36.9
/// MB and 132 MB measured), and figures are still drawn. `--csv` still writes the
/// full-rate CSV.
#[test]
fn default_runs_record_compactly_and_csv_is_a_choice() {
    let _g = spin_lock(); // a busy core: not next to a stack test
    let d = TempDir::new("disk-use");
    let sim = d.join("sim");
    let out = run(&["simulate", "--quiet", "--json", "--out", sim.to_str().unwrap()], Duration::from_secs(300));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = json(&out);
    assert_eq!(s["trace_rows"], 200_000);
    assert!(!sim.join("trace.csv").exists(), "the CSV is opt-in");
    for f in ["run.mcap", "summary.json", "fig1.png", "fig2.png"] {
        assert!(sim.join(f).is_file(), "{f} missing");
    }
    let bytes = folder_bytes(&sim);
    eprintln!("simulate, default: {:.1} MB", bytes as f64 / 1e6);
    assert!(bytes < 48_000_000, "a default simulate wrote {bytes} bytes (was 96 MB with the CSV)");

    let cmp = d.join("cmp");
    let out = run(&["compare", "--quiet", "--out", cmp.to_str().unwrap()], Duration::from_secs(600));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = folder_bytes(&cmp);
    eprintln!("compare, default: {:.1} MB", bytes as f64 / 1e6);
    assert!(bytes < 160_000_000, "a default compare wrote {bytes} bytes (was 287 MB)");
    assert!(cmp.join("overlay.png").is_file() && cmp.join("pid/fig1.png").is_file());
    assert!(!cmp.join("smi-arc/trace.csv").exists());

    // --csv: the full-rate CSV as before (header + one row per period), beside run.mcap;
    // the same trace hash as without it (the hash is of the values, not of a file)
    let csv = d.join("csv");
    let out = run(
        &["simulate", "--duration", "2", "--csv", "--quiet", "--json", "--out", csv.to_str().unwrap()],
        Duration::from_secs(120),
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(csv.join("trace.csv")).unwrap();
    assert_eq!(text.lines().count(), 20_001);
    assert!(text.starts_with("t,x,xdot,x_d,e,u,theta_hat_M"), "{}", &text[..80]);
    let plain = d.join("plain");
    let out2 = run(
        &["simulate", "--duration", "2", "--quiet", "--json", "--out", plain.to_str().unwrap()],
        Duration::from_secs(120),
    );
    assert_eq!(json(&out)["trace_sha256"], json(&out2)["trace_sha256"]);

    // without run.mcap the figures come from trace.csv
    let only_csv = d.join("only-csv");
    let out = run(
        &["simulate", "--duration", "0.5", "--csv", "--no-mcap", "--quiet", "--out", only_csv.to_str().unwrap()],
        Duration::from_secs(120),
    );
    assert!(out.status.success() && out.stderr.is_empty(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(!only_csv.join("run.mcap").exists() && only_csv.join("fig1.png").is_file());
}
