//! Error of an image against a reference, over linear RGB.

use crate::film::Image;
use anyhow::{bail, Result};

/// Errors of one image against a reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Errors {
    /// Root of the mean over pixels and channels of (x - r)^2.
    pub rmse: f64,
    /// Mean over pixels and channels of (x - r)^2 / (r^2 + 0.01).
    pub relmse: f64,
    /// pbrt-v4 imgtool's MRSE: mean over pixels and channels of (x - r)^2 / (r + 0.01)^2, terms
    /// that are infinite skipped.
    pub mrse: f64,
    pub mean_luminance: f64,
    pub reference_mean_luminance: f64,
}

impl Errors {
    /// Mean luminance minus the reference's.
    pub fn luminance_difference(&self) -> f64 {
        self.mean_luminance - self.reference_mean_luminance
    }
}

/// Checks that `reference` can serve as one for images of `width` x `height`.
pub fn check_reference(reference: &Image, width: u32, height: u32) -> Result<()> {
    if (reference.width, reference.height) != (width, height) {
        bail!(
            "the reference is {}x{} but the render is {width}x{height}; render the reference at the same size",
            reference.width,
            reference.height
        );
    }
    if let Some(i) = reference.pixels.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        bail!("the reference has a non-finite pixel at ({}, {})", i as u32 % width, i as u32 / width);
    }
    Ok(())
}

/// One channel's term of the relMSE: (x - r)^2 / (r^2 + 0.01).
pub fn relmse_term(x: f64, r: f64) -> f64 {
    (x - r) * (x - r) / (r * r + 0.01)
}

pub fn compare(image: &Image, reference: &Image) -> Result<Errors> {
    check_reference(reference, image.width, image.height)?;
    let (mut se, mut rel, mut mrse) = (0.0f64, 0.0f64, 0.0f64);
    for (p, r) in image.pixels.iter().zip(&reference.pixels) {
        for c in 0..3 {
            let (x, r) = (p[c] as f64, r[c] as f64);
            let d2 = (x - r) * (x - r);
            se += d2;
            rel += relmse_term(x, r);
            let m = d2 / ((r + 0.01) * (r + 0.01));
            if m.is_finite() {
                mrse += m;
            }
        }
    }
    let n = (image.pixels.len() * 3) as f64;
    Ok(Errors {
        rmse: (se / n).sqrt(),
        relmse: rel / n,
        mrse: mrse / n,
        mean_luminance: image.mean_luminance(),
        reference_mean_luminance: reference.mean_luminance(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(pixels: &[[f32; 3]]) -> Image {
        Image { width: pixels.len() as u32, height: 1, pixels: pixels.to_vec() }
    }

    #[test]
    fn metrics_match_hand_computed_values() {
        // Two pixels; differences (1, 0, 0) and (0, 0, -0.5) from reference (1,1,1), (0,0,0.5).
        let r = img(&[[1.0, 1.0, 1.0], [0.0, 0.0, 0.5]]);
        let x = img(&[[2.0, 1.0, 1.0], [0.0, 0.0, 0.0]]);
        let e = compare(&x, &r).unwrap();
        // Squared errors: 1 and 0.25 over 6 terms.
        assert!((e.rmse - (1.25f64 / 6.0).sqrt()).abs() < 1e-12);
        // relMSE: 1 / (1 + 0.01) + 0.25 / (0.25 + 0.01), over 6.
        assert!((e.relmse - (1.0 / 1.01 + 0.25 / 0.26) / 6.0).abs() < 1e-12);
        // MRSE: 1 / 1.01^2 + 0.25 / 0.51^2, over 6.
        assert!((e.mrse - (1.0 / (1.01f64 * 1.01) + 0.25 / (0.51f64 * 0.51)) / 6.0).abs() < 1e-12);
        // Luminance: x has (2.2126 + 0) / 2 ... computed with the Rec. 709 weights.
        let lum_x = (0.2126 * 2.0 + 0.7152 + 0.0722) / 2.0;
        let lum_r = (1.0 + 0.0722 * 0.5) / 2.0;
        assert!((e.mean_luminance - lum_x).abs() < 1e-7 && (e.reference_mean_luminance - lum_r).abs() < 1e-7);
        assert!((e.luminance_difference() - (lum_x - lum_r)).abs() < 1e-7);
        // An image against itself has no error.
        let z = compare(&r, &r).unwrap();
        assert_eq!((z.rmse, z.relmse, z.mrse), (0.0, 0.0, 0.0));
    }

    #[test]
    fn bad_references_are_clear_errors() {
        let r = img(&[[1.0; 3], [f32::NAN, 0.0, 0.0]]);
        let e = compare(&img(&[[1.0; 3], [1.0; 3]]), &r).unwrap_err().to_string();
        assert!(e.contains("non-finite pixel at (1, 0)"), "{e}");
        let e = compare(&img(&[[1.0; 3]]), &img(&[[1.0; 3], [1.0; 3]])).unwrap_err().to_string();
        assert!(e.contains("the reference is 2x1 but the render is 1x1"), "{e}");
    }
}
