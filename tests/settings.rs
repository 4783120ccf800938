//! docs/settings.md, the page on choosing the settings: every scenario field it cites
//! exists, and its worked example (examples/vertical-axis.toml) runs and shows what the
//! page says: no divergence with its δ, divergences and a true residual above 1 with too
//! small a δ, the infeasibility warning with too small an amplifier.

mod common;
use common::*;
use std::time::Duration;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// `section.field` names in backticks (an index `[i]` and a `=value` dropped).
fn cited_fields(doc: &str) -> Vec<String> {
    let sections = ["rates.", "model.", "plant.", "trajectory.", "controller.", "identifier.", "supervision."];
    doc.split('`')
        .skip(1)
        .step_by(2)
        .filter(|c| sections.iter().any(|s| c.starts_with(s)))
        .map(|c| c.split(['=', ' ', '[']).next().unwrap_or(c).to_string())
        .collect()
}

#[test]
fn settings_page_cites_only_fields_that_exist() {
    let doc = std::fs::read_to_string(format!("{ROOT}/docs/settings.md")).expect("docs/settings.md");
    let sc = smiarc_contract::load_scenario(&format!("{ROOT}/examples/vertical-axis.toml"), &[])
        .unwrap_or_else(|e| panic!("examples/vertical-axis.toml: {e}"));
    let tree = serde_json::to_value(&sc).unwrap();
    let fields = cited_fields(&doc);
    assert!(fields.len() > 30, "{fields:?}");
    for f in &fields {
        let found = f.split('.').try_fold(&tree, |node, key| node.get(key));
        assert!(found.is_some(), "docs/settings.md cites `{f}`, which is not a scenario field");
    }
    // and the README links the page
    let readme = std::fs::read_to_string(format!("{ROOT}/README.md")).unwrap();
    assert!(readme.contains("(docs/settings.md)"));
}

fn simulate_example(tag: &str, sets: &[&str]) -> serde_json::Value {
    let d = TempDir::new(tag);
    let scenario = format!("{ROOT}/examples/vertical-axis.toml");
    let mut args = vec!["simulate", "--scenario", &scenario, "--trace-every", "0", "--no-mcap", "--json", "--out"];
    args.push(d.path().to_str().unwrap());
    for s in sets {
        args.extend(["--set", s]);
    }
    let out = run(&args, Duration::from_secs(120));
    assert!(out.status.success(), "simulate {sets:?}: {}", String::from_utf8_lossy(&out.stderr));
    json(&out)
}

#[test]
fn settings_worked_example_runs_and_flags_a_too_small_delta_and_an_infeasible_task() {
    let s = simulate_example("settings-example", &[]);
    assert_eq!(s["obe_divergences"], 0, "{s}");
    assert!(s["obe_skipped"].as_u64().unwrap() > s["obe_updates"].as_u64().unwrap(), "{s}");
    assert!(s["max_normalized_residual_true_theta"].as_f64().unwrap() <= 1.0, "{s}");
    assert!(s["theta_inside_bounds_always"].as_bool().unwrap(), "{s}");
    assert!(s["infeasible"].is_null(), "{s}");

    let small = simulate_example("settings-small-delta", &["model.delta=0.2"]);
    assert!(small["obe_divergences"].as_u64().unwrap() > 0, "{small}");
    assert!(small["max_normalized_residual_true_theta"].as_f64().unwrap() > 1.0, "{small}");

    let weak = simulate_example("settings-infeasible", &["trajectory.amplitude=0.25", "controller.u_max=18"]);
    assert!(weak["infeasible"]["at_least_n"].as_f64().unwrap() > 18.0, "{weak}");
}
