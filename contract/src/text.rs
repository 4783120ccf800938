//! Numbers as messages print them. A time computed from periods (k·h, n·h) carries the
//! float noise of the product (39816 · 1e-4 = 3.9816000000000003, 29665 · 1e-4 =
//! 2.9665000000000004); rounded to the nanosecond it prints as meant (3.9816, 2.9665).

/// `x` seconds rounded to the nanosecond, for `{}` in a message: the shortest form that
/// reads back to it has at most 9 decimals. Non-finite values and values beyond 10⁹ s are
/// returned as they are.
pub fn secs(x: f64) -> f64 {
    if !x.is_finite() || x.abs() >= 1e9 {
        return x;
    }
    (x * 1e9).round() / 1e9
}

#[cfg(test)]
mod tests {
    use super::secs;

    #[test]
    fn periods_times_steps_print_as_meant() {
        assert_eq!(format!("{}", 29665.0 * 1e-4), "2.9665000000000004");
        assert_eq!(format!("{}", secs(29665.0 * 1e-4)), "2.9665");
        assert_eq!(format!("{}", 39816.0 * 1e-4), "3.9816000000000003");
        assert_eq!(format!("{}", secs(39816.0 * 1e-4)), "3.9816");
        assert_eq!(format!("{}", secs(0.1 + 0.2)), "0.3");
        assert_eq!(format!("{}", secs(1.5e-9)), "0.000000002");
        assert_eq!(format!("{}", secs(0.0001)), "0.0001");
        assert_eq!(secs(-0.25), -0.25);
        assert!(secs(f64::NAN).is_nan());
        assert_eq!(secs(f64::INFINITY), f64::INFINITY);
        assert_eq!(secs(1e12), 1e12);
    }
}
