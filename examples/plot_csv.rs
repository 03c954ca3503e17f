//! A log-log plot of columns of a CSV table (bench/growth.sh, bench/triangles.sh): one line per
//! Y column against the X column. Values may carry an SI suffix (235.1k, 1.39M).
//!
//! `cargo run --release --example plot_csv -- IN.csv X Y1,Y2,... OUT.png [TITLE]`

use anyhow::{bail, Context as _, Result};
use std::path::Path;
use vkmlt::plot::{write_png, Panel};

fn value(text: &str) -> Option<f64> {
    let t = text.trim();
    let (digits, scale) = match t.chars().last()? {
        'k' => (&t[..t.len() - 1], 1e3),
        'M' => (&t[..t.len() - 1], 1e6),
        'G' => (&t[..t.len() - 1], 1e9),
        _ => (t, 1.0),
    };
    digits.parse::<f64>().ok().map(|v| v * scale)
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, x, ys, out, rest @ ..] = args.as_slice() else {
        bail!("usage: plot_csv IN.csv X Y1,Y2,... OUT.png [TITLE]");
    };
    let text = std::fs::read_to_string(input).with_context(|| format!("cannot read {input}"))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().context("an empty table")?.split(',').collect();
    let column =
        |name: &str| header.iter().position(|h| *h == name).with_context(|| format!("no column {name} in {input}"));
    let xi = column(x)?;
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let mut series = Vec::new();
    for y in ys.split(',') {
        let yi = column(y)?;
        let points = rows.iter().filter_map(|r| Some((value(r.get(xi)?)?, value(r.get(yi)?)?))).collect();
        series.push((y.to_string(), points));
    }
    let title = rest.first().cloned().unwrap_or_else(|| input.clone());
    write_png(Path::new(out), &[Panel { title, x_label: x.clone(), y_label: ys.replace(',', ", "), series }])
}
