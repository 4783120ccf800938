//! Property tests of the DPVB adaptation law (24)–(27) and the bound-shrinking algorithm
//! (28)–(29), driven together as the control loop drives them.
//!
//! (e) P1 (26) ρ̂_l ≤ θ̂ ≤ ρ̂_u at every control step, for random β sequences (tightening,
//!     loosening, non-finite, reversed, crossing, meeting) at random SMI instants (some late),
//!     and random large/small Γτ; P2 (27) θ̃ᵀ[Γ⁻¹Proj(Γτ) − τ] ≤ 0 (up to rounding) at every
//!     step when every β contains the true θ.
//! (f) ρ̂ never widens (sampled at every control step and three points in between), the
//!     targets follow the reference rule max/min of the valid β, non-finite or reversed β
//!     entries are ignored and counted (and change nothing: a twin fed a harmless loose β
//!     instead gives bit-identical ρ̂ and ρ̂̇ at every sample), and a parameter whose bounds
//!     would cross freezes where it is, for good. Both shrink profiles.

// θ̂, θ, Γ, τ and the bounds are parallel arrays indexed by parameter.
#![allow(clippy::needless_range_loop)]

use proptest::prelude::*;
use proptest::test_runner::Config as ProptestConfig;
use smiarc_contract::scenario::ShrinkProfile;
use smiarc_controller::bound_shrink::{BoundShrink, ShrinkCounters};
use smiarc_controller::dpvb;
use smiarc_controller::{ControllerCore, ControllerKind};

// ---------------------------------------------------------------------------------------
// helpers

/// SplitMix64: the per-step Γτ stream (too long to draw through proptest itself).
struct SplitMix(u64);

impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Log-uniform magnitude in [10^lo, 10^hi).
    fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        10f64.powf(lo + (hi - lo) * self.unit())
    }
}

#[derive(Debug, Clone, Default)]
struct Bounds {
    lo: Vec<f64>,
    up: Vec<f64>,
    dlo: Vec<f64>,
    dup: Vec<f64>,
}

impl Bounds {
    fn new(p: usize) -> Self {
        Bounds { lo: vec![0.0; p], up: vec![0.0; p], dlo: vec![0.0; p], dup: vec![0.0; p] }
    }
    fn eval(&mut self, b: &BoundShrink, t: f64) {
        b.evaluate(t, &mut self.lo, &mut self.up, &mut self.dlo, &mut self.dup);
    }
    fn now(&self) -> (&[f64], &[f64], &[f64], &[f64]) {
        (&self.lo, &self.up, &self.dlo, &self.dup)
    }
}

fn profile_strategy() -> impl Strategy<Value = ShrinkProfile> {
    prop_oneof![Just(ShrinkProfile::Linear), Just(ShrinkProfile::Smooth)]
}

/// What one β entry does relative to the current targets [tl, tu].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// A sub-interval of the targets.
    Tighten,
    /// A super-interval (changes nothing).
    Loosen,
    /// Lower tighter, upper looser.
    LowOnly,
    /// Upper tighter, lower looser.
    HighOnly,
    /// β_l = β_u inside the targets (the bounds meet).
    Meet,
    /// One or both entries NaN / ±∞ (selector 0..9).
    NonFinite(u8),
    /// Finite β_l > β_u.
    Reversed,
    /// An interval entirely above (a < 0.5) or below the targets: the bounds would cross.
    Cross,
}

#[derive(Debug, Clone, Copy)]
struct Entry {
    kind: Kind,
    a: f64,
    b: f64,
}

fn kind_strategy(allow_cross: bool) -> BoxedStrategy<Kind> {
    let common = prop_oneof![
        4 => Just(Kind::Tighten),
        2 => Just(Kind::Loosen),
        1 => Just(Kind::LowOnly),
        1 => Just(Kind::HighOnly),
        1 => Just(Kind::Meet),
        2 => (0u8..9).prop_map(Kind::NonFinite),
        1 => Just(Kind::Reversed),
    ];
    if allow_cross {
        prop_oneof![8 => common, 1 => Just(Kind::Cross)].boxed()
    } else {
        common.boxed()
    }
}

fn entry_strategy(allow_cross: bool) -> impl Strategy<Value = Entry> {
    (kind_strategy(allow_cross), 0.0f64..1.0, 0.0f64..1.0).prop_map(|(kind, a, b)| Entry { kind, a, b })
}

/// One β arrival: `gap` SMI periods after the previous nominal instant, `late` control
/// steps after that instant (0 most of the time), one entry per parameter.
#[derive(Debug, Clone)]
struct Event {
    gap: usize,
    late_frac: Option<f64>,
    entries: Vec<Entry>,
}

fn events_strategy(p: usize, allow_cross: bool) -> impl Strategy<Value = Vec<Event>> {
    prop::collection::vec(
        (
            prop_oneof![4 => Just(1usize), 1 => 2usize..4],
            prop_oneof![3 => Just(None), 1 => (0.0f64..1.0).prop_map(Some)],
            prop::collection::vec(entry_strategy(allow_cross), p),
        )
            .prop_map(|(gap, late_frac, entries)| Event { gap, late_frac, entries }),
        1..12,
    )
}

/// Control-step index of each event (strictly increasing). `ratio` = T/h.
fn event_steps(events: &[Event], ratio: usize) -> Vec<usize> {
    let mut nominal = 0usize;
    let mut last: Option<usize> = None;
    let mut out = Vec::with_capacity(events.len());
    for ev in events {
        nominal += ev.gap * ratio;
        let late = ev.late_frac.map_or(0, |f| (f * ratio as f64) as usize);
        let mut k = nominal + late;
        if let Some(l) = last {
            k = k.max(l + 1);
        }
        out.push(k);
        last = Some(k);
    }
    out
}

const NON_FINITE: [f64; 3] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];

/// β entry for the current targets [tl, tu]. With `theta = Some(θ_i)` the result always
/// contains θ_i (or is ignored by the rule: non-finite or reversed).
fn make_beta(e: &Entry, tl: f64, tu: f64, theta: Option<f64>) -> (f64, f64) {
    let w = tu - tl;
    let (lo, hi) = (e.a.min(e.b), e.a.max(e.b));
    match (e.kind, theta) {
        (Kind::Tighten, None) => (tl + lo * w, tl + hi * w),
        (Kind::Tighten, Some(th)) => ((tl + e.a * (th - tl)).min(th), (th + e.b * (tu - th)).max(th)),
        (Kind::Loosen, _) => (tl - e.a * (w + 1.0), tu + e.b * (w + 1.0)),
        (Kind::LowOnly, None) => (tl + e.a * w, tu + e.b * (w + 1.0)),
        (Kind::LowOnly, Some(th)) => ((tl + e.a * (th - tl)).min(th), tu + e.b * (w + 1.0)),
        (Kind::HighOnly, None) => (tl - e.a * (w + 1.0), tu - e.b * w),
        (Kind::HighOnly, Some(th)) => (tl - e.a * (w + 1.0), (th + e.b * (tu - th)).max(th)),
        (Kind::Meet, None) => {
            let m = (tl + e.a * w).min(tu);
            (m, m)
        }
        (Kind::Meet, Some(th)) => (th, th),
        (Kind::NonFinite(sel), _) => {
            let finite = (tl + lo * w, tl + hi * w);
            let bad = NON_FINITE[(sel % 3) as usize];
            match sel / 3 {
                0 => (bad, finite.1),
                1 => (finite.0, bad),
                _ => (bad, NON_FINITE[((sel + 1) % 3) as usize]),
            }
        }
        (Kind::Reversed, _) => {
            let m = tl + e.a * w;
            let d = 1e-9 + e.b * (w + 1.0);
            (m + d, m - d)
        }
        (Kind::Cross, None) => {
            let d = 1e-9 + e.b * (w + 1.0);
            if e.a < 0.5 {
                (tu + d, tu + 2.0 * d)
            } else {
                (tl - 2.0 * d, tl - d)
            }
        }
        (Kind::Cross, Some(_)) => unreachable!("no crossing β when θ must stay inside"),
    }
}

/// Initial bounds [l, u], l < u, plus a point strictly inside for θ̂(0) and θ.
fn initial_bounds_strategy(p: usize) -> impl Strategy<Value = Vec<(f64, f64, f64, f64)>> {
    prop::collection::vec(
        (-10.0f64..10.0, 1e-3f64..20.0, 0.0f64..1.0, 0.0f64..1.0).prop_map(|(l, w, a, b)| (l, l + w, a, b)),
        p,
    )
}

// ---------------------------------------------------------------------------------------
// (e) DPVB: P1 and P2

#[derive(Debug, Clone)]
struct DpvbCase {
    profile: ShrinkProfile,
    h: f64,
    ratio: usize,
    init: Vec<(f64, f64, f64, f64)>,
    gamma_exp: Vec<Option<f64>>,
    events: Vec<Event>,
    seed: u64,
}

fn dpvb_case(allow_cross: bool) -> impl Strategy<Value = DpvbCase> {
    (1usize..6).prop_flat_map(move |p| {
        (
            profile_strategy(),
            prop_oneof![Just(1e-4), Just(1e-3), Just(5e-5), Just(0.1)],
            prop_oneof![Just(1usize), 2usize..8, 8usize..120],
            initial_bounds_strategy(p),
            prop::collection::vec(prop_oneof![1 => Just(None), 9 => (-3.0f64..4.0).prop_map(Some)], p),
            events_strategy(p, allow_cross),
            any::<u64>(),
        )
            .prop_map(|(profile, h, ratio, init, gamma_exp, events, seed)| DpvbCase {
                profile,
                h,
                ratio,
                init,
                gamma_exp,
                events,
                seed,
            })
    })
}

/// Runs the loop of `ControllerCore::step` (bounds at t, DPVB step, clamp into ρ̂(t + h))
/// and checks P1 at every step; with `contain`, every β contains θ and P2 is checked too.
fn run_dpvb(case: &DpvbCase, contain: bool) -> Result<(), TestCaseError> {
    let p = case.init.len();
    let lo0: Vec<f64> = case.init.iter().map(|c| c.0).collect();
    let up0: Vec<f64> = case.init.iter().map(|c| c.1).collect();
    let mut theta_hat: Vec<f64> = case.init.iter().map(|c| c.0 + c.2 * (c.1 - c.0)).collect();
    let theta: Vec<f64> = case.init.iter().map(|c| c.0 + c.3 * (c.1 - c.0)).collect();
    let gamma: Vec<f64> = case.gamma_exp.iter().map(|g| g.map_or(0.0, |e| 10f64.powf(e))).collect();
    let h = case.h;
    let period = h * case.ratio as f64;
    let mut shrink = BoundShrink::new(&lo0, &up0, period, case.profile);
    let steps = event_steps(&case.events, case.ratio);
    let n_steps = steps.last().copied().unwrap_or(0) + 2 * case.ratio + 3;
    let mut rng = SplitMix(case.seed);
    let mut now = Bounds::new(p);
    let mut next = Bounds::new(p);
    let mut rate = vec![0.0; p];
    let mut tau = vec![0.0; p];
    let mut sign = vec![1.0; p];
    let mut ev = 0usize;
    let (mut bl, mut bu) = (vec![0.0; p], vec![0.0; p]);
    for k in 0..n_steps {
        let t = k as f64 * h;
        while ev < steps.len() && steps[ev] == k {
            let (tl, tu) = shrink.targets();
            for i in 0..p {
                let th = if contain { Some(theta[i]) } else { None };
                (bl[i], bu[i]) = make_beta(&case.events[ev].entries[i], tl[i], tu[i], th);
            }
            shrink.apply_beta(t, &bl, &bu);
            ev += 1;
        }
        now.eval(&shrink, t);
        for i in 0..p {
            prop_assert!(now.lo[i] <= now.up[i], "k={k} i={i}: ρ̂_l {} > ρ̂_u {}", now.lo[i], now.up[i]);
            prop_assert!(
                now.lo[i] <= theta_hat[i] && theta_hat[i] <= now.up[i],
                "P1 violated at k={k} (t={t}) i={i}: ρ̂_l={:e} θ̂={:e} ρ̂_u={:e} (Δl={:e}, Δu={:e})",
                now.lo[i],
                theta_hat[i],
                now.up[i],
                theta_hat[i] - now.lo[i],
                now.up[i] - theta_hat[i]
            );
        }
        // Γτ: blocks of one sign, magnitudes from tiny to huge, sometimes exactly 0
        for i in 0..p {
            if rng.unit() < 0.1 {
                sign[i] = -sign[i];
            }
            let u = rng.unit();
            let mag = if u < 0.05 {
                0.0
            } else if u < 0.45 {
                rng.log_uniform(-8.0, 0.0)
            } else if u < 0.8 {
                rng.log_uniform(0.0, 4.0)
            } else {
                rng.log_uniform(4.0, 14.0)
            };
            rate[i] = sign[i] * mag;
            tau[i] = if gamma[i] > 0.0 { rate[i] / gamma[i] } else { sign[i] * rng.log_uniform(-3.0, 3.0) };
            // the rate dpvb_step will use
            rate[i] = gamma[i] * tau[i];
        }
        if contain {
            for i in 0..p {
                prop_assert!(
                    now.lo[i] <= theta[i] && theta[i] <= now.up[i],
                    "θ left ρ̂ although every β contained it: k={k} i={i} [{:e}, {:e}] ∌ {:e}",
                    now.lo[i],
                    now.up[i],
                    theta[i]
                );
            }
            let p2 = dpvb::p2_value(&theta_hat, &theta, &gamma, &tau, now.now());
            let mut scale = 0.0;
            for i in 0..p {
                if gamma[i] > 0.0 {
                    let err = (theta_hat[i] - theta[i]).abs();
                    scale += err * (tau[i].abs() + (now.dlo[i].abs() + now.dup[i].abs()) / gamma[i]);
                }
            }
            prop_assert!(
                p2 <= 1e-12 * scale,
                "P2 violated at k={k}: θ̃ᵀ[Γ⁻¹Proj(Γτ) − τ] = {p2:e} (scale {scale:e}); \
                 θ̂={theta_hat:?} θ={theta:?} Γ={gamma:?} τ={tau:?} bounds={now:?}"
            );
        }
        // bounds_next at the time the next step will evaluate them, (k + 1)·h: that is the
        // contract of dpvb_step. (ControllerCore uses t + h instead, which differs from
        // (k + 1)·h by rounding; see controller_core_keeps_p1_at_its_sample_times.)
        next.eval(&shrink, (k + 1) as f64 * h);
        dpvb::dpvb_step(&mut theta_hat, &gamma, &tau, h, now.now(), (&next.lo, &next.up));
        for i in 0..p {
            prop_assert!(theta_hat[i].is_finite());
            prop_assert!(
                next.lo[i] <= theta_hat[i] && theta_hat[i] <= next.up[i],
                "θ̂ outside ρ̂(t+h) right after dpvb_step: k={k} i={i}"
            );
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1024, failure_persistence: None, ..ProptestConfig::default() })]

    /// (e) P1 at every step, with every kind of β, crossing ones included.
    #[test]
    fn dpvb_keeps_theta_hat_inside_the_moving_bounds(case in dpvb_case(true)) {
        run_dpvb(&case, false)?;
    }

    /// (e) P1 and P2 at every step when every β contains the true θ.
    #[test]
    fn dpvb_p2_holds_when_bounds_contain_theta(case in dpvb_case(false)) {
        run_dpvb(&case, true)?;
    }
}

/// The same property through the real loop: `ControllerCore` (smi-arc, paper scenario) at the
/// sample times t_k = k·h that `simulate` uses, random states x̄ (so Γτ = Γφ_c s is large and
/// θ̂ rides on the moving bounds), β sequences as above (containing the true θ or not).
/// P1 is checked on what `step` reports: `theta_hat()` (θ̂ used at t_k) against `rho()` (ρ̂(t_k)).
fn run_core(events: &[Event], contain: bool, seed: u64) -> Result<(), TestCaseError> {
    let sc = smiarc_contract::load_scenario("paper", &[]).expect("paper scenario");
    let theta = sc.plant.theta.clone();
    let p = theta.len();
    let h = sc.rates.control_period_s;
    let ratio = sc.smi_ratio() as usize;
    let mut core = ControllerCore::from_scenario(&sc, ControllerKind::SmiArc);
    let steps = event_steps(events, ratio);
    let n_steps = steps.last().copied().unwrap_or(0) + ratio + 3;
    let mut rng = SplitMix(seed);
    let (mut bl, mut bu) = (vec![0.0; p], vec![0.0; p]);
    let mut ev = 0usize;
    let mut x = [0.0f64; 2];
    for k in 0..n_steps {
        let t = k as f64 * h;
        while ev < steps.len() && steps[ev] == k {
            let (tl, tu) = core.shrink().targets();
            for i in 0..p {
                let th = if contain { Some(theta[i]) } else { None };
                (bl[i], bu[i]) = make_beta(&events[ev].entries[i], tl[i], tu[i], th);
            }
            core.apply_bounds(t, &bl, &bu, true);
            ev += 1;
        }
        // a wandering state, now and then a jump
        if rng.unit() < 0.02 {
            x = [2.0 * rng.unit() - 1.0, 20.0 * rng.unit() - 10.0];
        } else {
            x[0] += 0.01 * (rng.unit() - 0.5);
            x[1] += 0.5 * (rng.unit() - 0.5);
        }
        let out = core.step(t, &x);
        prop_assert!(out.u.abs() <= core.u_max());
        let th = core.theta_hat();
        let (lo, up) = core.rho();
        for i in 0..p {
            prop_assert!(
                lo[i] <= th[i] && th[i] <= up[i],
                "P1 violated by ControllerCore at k={k} (t={t}) i={i}: ρ̂_l={:e} θ̂={:e} ρ̂_u={:e} \
                 (θ̂ − ρ̂_l = {:e}, ρ̂_u − θ̂ = {:e})",
                lo[i],
                th[i],
                up[i],
                th[i] - lo[i],
                up[i] - th[i]
            );
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, failure_persistence: None, ..ProptestConfig::default() })]

    /// (e) P1 through `ControllerCore::step` at t_k = k·h.
    #[test]
    fn controller_core_keeps_p1_at_its_sample_times(
        events in events_strategy(4, true),
        contain in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let events: Vec<Event> = if contain {
            // no crossing β when θ must stay inside: turn them into tightening ones
            events
                .into_iter()
                .map(|mut e| {
                    for en in &mut e.entries {
                        if en.kind == Kind::Cross {
                            en.kind = Kind::Tighten;
                        }
                    }
                    e
                })
                .collect()
        } else {
            events
        };
        run_core(&events, contain, seed)?;
    }
}

// ---------------------------------------------------------------------------------------
// (f) bound shrinking

#[derive(Debug, Clone)]
struct ShrinkCase {
    profile: ShrinkProfile,
    h: f64,
    ratio: usize,
    init: Vec<(f64, f64, f64, f64)>,
    events: Vec<Event>,
}

fn shrink_case() -> impl Strategy<Value = ShrinkCase> {
    (1usize..5).prop_flat_map(|p| {
        (
            profile_strategy(),
            prop_oneof![Just(1e-4), Just(1e-3), Just(5e-5), Just(0.1)],
            prop_oneof![Just(1usize), 2usize..8, 8usize..100],
            initial_bounds_strategy(p),
            events_strategy(p, true),
        )
            .prop_map(|(profile, h, ratio, init, events)| ShrinkCase { profile, h, ratio, init, events })
    })
}

/// The reference rule of (28)–(29) with the robustness rules of docs/paper-notes.md.
struct Reference {
    tl: Vec<f64>,
    tu: Vec<f64>,
    frozen: Vec<bool>,
    counters: ShrinkCounters,
}

fn run_shrink(case: &ShrinkCase) -> Result<(), TestCaseError> {
    let p = case.init.len();
    let lo0: Vec<f64> = case.init.iter().map(|c| c.0).collect();
    let up0: Vec<f64> = case.init.iter().map(|c| c.1).collect();
    let h = case.h;
    let period = h * case.ratio as f64;
    let mut b = BoundShrink::new(&lo0, &up0, period, case.profile);
    // the twin gets a harmless loose interval wherever `b` gets an entry the rule ignores
    let mut twin = BoundShrink::new(&lo0, &up0, period, case.profile);
    let mut rf =
        Reference { tl: lo0.clone(), tu: up0.clone(), frozen: vec![false; p], counters: ShrinkCounters::default() };
    let mut frozen_at: Vec<Option<(f64, f64)>> = vec![None; p];
    let steps = event_steps(&case.events, case.ratio);
    let n_steps = steps.last().copied().unwrap_or(0) + 2 * case.ratio + 3;
    let mut prev: Option<Bounds> = None;
    let mut cur = Bounds::new(p);
    let mut tw = Bounds::new(p);
    let mut last_apply = f64::NEG_INFINITY;
    let (mut bl, mut bu, mut sl, mut su) = (vec![0.0; p], vec![0.0; p], vec![0.0; p], vec![0.0; p]);
    let mut ev = 0usize;

    // one sample: monotone, ordered, frozen constant, equal to the twin, at target after the ramp
    let check = |cur: &Bounds,
                 tw: &Bounds,
                 prev: &mut Option<Bounds>,
                 rf: &Reference,
                 frozen_at: &[Option<(f64, f64)>],
                 t: f64,
                 last_apply: f64|
     -> Result<(), TestCaseError> {
        for i in 0..p {
            prop_assert!(cur.lo[i] <= cur.up[i], "t={t} i={i}: ρ̂_l {:e} > ρ̂_u {:e}", cur.lo[i], cur.up[i]);
            prop_assert!(cur.lo[i] >= lo0[i] && cur.up[i] <= up0[i], "t={t} i={i}: outside ρ̂(0)");
            prop_assert!(cur.lo[i] <= rf.tl[i] && cur.up[i] >= rf.tu[i], "t={t} i={i}: beyond the target");
            prop_assert!(
                cur.dlo[i] >= 0.0 && cur.dup[i] <= 0.0,
                "t={t} i={i}: rate widens ({:e}, {:e})",
                cur.dlo[i],
                cur.dup[i]
            );
            if let Some(pr) = prev.as_ref() {
                prop_assert!(
                    cur.lo[i] >= pr.lo[i],
                    "ρ̂_l decreased at t={t} i={i}: {:e} -> {:e} (by {:e})",
                    pr.lo[i],
                    cur.lo[i],
                    pr.lo[i] - cur.lo[i]
                );
                prop_assert!(
                    cur.up[i] <= pr.up[i],
                    "ρ̂_u increased at t={t} i={i}: {:e} -> {:e} (by {:e})",
                    pr.up[i],
                    cur.up[i],
                    cur.up[i] - pr.up[i]
                );
            }
            if let Some((fl, fu)) = frozen_at[i] {
                prop_assert!(
                    cur.lo[i] == fl && cur.up[i] == fu && cur.dlo[i] == 0.0 && cur.dup[i] == 0.0,
                    "frozen parameter {i} moved at t={t}: [{:e}, {:e}] (frozen at [{fl:e}, {fu:e}])",
                    cur.lo[i],
                    cur.up[i]
                );
            }
            if t >= last_apply + period * (1.0 + 1e-6) && !rf.frozen[i] {
                prop_assert!(
                    cur.lo[i] == rf.tl[i] && cur.up[i] == rf.tu[i] && cur.dlo[i] == 0.0 && cur.dup[i] == 0.0,
                    "t={t} i={i}: ramp over but ρ̂ = [{:e}, {:e}] ≠ target [{:e}, {:e}]",
                    cur.lo[i],
                    cur.up[i],
                    rf.tl[i],
                    rf.tu[i]
                );
            }
        }
        prop_assert_eq!(&cur.lo, &tw.lo, "ignored β entries changed ρ̂_l at t={}", t);
        prop_assert_eq!(&cur.up, &tw.up, "ignored β entries changed ρ̂_u at t={}", t);
        prop_assert_eq!(&cur.dlo, &tw.dlo, "ignored β entries changed ρ̂̇_l at t={}", t);
        prop_assert_eq!(&cur.dup, &tw.dup, "ignored β entries changed ρ̂̇_u at t={}", t);
        *prev = Some(cur.clone());
        Ok(())
    };

    for k in 0..n_steps {
        // samples strictly between the control instants k − 1 and k
        if k > 0 {
            for j in 1..4 {
                let t = (4 * (k - 1) + j) as f64 * h / 4.0;
                cur.eval(&b, t);
                tw.eval(&twin, t);
                check(&cur, &tw, &mut prev, &rf, &frozen_at, t, last_apply)?;
            }
        }
        let t = k as f64 * h;
        cur.eval(&b, t);
        tw.eval(&twin, t);
        check(&cur, &tw, &mut prev, &rf, &frozen_at, t, last_apply)?;
        while ev < steps.len() && steps[ev] == k {
            let before = cur.clone();
            rf.counters.received += 1;
            for i in 0..p {
                (bl[i], bu[i]) = make_beta(&case.events[ev].entries[i], rf.tl[i], rf.tu[i], None);
                (sl[i], su[i]) = (bl[i], bu[i]);
                if rf.frozen[i] {
                    continue;
                }
                let valid = bl[i].is_finite() && bu[i].is_finite() && bl[i] <= bu[i];
                if !valid {
                    rf.counters.ignored_entries += 1;
                    (sl[i], su[i]) = (rf.tl[i] - 1.0, rf.tu[i] + 1.0);
                    continue;
                }
                if bl[i] < rf.tl[i] && bu[i] > rf.tu[i] {
                    rf.counters.looser_entries += 1; // changes nothing, but is counted
                }
                let (nl, nu) = (rf.tl[i].max(bl[i]), rf.tu[i].min(bu[i]));
                if nl > nu {
                    rf.frozen[i] = true;
                    rf.counters.frozen += 1;
                    frozen_at[i] = Some((before.lo[i], before.up[i]));
                    (rf.tl[i], rf.tu[i]) = (before.lo[i], before.up[i]);
                } else {
                    (rf.tl[i], rf.tu[i]) = (nl, nu);
                }
            }
            b.apply_beta(t, &bl, &bu);
            twin.apply_beta(t, &sl, &su);
            last_apply = t;
            ev += 1;
            prop_assert_eq!(b.counters(), rf.counters, "counters after β #{} at t={}", ev, t);
            prop_assert_eq!(b.frozen(), &rf.frozen[..], "frozen flags after β #{} at t={}", ev, t);
            let (tl, tu) = b.targets();
            prop_assert_eq!(tl, &rf.tl[..], "lower targets after β #{} at t={} (β_l={:?})", ev, t, bl);
            prop_assert_eq!(tu, &rf.tu[..], "upper targets after β #{} at t={} (β_u={:?})", ev, t, bu);
            // applying β does not move ρ̂ at the instant itself (continuity of (28)–(29))
            cur.eval(&b, t);
            tw.eval(&twin, t);
            prop_assert_eq!(&cur.lo, &before.lo, "ρ̂_l jumped when β arrived at t={}", t);
            prop_assert_eq!(&cur.up, &before.up, "ρ̂_u jumped when β arrived at t={}", t);
            check(&cur, &tw, &mut prev, &rf, &frozen_at, t, last_apply)?;
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1024, failure_persistence: None, ..ProptestConfig::default() })]

    /// (f) never widens, follows the reference rule, ignores non-finite and reversed β,
    /// freezes crossing parameters, for both profiles.
    #[test]
    fn bound_shrink_never_widens_ignores_bad_beta_and_freezes(case in shrink_case()) {
        run_shrink(&case)?;
    }
}

/// (f) deterministic: a frozen parameter ignores a later β that would tighten it, and a
/// non-finite entry of a frozen parameter is not counted (it is ignored because of the freeze).
#[test]
fn frozen_parameter_ignores_later_tightening_beta() {
    for profile in [ShrinkProfile::Linear, ShrinkProfile::Smooth] {
        let mut b = BoundShrink::new(&[0.0, 0.0], &[1.0, 1.0], 0.02, profile);
        let mut bd = Bounds::new(2);
        b.apply_beta(0.02, &[0.4, 0.1], &[0.5, 0.9]);
        bd.eval(&b, 0.03); // half way: [0.2, 0.75] for f = x and for 3x² − 2x³
        let mid = (bd.lo[0], bd.up[0]);
        assert!((mid.0 - 0.2).abs() < 1e-12 && (mid.1 - 0.75).abs() < 1e-12, "{mid:?}");
        b.apply_beta(0.03, &[0.6, 0.2], &[0.7, 0.8]); // 0.6 > target_u 0.5: parameter 0 crosses
        assert_eq!(b.frozen(), &[true, false]);
        assert_eq!(b.counters().frozen, 1);
        for (i, t) in [0.03, 0.031, 0.05, 0.07, 1.0].into_iter().enumerate() {
            if i == 2 {
                b.apply_beta(t, &[0.3, 0.3], &[0.31, 0.7]); // would tighten parameter 0
                b.apply_beta(t + 1e-4, &[f64::NAN, 0.3], &[0.31, 0.7]);
                assert_eq!(b.counters().ignored_entries, 0);
            }
            bd.eval(&b, t);
            assert_eq!((bd.lo[0], bd.up[0]), mid, "t = {t}");
            assert_eq!((bd.dlo[0], bd.dup[0]), (0.0, 0.0));
        }
        bd.eval(&b, 1.0);
        assert_eq!((bd.lo[1], bd.up[1]), (0.3, 0.7));
    }
}
