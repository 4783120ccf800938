//! Latency histograms (hdrhistogram): record in the hot loop without allocating, report
//! p50/p90/p99/p99.9/p99.99/max, save a percentile table into the run folder.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// A latency histogram from 1 ns to 10 s at 3 significant digits (allocated once).
pub struct Latency {
    name: String,
    h: Histogram<u64>,
    overflow: u64,
}

/// The percentiles a report gives, ns.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
pub struct Percentiles {
    pub count: u64,
    pub p50: u64,
    pub p90: u64,
    pub p99: u64,
    pub p999: u64,
    pub p9999: u64,
    pub max: u64,
    pub mean: f64,
}

/// An empty histogram with the stack's range and precision: 1 ns … 10 s, 3 significant
/// digits (every latency histogram of the stack and the bench has this layout).
pub fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid histogram bounds")
}

/// Records one value (ns) into `h`, clamped into its range.
#[inline]
pub fn record_clamped(h: &mut Histogram<u64>, ns: u64) {
    let _ = h.record(ns.clamp(1, h.high()));
}

impl Percentiles {
    /// The percentiles of `h` (all 0 when empty).
    pub fn of(h: &Histogram<u64>) -> Percentiles {
        if h.is_empty() {
            return Percentiles::default();
        }
        Percentiles {
            count: h.len(),
            p50: h.value_at_quantile(0.5),
            p90: h.value_at_quantile(0.9),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            p9999: h.value_at_quantile(0.9999),
            max: h.max(),
            mean: h.mean(),
        }
    }
}

/// `h` as HdrHistogram's percentile table (value ns, quantile, cumulative count,
/// 1/(1−q)); the footer gives the overflow count where one is kept.
pub fn percentile_table(h: &Histogram<u64>, overflow: Option<u64>) -> String {
    let mut s = String::from("       Value     Percentile TotalCount 1/(1-Percentile)\n\n");
    let mut total = 0u64;
    if !h.is_empty() {
        for v in h.iter_quantiles(2) {
            total += v.count_since_last_iteration();
            let q = v.quantile_iterated_to();
            let inv = if q < 1.0 { 1.0 / (1.0 - q) } else { f64::INFINITY };
            s.push_str(&format!("{:12} {:14.12} {:10} {:14.2}\n", v.value_iterated_to(), q, total, inv));
        }
    }
    let p = Percentiles::of(h);
    let over = overflow.map(|o| format!(", Overflow = {o}")).unwrap_or_default();
    s.push_str(&format!("#[Mean = {:.1}, Max = {}, Total count = {}{over}]\n", p.mean, p.max, p.count));
    s
}

impl Latency {
    pub fn new(name: &str) -> Self {
        Latency { name: name.to_string(), h: histogram(), overflow: 0 }
    }

    /// Records one value (ns). Values beyond the range are clamped and counted.
    #[inline]
    pub fn record(&mut self, ns: u64) {
        if self.h.record(ns.max(1)).is_err() {
            self.overflow += 1;
            let _ = self.h.record(self.h.high());
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn percentiles(&self) -> Percentiles {
        Percentiles::of(&self.h)
    }

    /// A percentile table (value_ns, quantile, count, 1/(1−q)), HdrHistogram's text layout.
    pub fn percentile_table(&self) -> String {
        percentile_table(&self.h, Some(self.overflow))
    }

    /// Writes `<dir>/<name>.hgrm`.
    pub fn save(&self, dir: &std::path::Path) -> std::io::Result<()> {
        std::fs::write(dir.join(format!("{}.hgrm", self.name)), self.percentile_table())
    }

    /// One line for logs.
    pub fn line(&self) -> String {
        let p = self.percentiles();
        format!(
            "{}: n={} p50={} p90={} p99={} p99.9={} p99.99={} max={} ns",
            self.name, p.count, p.p50, p.p90, p.p99, p.p999, p.p9999, p.max
        )
    }
}
