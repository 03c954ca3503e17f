//! `vkmlt bench`: error against a reference at log-spaced moments of one run per integrator.

use super::common::{check_seconds, si, Budget, Driver, IntegratorArg, MltArgs, SceneArgs, Session};
use anyhow::{bail, Result};
use clap::Args;
use std::path::PathBuf;
use std::time::Instant;
use vkmlt::film::Image;
use vkmlt::metrics;
use vkmlt::plot::{self, Panel};

#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Reference image (OpenEXR), e.g. a long `vkmlt render --integrator pt`. Its size is the
    /// render size unless --width/--height say otherwise.
    #[arg(long)]
    pub reference: PathBuf,
    /// Integrators to compare.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "pt,mlt")]
    pub integrators: Vec<IntegratorArg>,
    /// Seconds of rendering per integrator (set-up such as the bootstrap included).
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub time: f64,
    /// Moments at which the error is measured, log-spaced from time/64 to time.
    #[arg(long, default_value_t = 8, allow_negative_numbers = true)]
    pub points: u32,
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Error (relMSE) against time, log-log, one line per integrator.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub mlt: MltArgs,
    /// Metropolis chains run in parallel [default: 65536 on a GPU, 16384 on a CPU device].
    #[arg(long, allow_negative_numbers = true)]
    pub chains: Option<u32>,
}

/// One measurement of a bench run.
pub struct Row {
    pub integrator: &'static str,
    pub point: u32,
    pub seconds: f64,
    /// Samples (pt) or mutations (mlt) per pixel.
    pub per_pixel: f64,
    pub errors: metrics::Errors,
}

pub const CSV_HEADER: &str =
    "integrator,point,seconds,samples_per_pixel,rmse,relmse,mrse,mean_luminance,luminance_difference";

pub fn run(mut args: BenchArgs) -> Result<()> {
    check_seconds("--time", Some(args.time))?;
    if args.points == 0 {
        bail!("--points must be at least 1");
    }
    let outputs = [("--csv", args.csv.as_deref()), ("--plot", args.plot.as_deref())];
    vkmlt::output::check_outputs(&[&args.scene.scene, &args.reference], &outputs)?;
    let reference = Image::read_exr(&args.reference)?;
    if args.scene.width.is_none() && args.scene.height.is_none() {
        args.scene.width = Some(reference.width);
        args.scene.height = Some(reference.height);
    }
    let session = Session::open(&args.scene)?;
    metrics::check_reference(&reference, session.width, session.height)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.reference.display()))?;
    let mlt = session.mlt_settings(&args.mlt, args.chains)?;
    let moments: Vec<f64> = (0..args.points)
        .map(|k| {
            let f = if args.points == 1 { 1.0 } else { k as f64 / (args.points - 1) as f64 };
            args.time * (1.0f64 / 64.0).powf(1.0 - f)
        })
        .collect();

    let mut rows = Vec::new();
    println!(
        "{:<4} {:>5} {:>9} {:>12} {:>11} {:>11} {:>11} {:>10}",
        "int", "point", "seconds", "per pixel", "rmse", "relmse", "mrse", "mean lum"
    );
    for &kind in &args.integrators {
        let start = Instant::now();
        let mut integrator = session.integrator(kind, &mlt)?;
        let setup = start.elapsed().as_secs_f64();
        let mut driver = Driver::new();
        for (k, &t) in moments.iter().enumerate() {
            while driver.pass(&mut integrator, Budget::Seconds((t - setup).max(0.0)))? {}
            let image = integrator.image()?;
            let paths = integrator.steps() * integrator.paths_per_step(session.pixels());
            let row = Row {
                integrator: kind.name(),
                point: k as u32,
                seconds: setup + driver.seconds,
                per_pixel: paths as f64 / session.pixels() as f64,
                errors: metrics::compare(&image, &reference)?,
            };
            let e = &row.errors;
            println!(
                "{:<4} {:>5} {:>9.3} {:>12} {:>11.4e} {:>11.4e} {:>11.4e} {:>10.5}",
                row.integrator,
                row.point,
                row.seconds,
                si(row.per_pixel),
                e.rmse,
                e.relmse,
                e.mrse,
                e.mean_luminance
            );
            rows.push(row);
        }
    }
    if let Some(path) = &args.csv {
        let mut text = String::from(CSV_HEADER);
        text.push('\n');
        for r in &rows {
            let e = &r.errors;
            text += &format!(
                "{},{},{:.6},{:.6},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}\n",
                r.integrator,
                r.point,
                r.seconds,
                r.per_pixel,
                e.rmse,
                e.relmse,
                e.mrse,
                e.mean_luminance,
                e.luminance_difference()
            );
        }
        vkmlt::output::write_atomically(path, |tmp| Ok(std::fs::write(tmp, text)?))?;
    }
    if let Some(path) = &args.plot {
        let series = args
            .integrators
            .iter()
            .map(|k| {
                // Moments before the first sample (during the bootstrap) have no image to plot.
                let points = rows
                    .iter()
                    .filter(|r| r.integrator == k.name() && r.per_pixel > 0.0)
                    .map(|r| (r.seconds, r.errors.relmse))
                    .collect();
                (k.name().to_string(), points)
            })
            .collect();
        let title = format!("{} at {}x{}", args.scene.scene.display(), session.width, session.height);
        let panel =
            Panel { title, x_label: "time (s)".into(), y_label: "relMSE (relative squared error)".into(), series };
        plot::write_png(path, &[panel])?;
    }
    Ok(())
}
