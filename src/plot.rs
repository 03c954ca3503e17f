//! Line plots (PNG) for the bench and scale studies: log-log axes, one line per series.

use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::Path;

/// One chart: its series are (name, points).
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<(String, Vec<(f64, f64)>)>,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// The range of positive values, widened to whole powers of ten around them.
fn log_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) =
        values.filter(|v| v.is_finite() && *v > 0.0).fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    if !(lo.is_finite() && hi > 0.0) {
        return 0.1..1.0;
    }
    let lo = 10f64.powf(lo.log10().floor());
    let hi = 10f64.powf(hi.log10().ceil()).max(lo * 10.0);
    lo..hi
}

/// Every power of ten in a range from `log_range`: the axis' labelled ticks.
fn decades(range: &std::ops::Range<f64>) -> Vec<f64> {
    let (lo, hi) = (range.start.log10().round() as i32, range.end.log10().round() as i32);
    (lo..=hi).map(|k| 10f64.powi(k)).collect()
}

/// A tick label: 3 significant digits, exponent form outside [0.01, 10^4).
fn compact(v: f64) -> String {
    if v != 0.0 && !(0.01..1e4).contains(&v.abs()) {
        format!("{v:.1e}")
    } else {
        format!("{}", (v * 1000.0).round() / 1000.0)
    }
}

/// Draws the panels side by side into a PNG at `path` (written whole or not at all).
pub fn write_png(path: &Path, panels: &[Panel]) -> Result<()> {
    let (width, height) = (720 * panels.len() as u32, 540);
    let mut rgb = vec![0u8; (width * height * 3) as usize];
    draw(&mut rgb, (width, height), panels)?;
    crate::output::write_rgb8_png(path, width, height, &rgb)
}

fn draw(rgb: &mut [u8], size: (u32, u32), panels: &[Panel]) -> Result<()> {
    let err = |e: &dyn std::fmt::Display| {
        anyhow!("cannot draw the plot: {e} (text needs fontconfig and a font, e.g. Debian's fonts-dejavu-core)")
    };
    let root = BitMapBackend::with_buffer(rgb, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let areas = root.split_evenly((1, panels.len()));
    for (panel, area) in panels.iter().zip(&areas) {
        let xs = log_range(panel.series.iter().flat_map(|s| s.1.iter().map(|p| p.0)));
        let ys = log_range(panel.series.iter().flat_map(|s| s.1.iter().map(|p| p.1)));
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(
                xs.clone().log_scale().with_key_points(decades(&xs)),
                ys.clone().log_scale().with_key_points(decades(&ys)),
            )
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(&panel.x_label)
            .y_desc(&panel.y_label)
            .x_label_formatter(&|v| compact(*v))
            .y_label_formatter(&|v| compact(*v))
            .draw()
            .map_err(|e| err(&e))?;
        for (i, (name, points)) in panel.series.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            let points: Vec<(f64, f64)> = points.iter().copied().filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
            chart
                .draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            chart.draw_series(points.iter().map(|p| Circle::new(*p, 3, color.filled()))).map_err(|e| err(&e))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
