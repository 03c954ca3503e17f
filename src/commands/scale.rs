//! `vkmlt scale`: throughput and error of the Metropolis integrator against the chain count.

use super::common::{check_seconds, si, Budget, Driver, MltArgs, SceneArgs, Session};
use anyhow::{bail, Context as _, Result};
use clap::Args;
use std::path::{Path, PathBuf};
use std::time::Instant;
use vkmlt::film::Image;
use vkmlt::integrator::{Integrator, IntegratorKind};
use vkmlt::metrics;
use vkmlt::mlt::{self, settings};
use vkmlt::output::Format;
use vkmlt::plot::{self, Panel};

#[derive(Args, Debug)]
pub struct ScaleArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Chain counts; k = 1024, M = 1024^2 (1k,4k,16k,64k,256k).
    #[arg(long = "chains", value_delimiter = ',', value_parser = parse_count, default_value = "1k,4k,16k,64k,256k")]
    pub counts: Vec<u32>,
    /// Mutations per pixel of each run (equal total mutations across chain counts).
    #[arg(long, default_value_t = 16, allow_negative_numbers = true)]
    pub mutations_per_pixel: u32,
    /// Reference image: adds relMSE at equal mutations and at equal time.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Seconds of the equal-time runs [default: the shortest equal-mutation run].
    #[arg(long, allow_negative_numbers = true)]
    pub equal_time: Option<f64>,
    /// Write the table as CSV (one row per chain count).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Throughput and error against chain count.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub mlt: MltArgs,
}

fn parse_count(s: &str) -> Result<u32, String> {
    let s = s.trim();
    let (digits, scale) = match s.chars().last() {
        Some('k' | 'K') => (&s[..s.len() - 1], 1u64 << 10),
        Some('m' | 'M') => (&s[..s.len() - 1], 1u64 << 20),
        _ => (s, 1),
    };
    let n: u64 = digits.parse().map_err(|e| format!("'{s}': {e}"))?;
    u32::try_from(n * scale).map_err(|_| format!("'{s}' is more than {} chains", u32::MAX))
}

pub const CSV_HEADER: &str = "chains,fits,mutations,bootstrap_seconds,iteration_seconds,mutations_per_second,\
bytes_per_chain,gpu_bytes,acceptance,relmse_equal_mutations,equal_time_seconds,relmse_equal_time";

#[derive(Default)]
struct Row {
    chains: u32,
    fits: bool,
    mutations: u64,
    bootstrap_seconds: f64,
    iteration_seconds: f64,
    bytes_per_chain: u64,
    gpu_bytes: u64,
    acceptance: f64,
    relmse_mutations: Option<f64>,
    /// relMSE of the equal-time run, and the seconds it took: whole iterations of every chain,
    /// so it ends up to one iteration past the budget.
    relmse_time: Option<f64>,
    equal_time_seconds: f64,
}

fn relmse(integrator: &Integrator, reference: Option<&Image>) -> Result<Option<f64>> {
    reference.map(|r| Ok(metrics::compare(&integrator.image()?, r)?.relmse)).transpose()
}

pub fn run(mut args: ScaleArgs) -> Result<()> {
    check_seconds("--equal-time", args.equal_time)?;
    if args.counts.is_empty() || args.counts.contains(&0) {
        bail!("--chains needs counts of at least 1");
    }
    if args.mutations_per_pixel == 0 {
        bail!("--mutations-per-pixel must be at least 1");
    }
    let mut inputs = vec![args.scene.scene.as_path()];
    inputs.extend(args.reference.as_deref());
    let outputs = [("--csv", Format::Csv, args.csv.as_deref()), ("--plot", Format::Png, args.plot.as_deref())];
    vkmlt::output::check_outputs(&inputs, &outputs)?;
    let reference = args.reference.as_ref().map(|p| Image::read_exr(p)).transpose()?;
    if let (Some(r), None, None) = (&reference, args.scene.width, args.scene.height) {
        args.scene.width = Some(r.width);
        args.scene.height = Some(r.height);
    }
    let session = Session::open(&args.scene)?;
    if let (Some(r), Some(p)) = (&reference, &args.reference) {
        metrics::check_reference(r, session.width, session.height)
            .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
    }
    let total = args.mutations_per_pixel as u64 * session.pixels();
    let state_dims = args.mlt.settings(1, session.pixels())?.state_dims(args.scene.max_depth, session.features.motion);
    let fits = mlt::max_chains(&session.ctx, state_dims);

    println!(
        "{:>8} {:>11} {:>10} {:>10} {:>13} {:>9} {:>10} {:>8} {:>10}",
        "chains", "mutations", "bootstrap", "iterate", "mutations/s", "B/chain", "GPU MiB", "accept", "relMSE"
    );
    let mut rows = Vec::new();
    for &chains in &args.counts {
        let bytes_per_chain = settings::bytes_per_chain(state_dims);
        if chains as u64 > fits {
            println!(
                "{chains:>8} does not fit: {} holds at most {fits} chains of {bytes_per_chain} bytes",
                session.ctx.info.name
            );
            rows.push(Row { chains, bytes_per_chain, ..Default::default() });
            continue;
        }
        let settings = args.mlt.settings(chains, session.pixels())?;
        let start = Instant::now();
        let mut integrator = session.integrator(IntegratorKind::Mlt, &settings)?;
        let bootstrap_seconds = start.elapsed().as_secs_f64();
        let mut driver = Driver::new();
        while driver.pass(&mut integrator, Budget::Steps(total.div_ceil(chains as u64)))? {}
        let m = integrator.as_metropolis().expect("a Metropolis integrator");
        let row = Row {
            chains,
            fits: true,
            mutations: m.stats.mutations,
            bootstrap_seconds,
            iteration_seconds: driver.seconds,
            bytes_per_chain,
            gpu_bytes: chains as u64 * bytes_per_chain
                + session.pixels() * 24
                + settings.bootstrap as u64 * 8
                + session.buffers.bytes(),
            acceptance: m.stats.acceptance(),
            relmse_mutations: relmse(&integrator, reference.as_ref())?,
            relmse_time: None,
            equal_time_seconds: 0.0,
        };
        println!(
            "{:>8} {:>11} {:>9.2}s {:>9.2}s {:>13} {:>9} {:>10.1} {:>8.3} {:>10}",
            row.chains,
            si(row.mutations as f64),
            row.bootstrap_seconds,
            row.iteration_seconds,
            si(row.mutations as f64 / row.iteration_seconds),
            row.bytes_per_chain,
            row.gpu_bytes as f64 / (1 << 20) as f64,
            row.acceptance,
            row.relmse_mutations.map(|e| format!("{e:.4e}")).unwrap_or_default()
        );
        rows.push(row);
    }

    // Equal time: every count again, for the same seconds (bootstrap included).
    let equal_time = args.equal_time.unwrap_or_else(|| {
        rows.iter().filter(|r| r.fits).map(|r| r.bootstrap_seconds + r.iteration_seconds).fold(f64::INFINITY, f64::min)
    });
    if reference.is_some() && equal_time.is_finite() {
        println!("equal time, {equal_time:.2} s each:");
        for row in rows.iter_mut().filter(|r| r.fits) {
            let settings = args.mlt.settings(row.chains, session.pixels())?;
            let start = Instant::now();
            let mut integrator = session.integrator(IntegratorKind::Mlt, &settings)?;
            let setup = start.elapsed().as_secs_f64();
            let mut driver = Driver::new();
            // At least one iteration, even when the bootstrap alone used up the time.
            while driver.pass(&mut integrator, Budget::Seconds((equal_time - setup).max(1e-9)))? {}
            row.relmse_time = relmse(&integrator, reference.as_ref())?;
            row.equal_time_seconds = setup + driver.seconds;
            println!(
                "{:>8} relMSE {} in {:.2} s",
                row.chains,
                row.relmse_time.map(|e| format!("{e:.4e}")).unwrap_or_default(),
                row.equal_time_seconds
            );
        }
    }

    if let Some(path) = &args.csv {
        vkmlt::output::write_atomically(path, |tmp| Ok(std::fs::write(tmp, csv_text(&rows))?))?;
    }
    if let Some(path) = &args.plot {
        write_plot(path, &rows, reference.is_some(), equal_time)?;
    }
    Ok(())
}

/// The table as CSV, one row per chain count.
fn csv_text(rows: &[Row]) -> String {
    let mut text = String::from(CSV_HEADER);
    text.push('\n');
    let opt = |v: Option<f64>| v.map(|e| format!("{e:.6e}")).unwrap_or_default();
    for r in rows {
        let rate = if r.fits { r.mutations as f64 / r.iteration_seconds } else { 0.0 };
        text += &format!(
            "{},{},{},{:.4},{:.4},{:.1},{},{},{:.4},{},{},{}\n",
            r.chains,
            r.fits,
            r.mutations,
            r.bootstrap_seconds,
            r.iteration_seconds,
            rate,
            r.bytes_per_chain,
            r.gpu_bytes,
            r.acceptance,
            opt(r.relmse_mutations),
            if r.relmse_time.is_some() { format!("{:.4}", r.equal_time_seconds) } else { String::new() },
            opt(r.relmse_time)
        );
    }
    text
}

/// The rows of a CSV that `csv_text` wrote.
fn parse_csv(text: &str, path: &Path) -> Result<Vec<Row>> {
    let mut lines = text.lines();
    if lines.next() != Some(CSV_HEADER) {
        bail!("{} is not a `vkmlt scale --csv` table (its first line is not the header)", path.display());
    }
    lines
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(n, line)| {
            let at = || format!("{} line {}", path.display(), n + 2);
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != CSV_HEADER.split(',').count() {
                bail!("{}: {} fields, expected {}", at(), f.len(), CSV_HEADER.split(',').count());
            }
            let num = |i: usize| f[i].parse::<f64>().with_context(|| format!("{}: field {i} '{}'", at(), f[i]));
            let opt = |i: usize| if f[i].is_empty() { Ok(None) } else { num(i).map(Some) };
            Ok(Row {
                chains: num(0)? as u32,
                fits: f[1] == "true",
                mutations: num(2)? as u64,
                bootstrap_seconds: num(3)?,
                iteration_seconds: num(4)?,
                bytes_per_chain: num(6)? as u64,
                gpu_bytes: num(7)? as u64,
                acceptance: num(8)?,
                relmse_mutations: opt(9)?,
                equal_time_seconds: opt(10)?.unwrap_or(0.0),
                relmse_time: opt(11)?,
            })
        })
        .collect()
}

/// Throughput against chain count, and with a reference the error at equal mutations and time.
fn write_plot(path: &Path, rows: &[Row], with_error: bool, equal_time: f64) -> Result<()> {
    let fitted: Vec<&Row> = rows.iter().filter(|r| r.fits).collect();
    let throughput = Panel {
        title: "throughput".into(),
        x_label: "chains".into(),
        y_label: "mutations per second".into(),
        series: vec![(
            "mlt".into(),
            fitted.iter().map(|r| (r.chains as f64, r.mutations as f64 / r.iteration_seconds)).collect(),
        )],
    };
    let by = |f: fn(&Row) -> Option<f64>| {
        fitted.iter().filter_map(|r| f(r).map(|e| (r.chains as f64, e))).collect::<Vec<_>>()
    };
    let mut panels = vec![throughput];
    // Without a reference there is no error to draw.
    if with_error {
        let series = vec![
            ("equal mutations".to_string(), by(|r| r.relmse_mutations)),
            (format!("equal time ({equal_time:.1} s)"), by(|r| r.relmse_time)),
        ];
        panels.push(Panel { title: "error".into(), x_label: "chains".into(), y_label: "relMSE".into(), series });
    }
    plot::write_png(path, &panels)
}

#[derive(Args, Debug)]
pub struct ScaleMergeArgs {
    /// CSVs of `vkmlt scale --csv` runs (e.g. one chain count per Slurm array task).
    #[arg(required = true)]
    pub tables: Vec<PathBuf>,
    /// The combined table, one row per chain count in increasing order.
    #[arg(long)]
    pub csv: PathBuf,
    /// Throughput and error against chain count, as `vkmlt scale --plot` draws them.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// `vkmlt scale-merge`: the tables of several `scale` runs as one, with its plot.
pub fn run_merge(args: ScaleMergeArgs) -> Result<()> {
    let inputs: Vec<&Path> = args.tables.iter().map(PathBuf::as_path).collect();
    vkmlt::output::check_outputs(
        &inputs,
        &[("--csv", Format::Csv, Some(&args.csv)), ("--plot", Format::Png, args.plot.as_deref())],
    )?;
    let mut rows = Vec::new();
    for path in &args.tables {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
        rows.extend(parse_csv(&text, path)?);
    }
    rows.sort_by_key(|r| r.chains);
    if let Some(pair) = rows.windows(2).find(|p| p[0].chains == p[1].chains) {
        bail!("the tables have two rows of {} chains", pair[0].chains);
    }
    vkmlt::output::write_atomically(&args.csv, |tmp| Ok(std::fs::write(tmp, csv_text(&rows))?))?;
    if let Some(path) = &args.plot {
        let with_error = rows.iter().any(|r| r.relmse_mutations.is_some());
        let equal_time = rows.iter().find(|r| r.relmse_time.is_some()).map_or(0.0, |r| r.equal_time_seconds);
        write_plot(path, &rows, with_error, equal_time)?;
    }
    println!("{} chain counts from {} tables into {}", rows.len(), args.tables.len(), args.csv.display());
    Ok(())
}
