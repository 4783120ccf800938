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

/// Runs `python3 watch.py ARGS` with `stubs` first on PYTHONPATH (bounded).
fn watch_py_with(stubs: &std::path::Path, args: &[&str]) -> std::process::Output {
    let child = Command::new("python3")
        .arg("watch.py")
        .args(args)
        .current_dir(EXAMPLES)
        .env("PYTHONPATH", stubs)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("python3");
    wait_output(child, Duration::from_secs(30), &["watch.py"])
}

/// A package directory `name` under `dir` whose import raises (as when it is not installed),
/// or, with `importable`, an empty one.
fn stub_package(dir: &std::path::Path, name: &str, importable: bool) {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    let body =
        if importable { String::new() } else { format!("raise ModuleNotFoundError(\"No module named '{name}'\")\n") };
    std::fs::write(d.join("__init__.py"), body).unwrap();
}

/// watch.py names a missing package (and how to install it) on one line of stderr with
/// exit code 2, not a traceback: iceoryx2 always, matplotlib with --plot (checked before
/// the watch, not after it). The stubs shadow whatever is installed, so this runs anywhere.
#[test]
fn python_example_names_a_missing_package_instead_of_a_traceback() {
    python_with("ctypes", &[]);
    let d = TempDir::new("python-missing");
    let (none, no_plot) = (d.join("none"), d.join("no-matplotlib"));
    stub_package(&none, "iceoryx2", false);
    stub_package(&no_plot, "iceoryx2", true);
    stub_package(&no_plot, "matplotlib", false);
    let png = d.join("e.png");
    let cases = [
        (&none, vec!["--seconds", "0"], "`iceoryx2==0.10.0`"),
        (&no_plot, vec!["--seconds", "0", "--plot", png.to_str().unwrap()], "`matplotlib`"),
    ];
    for (stubs, args, package) in cases {
        let out = watch_py_with(stubs, &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "watch.py {args:?}: {err}");
        assert!(!err.contains("Traceback"), "watch.py {args:?} gave a traceback:\n{err}");
        let line = err.lines().find(|l| l.starts_with("watch.py: error:")).unwrap_or_else(|| panic!("{err}"));
        assert!(line.contains(package) && line.contains("pip install"), "{line}");
    }
    assert!(!png.exists());
}

/// examples/python/requirements.txt lists what watch.py imports, with iceoryx2 pinned to
/// the Rust crate's version (Cargo.toml), and watch.py's header points at it.
#[test]
fn python_requirements_list_iceoryx2_at_the_rust_version_and_matplotlib() {
    let req = std::fs::read_to_string(format!("{EXAMPLES}/requirements.txt")).expect("requirements.txt");
    let cargo = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml")).unwrap();
    let rust = cargo
        .lines()
        .find_map(|l| l.strip_prefix("iceoryx2 = \"="))
        .and_then(|v| v.split('"').next())
        .expect("the workspace's iceoryx2 version");
    let packages: Vec<&str> =
        req.lines().map(|l| l.split('#').next().unwrap_or("").trim()).filter(|l| !l.is_empty()).collect();
    assert!(packages.contains(&format!("iceoryx2=={rust}").as_str()), "{packages:?} vs iceoryx2 {rust}");
    assert!(packages.contains(&"matplotlib"), "{packages:?}");
    let watch = std::fs::read_to_string(format!("{EXAMPLES}/watch.py")).unwrap();
    assert!(watch.contains("requirements.txt") && watch.contains(&format!("iceoryx2=={rust}")));
}
