//! docs/run-folder.md against real runs (issue 16, typed run folders): every field its
//! tables list is in `summary.json`, every field of `summary.json` is listed, the
//! summary reads back as the typed `Summary` (with the stack's part for a stack run), and
//! the files the table names for each kind of run are there.

mod common;
use common::*;
use std::collections::BTreeSet;
use std::time::Duration;

/// The field names in the first column of the doc's tables under `## summary.json…`
/// headings (several names per cell, each in backticks).
fn documented_fields(doc: &str, heading: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut inside = false;
    for line in doc.lines() {
        if line.starts_with("## ") {
            inside = line.starts_with(heading);
            continue;
        }
        if !inside || !line.starts_with("| `") {
            continue;
        }
        let cell = line.split('|').nth(1).unwrap_or("");
        for (i, part) in cell.split('`').enumerate() {
            if i % 2 == 1 {
                out.insert(part.to_string());
            }
        }
    }
    out
}

fn keys(v: &serde_json::Value) -> BTreeSet<String> {
    v.as_object().expect("summary.json is an object").keys().cloned().collect()
}

fn doc() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/run-folder.md")).expect("docs/run-folder.md")
}

#[test]
fn a_simulate_summary_has_exactly_the_documented_fields() {
    let d = TempDir::new("rf_sim");
    let out = d.join("sim");
    let o = run(&["simulate", "--duration", "1", "--out", out.to_str().unwrap()], Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let every = documented_fields(&doc(), "## `summary.json`: every run");
    assert!(every.len() > 40, "the doc's table was not found: {every:?}");
    let got = keys(&read_json(&out.join("summary.json")));
    assert_eq!(got, every, "missing in summary.json: {:?}; not documented: {:?}", &every - &got, &got - &every);
    let typed = smiarc::run_dir::files::read_summary(&out).expect("reads as the typed Summary");
    assert!(typed.stack.is_none());
    for f in ["scenario.toml", "summary.json", "run.mcap", "fig1.png", "fig2.png"] {
        assert!(out.join(f).is_file(), "simulate left no {f}");
    }
}

#[test]
fn a_stack_summary_adds_exactly_the_documented_stack_fields() {
    let _g = spin_lock();
    let d = TempDir::new("rf_run");
    let out = d.join("run");
    let p = prefix("rf_run");
    let _r = Reaper(p.clone());
    let args = ["run", "--mode", "lockstep", "--duration", "0.5", "--prefix", &p, "--out", out.to_str().unwrap()];
    let o = run(&args, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc = doc();
    let every = documented_fields(&doc, "## `summary.json`: every run");
    let stack = documented_fields(&doc, "## `summary.json`: stack runs add");
    assert!(stack.len() > 40, "the doc's stack table was not found: {stack:?}");
    assert!(every.is_disjoint(&stack), "a field listed twice: {:?}", every.intersection(&stack).collect::<Vec<_>>());
    let want: BTreeSet<String> = every.union(&stack).cloned().collect();
    let got = keys(&read_json(&out.join("summary.json")));
    assert_eq!(got, want, "missing in summary.json: {:?}; not documented: {:?}", &want - &got, &got - &want);
    let typed = smiarc::run_dir::files::read_summary(&out).expect("reads as the typed Summary");
    let st = typed.stack.expect("a stack run's summary has the stack's part");
    assert_eq!(st.mode, "lockstep");
    assert_eq!(st.samples_published, 5000, "0.5 s at 10 kHz");
    for f in ["scenario.toml", "plant.json", "controller.json", "identifier.json", "plant.log", "plant_round_trip.hgrm"]
    {
        assert!(out.join(f).is_file(), "the stack run left no {f}");
    }
}
