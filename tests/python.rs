//! The Python example (examples/python/): its ctypes mirrors have the Rust messages'
//! sizes, and `watch.py` subscribes to a running stack's telemetry, bounds and health with
//! iceoryx2's Python package and prints them. Needs python3 with `iceoryx2==0.10.0`
//! (installed with pip when it is missing; `.ci/run` installs it too); a package that
//! cannot be had fails the test, it is never skipped.

mod common;
use common::*;
use smiarc_contract::health::{LatencyWindow, RoleHealth, StackHealth};
use smiarc_contract::messages::{Bounds, Header, Telemetry};
use std::process::Command;
use std::time::Duration;

const EXAMPLES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/python");

#[test]
fn the_ctypes_mirrors_have_the_rust_sizes() {
    python_with("ctypes", &[]);
    let out = Command::new("python3").arg("smiarc_messages.py").current_dir(EXAMPLES).output().expect("python3");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let size = |name: &str| -> usize {
        let line = text.lines().find(|l| l.split_whitespace().next() == Some(name)).unwrap_or_else(|| panic!("{name}"));
        line.split_whitespace().nth(1).unwrap().parse().unwrap()
    };
    use std::mem::size_of;
    assert_eq!(size("Header"), size_of::<Header>());
    assert_eq!(size("Telemetry"), size_of::<Telemetry>());
    assert_eq!(size("Bounds"), size_of::<Bounds>());
    assert_eq!(size("RoleHealth"), size_of::<RoleHealth>());
    assert_eq!(size("LatencyWindow"), size_of::<LatencyWindow>());
    assert_eq!(size("StackHealth"), size_of::<StackHealth>());
}

#[test]
fn the_python_example_prints_a_running_stacks_telemetry_and_bounds() {
    python_with("iceoryx2", &["iceoryx2==0.10.0"]);
    let _g = spin_lock();
    let (p, stack, _d) = stack_1khz("python", "5");
    let _r = Reaper(p.clone());
    // `top --once` returns as soon as the launcher publishes: the stack is running
    let up = run(&["top", "--prefix", &p, "--once", "--json", "--wait", "20"], Duration::from_secs(30));
    assert!(up.status.success(), "the stack did not come up: {}", String::from_utf8_lossy(&up.stderr));
    let child = Command::new("python3")
        .args(["watch.py", "--prefix", &p, "--seconds", "2", "--every", "200", "--health"])
        .current_dir(EXAMPLES)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("python3");
    let out = wait_output(child, Duration::from_secs(60), &["watch.py"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "watch.py failed:\n{text}\n{}", String::from_utf8_lossy(&out.stderr));
    for want in ["telemetry k=", "bounds smi_k=", "health t=", "received "] {
        assert!(text.contains(want), "`{want}` missing:\n{text}");
    }
    let received: u64 =
        text.lines().last().and_then(|l| l.split_whitespace().nth(1)).and_then(|n| n.parse().ok()).unwrap_or(0);
    assert!(received > 500, "2 s of a 1 kHz stack gave {received} telemetry messages:\n{text}");
    let out = wait_output(stack, Duration::from_secs(60), &["run"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}
