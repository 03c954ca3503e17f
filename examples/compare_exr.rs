//! The errors of one OpenEXR image against another (the difference of two reference seeds), and
//! with `--mean OUT.exr` their average written as a combined reference.
//!
//! `cargo run --release --example compare_exr -- A.exr B.exr [--mean OUT.exr | --worst K]`
//! (`--worst K`: the K pixels of A that hold most of its relMSE against B, with their share,
//! and the relMSE less their terms).

use anyhow::{bail, Result};
use std::path::Path;
use vkmlt::film::Image;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (a, b) = match args.as_slice() {
        [a, b, ..] => (Image::read_exr(Path::new(a))?, Image::read_exr(Path::new(b))?),
        _ => bail!("usage: compare_exr A.exr B.exr [--mean OUT.exr]"),
    };
    let e = vkmlt::metrics::compare(&a, &b)?;
    println!(
        "relmse {:.4e} rmse {:.4e} mean luminance {:.6} vs {:.6}",
        e.relmse, e.rmse, e.mean_luminance, e.reference_mean_luminance
    );
    if let [_, _, flag, k] = args.as_slice() {
        if flag == "--worst" {
            worst(&a, &b, k.parse()?);
            return Ok(());
        }
    }
    if let [_, _, flag, out] = args.as_slice() {
        if flag != "--mean" {
            bail!("unknown option {flag}");
        }
        let pixels = a.pixels.iter().zip(&b.pixels).map(|(p, q)| [0, 1, 2].map(|c| 0.5 * (p[c] + q[c]))).collect();
        Image { pixels, ..a }.write_exr(Path::new(out), &[])?;
    }
    Ok(())
}

/// Prints the `k` pixels of `a` with the largest relMSE terms against `b`, and their share.
fn worst(a: &Image, b: &Image, k: usize) {
    use vkmlt::film::luminance;
    let terms: Vec<(usize, f64)> = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .enumerate()
        .map(|(i, (p, q))| {
            // The pixel's terms of metrics::compare's relMSE.
            (i, (0..3).map(|c| vkmlt::metrics::relmse_term(p[c] as f64, q[c] as f64)).sum::<f64>())
        })
        .collect();
    let total: f64 = terms.iter().map(|t| t.1).sum();
    let mut sorted = terms.clone();
    sorted.sort_by(|x, y| y.1.total_cmp(&x.1));
    let worst_sum: f64 = sorted.iter().take(k).map(|t| t.1).sum();
    // The relMSE of the other pixels (over all of them): a figure that fireflies do not set.
    println!("relmse without these {k} pixels {:.4e}", (total - worst_sum) / (3 * terms.len()) as f64);
    for &(i, t) in sorted.iter().take(k) {
        let (x, y) = (i as u32 % a.width, i as u32 / a.width);
        println!(
            "pixel ({x}, {y}): {:.4} against {:.4}, {:.1}% of the error",
            luminance(a.pixels[i]),
            luminance(b.pixels[i]),
            100.0 * t / total
        );
    }
}
