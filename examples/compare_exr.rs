//! The errors of one OpenEXR image against another (the difference of two reference seeds), and
//! with `--mean OUT.exr` their average written as a combined reference.
//!
//! `cargo run --release --example compare_exr -- A.exr B.exr [--mean OUT.exr]`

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
    if let [_, _, flag, out] = args.as_slice() {
        if flag != "--mean" {
            bail!("unknown option {flag}");
        }
        let pixels = a.pixels.iter().zip(&b.pixels).map(|(p, q)| [0, 1, 2].map(|c| 0.5 * (p[c] + q[c]))).collect();
        Image { pixels, ..a }.write_exr(Path::new(out), &[])?;
    }
    Ok(())
}
