//! `vkmlt bench`: error against a reference at log-spaced moments of one run per integrator
//! (with `--throughput`, rates instead: src/commands/throughput.rs).

use super::common::{check_seconds, si, Budget, Driver, MltArgs, SceneArgs, Session};
use anyhow::{bail, Result};
use clap::Args;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use vkmlt::film::Image;
use vkmlt::integrator::IntegratorKind;
use vkmlt::metrics;
use vkmlt::output::Format;
use vkmlt::plot::{self, Panel};

#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Reference image (OpenEXR), e.g. a long `vkmlt render --integrator pt`. Its size is the
    /// render size unless --width/--height say otherwise.
    #[arg(long, required_unless_present = "throughput", conflicts_with = "throughput")]
    pub reference: Option<PathBuf>,
    /// Measure rays, samples and mutations per second instead of error (no reference): each
    /// integrator for --time seconds after its set-up and one warm-up step.
    #[arg(long)]
    pub throughput: bool,
    /// Integrators to compare.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "pt,mlt")]
    pub integrators: Vec<IntegratorKind>,
    /// Seconds of wall time per integrator (set-up such as kernel compilation and the
    /// bootstrap included; Metropolis fits its bootstrap and restarts to them as `render --time`
    /// does).
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub time: f64,
    /// Moments at which the error is measured, log-spaced from time/64 to time.
    #[arg(long, default_value_t = 8, allow_negative_numbers = true)]
    pub points: u32,
    /// Write the table as CSV (one row per integrator and moment).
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
    pub kind: IntegratorKind,
    pub point: u32,
    pub seconds: f64,
    /// Samples (pt) or mutations (mlt) per pixel.
    pub per_pixel: f64,
    pub errors: metrics::Errors,
    /// Metropolis: b and its 95% interval.
    pub b: Option<(f64, f64, f64)>,
    /// Steps done (samples per pixel, or iterations per chain).
    pub steps: u64,
}

/// `per_pixel` counts samples (pt) or mutations (mlt), as `per_pixel_unit` says.
pub const CSV_HEADER: &str = "integrator,point,seconds,per_pixel,per_pixel_unit,rmse,relmse,mrse,mean_luminance,\
luminance_difference,b,b_low,b_high";

pub fn run(mut args: BenchArgs) -> Result<()> {
    check_seconds("--time", Some(args.time))?;
    let Some(reference_path) = args.reference.clone() else {
        return super::throughput::run(&args);
    };
    if args.points == 0 {
        bail!("--points must be at least 1");
    }
    let outputs = [("--csv", Format::Csv, args.csv.as_deref()), ("--plot", Format::Png, args.plot.as_deref())];
    vkmlt::output::check_outputs(&[&args.scene.scene, &reference_path], &outputs)?;
    let reference = Image::read_exr(&reference_path)?;
    if args.scene.width.is_none() && args.scene.height.is_none() {
        args.scene.width = Some(reference.width);
        args.scene.height = Some(reference.height);
    }
    let session = Session::open(&args.scene)?;
    metrics::check_reference(&reference, session.width, session.height)
        .map_err(|e| anyhow::anyhow!("{}: {e}", reference_path.display()))?;
    let mlt = session.mlt_settings(&args.mlt, args.chains)?;
    let moments: Vec<f64> = (0..args.points)
        .map(|k| {
            let f = if args.points == 1 { 1.0 } else { k as f64 / (args.points - 1) as f64 };
            args.time * (1.0f64 / 64.0).powf(1.0 - f)
        })
        .collect();

    let mut rows = Vec::new();
    println!(
        "{:<4} {:>5} {:>9} {:>12} {:>11} {:>11} {:>11} {:>10}  b (95% interval)",
        "int", "point", "seconds", "per pixel", "rmse", "relmse", "mrse", "mean lum"
    );
    for &kind in &args.integrators {
        let start = Instant::now();
        let deadline = start + Duration::from_secs_f64(args.time);
        let mut integrator = session.start_integrator(kind, &mlt, Some(deadline), &mut |_| {})?;
        let setup = start.elapsed().as_secs_f64();
        let mut driver = Driver::new();
        let mut skipped = 0;
        for (k, &t) in moments.iter().enumerate() {
            while driver.pass(&mut integrator, Budget::Seconds((t - setup).max(0.0)))? {}
            // A moment inside the set-up, or one no pass reached since the last, has no new image.
            let steps = integrator.steps();
            if steps == 0 || rows.last().is_some_and(|r: &Row| r.kind == kind && r.steps == steps) {
                skipped += 1;
                continue;
            }
            let image = integrator.image()?;
            let paths = steps * integrator.paths_per_step(session.pixels());
            let b = integrator.as_metropolis().map(|m| (m.b, m.b - 1.96 * m.b_error, m.b + 1.96 * m.b_error));
            let row = Row {
                kind,
                point: k as u32,
                seconds: setup + driver.seconds,
                per_pixel: paths as f64 / session.pixels() as f64,
                errors: metrics::compare(&image, &reference)?,
                b,
                steps,
            };
            let e = &row.errors;
            let b_text = row.b.map(|(b, lo, hi)| format!("{b:.5} ({lo:.5} .. {hi:.5})")).unwrap_or_default();
            println!(
                "{:<4} {:>5} {:>9.3} {:>12} {:>11.4e} {:>11.4e} {:>11.4e} {:>10.5}  {b_text}",
                row.kind.name(),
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
        if skipped > 0 {
            println!(
                "{:<4} {skipped} moments before the first step or without a new step (set-up {setup:.2} s) left out",
                kind.name()
            );
        }
    }
    if let Some(path) = &args.csv {
        let mut text = String::from(CSV_HEADER);
        text.push('\n');
        for r in &rows {
            let e = &r.errors;
            let unit = r.kind.step_unit();
            let b = r.b.map(|(b, lo, hi)| format!("{b:.6e},{lo:.6e},{hi:.6e}")).unwrap_or_else(|| ",,".into());
            text += &format!(
                "{},{},{:.6},{:.6},{unit},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{b}\n",
                r.kind.name(),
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
                let points = rows.iter().filter(|r| r.kind == *k).map(|r| (r.seconds, r.errors.relmse)).collect();
                (k.name().to_string(), points)
            })
            .collect();
        let name = args.scene.scene.file_name().unwrap_or(args.scene.scene.as_os_str()).to_string_lossy();
        let title = format!("{name} at {}x{}", session.width, session.height);
        let panel =
            Panel { title, x_label: "time (s)".into(), y_label: "relMSE (relative squared error)".into(), series };
        plot::write_png(path, &[panel])?;
    }
    Ok(())
}
