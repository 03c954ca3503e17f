//! `vkmlt bench --throughput`: rays, samples and mutations per second of each integrator, its
//! set-up (kernel compilation, scene upload, Metropolis' first bootstrap) and one warm-up step
//! left out of the rates. Metropolis' restarts (a fresh bootstrap every N iterations) come
//! rarely at large images: its rates are also given without them and with their cost spread
//! over the iterations between two, from a restart timed after the window if it held none.

use super::bench::BenchArgs;
use super::common::{si, Budget, Driver, Session};
use anyhow::Result;
use vkmlt::output::Format;

pub const CSV_HEADER: &str = "integrator,width,height,setup_seconds,seconds,paths,path_unit,paths_per_second,\
rays,rays_per_second,rays_per_path,paths_per_second_without_restarts,paths_per_second_with_restarts";

pub fn run(args: &BenchArgs) -> Result<()> {
    let outputs = [("--csv", Format::Csv, args.csv.as_deref()), ("--plot", Format::Png, args.plot.as_deref())];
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
        let restarts0 = restarts(&integrator);
        let mut driver = Driver::new();
        while driver.pass(&mut integrator, Budget::Seconds(args.time))? {}
        let steps = integrator.steps() - steps0;
        let paths = steps * integrator.paths_per_step(session.pixels());
        let rays = integrator.rays() - rays0;
        let seconds = driver.seconds.max(1e-9);
        let per_path = rays as f64 / paths.max(1) as f64;
        let restarts1 = restarts(&integrator);
        let (count, restart_seconds) = (restarts1.0 - restarts0.0, restarts1.1 - restarts0.1);
        let without = (seconds - restart_seconds).max(1e-9);
        let mut with = without;
        let mut restart_line = None;
        if let Some(m) = integrator.as_metropolis_mut().filter(|m| m.restart_iterations() > 0) {
            let every = m.restart_iterations();
            let per_restart = if count > 0 {
                restart_seconds / count as f64
            } else {
                let before = m.stats.restart_seconds;
                m.restart_now()?;
                m.stats.restart_seconds - before
            };
            with = without + per_restart * steps as f64 / every as f64;
            restart_line = Some(format!(
                "     restarts: one per {every} iterations, {per_restart:.2} s each, {count} in the window; \
                 {} {}/s without them, {}/s with their share",
                si(paths as f64 / without),
                kind.step_unit(),
                si(paths as f64 / with),
            ));
        }
        println!(
            "{:<4} {setup:>9.2} {seconds:>9.2} {:>12} {:>10} {:>10} {per_path:>9.2}  (paths: {})",
            kind.name(),
            si(paths as f64),
            si(paths as f64 / seconds),
            si(rays as f64 / seconds),
            kind.step_unit(),
        );
        if let Some(line) = restart_line {
            println!("{line}");
        }
        csv += &format!(
            "{},{width},{height},{setup:.4},{seconds:.4},{paths},{},{:.6e},{rays},{:.6e},{per_path:.4},{:.6e},{:.6e}\n",
            kind.name(),
            kind.step_unit(),
            paths as f64 / seconds,
            rays as f64 / seconds,
            paths as f64 / without,
            paths as f64 / with,
        );
    }
    if let Some(path) = &args.csv {
        vkmlt::output::write_atomically(path, |tmp| Ok(std::fs::write(tmp, &csv)?))?;
    }
    Ok(())
}

/// Metropolis' restarts so far and their wall seconds; none for the other integrators.
fn restarts(integrator: &vkmlt::integrator::Integrator) -> (u32, f64) {
    integrator.as_metropolis().map_or((0, 0.0), |m| (m.stats.restarts, m.stats.restart_seconds))
}
