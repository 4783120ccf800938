//! Decimation for plotting: a trace has up to 200 000 rows, a figure a thousand pixels
//! across. Each bucket of consecutive rows keeps its minimum and its maximum (in time
//! order), so spikes and the envelope of chattering survive; non-finite values are dropped.

/// Min/max decimation of (x, y) into at most `2·buckets` points.
pub fn minmax(x: &[f64], y: &[f64], buckets: usize) -> Vec<(f64, f64)> {
    let n = x.len().min(y.len());
    let buckets = buckets.max(1);
    if n <= 2 * buckets {
        return (0..n).filter(|i| y[*i].is_finite() && x[*i].is_finite()).map(|i| (x[i], y[i])).collect();
    }
    let mut out = Vec::with_capacity(2 * buckets);
    for b in 0..buckets {
        let (lo, hi) = (b * n / buckets, (b + 1) * n / buckets);
        let mut imin = usize::MAX;
        let mut imax = usize::MAX;
        for i in lo..hi {
            let v = y[i];
            if !v.is_finite() || !x[i].is_finite() {
                continue;
            }
            if imin == usize::MAX || v < y[imin] {
                imin = i;
            }
            if imax == usize::MAX || v > y[imax] {
                imax = i;
            }
        }
        if imin == usize::MAX {
            continue;
        }
        let (a, c) = if imin <= imax { (imin, imax) } else { (imax, imin) };
        out.push((x[a], y[a]));
        if c != a {
            out.push((x[c], y[c]));
        }
    }
    out
}

/// The upper envelope of (x, y): the maximum of each of `buckets` consecutive windows, at
/// the x where it occurs (non-finite values dropped).
pub fn envelope_max(x: &[f64], y: &[f64], buckets: usize) -> Vec<(f64, f64)> {
    let n = x.len().min(y.len());
    let buckets = buckets.clamp(1, n.max(1));
    let mut out = Vec::with_capacity(buckets);
    for b in 0..buckets {
        let (lo, hi) = (b * n / buckets, (b + 1) * n / buckets);
        let best = (lo..hi).filter(|i| y[*i].is_finite() && x[*i].is_finite()).max_by(|a, b| y[*a].total_cmp(&y[*b]));
        if let Some(i) = best {
            out.push((x[i], y[i]));
        }
    }
    out
}

/// Splits a polyline where it leaves [lo, hi] (or a value is not finite), so that nothing
/// is drawn off the chart: the off-scale stretch is left out, not clamped to the border.
pub fn segments(points: &[(f64, f64)], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![];
    let mut cur: Vec<(f64, f64)> = vec![];
    for &(x, y) in points {
        if y.is_finite() && y >= lo && y <= hi {
            cur.push((x, y));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_spikes_and_bounds_the_count() {
        let x: Vec<f64> = (0..100_000).map(|i| i as f64).collect();
        let mut y = vec![0.0; 100_000];
        y[54_321] = 7.0;
        y[12_345] = -3.0;
        y[99] = f64::NAN;
        let d = minmax(&x, &y, 500);
        assert!(d.len() <= 1000);
        assert!(d.contains(&(54_321.0, 7.0)));
        assert!(d.contains(&(12_345.0, -3.0)));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0), "time order kept");
        assert!(d.iter().all(|p| p.1.is_finite()));
    }

    #[test]
    fn envelope_takes_window_maxima() {
        let x: Vec<f64> = (0..10).map(|i| i as f64).collect();
        let y = [1.0, 5.0, 2.0, 0.0, f64::NAN, 3.0, 9.0, 1.0, 1.0, 2.0];
        assert_eq!(envelope_max(&x, &y, 2), vec![(1.0, 5.0), (6.0, 9.0)]);
        assert_eq!(envelope_max(&x, &y, 100).len(), 9);
    }

    #[test]
    fn short_series_pass_through() {
        let d = minmax(&[0.0, 1.0, 2.0], &[1.0, f64::NAN, 3.0], 10);
        assert_eq!(d, vec![(0.0, 1.0), (2.0, 3.0)]);
    }

    #[test]
    fn segments_split_out_of_range() {
        let p = [(0.0, 0.0), (1.0, 9.0), (2.0, 0.5), (3.0, 0.6)];
        assert_eq!(segments(&p, -1.0, 1.0), vec![vec![(0.0, 0.0)], vec![(2.0, 0.5), (3.0, 0.6)]]);
    }
}
