//! The percentile plot: round-trip latency (µs, log) against the percentile on a log
//! 1/(1−q) axis, one line per case. Text is drawn with the bundled DejaVu Sans
//! (assets/fonts/, through plotters' ab_glyph): no system font is needed at run time.

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

fn register() -> Result<(), String> {
    static ONCE: Once = Once::new();
    let mut r = Ok(());
    ONCE.call_once(|| {
        r = register_font("sans-serif", FontStyle::Normal, FONT).map_err(|_| "the bundled font is invalid".to_string());
    });
    r
}

/// "99.9 %" for 1/(1−q) = 1000.
pub fn percentile_label(inv: f64) -> String {
    if inv <= 1.0 {
        return "0%".into();
    }
    let q = 100.0 * (1.0 - 1.0 / inv);
    let digits = (inv.log10().round() as i64 - 2).max(0) as usize;
    format!("{q:.digits$}%")
}

const COLORS: [RGBColor; 8] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(127, 127, 127),
];

/// Draws `series` (name, points (1/(1−q), ns)) into a PNG at `path`.
pub fn percentile_plot(path: &Path, title: &str, series: &[(String, Vec<(f64, u64)>)]) -> Result<(), String> {
    register()?;
    let e = |e: &dyn std::fmt::Display| format!("plot {}: {e}", path.display());
    let xmax = series.iter().flat_map(|(_, p)| p.iter().map(|(x, _)| *x)).fold(10.0, f64::max) * 1.5;
    let (mut ymin, mut ymax) = (f64::MAX, 0.0f64);
    for (_, pts) in series {
        for (_, v) in pts {
            let us = *v as f64 / 1000.0;
            ymin = ymin.min(us);
            ymax = ymax.max(us);
        }
    }
    if ymax <= 0.0 {
        ymin = 0.1;
        ymax = 10.0;
    }
    let ymin = 10f64.powf((ymin.max(1e-3)).log10().floor());
    let ymax = 10f64.powf(ymax.log10().ceil()).max(ymin * 10.0);
    let root = BitMapBackend::new(path, (1280, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 26))
        .margin(24)
        .x_label_area_size(56)
        .y_label_area_size(84)
        .build_cartesian_2d((1.0f64..xmax).log_scale(), (ymin..ymax).log_scale())
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("percentile (log 1/(1−q) axis)")
        .y_desc("round trip, µs")
        .label_style(("sans-serif", 18))
        .axis_desc_style(("sans-serif", 20))
        .x_label_formatter(&|x| percentile_label(*x))
        .y_label_formatter(&|y| if *y >= 1.0 { format!("{y:.0}") } else { format!("{y}") })
        .draw()
        .map_err(|x| e(&x))?;
    for (i, (name, pts)) in series.iter().enumerate() {
        let c = COLORS[i % COLORS.len()];
        chart
            .draw_series(LineSeries::new(pts.iter().map(|(x, v)| (*x, *v as f64 / 1000.0)), c.stroke_width(3)))
            .map_err(|x| e(&x))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 18))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels() {
        assert_eq!(percentile_label(1.0), "0%");
        assert_eq!(percentile_label(10.0), "90%");
        assert_eq!(percentile_label(100.0), "99%");
        assert_eq!(percentile_label(1000.0), "99.9%");
        assert_eq!(percentile_label(100_000.0), "99.999%");
    }

    #[test]
    fn draws_with_the_bundled_font() {
        let dir = std::env::temp_dir().join(format!("smiarc-bench-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.png");
        let s = vec![("a".to_string(), vec![(1.0, 1000), (10.0, 2000), (100.0, 50_000)])];
        percentile_plot(&p, "test", &s).unwrap();
        assert!(std::fs::metadata(&p).unwrap().len() > 1000);
        let _ = std::fs::remove_dir_all(dir);
    }
}
