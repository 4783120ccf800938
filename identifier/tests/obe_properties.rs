//! Property tests of the OBE recursion (paper Section III, docs/paper-notes.md items 5–7).
//!
//! (a) the ellipsoid always contains the true θ for consistent data (and never diverges);
//! (b) ω of (17) minimises det P(kT) = z^p det Z over ω ≥ 0;
//! (c) θc ± √diag(P) equals the paper's recursion (18)–(23);
//! (d) β contains the exact coordinate bounds of the feasible set (ball ∩ slabs), computed
//!     with an SOCP solver (clarabel);
//! (e) `SmiCore` reports its first SMI step at sample `ratio`, with k = 1;
//! (f) the controller's `follow_smi` rule, fed the β of consistent OBE updates, relocates a
//!     ρ̂(0) that misses θ onto a ρ̂ that contains the exact feasible set (as (d)) and lies
//!     inside every β it used (docs/unknown-bounds.md).
//!
//! Every property runs with a fixed seed (ChaCha) and no failure persistence, so runs are
//! reproducible.

use std::cell::Cell;

use nalgebra::{DMatrix, DVector};
use proptest::collection::vec;
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngAlgorithm, RngSeed, TestRunner};
use smiarc_identifier::ellipsoid_bounds::{coordinate_bounds, PaperRecursion};
use smiarc_identifier::obe::{optimal_weight, DivergencePolicy, Obe, ObeOutcome};
use smiarc_identifier::SmiCore;

#[path = "support/exact.rs"]
mod exact;
use exact::exact_bound;

fn config(cases: u32, seed: u64) -> ProptestConfig {
    ProptestConfig {
        cases,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        max_shrink_iters: 4096,
        ..ProptestConfig::default()
    }
}

fn dv(v: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(v)
}

/// log det of an SPD matrix via Cholesky; `None` if it is not (numerically) PD.
fn log_det_spd(a: &DMatrix<f64>) -> Option<f64> {
    let ch = a.clone().cholesky()?;
    let l = ch.l_dirty();
    Some((0..a.nrows()).map(|i| 2.0 * l[(i, i)].ln()).sum())
}

/// (θ − θc)ᵀ P⁻¹ (θ − θc).
fn quad_form(obe: &Obe, theta: &DVector<f64>) -> f64 {
    let d = theta - obe.center();
    let ch = obe.shape().clone().cholesky().expect("P is positive definite");
    d.dot(&ch.solve(&d))
}

/// Normalised noise Δ' with |Δ'| ≤ 1, often exactly at the bound.
fn noise() -> impl Strategy<Value = f64> {
    prop_oneof![2 => Just(1.0), 2 => Just(-1.0), 6 => -1.0f64..=1.0]
}

// ---------------------------------------------------------------------------------------
// (a) the ellipsoid contains the true θ after every update
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct ContainCase {
    theta: Vec<f64>,
    theta_c0: Vec<f64>,
    p0: f64,
    pd_check_every: u32,
    /// (φ', y').
    data: Vec<(Vec<f64>, f64)>,
}

/// One regressor: entries in [−10, 10] times a scale 10^[−2, 2].
fn regressor(p: usize) -> impl Strategy<Value = Vec<f64>> {
    (vec(-10.0f64..10.0, p), -2.0f64..2.0).prop_map(|(v, e)| {
        let s = 10f64.powf(e);
        v.into_iter().map(|x| x * s).collect()
    })
}

fn contain_case() -> impl Strategy<Value = ContainCase> {
    (2usize..=8)
        .prop_flat_map(|p| {
            (
                vec(-5.0f64..5.0, p),
                vec(-3.0f64..3.0, p),
                // θ near the boundary of the initial ball, at times
                prop_oneof![1 => 1e-6f64..1e-3, 3 => 1e-3f64..3.0],
                prop_oneof![Just(1u32), Just(16u32)],
                // a pool of regressors; `poor` excitation draws the data from a few of them
                vec(regressor(p), 1..=p + 2),
                any::<bool>(),
                vec((any::<prop::sample::Index>(), regressor(p), noise()), 20..=60),
            )
        })
        .prop_map(|(theta, off, log_factor, pd_check_every, pool, poor, raw)| {
            let theta_c0: Vec<f64> = theta.iter().zip(&off).map(|(t, o)| t + o).collect();
            let d2: f64 = off.iter().map(|o| o * o).sum();
            // the ball ‖θ − θc0‖² ≤ p0 contains θ, with a margin factor 10^[1e-6, 3]
            let p0 = d2.max(1e-2) * 10f64.powf(log_factor);
            let data = raw
                .into_iter()
                .map(|(idx, fresh, nz)| {
                    let phi = if poor { pool[idx.index(pool.len())].clone() } else { fresh };
                    let y = phi.iter().zip(&theta).map(|(a, b)| a * b).sum::<f64>() + nz;
                    (phi, y)
                })
                .collect();
            ContainCase { theta, theta_c0, p0, pd_check_every, data }
        })
}

proptest! {
    #![proptest_config(config(1024, 0x5A1A_0001))]

    #[test]
    fn a_ellipsoid_always_contains_true_theta(case in contain_case()) {
        let theta = dv(&case.theta);
        let mut obe = Obe::new(dv(&case.theta_c0), case.p0, DivergencePolicy::Freeze, 1e-12)
            .with_pd_check_every(case.pd_check_every);
        prop_assert!(obe.contains(&theta, 1e-7), "initial ball misses θ");
        let mut log_det = log_det_spd(obe.shape()).unwrap();
        for (j, (phi, y)) in case.data.iter().enumerate() {
            let phi = dv(phi);
            let out = obe.update(&phi, *y);
            prop_assert!(
                !matches!(out, ObeOutcome::Diverged(_)),
                "update {j} diverged on consistent data: {out:?}"
            );
            let q = quad_form(&obe, &theta);
            prop_assert!(
                obe.contains(&theta, 1e-7),
                "after update {j} ({out:?}) θ left the ellipsoid: (θ−θc)ᵀP⁻¹(θ−θc) = {q}"
            );
            // the minimal-volume weight never increases the volume: exactly (closed form
            // p ln z − ln(1 + ωG) of the committed step) and as computed from P (up to the
            // round-off of a log det with condition number κ)
            let ld = log_det_spd(obe.shape()).expect("P positive definite");
            if let ObeOutcome::Updated { .. } = out {
                let (z, w, g, _) = obe.last_step();
                let f = case.theta.len() as f64 * z.ln() - (1.0 + w * g).ln();
                // (ω ≈ 1e-15 from the cancellation in (17) can round z up by one ulp)
                prop_assert!(f <= 8.0 * f64::EPSILON * case.theta.len() as f64, "update {j}: log det ratio {f} > 0 (z = {z}, ω = {w}, G = {g})");
                let ev = obe.shape().symmetric_eigenvalues();
                let kappa = ev.max() / ev.min();
                let tol = 1e-12 * (1.0 + log_det.abs()) + 16.0 * kappa * f64::EPSILON;
                prop_assert!(ld <= log_det + tol,
                    "update {j} increased log det P: {log_det} -> {ld} (κ = {kappa:e})");
            } else {
                prop_assert_eq!(ld, log_det);
            }
            log_det = ld;
        }
    }
}

// ---------------------------------------------------------------------------------------
// (b) ω of (17) minimises det(z Z) over ω ≥ 0
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct WeightCase {
    p: DMatrix<f64>,
    phi: DVector<f64>,
    g: f64,
    eps: f64,
}

fn weight_case() -> impl Strategy<Value = WeightCase> {
    (2usize..=8)
        .prop_flat_map(|p| {
            (
                Just(p),
                vec(-1.0f64..1.0, p * p),
                0.05f64..1.0,
                -2.0f64..3.0,
                vec(-10.0f64..10.0, p),
                -3.0f64..4.0,
                prop_oneof![
                    3 => 0.0f64..1.0,
                    1 => 0.99f64..0.9999,
                    1 => 0.0f64..0.05,
                    1 => Just(0.0),
                ],
                any::<bool>(),
            )
        })
        .prop_map(|(p, a, ridge, log_scale, dir, log_g, frac, neg)| {
            // P = s (A Aᵀ + r I): SPD
            let a = DMatrix::from_column_slice(p, p, &a);
            let s = 10f64.powf(log_scale);
            let pm = (&a * a.transpose() + DMatrix::identity(p, p) * ridge) * s;
            let pm = (&pm + pm.transpose()) * 0.5;
            let mut phi = dv(&dir);
            if phi.norm() < 1e-3 {
                phi[0] = 1.0;
            }
            // rescale φ so that G = φᵀPφ = 10^log_g exactly (up to round-off)
            let g0 = phi.dot(&(&pm * &phi));
            phi *= (10f64.powf(log_g) / g0).sqrt();
            let g = phi.dot(&(&pm * &phi));
            // consistent datum: |ε| < 1 + √G
            let eps = frac * (1.0 + g.sqrt()) * if neg { -1.0 } else { 1.0 };
            WeightCase { p: pm, phi, g, eps }
        })
}

/// log det(z(ω) Z(ω)) − log det P = p ln z(ω) − ln(1 + ωG), since det Z = det P/(1 + ωG).
fn log_det_ratio(p: usize, g: f64, eps2: f64, omega: f64) -> f64 {
    let q = 1.0 + omega * g;
    let z = 1.0 + omega - omega * eps2 / q;
    if z <= 0.0 {
        return f64::INFINITY;
    }
    p as f64 * z.ln() - q.ln()
}

/// The same, from the matrices (8), (9), (11).
fn log_det_ratio_matrix(pm: &DMatrix<f64>, phi: &DVector<f64>, eps: f64, omega: f64) -> f64 {
    let pphi = pm * phi;
    let g = phi.dot(&pphi);
    let q = 1.0 + omega * g;
    let z = 1.0 + omega - omega * eps * eps / q;
    let zm = pm - &pphi * pphi.transpose() * (omega / q);
    let pk = zm * z;
    log_det_spd(&pk).expect("P(kT) positive definite") - log_det_spd(pm).unwrap()
}

/// Golden-section minimisation of `f` on [a, b].
fn golden(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> (f64, f64) {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..200 {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d);
        }
        if (b - a).abs() <= 1e-15 * b.abs().max(1e-300) {
            break;
        }
    }
    if fc < fd {
        (c, fc)
    } else {
        (d, fd)
    }
}

proptest! {
    #![proptest_config(config(600, 0x5A1A_0002))]

    #[test]
    fn b_optimal_weight_minimises_det(case in weight_case()) {
        let p = case.p.nrows();
        let eps2 = case.eps * case.eps;
        let w_star = optimal_weight(p, case.g, eps2);
        prop_assert!(w_star.is_finite() && w_star >= 0.0, "ω* = {w_star}");
        let f = |w: f64| log_det_ratio(p, case.g, eps2, w);

        let w_max = 4.0 * w_star.max(1.0);
        // linear scan, plus a logarithmic one to resolve tiny ω
        let n_lin = 20_000;
        let n_log = 4_000;
        let mut grid: Vec<f64> = (0..=n_lin).map(|k| w_max * k as f64 / n_lin as f64).collect();
        grid.extend((0..=n_log).map(|k| w_max * 10f64.powf(-12.0 * (1.0 - k as f64 / n_log as f64))));
        grid.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let (best_k, f_scan) = grid
            .iter()
            .map(|&w| f(w))
            .enumerate()
            .fold((0, f64::INFINITY), |acc, (k, v)| if v < acc.1 { (k, v) } else { acc });
        let lo = grid[best_k.saturating_sub(1)];
        let hi = grid[(best_k + 1).min(grid.len() - 1)];
        let (w_ref, f_ref) = golden(f, lo, hi);
        let f_min = f_scan.min(f_ref);

        let f_star = f(w_star);
        prop_assert!(
            f_star <= f_min + 1e-6,
            "ω* = {w_star} gives log det ratio {f_star}, but ω = {w_ref} gives {f_min} \
             (p = {p}, G = {}, ε = {})",
            case.g,
            case.eps
        );
        // ω* = 0 must be a true "no update": no ω > 0 shrinks the volume noticeably
        if w_star == 0.0 {
            prop_assert!(f_min >= -1e-6, "ω* = 0 but ω = {w_ref} gives {f_min}");
        }
        // the closed form is det(zZ)/det(P), computed from the matrices
        for w in [w_star, w_ref, w_max] {
            let fm = log_det_ratio_matrix(&case.p, &case.phi, case.eps, w);
            let fc = f(w);
            prop_assert!(
                (fm - fc).abs() <= 1e-6 * (1.0 + fc.abs()),
                "matrix log det ratio {fm} vs closed form {fc} at ω = {w}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// (c) √diag(P) bounds equal the paper's recursion (18)–(23)
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct BoundsCase {
    theta: Vec<f64>,
    theta_c0: Vec<f64>,
    p0: f64,
    data: Vec<(Vec<f64>, f64)>,
}

fn bounds_case() -> impl Strategy<Value = BoundsCase> {
    (2usize..=6)
        .prop_flat_map(|p| {
            (
                vec(-2.0f64..2.0, p),
                vec(-1.0f64..1.0, p),
                1.5f64..10.0,
                vec((vec(-1.0f64..1.0, p), 0.5f64..3.0, noise()), 8..=30),
            )
        })
        .prop_map(|(theta, off, factor, raw)| {
            let theta_c0: Vec<f64> = theta.iter().zip(&off).map(|(t, o)| t + o).collect();
            let d2: f64 = off.iter().map(|o| o * o).sum();
            let p0 = d2.max(0.1) * factor;
            let data = raw
                .into_iter()
                .map(|(v, s, nz)| {
                    let phi: Vec<f64> = v.iter().map(|x| x * s).collect();
                    let y = phi.iter().zip(&theta).map(|(a, b)| a * b).sum::<f64>() + nz;
                    (phi, y)
                })
                .collect();
            BoundsCase { theta, theta_c0, p0, data }
        })
}

proptest! {
    #![proptest_config(config(300, 0x5A1A_0003))]

    #[test]
    fn c_sqrt_diag_bounds_match_paper_recursion(case in bounds_case()) {
        let p = case.theta.len();
        let mut obe = Obe::new(dv(&case.theta_c0), case.p0, DivergencePolicy::Freeze, 1e-12);
        let mut rec = PaperRecursion::new(p, case.p0);
        let (mut lo, mut hi) = (vec![0.0; p], vec![0.0; p]);
        let mut committed = 0usize;
        for (j, (phi, y)) in case.data.iter().enumerate() {
            let phi = dv(phi);
            let out = obe.update(&phi, *y);
            prop_assert!(!matches!(out, ObeOutcome::Diverged(_)), "update {j}: {out:?}");
            if let ObeOutcome::Updated { omega } = out {
                let (z, w, _g, _eps) = obe.last_step();
                prop_assert_eq!(w, omega);
                rec.update(&phi, w, z);
                committed += 1;
            }
            if committed < 3 {
                continue;
            }
            coordinate_bounds(obe.center(), obe.shape(), &mut lo, &mut hi);
            let (plo, phi_) = rec.bounds(obe.center());
            for i in 0..p {
                let scale = obe.center()[i].abs() + obe.shape()[(i, i)].sqrt();
                let tol = 1e-6 * scale;
                prop_assert!(
                    (lo[i] - plo[i]).abs() <= tol && (hi[i] - phi_[i]).abs() <= tol,
                    "update {j}, coordinate {i}: √diag bounds [{}, {}] vs paper [{}, {}]",
                    lo[i], hi[i], plo[i], phi_[i]
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// (d) β contains the exact coordinate bounds of ball ∩ slabs (SOCP, clarabel)
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct FeasibleCase {
    theta: Vec<f64>,
    theta_c0: Vec<f64>,
    p0: f64,
    data: Vec<(Vec<f64>, f64)>,
    /// An intermediate number of data after which to check as well.
    mid: usize,
}

fn feasible_case() -> impl Strategy<Value = FeasibleCase> {
    (2usize..=4)
        .prop_flat_map(|p| {
            (
                vec(-2.0f64..2.0, p),
                vec(-1.5f64..1.5, p),
                0.005f64..1.5,
                vec((vec(-3.0f64..3.0, p), noise()), 3..=10),
                any::<prop::sample::Index>(),
            )
        })
        .prop_map(|(theta, off, log_factor, raw, mid)| {
            let theta_c0: Vec<f64> = theta.iter().zip(&off).map(|(t, o)| t + o).collect();
            let d2: f64 = off.iter().map(|o| o * o).sum();
            let p0 = d2.max(0.05) * 10f64.powf(log_factor);
            let mid = 1 + mid.index(raw.len() - 1);
            let data: Vec<(Vec<f64>, f64)> = raw
                .into_iter()
                .map(|(phi, nz)| {
                    let y = phi.iter().zip(&theta).map(|(a, b)| a * b).sum::<f64>() + nz;
                    (phi, y)
                })
                .collect();
            FeasibleCase { theta, theta_c0, p0, data, mid }
        })
}

#[test]
fn d_beta_contains_exact_feasible_set_bounds() {
    let solves = Cell::new(0usize);
    let solved = Cell::new(0usize);
    let mut runner = TestRunner::new(config(300, 0x5A1A_0004));
    let result = runner.run(&feasible_case(), |case| {
        let p = case.theta.len();
        let mut obe = Obe::new(dv(&case.theta_c0), case.p0, DivergencePolicy::Freeze, 1e-12);
        let (mut lo, mut hi) = (vec![0.0; p], vec![0.0; p]);
        for (j, (phi, y)) in case.data.iter().enumerate() {
            let out = obe.update(&dv(phi), *y);
            prop_assert!(!matches!(out, ObeOutcome::Diverged(_)), "update {j}: {out:?}");
            let seen = j + 1;
            if seen != case.mid && seen != case.data.len() {
                continue;
            }
            coordinate_bounds(obe.center(), obe.shape(), &mut lo, &mut hi);
            for i in 0..p {
                for (sign, beta) in [(1.0, lo[i]), (-1.0, hi[i])] {
                    solves.set(solves.get() + 1);
                    let Some(ext) = exact_bound(&case.theta_c0, case.p0, &case.data[..seen], i, sign) else {
                        continue;
                    };
                    solved.set(solved.get() + 1);
                    // the exact extremes bracket the true θ
                    prop_assert!(sign * (case.theta[i] - ext) >= -1e-6 * (1.0 + ext.abs()));
                    let tol = 1e-6 * (1.0 + ext.abs());
                    if sign > 0.0 {
                        prop_assert!(beta <= ext + tol, "{seen} data, θ_{i}: β_l = {beta} > exact min {ext}");
                    } else {
                        prop_assert!(beta >= ext - tol, "{seen} data, θ_{i}: β_u = {beta} < exact max {ext}");
                    }
                }
            }
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let (n, s) = (solves.get(), solved.get());
    assert!(n > 0);
    assert!(s * 10 >= n * 9, "only {s} of {n} SOCPs were solved");
}

// ---------------------------------------------------------------------------------------
// (e) SmiCore: the first SMI step is at sample index `ratio`, with k = 1
// ---------------------------------------------------------------------------------------

fn first_steps(overrides: &[String]) -> (u64, Vec<(u64, u64)>) {
    let sc = smiarc_contract::load_scenario("paper", overrides).expect("scenario");
    let mut smi = SmiCore::from_scenario(&sc);
    let ratio = smi.ratio();
    let h = sc.rates.control_period_s;
    let mut steps = Vec::new();
    for idx in 0..(3 * ratio + 1) {
        let t = idx as f64 * h;
        let xbar = [0.1 * (5.0 * t).sin(), 0.5 * (5.0 * t).cos()];
        let u = (3.0 * t).sin();
        if let Some(step) = smi.push_sample(&xbar, u, t) {
            steps.push((idx, step.k));
        }
        assert_eq!(smi.samples_seen(), idx + 1);
    }
    (ratio, steps)
}

#[test]
fn e_smi_core_first_step_is_at_sample_ratio_with_k_one() {
    for overrides in [vec![], vec!["rates.smi_period_s=3e-4".to_string()], vec!["rates.smi_period_s=1e-4".to_string()]]
    {
        let (ratio, steps) = first_steps(&overrides);
        assert!(ratio >= 1);
        assert_eq!(
            steps,
            vec![(ratio, 1), (2 * ratio, 2), (3 * ratio, 3)],
            "ratio {ratio}: SMI steps (sample index, k)"
        );
    }
}

// ---------------------------------------------------------------------------------------
// (f) follow_smi: the relocated ρ̂ contains every θ consistent with all data so far
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct RelocCase {
    theta: Vec<f64>,
    theta_c0: Vec<f64>,
    p0: f64,
    rho_l0: Vec<f64>,
    rho_u0: Vec<f64>,
    data: Vec<(Vec<f64>, f64)>,
}

/// A random θ, a ρ̂(0) that misses it on at least one coordinate (by a gap), a prior ball
/// that contains it, and 12–40 data with |Δ'| ≤ 1.
fn reloc_case() -> impl Strategy<Value = RelocCase> {
    (2usize..=4)
        .prop_flat_map(|p| {
            (
                vec(-2.0f64..2.0, p),
                vec(-1.5f64..1.5, p),
                vec((-1.5f64..1.5, 0.05f64..1.0), p),
                (any::<prop::sample::Index>(), 0.1f64..1.5, any::<bool>()),
                0.005f64..1.5,
                vec((vec(-20.0f64..20.0, p), noise()), 12..=40),
            )
        })
        .prop_map(|(theta, off, boxes, (miss, gap, above), log_factor, raw)| {
            let p = theta.len();
            let j = miss.index(p);
            let (mut rho_l0, mut rho_u0) = (vec![0.0; p], vec![0.0; p]);
            for i in 0..p {
                let (c_off, w) = boxes[i];
                // coordinate j misses θ_j by `gap`; the others may or may not contain it
                let c = if i == j { theta[i] + if above { w + gap } else { -(w + gap) } } else { theta[i] + c_off };
                rho_l0[i] = c - w;
                rho_u0[i] = c + w;
            }
            let theta_c0: Vec<f64> = theta.iter().zip(&off).map(|(t, o)| t + o).collect();
            let d2: f64 = off.iter().map(|o| o * o).sum();
            let p0 = d2.max(0.05) * 10f64.powf(log_factor);
            let data = raw
                .into_iter()
                .map(|(phi, nz)| {
                    let y = phi.iter().zip(&theta).map(|(a, b)| a * b).sum::<f64>() + nz;
                    (phi, y)
                })
                .collect();
            RelocCase { theta, theta_c0, p0, rho_l0, rho_u0, data }
        })
}

#[test]
fn f_follow_smi_relocation_contains_the_exact_feasible_set() {
    use smiarc_contract::scenario::ShrinkProfile;
    use smiarc_controller::bound_relocate::FollowSmi;
    use smiarc_controller::BoundShrink;
    const T: f64 = 0.02;
    let relocated = Cell::new(0usize);
    let checked = Cell::new(0usize);
    let mut runner = TestRunner::new(config(200, 0x5A1A_0006));
    let result = runner.run(&reloc_case(), |case| {
        let p = case.theta.len();
        let mut obe = Obe::new(dv(&case.theta_c0), case.p0, DivergencePolicy::Freeze, 1e-12);
        let mut shrink = BoundShrink::new(&case.rho_l0, &case.rho_u0, T, ShrinkProfile::Linear);
        let mut rule = FollowSmi::new(p);
        let (mut bl, mut bu) = (vec![0.0; p], vec![0.0; p]);
        let (mut lo, mut up, mut dl, mut du) = (vec![0.0; p], vec![0.0; p], vec![0.0; p], vec![0.0; p]);
        // the consistent β's so far, to check "never beyond the evidence"
        let mut used: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
        let mut checks = 0;
        for (k, (phi, y)) in case.data.iter().enumerate() {
            let out = obe.update(&dv(phi), *y);
            prop_assert!(!matches!(out, ObeOutcome::Diverged(_)), "update {k}: {out:?}");
            coordinate_bounds(obe.center(), obe.shape(), &mut bl, &mut bu);
            let t = T * (k + 1) as f64;
            rule.apply(&mut shrink, t, &bl, &bu, true);
            used.push((bl.clone(), bu.clone()));
            if !rule.following() {
                continue;
            }
            // at the relocation, then every 4th datum, and at the end
            let first = rule.counters().first_relocation_t == Some(t);
            if !(first || k % 4 == 0 || k + 1 == case.data.len()) {
                continue;
            }
            checks += 1;
            let (tl, tu) = shrink.targets();
            shrink.evaluate(t, &mut lo, &mut up, &mut dl, &mut du);
            for i in 0..p {
                // θ inside ρ̂ now (P4's premise), and ρ̂ inside every β the rule used
                prop_assert!(lo[i] <= case.theta[i] && case.theta[i] <= up[i], "datum {k}: θ_{i} outside ρ̂");
                for (j, (ul, uu)) in used.iter().enumerate() {
                    prop_assert!(tl[i] >= ul[i] && tu[i] <= uu[i], "datum {k}: ρ̂_{i} beyond β of datum {j}");
                }
                for (sign, target) in [(1.0, tl[i]), (-1.0, tu[i])] {
                    let Some(ext) = exact_bound(&case.theta_c0, case.p0, &case.data[..=k], i, sign) else {
                        continue;
                    };
                    let tol = 1e-6 * (1.0 + ext.abs());
                    if sign > 0.0 {
                        prop_assert!(target <= ext + tol, "datum {k}, θ_{i}: ρ̂_l = {target} > exact min {ext}");
                    } else {
                        prop_assert!(target >= ext - tol, "datum {k}, θ_{i}: ρ̂_u = {target} < exact max {ext}");
                    }
                }
            }
        }
        if rule.following() {
            relocated.set(relocated.get() + 1);
            checked.set(checked.get() + checks);
            prop_assert_eq!(rule.counters().relocations, 1);
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    // ρ̂(0) misses θ in every case: the rule must have noticed in most of them
    let (r, c) = (relocated.get(), checked.get());
    assert!(r >= 150, "only {r} of 200 cases relocated");
    assert!(c >= 2 * r, "{c} checks");
}
