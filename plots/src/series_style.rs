//! The latency chart's series styles: each series its own colour and a dash pattern, so
//! that the nine cases of a default bench run (and the analysis variants beside them) can
//! be told apart, also in grey print: colour `i mod 10`, dash `i mod 3`.

/// Ten colours that read apart on white (the Tableau 10 hues, darkened where light).
pub const LATENCY_COLOURS: [(u8, u8, u8); 10] = [
    (31, 94, 196),  // blue
    (230, 120, 0),  // orange
    (0, 150, 70),   // green
    (205, 30, 40),  // red
    (130, 60, 170), // purple
    (90, 90, 90),   // grey
    (150, 90, 40),  // brown
    (214, 90, 177), // pink
    (150, 150, 20), // olive
    (20, 160, 180), // cyan
];

/// Dash patterns (dash, gap) in pixels; `None` is a solid line.
pub const LATENCY_DASHES: [Option<(u32, u32)>; 3] = [None, Some((12, 6)), Some((3, 4))];

/// Series with pairwise different colours: the first [`LATENCY_COLOURS`]`.len()`.
pub const DISTINCT_COLOURS: usize = LATENCY_COLOURS.len();

/// Series with pairwise different (colour, dash): lcm(10, 3) = 30.
pub const DISTINCT_STYLES: usize = 30;

/// How one series of the latency chart is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SeriesStyle {
    /// RGB.
    pub colour: (u8, u8, u8),
    /// (dash, gap) in pixels; `None`: solid.
    pub dash: Option<(u32, u32)>,
}

/// The style of the `i`-th series (0-based, in drawing order).
pub fn latency_style(i: usize) -> SeriesStyle {
    SeriesStyle { colour: LATENCY_COLOURS[i % LATENCY_COLOURS.len()], dash: LATENCY_DASHES[i % LATENCY_DASHES.len()] }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn the_first_ten_series_have_ten_colours_and_the_first_thirty_thirty_styles() {
        let colours: HashSet<_> = (0..DISTINCT_COLOURS).map(|i| latency_style(i).colour).collect();
        assert_eq!(colours.len(), DISTINCT_COLOURS);
        let styles: HashSet<_> = (0..DISTINCT_STYLES).map(latency_style).collect();
        assert_eq!(styles.len(), DISTINCT_STYLES);
        // the 31st repeats the first: the bound is tight
        assert_eq!(latency_style(DISTINCT_STYLES), latency_style(0));
    }

    #[test]
    fn the_colours_are_far_apart() {
        // no two closer than this in RGB (a pair that shared a hue would be)
        for (i, a) in LATENCY_COLOURS.iter().enumerate() {
            for b in &LATENCY_COLOURS[i + 1..] {
                let d2: i32 =
                    [(a.0, b.0), (a.1, b.1), (a.2, b.2)].iter().map(|(x, y)| (*x as i32 - *y as i32).pow(2)).sum();
                assert!(d2 > 60 * 60, "{a:?} and {b:?} are too close");
            }
        }
    }
}
