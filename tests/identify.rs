//! `smiarc identify` (issue 7, item 5): the identifier run offline on a recorded trace.
//! Acceptance: on a full-rate trace of a `simulate` run it reproduces that run's final β
//! (`summary.json` `beta_final`) — here exactly, since the trace's floats round-trip.

use smiarc::identify::{identify, ColumnMap, IdentifyError, IdentifyOptions, UTiming};
use smiarc::record::Recording;
use smiarc::simulate::simulate;
use smiarc_contract::load_scenario;
use smiarc_controller::ControllerKind;
use std::path::PathBuf;

struct Dir(PathBuf);
impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
fn tempdir(tag: &str) -> Dir {
    let d = std::env::temp_dir().join(format!("smiarc-identify-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    Dir(d)
}

fn close(a: &[f64], b: &[f64], rel: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= rel * (x.abs().max(y.abs()).max(1e-12)))
}

#[test]
fn identify_on_a_full_rate_simulate_trace_reproduces_beta_final() {
    let sc = load_scenario("paper", &["duration_s=2".to_string()]).unwrap();
    let d = tempdir("sim");
    let s = simulate(&sc, ControllerKind::SmiArc, &d.0, &Recording::every(1).with_csv()).unwrap();
    let rep = identify(&d.0.join("trace.csv"), &sc, &IdentifyOptions::default()).unwrap();
    assert_eq!(rep.format, "stack-trace");
    assert_eq!(rep.rows, s.steps);
    assert_eq!(rep.samples_missing, 0);
    assert_eq!(rep.obe_updates, s.obe_updates);
    assert_eq!(rep.obe_skipped, s.obe_skipped);
    // bit for bit (the summary's β and the one recomputed from the trace)
    assert_eq!(rep.beta_final.lower, s.beta_final.lower, "β_l");
    assert_eq!(rep.beta_final.upper, s.beta_final.upper, "β_u");
    // the same from the run's run.mcap, and from the run folder (which reads run.mcap)
    for input in [d.0.join("run.mcap"), d.0.clone()] {
        let m = identify(&input, &sc, &IdentifyOptions::default()).unwrap();
        assert_eq!(m.format, "stack-trace", "{}", input.display());
        assert_eq!(m.rows, s.steps);
        assert_eq!((m.obe_updates, m.obe_skipped), (s.obe_updates, s.obe_skipped));
        assert_eq!(m.beta_final, rep.beta_final, "{}", input.display());
    }
    // and the bounds did shrink (the run identified something)
    let w: Vec<f64> = rep.beta_final.widths();
    let w0: Vec<f64> = rep.beta_initial.widths();
    assert!(w[0] < 0.5 * w0[0], "width of M {} of initial {}", w[0], w0[0]);
    // the CLI gives the same numbers in its JSON
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_smiarc"))
        .args([
            "identify",
            d.0.join("trace.csv").to_str().unwrap(),
            "--set",
            "duration_s=2",
            "--json",
            "--every",
            "10",
            "--plot",
            d.0.join("beta.png").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let png = std::fs::read(d.0.join("beta.png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG", "a Fig. 2-style PNG");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let lower: Vec<f64> = v["beta_final"]["lower"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(lower, s.beta_final.lower);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.0.join("summary.json")).unwrap()).unwrap();
    assert_eq!(v["beta_final"], summary["beta_final"]);
    // SMI steps at samples 200, 400, …, 19 800 (2 s at T = 20 ms: 99 steps; the first
    // update is at k = 1); kept: steps 1, 11, …, 91 and the last
    assert_eq!(v["smi_steps"].as_u64(), Some(99));
    assert_eq!(v["history"].as_array().unwrap().len(), 11);
}

#[test]
fn a_plain_csv_with_a_column_map_gives_the_same_bounds_and_position_only_is_close() {
    let sc = load_scenario("paper", &["duration_s=2".to_string()]).unwrap();
    let d = tempdir("csv");
    let s = simulate(&sc, ControllerKind::SmiArc, &d.0, &Recording::every(1).with_csv()).unwrap();
    // rewrite the trace as a logger would: other column names and order, the force that
    // was held over the interval ending at each sample
    let text = std::fs::read_to_string(d.0.join("trace.csv")).unwrap();
    let mut csv = String::from("force,pos,time,vel\n");
    let mut prev_u = 0.0;
    for l in text.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        csv.push_str(&format!("{prev_u},{},{},{}\n", f[1], f[0], f[2]));
        prev_u = f[5].parse().unwrap();
    }
    let path = d.0.join("log.csv");
    std::fs::write(&path, csv).unwrap();
    let full = IdentifyOptions {
        columns: Some(ColumnMap::parse("t=time,x=pos,xdot=vel,u=force").unwrap()),
        u_timing: UTiming::Held,
        ..Default::default()
    };
    let rep = identify(&path, &sc, &full).unwrap();
    assert_eq!(rep.format, "csv");
    assert_eq!(rep.beta_final.lower, s.beta_final.lower);
    assert_eq!(rep.beta_final.upper, s.beta_final.upper);
    // position only: velocity by central difference; the bounds are not the same numbers,
    // but they are consistent with the true θ and still shrink
    let pos = IdentifyOptions { columns: Some(ColumnMap::parse("t=time,x=pos,u=force").unwrap()), ..full.clone() };
    let rp = identify(&path, &sc, &pos).unwrap();
    assert_eq!(rp.velocity_source, "central difference of x");
    for (i, th) in sc.plant.theta.iter().enumerate() {
        let (l, u) = (rp.beta_final.lower[i], rp.beta_final.upper[i]);
        assert!(l <= *th && *th <= u, "θ_{i} = {th} outside [{l}, {u}] with derived velocity");
    }
    assert!(close(&rp.beta_final.lower[..1], &s.beta_final.lower[..1], 0.2), "{:?}", rp.beta_final);
    // a gap in the time column is counted and restarts the filters
    let gapped: String = std::fs::read_to_string(&path)
        .unwrap()
        .lines()
        .enumerate()
        .filter(|(i, _)| !(5000..5010).contains(i))
        .map(|(_, l)| format!("{l}\n"))
        .collect();
    std::fs::write(&path, gapped).unwrap();
    let rg = identify(&path, &sc, &full).unwrap();
    assert_eq!(rg.samples_missing, 10);
    assert_eq!(rg.filter_restarts, 1);
}

#[test]
fn wrong_files_fail_with_one_clear_line() {
    let sc = load_scenario("paper", &[]).unwrap();
    let d = tempdir("bad");
    let p = d.0.join("x.csv");
    std::fs::write(&p, "a,b\n1,2\n").unwrap();
    let e = identify(&p, &sc, &IdentifyOptions::default()).unwrap_err();
    assert!(matches!(e, IdentifyError::NotStackTrace { order: 2, .. }), "{e:?}");
    assert!(e.to_string().contains("not a smiarc trace"), "{e}");
    std::fs::write(&p, "time,pos,force\n0,0,0\n0.00015,0,0\n").unwrap();
    let o = IdentifyOptions { columns: Some(ColumnMap::parse("t=time,x=pos,u=force").unwrap()), ..Default::default() };
    let e = identify(&p, &sc, &o).unwrap_err();
    assert!(matches!(e, IdentifyError::OffGrid { .. }), "{e:?}");
    assert!(e.to_string().contains("not on the scenario's grid"), "{e}");
}

/// `smiarc identify ARGS` (the real binary): (exit code, stdout, stderr).
fn identify_cli(args: &[&str]) -> (Option<i32>, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_smiarc"))
        .arg("identify")
        .args(args)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (out.status.code(), text(&out.stdout), text(&out.stderr))
}

/// `smiarc simulate ARGS --out DIR --json --quiet`, which must succeed.
fn simulate_cli(dir: &std::path::Path, args: &[&str]) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_smiarc"))
        .arg("simulate")
        .args(args)
        .args(["--out", dir.to_str().unwrap(), "--json", "--quiet"])
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    assert!(out.status.success(), "simulate {args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

/// Issue 32, item 6: a recording that is not one row per period of the scenario's grid (a
/// `--trace-every 10` recording; a paper-1khz run identified with `--scenario paper`) is
/// refused with the grid error, exit 1, through run.mcap as through trace.csv, instead of
/// "succeeding" with the initial ellipsoid. The recording of the right scenario is taken.
#[test]
fn item_6_identify_refuses_a_recording_off_the_scenarios_grid() {
    let d = tempdir("item6");
    let every10 = d.0.join("every10");
    simulate_cli(&every10, &["--duration", "0.5", "--trace-every", "10", "--csv"]);
    for input in [every10.clone(), every10.join("run.mcap"), every10.join("trace.csv")] {
        let (code, out, err) = identify_cli(&[input.to_str().unwrap()]);
        assert_eq!(code, Some(1), "{}: {err}{out}", input.display());
        assert!(out.is_empty(), "no report on stdout: {out}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.starts_with("smiarc: error: "), "{err}");
        for want in ["10 periods apart", "not on the scenario's grid h = 0.0001 s", "--trace-every 1"] {
            assert!(err.contains(want), "{}: `{want}` not in: {err}", input.display());
        }
    }
    let khz = d.0.join("khz");
    simulate_cli(&khz, &["--scenario", "paper-1khz", "--duration", "1"]);
    let (code, out, err) = identify_cli(&[khz.to_str().unwrap(), "--scenario", "paper"]);
    assert_eq!(code, Some(1), "{err}{out}");
    assert!(
        err.contains("not on the scenario's grid h = 0.0001 s") && err.contains("--set rates.control_period_s"),
        "{err}"
    );
    // the same recording with its own scenario (scenario.toml of the folder) is identified
    let (code, out, err) = identify_cli(&[khz.to_str().unwrap(), "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["samples_missing"], 0, "{v}");
    assert!(v["smi_steps"].as_u64().unwrap() > 0 && v["obe_updates"].as_u64().unwrap() > 0, "{v}");
    assert_ne!(v["beta_final"], v["beta_initial"], "β moved off the initial ellipsoid");
}
