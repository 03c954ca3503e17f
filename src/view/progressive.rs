//! A render advanced in short time slices, restartable with new settings: what the viewer runs
//! between frames. Works headless too (tests use it without a window).

use super::state::{IntegratorKind, Readouts, RenderSettings};
use crate::gpu::{Context, GpuResult};
use crate::integrator::Integrator;
use crate::layout::GpuFrame;
use crate::mlt::{MltSettings, MltStart};
use crate::scene::features::Features;
use crate::scene_gpu::SceneBuffers;
use std::sync::Arc;
use std::time::Instant;

/// Paths of the first slice after a start, before the rate is known.
const FIRST_SLICE_PATHS: u64 = 1024;
/// Weight of the newest slice in the rate estimate.
const RATE_SMOOTHING: f64 = 0.2;
/// Seconds a Metropolis start may bootstrap behind the black image before the chains show: a
/// default bootstrap is cut to what fits (a 512x512 image's million paths took about a minute
/// on lavapipe); the restarts' bootstraps then narrow b as the render runs.
const VIEW_BOOTSTRAP_SECONDS: f64 = 3.0;

pub struct Progressive {
    ctx: Arc<Context>,
    scene: Arc<SceneBuffers>,
    frame: GpuFrame,
    features: Features,
    /// Metropolis settings other than the chains and the large-step probability.
    mlt_base: MltSettings,
    pub settings: RenderSettings,
    pub integrator: Integrator,
    /// Seconds spent rendering since the start: the start itself (the Metropolis bootstrap) and
    /// every slice.
    pub elapsed: f64,
    /// Paths per second, smoothed over recent slices.
    pub paths_per_second: f64,
    /// Bumped whenever `integrator` is replaced, so a display knows to rebind.
    pub generation: u64,
    /// A Metropolis restart whose bootstrap runs in the coming slices (the render it replaces
    /// stays on show meanwhile), with its settings and the seconds spent on it so far.
    pending: Option<(MltStart, RenderSettings, f64)>,
    /// Bootstrap paths per second, smoothed.
    bootstrap_per_second: f64,
    /// Slices the pending start has bootstrapped.
    bootstrap_slices: u32,
}

impl Progressive {
    pub fn new(
        ctx: &Arc<Context>,
        scene: &Arc<SceneBuffers>,
        frame: &GpuFrame,
        features: Features,
        mlt_base: MltSettings,
        settings: RenderSettings,
    ) -> GpuResult<Self> {
        let started = Instant::now();
        let (frame_s, mlt) = Self::settings_for(frame, &mlt_base, &settings);
        // A Metropolis start bootstraps in the first slices, like a restart; meanwhile an empty
        // path-traced film (black) is on show, and stays the render if the start fails.
        let integrator = match settings.integrator {
            IntegratorKind::Bdpt => Integrator::bidirectional(ctx, scene, &frame_s, &features)?,
            _ => Integrator::path_tracer(ctx, scene, &frame_s, &features)?,
        };
        let pending = match settings.integrator {
            IntegratorKind::Pt | IntegratorKind::Bdpt => None,
            IntegratorKind::Mlt => {
                let start = MltStart::new(ctx, scene, &frame_s, &features, &mlt)?;
                Some((start, settings, started.elapsed().as_secs_f64()))
            }
        };
        Ok(Progressive {
            ctx: ctx.clone(),
            scene: scene.clone(),
            frame: *frame,
            features,
            mlt_base,
            settings: RenderSettings {
                integrator: if pending.is_some() { IntegratorKind::Pt } else { settings.integrator },
                ..settings
            },
            integrator,
            elapsed: if pending.is_some() { 0.0 } else { started.elapsed().as_secs_f64() },
            paths_per_second: 0.0,
            generation: 0,
            pending,
            bootstrap_per_second: 0.0,
            bootstrap_slices: 0,
        })
    }

    /// The frame and Metropolis settings of a render with `s`.
    fn settings_for(frame: &GpuFrame, mlt_base: &MltSettings, s: &RenderSettings) -> (GpuFrame, MltSettings) {
        let mlt = MltSettings { chains: s.chains, large_step: s.large_step, ..mlt_base.clone() };
        (GpuFrame { max_depth: s.max_depth, ..*frame }, mlt)
    }

    /// Starts again with `settings`; on an error the render running now is kept. A path tracer
    /// starts at once; Metropolis prepares here and bootstraps in the following slices.
    pub fn restart(&mut self, settings: RenderSettings) -> GpuResult<()> {
        let started = Instant::now();
        let (frame, mlt) = Self::settings_for(&self.frame, &self.mlt_base, &settings);
        self.pending = None;
        match settings.integrator {
            IntegratorKind::Pt => {
                self.integrator = Integrator::path_tracer(&self.ctx, &self.scene, &frame, &self.features)?;
                self.started(settings, started.elapsed().as_secs_f64());
            }
            IntegratorKind::Bdpt => {
                self.integrator = Integrator::bidirectional(&self.ctx, &self.scene, &frame, &self.features)?;
                self.started(settings, started.elapsed().as_secs_f64());
            }
            IntegratorKind::Mlt => {
                let start = MltStart::new(&self.ctx, &self.scene, &frame, &self.features, &mlt)?;
                self.pending = Some((start, settings, started.elapsed().as_secs_f64()));
                self.bootstrap_slices = 0;
            }
        }
        Ok(())
    }

    fn started(&mut self, settings: RenderSettings, seconds: f64) {
        self.settings = settings;
        self.elapsed = seconds;
        self.paths_per_second = 0.0;
        self.generation += 1;
    }

    /// The fraction of a pending Metropolis start's bootstrap that is done.
    pub fn starting(&self) -> Option<f64> {
        self.pending.as_ref().map(|(s, _, _)| s.done as f64 / (s.done + s.remaining()).max(1) as f64)
    }

    /// Renders for about `seconds` (or bootstraps a pending start for that long).
    pub fn slice(&mut self, seconds: f64) -> GpuResult<()> {
        if self.pending.is_some() {
            let result = self.bootstrap_slice(seconds);
            if result.is_err() {
                self.pending = None;
            }
            return result;
        }
        if self.integrator.exhausted() {
            self.paths_per_second = 0.0;
            return Ok(());
        }
        let paths = if self.paths_per_second > 0.0 {
            (self.paths_per_second * seconds).max(1.0) as u64
        } else {
            FIRST_SLICE_PATHS
        };
        let started = Instant::now();
        self.integrator.advance_paths(paths)?;
        let spent = started.elapsed().as_secs_f64().max(1e-6);
        self.elapsed += spent;
        let rate = paths as f64 / spent;
        self.paths_per_second = if self.paths_per_second > 0.0 {
            (1.0 - RATE_SMOOTHING) * self.paths_per_second + RATE_SMOOTHING * rate
        } else {
            rate
        };
        Ok(())
    }

    /// One slice of a pending Metropolis start; the render replaces the old one once done.
    fn bootstrap_slice(&mut self, seconds: f64) -> GpuResult<()> {
        let Some((start, _, spent)) = &mut self.pending else { return Ok(()) };
        let paths = if self.bootstrap_per_second > 0.0 {
            (self.bootstrap_per_second * seconds).clamp(1.0, u32::MAX as f64) as u32
        } else {
            FIRST_SLICE_PATHS as u32
        };
        let t = Instant::now();
        start.bootstrap(paths)?;
        let dt = t.elapsed().as_secs_f64().max(1e-6);
        *spent += dt;
        self.bootstrap_per_second = paths as f64 / dt;
        self.bootstrap_slices += 1;
        // From the second slice's rate (the first compiles the kernel on lavapipe), as a time
        // budget cuts `render`'s bootstrap (commands/common.rs).
        if self.bootstrap_slices == 2 {
            start.cut_bootstrap_to_time(self.bootstrap_per_second, VIEW_BOOTSTRAP_SECONDS - *spent);
        }
        if start.remaining() == 0 {
            let (start, settings, spent) = self.pending.take().unwrap();
            let t = Instant::now();
            self.integrator = Integrator::new(start.finish()?);
            self.started(settings, spent + t.elapsed().as_secs_f64());
        }
        Ok(())
    }

    pub fn pixels(&self) -> u64 {
        self.frame.width as u64 * self.frame.height as u64
    }

    /// The figures the viewer shows (device name and frame rate are the window's to fill in).
    pub fn readouts(&self) -> Readouts {
        let i = &self.integrator;
        let pixels = self.pixels() as f64;
        let (acceptance, b) = match i.as_metropolis() {
            None => (None, None),
            Some(m) => (Some(m.stats.acceptance()), Some((m.b, m.b_error))),
        };
        Readouts {
            width: self.frame.width,
            height: self.frame.height,
            elapsed: self.elapsed,
            per_pixel: i.progress() * i.paths_per_step(self.pixels()) as f64 / pixels,
            rate: self.paths_per_second,
            acceptance,
            b,
            guarded: i.guarded(),
            starting: self.starting(),
            ..Default::default()
        }
    }
}
