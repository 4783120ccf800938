//! Latency histograms of the benchmark: the stack's own (`smiarc_ipc::latency`: 1 ns … 10
//! s, 3 significant digits, the same percentiles and table), merged across rounds, and
//! rebuilt from a stack run's percentile table.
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
pub use smiarc_ipc::latency::{histogram as new_hist, percentile_table, record_clamped as record, Percentiles as Pcts};

/// The rows (value ns, cumulative count) of a percentile table written by
/// [`smiarc_ipc::latency::percentile_table`] (parsed by smiarc-plots, which draws them).
pub fn parse_hgrm(text: &str) -> Vec<(u64, u64)> {
    smiarc_plots::parse_hgrm(text)
        .map(|rows| rows.iter().map(|r| (r.value_ns as u64, r.total)).collect())
        .unwrap_or_default()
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

/// The percentile curve of `h` for the plot (smiarc-plots' latency chart): the distinct
/// quantile steps, then the maximum at quantile 1.
pub fn curve(h: &Histogram<u64>) -> Vec<smiarc_plots::HgrmPoint> {
    let mut out = vec![];
    if h.is_empty() {
        return out;
    }
    for v in h.iter_quantiles(8) {
        let q = v.quantile_iterated_to();
        if q >= 1.0 {
            break;
        }
        out.push(smiarc_plots::HgrmPoint { value_ns: v.value_iterated_to() as f64, quantile: q, total: 0 });
    }
    out.push(smiarc_plots::HgrmPoint { value_ns: h.max() as f64, quantile: 1.0, total: h.len() });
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
        let rebuilt = from_cdf_points(&stack_run_points(&percentile_table(&h, None), &exact));
        // the percentiles and count are exact; the mean of a rebuilt histogram is not
        let no_mean = |p: Pcts| Pcts { mean: 0.0, ..p };
        assert_eq!(no_mean(Pcts::of(&rebuilt)), no_mean(exact));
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
        let mut pts = stack_run_points(&percentile_table(&a, None), &Pcts::of(&a));
        let mut merged = from_cdf_points(&pts);
        pts = stack_run_points(&percentile_table(&b, None), &Pcts::of(&b));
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
