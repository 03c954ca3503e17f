//! The integrators behind one progressive interface, as the command line and the viewer use them.

use crate::film::Image;
use crate::gpu::{Buffer, Context, GpuResult};
use crate::layout::GpuFrame;
use crate::mlt::{Mlt, MltSettings};
use crate::pt::PathTracer;
use crate::scene::features::Features;
use crate::scene_gpu::SceneBuffers;
use std::sync::Arc;

/// See [`Integrator::film_view`].
pub struct FilmView<'a> {
    pub buffer: &'a Buffer,
    /// The Metropolis fixed-point film (else the path tracer's float sums).
    pub fixed_point: bool,
    /// Metropolis: film units to pixel values.
    pub scale: f32,
    /// Path tracer: samples every pixel has; pixels below `sweep_pixels` have one more.
    pub samples: u32,
    pub sweep_pixels: u32,
}

pub enum Integrator {
    Pt(Box<PathTracer>),
    Mlt(Box<Mlt>),
}

impl Integrator {
    /// A path tracer whose kernels carry `features` (usually the scene's own).
    pub fn path_tracer(
        ctx: &Arc<Context>,
        scene: &Arc<SceneBuffers>,
        frame: &GpuFrame,
        features: &Features,
    ) -> GpuResult<Self> {
        Ok(Integrator::Pt(Box::new(PathTracer::new(ctx, scene, frame, features)?)))
    }

    pub fn metropolis(
        ctx: &Arc<Context>,
        scene: &Arc<SceneBuffers>,
        frame: &GpuFrame,
        features: &Features,
        s: &MltSettings,
    ) -> GpuResult<Self> {
        Ok(Integrator::Mlt(Box::new(Mlt::new(ctx, scene, frame, features, s)?)))
    }

    pub fn name(&self) -> &'static str {
        match self {
            Integrator::Pt(_) => "pt",
            Integrator::Mlt(_) => "mlt",
        }
    }

    /// Advances by `steps`: samples per pixel (pt) or iterations of every chain (mlt).
    pub fn advance(&mut self, steps: u32) -> GpuResult<()> {
        match self {
            Integrator::Pt(p) => p.pass(steps),
            Integrator::Mlt(m) => m.iterate(steps),
        }
    }

    /// Advances by about `paths` traced paths (at least one): a slice of a step for the viewer,
    /// which must stay responsive even where one step over every pixel or chain takes seconds.
    pub fn advance_paths(&mut self, paths: u64) -> GpuResult<()> {
        let mut left = paths.max(1);
        while left > 0 {
            let n = left.min(u32::MAX as u64) as u32;
            let done = match self {
                Integrator::Pt(p) => p.slice(n)?,
                Integrator::Mlt(m) => m.slice(n)?,
            };
            left = left.saturating_sub(done as u64);
        }
        Ok(())
    }

    /// Steps done so far, with the fraction of the step in progress.
    pub fn progress(&self) -> f64 {
        match self {
            Integrator::Pt(p) => p.stats.samples as f64 + p.sweep.fraction(),
            Integrator::Mlt(m) => m.stats.iterations as f64 + m.sweep.fraction(),
        }
    }

    /// Completed steps so far.
    pub fn steps(&self) -> u64 {
        match self {
            Integrator::Pt(p) => p.stats.samples as u64,
            Integrator::Mlt(m) => m.stats.iterations as u64,
        }
    }

    /// Paths traced per step: one per pixel (pt) or per chain (mlt).
    pub fn paths_per_step(&self, pixels: u64) -> u64 {
        match self {
            Integrator::Pt(_) => pixels,
            Integrator::Mlt(m) => m.chain_count as u64,
        }
    }

    pub fn rays(&self) -> u64 {
        match self {
            Integrator::Pt(p) => p.stats.rays,
            Integrator::Mlt(m) => m.stats.rays,
        }
    }

    pub fn guarded(&self) -> u64 {
        match self {
            Integrator::Pt(p) => p.stats.guarded,
            Integrator::Mlt(m) => m.stats.guarded + m.stats.bootstrap_guarded,
        }
    }

    /// The film on the GPU and how its words become pixel values (for the viewer's display).
    pub fn film_view(&self) -> FilmView<'_> {
        match self {
            Integrator::Pt(p) => FilmView {
                buffer: p.film(),
                fixed_point: false,
                scale: 1.0,
                samples: p.stats.samples,
                sweep_pixels: p.sweep.done,
            },
            Integrator::Mlt(m) => FilmView {
                buffer: m.film(),
                fixed_point: true,
                scale: m.film_scale() as f32,
                samples: 0,
                sweep_pixels: 0,
            },
        }
    }

    /// The linear RGB of one pixel so far (reads back that pixel only).
    pub fn pixel(&self, index: u32) -> GpuResult<[f32; 3]> {
        match self {
            Integrator::Pt(p) => p.pixel(index),
            Integrator::Mlt(m) => m.pixel(index),
        }
    }

    pub fn image(&self) -> GpuResult<Image> {
        match self {
            Integrator::Pt(p) => p.image(),
            Integrator::Mlt(m) => m.image(),
        }
    }

    /// What the EXR header records of this integrator's state (reads the chains back for the
    /// Metropolis diagnostics).
    pub fn metadata(&self) -> GpuResult<Vec<(String, String)>> {
        let mut out = vec![("integrator".to_string(), self.name().to_string())];
        match self {
            Integrator::Pt(p) => out.push(("samples_per_pixel".into(), p.stats.samples.to_string())),
            Integrator::Mlt(m) => {
                let s = &m.stats;
                out.extend([
                    ("chains".into(), m.chain_count.to_string()),
                    ("iterations_per_chain".into(), s.iterations.to_string()),
                    ("mutations".into(), s.mutations.to_string()),
                    ("acceptance".into(), format!("{:.4}", s.acceptance())),
                    ("b".into(), format!("{:.6e}", m.b)),
                    ("b_standard_error".into(), format!("{:.3e}", m.b_error)),
                    ("bootstrap_seconds".into(), format!("{:.3}", s.bootstrap_seconds)),
                    ("bytes_per_chain".into(), m.bytes_per_chain().to_string()),
                ]);
                out.extend(m.diagnostics()?.metadata());
            }
        }
        out.push(("guarded_samples".into(), self.guarded().to_string()));
        Ok(out)
    }
}
