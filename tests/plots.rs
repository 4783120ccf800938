//! Every figure, rendered from a short real run (and the latency plot from synthetic
//! `.hgrm` tables): each file must be a valid PNG of the documented size that is not blank.

mod common;
use common::*;
use std::path::Path;
use std::time::Duration;

/// Decodes a PNG; returns (width, height, luminance of every pixel).
fn decode(path: &Path) -> (u32, u32, Vec<f64>) {
    let f = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut dec = png::Decoder::new(std::io::BufReader::new(f));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec.read_info().unwrap_or_else(|e| panic!("{}: not a PNG: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap_or_else(|e| panic!("{}: bad PNG data: {e}", path.display()));
    let channels = info.color_type.samples();
    let px = &buf[..info.buffer_size()];
    let lum =
        px.chunks_exact(channels)
            .map(|c| {
                if channels >= 3 {
                    0.299 * c[0] as f64 + 0.587 * c[1] as f64 + 0.114 * c[2] as f64
                } else {
                    c[0] as f64
                }
            })
            .collect();
    (info.width, info.height, lum)
}

/// Valid PNG, the expected size, and not blank: luminance variance above a floor, and a
/// share of pixels that are not background.
fn check_png(path: &Path, size: (u32, u32)) {
    let (w, h, lum) = decode(path);
    assert_eq!((w, h), size, "{}: size", path.display());
    let n = lum.len() as f64;
    let mean = lum.iter().sum::<f64>() / n;
    let var = lum.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / n;
    let inked = lum.iter().filter(|l| **l < 200.0).count() as f64 / n;
    assert!(var > 200.0, "{}: blank? luminance variance {var:.1}", path.display());
    assert!(inked > 0.005, "{}: blank? {:.3} % of pixels drawn", path.display(), 100.0 * inked);
    assert!(inked < 0.6, "{}: {:.1} % of pixels dark: not a chart", path.display(), 100.0 * inked);
}

#[test]
fn every_plot_renders_from_a_short_run() {
    let d = TempDir::new("plots");
    let run_dir = d.join("sim");
    // `simulate` writes Fig. 1 and Fig. 2 into its run folder by itself
    let out =
        run(&["simulate", "--duration", "0.5", "--out", run_dir.to_str().unwrap(), "--json"], Duration::from_secs(120));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.stderr.is_empty(), "unexpected stderr: {}", String::from_utf8_lossy(&out.stderr));
    check_png(&run_dir.join("fig1.png"), smiarc_plots::FIG1_SIZE);
    check_png(&run_dir.join("fig2.png"), smiarc_plots::FIG2_SIZE);
    assert!(!run_dir.join("latency.png").exists(), "a simulate run has no latency tables");

    // synthetic latency tables, in the layout the stack's processes write
    for (name, base) in [("plant_round_trip", 20_000u64), ("controller_compute", 2_000), ("sample_to_command", 5_000)] {
        let mut l = smiarc_ipc::latency::Latency::new(name);
        for i in 0..100_000u64 {
            // a body around `base` and a tail of rare long ones
            let jitter = (i * 7919) % 1000;
            l.record(base + jitter * base / 1000 + if i % 997 == 0 { 40 * base } else { 0 });
        }
        l.save(&run_dir).unwrap();
    }
    let table = std::fs::read_to_string(run_dir.join("controller_compute.hgrm")).unwrap();
    let points = smiarc_plots::parse_hgrm(&table).unwrap();
    assert!(points.len() > 10 && points.last().unwrap().quantile == 1.0);

    // `smiarc plot` re-renders the folder, now with the latency plot
    std::fs::remove_file(run_dir.join("fig1.png")).unwrap();
    let out = run(&["plot", run_dir.to_str().unwrap()], Duration::from_secs(60));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let listed = String::from_utf8_lossy(&out.stdout);
    for f in ["fig1.png", "fig2.png", "latency.png"] {
        assert!(listed.contains(f), "`smiarc plot` did not list {f}: {listed}");
    }
    check_png(&run_dir.join("fig1.png"), smiarc_plots::FIG1_SIZE);
    check_png(&run_dir.join("latency.png"), smiarc_plots::LATENCY_SIZE);

    // the overlay of a comparison (four short runs), and its table
    let cmp = d.join("cmp");
    let out = run(
        &["compare", "--duration", "0.5", "--out", cmp.to_str().unwrap(), "--trace-every", "2"],
        Duration::from_secs(300),
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let printed = String::from_utf8_lossy(&out.stdout);
    let md = std::fs::read_to_string(cmp.join("compare.md")).unwrap();
    for c in ["smi-arc", "fixed-arc", "drc", "pid"] {
        assert!(md.contains(&format!("| {c} |")), "compare.md lacks {c}: {md}");
        assert!(printed.contains(&format!("| {c} |")), "printed table lacks {c}");
        check_png(&cmp.join(c).join("fig1.png"), smiarc_plots::FIG1_SIZE);
    }
    check_png(&cmp.join("overlay.png"), smiarc_plots::OVERLAY_SIZE);
}

#[test]
fn a_run_without_trace_rows_has_no_figures_says_so_and_plot_says_why() {
    let d = TempDir::new("plots-empty");
    let out = run(
        &["simulate", "--duration", "0.2", "--trace-every", "0", "--out", d.path().to_str().unwrap(), "--json"],
        Duration::from_secs(60),
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // no figures, and one warning line that says so (issue 17, item 10)
    let warn = String::from_utf8_lossy(&out.stderr);
    assert_eq!(warn.lines().count(), 1, "{warn}");
    assert!(warn.starts_with("smiarc: warning: no figures") && warn.contains("--trace-every 0"), "{warn}");
    assert!(!d.join("fig1.png").exists());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is the summary only");
    assert_eq!(v["trace_rows"], 0);
    // re-rendering it is an error: one line, non-zero exit
    let out = run(&["plot", d.path().to_str().unwrap()], Duration::from_secs(60));
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("smiarc: error: "), "{err}");
}

#[test]
fn the_bar_does_not_change_the_trace() {
    // the progress hook only observes: a run with a hook that counts gives the same bytes
    let sc = smiarc_contract::load_scenario("paper", &["duration_s=0.5".to_string()]).unwrap();
    let d = TempDir::new("plots-hook");
    let (a, b) = (d.join("a"), d.join("b"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    let kind = smiarc_controller::ControllerKind::SmiArc;
    let rec = smiarc::record::Recording::every(1).with_csv();
    let s1 = smiarc::simulate::simulate(&sc, kind, &a, &rec).unwrap();
    let mut calls = 0u64;
    let mut bar = smiarc::progress::Progress::new("test", sc.steps(), true);
    let s2 = smiarc::simulate::simulate_with_progress(&sc, kind, &b, &rec, &mut |k, _| {
        calls += 1;
        bar.update(k);
    })
    .unwrap();
    bar.finish();
    assert!(calls >= sc.steps() / smiarc::simulate::PROGRESS_EVERY);
    assert_eq!(s1.trace_sha256, s2.trace_sha256);
    assert!(std::fs::read(a.join("trace.csv")).unwrap() == std::fs::read(b.join("trace.csv")).unwrap());
    assert!(std::fs::read(a.join("run.mcap")).unwrap() == std::fs::read(b.join("run.mcap")).unwrap());
}

/// Pixels of `path` within 30 (per channel) of `rgb`, among rows [y0, y1) of the image.
fn pixels_near(path: &Path, rgb: [u8; 3], rows: std::ops::Range<f64>) -> usize {
    let f = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut dec = png::Decoder::new(std::io::BufReader::new(f));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let (w, h, ch) = (info.width as usize, info.height as f64, info.color_type.samples());
    let (y0, y1) = ((rows.start * h) as usize, (rows.end * h) as usize);
    buf[..info.buffer_size()]
        .chunks_exact(ch)
        .enumerate()
        .filter(|(i, _)| (y0..y1).contains(&(i / w)))
        .filter(|(_, c)| c.iter().zip(rgb).all(|(a, b)| (*a as i32 - b as i32).abs() <= 30))
        .count()
}

/// The plots' colours (plots/src/lib.rs): the applied force and β, θ̂, the true θ.
const ORANGE: [u8; 3] = [230, 120, 0];
const BLUE: [u8; 3] = [31, 94, 196];
const GREEN: [u8; 3] = [0, 150, 70];

/// Issue 32, "figures that show what happened": where the applied force differs from the
/// command (here a safe stop written into the trace: u_applied = 0 from t = 0.25 s on),
/// Fig. 1 draws it (orange, in the input panel); a healthy run's Fig. 1 has no such line.
#[test]
fn figures_fig1_draws_the_applied_force_where_it_differs_from_the_command() {
    let d = TempDir::new("plots-applied");
    let dir = d.join("r");
    let out = run(
        &["simulate", "--duration", "0.5", "--no-mcap", "--csv", "--out", dir.to_str().unwrap(), "--json"],
        Duration::from_secs(120),
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let fig1 = dir.join("fig1.png");
    let healthy = pixels_near(&fig1, ORANGE, 0.0..1.0);
    assert!(healthy < 20, "a healthy run's Fig. 1 draws no applied force: {healthy} orange pixels");
    // the plant stops applying the command half-way
    let trace = dir.join("trace.csv");
    let text = std::fs::read_to_string(&trace).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let ua = header.split(',').position(|c| c == "u_applied").expect("trace.csv has u_applied");
    let mut edited = format!("{header}\n");
    for l in lines {
        let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
        if f[0].parse::<f64>().unwrap() >= 0.25 {
            f[ua] = "0".into();
        }
        edited.push_str(&(f.join(",") + "\n"));
    }
    std::fs::write(&trace, edited).unwrap();
    let out = run(&["plot", dir.to_str().unwrap()], Duration::from_secs(60));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    check_png(&fig1, smiarc_plots::FIG1_SIZE);
    // the input panel is the lowest third; the applied force is drawn there, and only there
    let drawn = pixels_near(&fig1, ORANGE, 2.0 / 3.0..1.0);
    assert!(drawn > 300, "the applied force is not drawn: {drawn} orange pixels in the input panel");
    assert_eq!(pixels_near(&fig1, ORANGE, 0.0..2.0 / 3.0), 0, "orange outside the input panel");
}

/// Issue 32, "figures that show what happened": PID has no θ̂ and no ρ̂, so its Fig. 2
/// draws none (no θ-estimate blue, which smi-arc's Fig. 2 has), only β and the true θ.
#[test]
fn figures_fig2_for_pid_draws_no_theta_hat_or_rho() {
    let d = TempDir::new("plots-pid");
    let mut blue = vec![];
    for c in ["pid", "smi-arc"] {
        let dir = d.join(c);
        let out = run(
            &["simulate", "--controller", c, "--duration", "0.5", "--out", dir.to_str().unwrap(), "--json"],
            Duration::from_secs(120),
        );
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let fig2 = dir.join("fig2.png");
        check_png(&fig2, smiarc_plots::FIG2_SIZE);
        assert!(pixels_near(&fig2, GREEN, 0.0..1.0) > 100, "{c}: the true θ is drawn");
        blue.push(pixels_near(&fig2, BLUE, 0.0..1.0));
    }
    assert!(blue[0] < 20, "pid's Fig. 2 draws a θ estimate: {} blue pixels", blue[0]);
    assert!(blue[1] > 500, "smi-arc's Fig. 2 draws its θ estimate: {} blue pixels", blue[1]);
}

/// Issue 32, item 7: `smiarc plot DIR` takes a folder with compare.md as a comparison;
/// a folder that only holds run folders (here `runs/` with one run) is refused: exit 1, one
/// line naming compare.md, nothing drawn. With compare.md it is drawn as a comparison.
#[test]
fn item_7_plot_refuses_a_folder_without_compare_md() {
    let d = TempDir::new("plots-item7");
    let runs = d.join("runs");
    let one = runs.join("a");
    let out =
        run(&["simulate", "--duration", "0.2", "--out", one.to_str().unwrap(), "--json"], Duration::from_secs(60));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::remove_file(one.join("fig1.png")).unwrap();
    let out = run(&["plot", runs.to_str().unwrap()], Duration::from_secs(60));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("smiarc: error: ") && err.contains("compare.md") && err.contains("summary.json"), "{err}");
    assert!(out.stdout.is_empty(), "{}", String::from_utf8_lossy(&out.stdout));
    assert!(!runs.join("overlay.png").exists(), "no overlay for a folder that is not a comparison");
    assert!(!one.join("fig1.png").exists(), "the runs in it are not redrawn");
    // an empty folder too
    let empty = d.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let out = run(&["plot", empty.to_str().unwrap()], Duration::from_secs(60));
    assert_eq!(out.status.code(), Some(1));
    // the same folder with compare.md is a comparison: its runs and the overlay
    std::fs::write(runs.join("compare.md"), "| controller |\n").unwrap();
    let out = run(&["plot", runs.to_str().unwrap()], Duration::from_secs(60));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(runs.join("overlay.png").exists() && one.join("fig1.png").exists());
}
