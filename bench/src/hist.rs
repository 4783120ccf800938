//! Latency histograms of the benchmark: the same layout as the stack's own
//! (`smiarc_ipc::latency::Latency`: 1 ns … 10 s, 3 significant digits), merged across
//! rounds, and rebuilt from a stack run's percentile table.
//!
//! A stack run leaves its round trips only as `plant_round_trip.hgrm` (HdrHistogram's
//! percentile table) and the exact percentiles in `plant.json`. Both are points of the
//! exact cumulative distribution F: a table row (v, n) is F(v) = n (v is the highest value
//! of its bucket, n the count up to and including it), and the percentile p_q says
//! F(p_q) ≥ ⌈q·N⌉. [`from_cdf_points`] records a histogram whose step CDF G is the largest
//! one below all points, so G ≤ F: its quantiles are upper bounds of the true ones, exact at
//! the table's rows and at p50 … p99.99 and max of one run, and within one table step for
//! a merge of several runs.

use hdrhistogram::Histogram;
use serde::Serialize;

/// A histogram with the stack's bounds and precision.
pub fn new_hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid histogram bounds")
}

/// Records one value (ns), clamped into the histogram's range.
#[inline]
pub fn record(h: &mut Histogram<u64>, ns: u64) {
    let v = ns.clamp(1, h.high());
    let _ = h.record(v);
}

/// The percentiles the benchmark reports, ns.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Pcts {
    pub p50: u64,
    pub p90: u64,
    pub p99: u64,
    pub p999: u64,
    pub p9999: u64,
    pub max: u64,
    pub count: u64,
}

impl Pcts {
    pub fn of(h: &Histogram<u64>) -> Pcts {
        if h.is_empty() {
            return Pcts::default();
        }
        Pcts {
            p50: h.value_at_quantile(0.5),
            p90: h.value_at_quantile(0.9),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            p9999: h.value_at_quantile(0.9999),
            max: h.max(),
            count: h.len(),
        }
    }
}

/// The rows (value ns, cumulative count) of a percentile table written by
/// `smiarc_ipc::latency::Latency::percentile_table` (or [`percentile_table`]).
pub fn parse_hgrm(text: &str) -> Vec<(u64, u64)> {
    let mut rows = vec![];
    for line in text.lines() {
        let mut it = line.split_whitespace();
        let (Some(v), Some(_q), Some(n)) = (it.next(), it.next(), it.next()) else { continue };
        if let (Ok(v), Ok(n)) = (v.parse::<u64>(), n.parse::<u64>()) {
            rows.push((v, n));
        }
    }
    rows
}

/// Rebuilds a histogram from points (v, n) of a cumulative distribution, each meaning
/// "at least n values are ≤ v" (see the module doc). The result has max(n) values.
pub fn from_cdf_points(points: &[(u64, u64)]) -> Histogram<u64> {
    let mut pts: Vec<(u64, u64)> = points.iter().copied().filter(|(v, _)| *v > 0).collect();
    pts.sort_unstable();
    let mut h = new_hist();
    let mut done = 0u64;
    for (v, n) in pts {
        if n > done {
            let v = v.min(h.high());
            let _ = h.record_n(v, n - done);
            done = n;
        }
    }
    h
}

/// The CDF points of one stack run: its percentile table and its exact percentiles.
pub fn stack_run_points(hgrm: &str, exact: &Pcts) -> Vec<(u64, u64)> {
    let mut pts = parse_hgrm(hgrm);
    let n = exact.count;
    if n > 0 {
        for (q, v) in
            [(0.5, exact.p50), (0.9, exact.p90), (0.99, exact.p99), (0.999, exact.p999), (0.9999, exact.p9999)]
        {
            pts.push((v, ((q * n as f64).ceil() as u64).clamp(1, n)));
        }
        pts.push((exact.max, n));
    }
    pts
}

/// HdrHistogram's percentile table (value ns, quantile, cumulative count, 1/(1−q)).
pub fn percentile_table(h: &Histogram<u64>) -> String {
    let mut s = String::from("       Value     Percentile TotalCount 1/(1-Percentile)\n\n");
    if h.is_empty() {
        return s;
    }
    let mut total = 0u64;
    for v in h.iter_quantiles(2) {
        total += v.count_since_last_iteration();
        let q = v.quantile_iterated_to();
        let inv = if q < 1.0 { 1.0 / (1.0 - q) } else { f64::INFINITY };
        s.push_str(&format!("{:12} {:14.12} {:10} {:14.2}\n", v.value_iterated_to(), q, total, inv));
    }
    s.push_str(&format!("#[Mean = {:.1}, Max = {}, Total count = {}]\n", h.mean(), h.max(), h.len()));
    s
}

/// Points (1/(1−q), value ns) of the percentile curve, for the plot: the distinct
/// quantile steps up to the last value below the maximum, then the maximum at 1/(1−q) = N.
pub fn curve(h: &Histogram<u64>) -> Vec<(f64, u64)> {
    let mut out = vec![];
    if h.is_empty() {
        return out;
    }
    let n = h.len() as f64;
    for v in h.iter_quantiles(8) {
        let q = v.quantile_iterated_to();
        if q >= 1.0 {
            break;
        }
        out.push((1.0 / (1.0 - q), v.value_iterated_to()));
    }
    out.push((n, h.max()));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_and_exact_points_rebuild_the_percentiles_of_one_run() {
        let mut h = new_hist();
        let mut x = 12345u64;
        for _ in 0..50_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            record(&mut h, 1000 + (x % 1000) * (x % 7 + 1) + if x.is_multiple_of(997) { 200_000 } else { 0 });
        }
        let exact = Pcts::of(&h);
        let rebuilt = from_cdf_points(&stack_run_points(&percentile_table(&h), &exact));
        assert_eq!(Pcts::of(&rebuilt), exact);
    }

    #[test]
    fn a_rebuilt_merge_bounds_the_true_merge_from_above() {
        let mut a = new_hist();
        let mut b = new_hist();
        for i in 0..20_000u64 {
            record(&mut a, 1000 + i % 3000);
            record(&mut b, 1500 + (i * 7) % 5000);
        }
        let mut truth = a.clone();
        truth.add(&b).unwrap();
        let mut pts = stack_run_points(&percentile_table(&a), &Pcts::of(&a));
        let mut merged = from_cdf_points(&pts);
        pts = stack_run_points(&percentile_table(&b), &Pcts::of(&b));
        merged.add(from_cdf_points(&pts)).unwrap();
        let (t, m) = (Pcts::of(&truth), Pcts::of(&merged));
        assert_eq!(m.count, t.count);
        assert_eq!(m.max, t.max);
        for (tv, mv) in [(t.p50, m.p50), (t.p90, m.p90), (t.p99, m.p99), (t.p999, m.p999)] {
            assert!(mv >= tv && mv as f64 <= tv as f64 * 1.3, "{mv} vs {tv}");
        }
    }

    #[test]
    fn parses_the_stack_table_layout() {
        let t = "       Value     Percentile TotalCount 1/(1-Percentile)\n\n        1605 0.000000000000          1           1.00\n        2079 0.250000000000       1105           1.33\n#[Mean = 4348.9, Max = 1549311, Total count = 4394, Overflow = 0]";
        assert_eq!(parse_hgrm(t), vec![(1605, 1), (2079, 1105)]);
    }
}
