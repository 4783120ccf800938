//! The pure part of `smiarc doctor`: a core's list of stalls (gaps between back-to-back
//! clock reads) → its stall profile, and the profiles → what loop rates and horizons the
//! machine supports. No clocks, no threads: everything here is tested on synthetic lists.
//!
//! **Late periods at rate f (period h).** The plant wants the command answering a sample
//! within 0.9·h of the sample's publication (docs/plant-contract.md, `--deadline-fraction`).
//! A period's work takes some time too; we take a nominal [`NOMINAL_COMPUTE_NS`] = 10 µs
//! for it (the stack's sample-to-command round trip is 2.3 µs at p50 and 12–30 µs at p99
//! on a 2-vCPU virtual machine, docs/performance.md; the tail is what the probe measures,
//! so the budget is the nominal part with room to spare). The slack is then
//! `0.9·h − 10 µs`: a stall up to the slack is absorbed, a stall g beyond it makes
//! ⌈g/h⌉ periods late (the one it falls into and each further period it covers). The
//! expected share of late periods is the sum of those over the probe, divided by the
//! number of periods in the probe time (f·T), at most 100 %.
//!
//! **Horizons.** A stall longer than the horizon the plant may run without fresh commands
//! ends a run in a safe stop. The horizons compared are [`HORIZONS_S`] (5, 10, 20 ms); the
//! recommendation is the smallest of them that is at least [`HORIZON_MARGIN`] (2×) the
//! longest stall seen: a 10 s probe sees a sample of the machine's stalls, longer ones
//! come over hours.
//!
//! **Grades.** A rate is `ok` when at most [`OK_LATE_PCT`] (0.1 %) of its periods are
//! expected late, `marginal` up to [`MARGINAL_LATE_PCT`] (1 %), `unfit` beyond. The
//! verdicts take the worst core: the loop runs on several cores (controller on one,
//! plant on another), and a stall of either makes a period late.

use serde::Serialize;

/// Gap thresholds counted in the profile, ns (50 µs, 100 µs, 1 ms).
pub const THRESHOLDS_NS: [u64; 3] = [50_000, 100_000, 1_000_000];
/// The loop rates judged: the drive rates 1–4 kHz and the paper's 10 kHz.
pub const RATES_HZ: [u32; 4] = [1_000, 2_000, 4_000, 10_000];
/// The horizons compared with the longest stall, s.
pub const HORIZONS_S: [f64; 3] = [0.005, 0.010, 0.020];
/// The plant's deadline as a fraction of the period (docs/plant-contract.md).
pub const DEADLINE_FRACTION: f64 = 0.9;
/// Nominal compute-and-transport time of one period, ns (see the module doc).
pub const NOMINAL_COMPUTE_NS: u64 = 10_000;
/// A recommended horizon covers this multiple of the longest stall seen.
pub const HORIZON_MARGIN: f64 = 2.0;
/// Grades: late periods (%) up to which a rate is `ok`, then `marginal`.
pub const OK_LATE_PCT: f64 = 0.1;
pub const MARGINAL_LATE_PCT: f64 = 1.0;

/// One core's stall profile.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Profile {
    /// Probe time, s.
    pub seconds: f64,
    /// Gaps recorded (every one at or above the probe's recording threshold).
    pub gaps: u64,
    /// Time lost in the recorded gaps, % of the probe time (0–100).
    pub lost_pct: f64,
    /// Gaps longer than 50 µs / 100 µs / 1 ms, counted.
    pub over_50us: u64,
    pub over_100us: u64,
    pub over_1ms: u64,
    /// The same per second of probe time.
    pub over_50us_per_s: f64,
    pub over_100us_per_s: f64,
    pub over_1ms_per_s: f64,
    /// The longest gap, µs (0 without gaps).
    pub longest_us: f64,
}

/// The stall profile of one core's gaps (ns) over a probe of `duration_ns`.
pub fn profile(gaps_ns: &[u64], duration_ns: u64) -> Profile {
    let seconds = duration_ns as f64 * 1e-9;
    let per_s = |n: u64| if seconds > 0.0 { n as f64 / seconds } else { 0.0 };
    let over = |t: u64| gaps_ns.iter().filter(|g| **g > t).count() as u64;
    let lost: u64 = gaps_ns.iter().sum();
    let lost_pct = if duration_ns > 0 { (100.0 * lost as f64 / duration_ns as f64).min(100.0) } else { 0.0 };
    let [c50, c100, c1000] = THRESHOLDS_NS.map(over);
    Profile {
        seconds,
        gaps: gaps_ns.len() as u64,
        lost_pct,
        over_50us: c50,
        over_100us: c100,
        over_1ms: c1000,
        over_50us_per_s: per_s(c50),
        over_100us_per_s: per_s(c100),
        over_1ms_per_s: per_s(c1000),
        longest_us: gaps_ns.iter().max().copied().unwrap_or(0) as f64 * 1e-3,
    }
}

/// The slack of a period of `period_ns`: what a stall may take before the period is late.
pub fn slack_ns(period_ns: f64) -> f64 {
    (DEADLINE_FRACTION * period_ns - NOMINAL_COMPUTE_NS as f64).max(0.0)
}

/// Expected share of late periods (0–1) at `rate_hz`, from one core's gaps (ns) over a
/// probe of `duration_ns`: each gap beyond the slack makes ⌈g/h⌉ periods late.
pub fn late_fraction(gaps_ns: &[u64], duration_ns: u64, rate_hz: f64) -> f64 {
    let h = 1e9 / rate_hz;
    let periods = duration_ns as f64 / h;
    if periods <= 0.0 {
        return 0.0;
    }
    let slack = slack_ns(h);
    let late: f64 = gaps_ns.iter().map(|g| *g as f64).filter(|g| *g > slack).map(|g| (g / h).ceil()).sum();
    (late / periods).min(1.0)
}

/// `ok`, `marginal` or `unfit` for a share of late periods in %.
pub fn grade(late_pct: f64) -> &'static str {
    if late_pct <= OK_LATE_PCT {
        "ok"
    } else if late_pct <= MARGINAL_LATE_PCT {
        "marginal"
    } else {
        "unfit"
    }
}

/// The verdict for one loop rate (over the worst core).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RateVerdict {
    pub rate_hz: u32,
    pub period_us: f64,
    /// 0.9·h − nominal compute, µs.
    pub slack_us: f64,
    /// Expected late periods, % (the worst core's).
    pub late_pct: f64,
    /// The core it was worst on.
    pub worst_core: usize,
    /// `ok`, `marginal` or `unfit`.
    pub grade: String,
}

/// One core's gaps, as the verdicts take them.
#[derive(Debug, Clone, Copy)]
pub struct CoreGaps<'a> {
    pub core: usize,
    pub gaps_ns: &'a [u64],
    pub duration_ns: u64,
}

/// The verdict of every rate of [`RATES_HZ`], each over the worst of `cores`.
pub fn rate_verdicts(cores: &[CoreGaps]) -> Vec<RateVerdict> {
    RATES_HZ.iter().map(|f| rate_verdict(cores, *f)).collect()
}

fn rate_verdict(cores: &[CoreGaps], rate_hz: u32) -> RateVerdict {
    let f = rate_hz as f64;
    let (worst_core, late) = cores
        .iter()
        .map(|c| (c.core, late_fraction(c.gaps_ns, c.duration_ns, f)))
        .fold((cores.first().map_or(0, |c| c.core), 0.0), |a, b| if b.1 > a.1 { b } else { a });
    let late_pct = 100.0 * late;
    RateVerdict {
        rate_hz,
        period_us: 1e6 / f,
        slack_us: slack_ns(1e9 / f) * 1e-3,
        late_pct,
        worst_core,
        grade: grade(late_pct).into(),
    }
}

/// The longest stall against the horizons of [`HORIZONS_S`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HorizonVerdict {
    /// The longest stall of any core, ms.
    pub longest_stall_ms: f64,
    /// The horizons (s) the longest stall exceeds.
    pub exceeded_s: Vec<f64>,
    /// The smallest horizon (s) of [`HORIZONS_S`] ≥ margin × the longest stall; none if
    /// even the largest is too short.
    pub recommended_s: Option<f64>,
    pub margin: f64,
}

/// Compares the longest stall (µs) with the horizons.
pub fn horizon_verdict(longest_us: f64) -> HorizonVerdict {
    let longest_s = longest_us * 1e-6;
    HorizonVerdict {
        longest_stall_ms: longest_us * 1e-3,
        exceeded_s: HORIZONS_S.iter().copied().filter(|h| longest_s > *h).collect(),
        recommended_s: HORIZONS_S.iter().copied().find(|h| *h >= HORIZON_MARGIN * longest_s),
        margin: HORIZON_MARGIN,
    }
}

/// "1 kHz", "2.5 kHz", "500 Hz".
pub fn rate_label(rate_hz: u32) -> String {
    if rate_hz >= 1000 {
        format!("{} kHz", rate_hz as f64 / 1000.0)
    } else {
        format!("{rate_hz} Hz")
    }
}

/// A duration in ms, shortest readable form ("5", "6.4", "12", "0.12").
fn ms(v: f64) -> String {
    let s = if v >= 10.0 {
        format!("{v:.0}")
    } else if v >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    };
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// "~0.8 %" with a precision that suits the value.
fn pct(v: f64) -> String {
    if v == 0.0 {
        "0 %".into()
    } else if v < 0.001 {
        "< 0.001 %".into()
    } else if v < 0.1 {
        format!("~{v:.3} %")
    } else {
        format!("~{v:.1} %")
    }
}

/// The verdict lines: one per rate, then the horizon.
pub fn verdict_lines(rates: &[RateVerdict], hz: &HorizonVerdict) -> Vec<String> {
    let mut lines: Vec<String> = rates
        .iter()
        .map(|r| {
            format!(
                "{}: {} late periods expected (worst core {}): {}",
                rate_label(r.rate_hz),
                pct(r.late_pct),
                r.worst_core,
                r.grade
            )
        })
        .collect();
    lines.push(horizon_line(hz));
    lines.push(recommendation_line(hz));
    lines
}

fn horizon_line(hz: &HorizonVerdict) -> String {
    let longest = ms(hz.longest_stall_ms);
    let names: Vec<String> = hz.exceeded_s.iter().map(|h| ms(h * 1e3)).collect();
    match names.as_slice() {
        [] => format!(
            "the longest stall {longest} ms is shorter than every horizon (the shortest, {} ms)",
            ms(HORIZONS_S[0] * 1e3)
        ),
        [one] => format!("the longest stall {longest} ms exceeds a {one} ms horizon"),
        [first @ .., last] => {
            format!("the longest stall {longest} ms exceeds the {} and {last} ms horizons", first.join(", "))
        }
    }
}

fn recommendation_line(hz: &HorizonVerdict) -> String {
    let all: Vec<String> = HORIZONS_S.iter().map(|h| ms(h * 1e3)).collect();
    let cover = format!("{}× the longest stall, {} ms", hz.margin, ms(hz.longest_stall_ms));
    match hz.recommended_s {
        Some(h) => format!(
            "horizon: set controller.horizon_s = {h} (the smallest of {} ms that covers {cover})",
            all.join(" / ")
        ),
        None => format!(
            "horizon: none of {} ms covers {cover}; set controller.horizon_s ≥ {:.3} or use a quieter machine",
            all.join(" / "),
            hz.margin * hz.longest_stall_ms * 1e-3
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn profile_of_no_gaps_is_zero() {
        let p = profile(&[], 10 * S);
        assert_eq!((p.gaps, p.over_50us, p.over_100us, p.over_1ms), (0, 0, 0, 0));
        assert_eq!((p.lost_pct, p.longest_us, p.seconds), (0.0, 0.0, 10.0));
    }

    #[test]
    fn profile_counts_strictly_above_each_threshold() {
        // 50 µs exactly is not "over 50 µs"; 100 µs exactly is over 50 but not over 100
        let gaps = [2_000, 50_000, 50_001, 100_000, 100_001, 1_000_000, 1_000_001, 6_400_000];
        let p = profile(&gaps, 2 * S);
        assert_eq!(p.gaps, 8);
        assert_eq!(p.over_50us, 6);
        assert_eq!(p.over_100us, 4);
        assert_eq!(p.over_1ms, 2);
        assert_eq!(p.over_50us_per_s, 3.0);
        assert_eq!(p.over_1ms_per_s, 1.0);
        assert!((p.longest_us - 6400.0).abs() < 1e-9);
        let lost: u64 = gaps.iter().sum();
        assert!((p.lost_pct - 100.0 * lost as f64 / (2 * S) as f64).abs() < 1e-12);
    }

    #[test]
    fn lost_time_is_a_share_of_the_probe_and_at_most_100() {
        let p = profile(&[250_000_000; 2], S);
        assert!((p.lost_pct - 50.0).abs() < 1e-12);
        assert_eq!(profile(&[3 * S], S).lost_pct, 100.0);
        assert_eq!(profile(&[5], 0).lost_pct, 0.0);
    }

    #[test]
    fn slack_is_ninety_percent_of_the_period_minus_compute() {
        assert!((slack_ns(100_000.0) - 80_000.0).abs() < 1e-9); // 10 kHz
        assert!((slack_ns(1_000_000.0) - 890_000.0).abs() < 1e-9); // 1 kHz
        assert_eq!(slack_ns(5_000.0), 0.0); // faster than the nominal compute
    }

    #[test]
    fn a_gap_within_the_slack_costs_nothing() {
        // 10 kHz: slack 80 µs
        assert_eq!(late_fraction(&[80_000, 79_000, 1_000], S, 10_000.0), 0.0);
    }

    #[test]
    fn a_gap_beyond_the_slack_costs_ceil_g_over_h_periods() {
        // 10 kHz, 1 s = 10 000 periods: 81 µs → 1, 100 µs → 1, 100.001 µs → 2, 6.4 ms → 64
        let late = late_fraction(&[81_000, 100_000, 100_001, 6_400_000], S, 10_000.0);
        assert!((late - (1.0 + 1.0 + 2.0 + 64.0) / 10_000.0).abs() < 1e-15);
        // the same gaps at 1 kHz (slack 890 µs): only the 6.4 ms one, 7 periods of 1 000
        let late = late_fraction(&[81_000, 100_000, 100_001, 6_400_000], S, 1_000.0);
        assert!((late - 7.0 / 1_000.0).abs() < 1e-15);
    }

    #[test]
    fn late_fraction_is_at_most_one() {
        assert_eq!(late_fraction(&[900_000; 2000], S, 1_000.0), 1.0);
        assert_eq!(late_fraction(&[900_000], 0, 1_000.0), 0.0);
    }

    #[test]
    fn rate_verdicts_take_the_worst_core() {
        let quiet = [1_000u64; 10];
        let noisy = [200_000u64; 8]; // 8 × 2 periods late at 10 kHz over 10 000 periods
        let cores = [
            CoreGaps { core: 0, gaps_ns: &quiet, duration_ns: S },
            CoreGaps { core: 1, gaps_ns: &noisy, duration_ns: S },
        ];
        let v = rate_verdicts(&cores);
        assert_eq!(v.iter().map(|r| r.rate_hz).collect::<Vec<_>>(), RATES_HZ.to_vec());
        let v10 = &v[3];
        assert_eq!(v10.worst_core, 1);
        assert!((v10.late_pct - 0.16).abs() < 1e-12);
        assert_eq!(v10.grade, "marginal");
        assert!((v10.period_us - 100.0).abs() < 1e-12 && (v10.slack_us - 80.0).abs() < 1e-12);
        // 200 µs fits within the 890 µs slack of 1 kHz
        assert_eq!((v[0].late_pct, v[0].grade.as_str()), (0.0, "ok"));
    }

    #[test]
    fn grades() {
        assert_eq!(grade(0.0), "ok");
        assert_eq!(grade(0.1), "ok");
        assert_eq!(grade(0.5), "marginal");
        assert_eq!(grade(1.0), "marginal");
        assert_eq!(grade(1.01), "unfit");
    }

    #[test]
    fn horizon_verdict_names_what_the_longest_stall_exceeds() {
        let v = horizon_verdict(6_400.0); // 6.4 ms
        assert_eq!(v.exceeded_s, vec![0.005]);
        assert_eq!(v.recommended_s, Some(0.020)); // 2 × 6.4 = 12.8 ms
        let v = horizon_verdict(2_400.0);
        assert!(v.exceeded_s.is_empty());
        assert_eq!(v.recommended_s, Some(0.005));
        let v = horizon_verdict(2_600.0); // 5.2 ms needed
        assert_eq!(v.recommended_s, Some(0.010));
        let v = horizon_verdict(25_000.0);
        assert_eq!(v.exceeded_s, vec![0.005, 0.010, 0.020]);
        assert_eq!(v.recommended_s, None);
    }

    #[test]
    fn verdict_lines_read_as_documented() {
        let gaps = [6_400_000u64];
        let cores = [CoreGaps { core: 1, gaps_ns: &gaps, duration_ns: 10 * S }];
        let rates = rate_verdicts(&cores);
        let lines = verdict_lines(&rates, &horizon_verdict(6_400.0));
        assert_eq!(lines.len(), RATES_HZ.len() + 2);
        // 64 of 100 000 periods
        assert_eq!(lines[3], "10 kHz: ~0.064 % late periods expected (worst core 1): ok");
        assert_eq!(lines[4], "the longest stall 6.4 ms exceeds a 5 ms horizon");
        assert!(lines[5].starts_with("horizon: set controller.horizon_s = 0.02 "), "{}", lines[5]);
        let none = verdict_lines(&rates, &horizon_verdict(12_000.0));
        assert_eq!(none[4], "the longest stall 12 ms exceeds the 5 and 10 ms horizons");
        let all = verdict_lines(&rates, &horizon_verdict(30_000.0));
        assert_eq!(all[4], "the longest stall 30 ms exceeds the 5, 10 and 20 ms horizons");
        let short = verdict_lines(&rates, &horizon_verdict(120.0));
        assert_eq!(short[4], "the longest stall 0.12 ms is shorter than every horizon (the shortest, 5 ms)");
        assert!(none[5].contains("none of 5 / 10 / 20 ms covers 2× the longest stall, 12 ms"), "{}", none[5]);
        assert!(none[5].contains("controller.horizon_s ≥ 0.024"), "{}", none[5]);
    }

    #[test]
    fn milliseconds_read_short() {
        assert_eq!(ms(5.0), "5");
        assert_eq!(ms(6.4), "6.4");
        assert_eq!(ms(16.73), "17");
        assert_eq!(ms(0.12), "0.12");
        assert_eq!(ms(0.1), "0.1");
        assert_eq!(ms(0.0), "0");
    }

    #[test]
    fn rate_labels() {
        assert_eq!(rate_label(1_000), "1 kHz");
        assert_eq!(rate_label(10_000), "10 kHz");
        assert_eq!(rate_label(2_500), "2.5 kHz");
        assert_eq!(rate_label(500), "500 Hz");
    }
}
