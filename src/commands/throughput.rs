//! `vkmlt bench --throughput`: rays, samples and mutations per second of each integrator, its
//! set-up (kernel compilation, scene upload, Metropolis' first bootstrap) and one warm-up step
//! left out of the rates.

use super::bench::BenchArgs;
use super::common::{si, Budget, Driver, Session};
use anyhow::Result;

pub const CSV_HEADER: &str = "integrator,width,height,setup_seconds,seconds,paths,path_unit,paths_per_second,\
rays,rays_per_second,rays_per_path";

pub fn run(args: &BenchArgs) -> Result<()> {
    let outputs = [("--csv", args.csv.as_deref()), ("--plot", args.plot.as_deref())];
    vkmlt::output::check_outputs(&[&args.scene.scene], &outputs)?;
    if args.plot.is_some() {
        anyhow::bail!("--plot plots error against time; --throughput writes a table (--csv)");
    }
    let session = Session::open(&args.scene)?;
    let mlt = session.mlt_settings(&args.mlt, args.chains)?;
    let (width, height) = (session.width, session.height);
    let mut csv = format!("{CSV_HEADER}\n");
    println!(
        "{:<4} {:>9} {:>9} {:>12} {:>10} {:>10} {:>9}",
        "int", "setup s", "seconds", "paths", "paths/s", "rays/s", "rays/path"
    );
    for &kind in &args.integrators {
        let start = std::time::Instant::now();
        let mut integrator = session.integrator(kind, &mlt)?;
        integrator.advance(1)?;
        let setup = start.elapsed().as_secs_f64();
        let (steps0, rays0) = (integrator.steps(), integrator.rays());
        let mut driver = Driver::new();
        while driver.pass(&mut integrator, Budget::Seconds(args.time))? {}
        let paths = (integrator.steps() - steps0) * integrator.paths_per_step(session.pixels());
        let rays = integrator.rays() - rays0;
        let seconds = driver.seconds.max(1e-9);
        let per_path = rays as f64 / paths.max(1) as f64;
        println!(
            "{:<4} {setup:>9.2} {seconds:>9.2} {:>12} {:>10} {:>10} {per_path:>9.2}  (paths: {})",
            kind.name(),
            si(paths as f64),
            si(paths as f64 / seconds),
            si(rays as f64 / seconds),
            kind.step_unit(),
        );
        csv += &format!(
            "{},{width},{height},{setup:.4},{seconds:.4},{paths},{},{:.6e},{rays},{:.6e},{per_path:.4}\n",
            kind.name(),
            kind.step_unit(),
            paths as f64 / seconds,
            rays as f64 / seconds,
        );
    }
    if let Some(path) = &args.csv {
        vkmlt::output::write_atomically(path, |tmp| Ok(std::fs::write(tmp, &csv)?))?;
    }
    Ok(())
}
