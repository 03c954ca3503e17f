//! Primary-sample-space Metropolis light transport (Kelemen et al. 2002) with many chains in
//! parallel, started from a resampled bootstrap so that even short chains are unbiased.
//!
//! Schedule: bootstrap (N independent paths, I = luminance(F) each; on the bidirectional
//! sampler full bidirectional samples) -> systematic resampling on the host (resample.rs) ->
//! every chain replays its path (on the bidirectional sampler, one strategy of it) -> chains
//! ordered by length -> iterations (mutate, trace, accept, splat), with the per-length weights
//! of lengths.rs refreshed as large steps refine b, and restarts from fresh bootstraps.
//! The image is sum(splats) * b_0 * pixels / mutations, the splats weighted per length
//! (lengths.rs states the estimator), plus, on the bidirectional sampler, the short paths
//! (emitters seen directly, direct lighting), also where seen through delta lobes (smooth
//! glass, or reflected by it), which the chains leave out: their own stratified
//! samples per pixel (shaders/mlt_start.wgsl MODE_DIRECT), as many as the chains would have
//! spent there.

pub mod diagnostics;
pub mod lengths;
pub mod resample;
pub mod settings;

use crate::film::Image;
use crate::gpu::{
    groups_for, Bindings, Buffer, BufferDesc, CompileAhead, Context, DataImage, DataLayout, GpuError, GpuResult,
    ImageBinding, Kernel,
};
use crate::layout::{
    GpuChain, GpuFrame, GpuLengthWeights, GpuMltParams, StartPass, StepPass, START_BOOTSTRAP, START_CHAINS,
    START_DIRECT, START_FOLD,
};
use crate::scene::features::Features;
use crate::scene_gpu::SceneBuffers;
use crate::sweep::{Slice, Sweep};
use lengths::Lengths;
pub use settings::{MltSampler, MltSettings};
use std::sync::Arc;
use std::time::Instant;

pub use crate::film::FILM_SCALE;
/// Bootstrap paths per dispatch, so that no single dispatch runs long.
const BOOTSTRAP_BATCH: u32 = 1 << 16;

#[derive(Clone, Copy, Debug, Default)]
pub struct MltStats {
    /// Iterations each chain has run.
    pub iterations: u32,
    pub mutations: u64,
    pub accepted: u64,
    pub rays: u64,
    /// Proposals the guard dropped for a NaN, infinite or negative radiance.
    pub guarded: u64,
    /// Restarts from a fresh bootstrap so far.
    pub restarts: u32,
    /// Bootstrap paths the guard dropped.
    pub bootstrap_guarded: u64,
    pub bootstrap_seconds: f64,
    /// Wall seconds spent in restarts: their bootstraps, resampling and chain starts.
    pub restart_seconds: f64,
    /// GPU time of each kernel (timestamp queries), seconds; zero where the queue has none.
    pub gpu: KernelSeconds,
}

/// GPU seconds per Metropolis kernel.
#[derive(Clone, Copy, Debug, Default)]
pub struct KernelSeconds {
    pub bootstrap: f64,
    pub init: f64,
    pub step: f64,
    /// Direct emission's passes.
    pub direct: f64,
}

impl MltStats {
    pub fn acceptance(&self) -> f64 {
        self.accepted as f64 / self.mutations.max(1) as f64
    }
}

pub struct Mlt {
    ctx: Arc<Context>,
    step: Arc<Kernel>,
    step_bindings: Option<Bindings>,
    /// The start's buffers and kernels, which the chains keep using (and restarts rerun).
    start: MltStart,
    /// Chains one step dispatch may run (their subpath vertices fit the vertex buffer).
    chains_per_dispatch: u32,
    /// A restart is due before the next iteration runs (made then, so that a render that ends
    /// on a restart's iteration does not pay for a bootstrap it never uses).
    restart_due: bool,
    /// A time-budgeted render's end: a restart whose bootstrap would not finish by then is
    /// skipped (the chains go on instead), since its paths would never reach the image.
    pub deadline: Option<Instant>,
    width: u32,
    height: u32,
    pub chain_count: u32,
    /// Chains that already ran the iteration in progress (a viewer slice may end inside one).
    pub sweep: Sweep,
    pub state_dims: u32,
    pub sampler: MltSampler,
    /// b: the mean of I over the bootstrap and every large step so far, summed over lengths.
    pub b: f64,
    /// Standard error of b.
    pub b_error: f64,
    /// Per path length: b_k, chains, the adaptive size.
    pub lengths: Lengths,
    pub stats: MltStats,
    /// Mutations before the epoch in progress.
    epoch_start_mutations: u64,
    /// The chain runs that restarts ended (diagnostics.rs).
    chain_runs: diagnostics::ChainRuns,
}

/// The path lengths the chains are indexed by: every length up to max_depth (bidirectional), or
/// one index, 0, for all (path sampler).
fn length_count(sampler: MltSampler, max_depth: u32) -> usize {
    match sampler {
        MltSampler::Bdpt => max_depth as usize + 1,
        MltSampler::Path => 1,
    }
}

/// The length of bootstrap path i (shaders/shared/mlt.wgsl `bootstrap_segments`).
fn bootstrap_segments(sampler: MltSampler, max_depth: u32, i: usize) -> usize {
    match sampler {
        MltSampler::Bdpt => i % max_depth as usize + 1,
        MltSampler::Path => 0,
    }
}

/// The largest chain count whose samples fit one data image (texel indices in u32) and whose
/// state fits a quarter of device memory.
pub fn max_chains(ctx: &Context, state_dims: u32) -> u64 {
    let texels = DataLayout::for_device(&ctx.info.data_image).capacity(&ctx.info.data_image).min(u32::MAX as u64);
    let per_image = texels / settings::texels_per_chain(state_dims).max(1);
    let by_memory = (ctx.info.device_local_bytes / 4) / settings::bytes_per_chain(state_dims);
    per_image.min(by_memory).min(u32::MAX as u64)
}

/// The path length of a chain started from a bootstrap path whose chosen strategy is `word`
/// (s | t << 16; shaders/mlt_start.wgsl, which gives the chain this length).
fn strategy_length(word: u32) -> u32 {
    ((word & 0xffff) + (word >> 16)).max(2) - 1
}

/// A Metropolis render being started: its buffers exist and its bootstrap runs in pieces
/// ([`MltStart::bootstrap`]), so a viewer can start one between frames; [`MltStart::finish`]
/// then estimates b and resamples the chains' starts.
pub struct MltStart {
    ctx: Arc<Context>,
    settings: MltSettings,
    constants: Vec<(&'static str, f64)>,
    /// The bootstrap and chain-start kernel (shaders/mlt_start.wgsl).
    kernel: Arc<Kernel>,
    /// The step kernel's compile, side by side with the start kernel's and the bootstrap.
    _step_compile: CompileAhead,
    /// Made on the first piece of the bootstrap (it binds the buffers below).
    bindings: Option<Bindings>,
    film: Buffer,
    counters: Buffer,
    chains: Buffer,
    /// Each chain's primary samples (shaders/shared/mlt.wgsl `chain_samples`).
    chain_samples: DataImage,
    /// The bootstrap's contributions (f32), then per chain the bootstrap path it starts from
    /// (u32), and from word `strategies` each bootstrap path's strategy: shaders/mlt_start.wgsl
    /// `resampling`.
    resampling: Buffer,
    strategies: u32,
    /// The render's seed (the resampling offset comes from it).
    seed: u32,
    max_depth: u32,
    frame: Buffer,
    params: Buffer,
    gpu_params: GpuMltParams,
    /// The bidirectional sampler's subpath vertices (a placeholder for the path sampler), and
    /// the invocations one dispatch may run with them.
    vertices: DataImage,
    slots: u32,
    scene: Arc<SceneBuffers>,
    width: u32,
    height: u32,
    state_dims: u32,
    /// Bootstrap paths done so far.
    pub done: u32,
    /// Direct emission: samples per pixel done so far.
    direct_samples: u32,
    /// Direct emission's sums of the longer paths it renders apart (mlt_start.wgsl tally 0).
    direct_tally: lengths::Tallies,
    rays: u64,
    guarded: u64,
    /// Per length, the full bidirectional samples' luminance sums (bootstrap counters' units).
    tallies: lengths::Tallies,
    gpu: KernelSeconds,
    /// Seconds spent starting so far.
    seconds: f64,
}

impl MltStart {
    /// Checks the settings, makes the buffers and compiles the bootstrap kernel.
    pub fn new(
        ctx: &Arc<Context>,
        scene: &Arc<SceneBuffers>,
        frame: &GpuFrame,
        features: &Features,
        settings: &MltSettings,
    ) -> GpuResult<Self> {
        let start = Instant::now();
        settings.validate().map_err(GpuError::Limit)?;
        crate::pt::check_image_size(ctx, frame)?;
        let state_dims = settings.state_dims(frame.max_depth, features.motion);
        let fits = max_chains(ctx, state_dims);
        if settings.chains as u64 > fits {
            return Err(GpuError::Limit(format!(
                "{} chains need {} MiB of chain state ({} bytes per chain); {} fits at most {fits} chains",
                settings.chains,
                (settings.chains as u64 * settings::bytes_per_chain(state_dims)) >> 20,
                settings::bytes_per_chain(state_dims),
                ctx.info.name
            )));
        }
        let mut constants = scene.constants(features);
        constants.extend(settings.constants());
        let (w, h) = (frame.width as f32, frame.height as f32);
        let film = |px: f32, side: f32| (px / side).min(0.5);
        let (lo_x, hi_x) = (film(settings.film_step_pixels.0, w), film(settings.film_step_pixels.1, w));
        let (lo_y, hi_y) = (film(settings.film_step_pixels.0, h), film(settings.film_step_pixels.1, h));
        // Off: a size of 0 (the kernel then keeps the time in small steps).
        let (time_lo, time_hi) = settings.time_mutation_size.unwrap_or((1.0, 0.0));
        let pixels = frame.width as u64 * frame.height as u64;
        let direct = settings.renders_direct_emission();
        let params = GpuMltParams {
            chains: settings.chains,
            state_dims,
            large_step: settings.large_step,
            small_lo: settings.mutation_size.0,
            small_hi: settings.mutation_size.1,
            small_log_ratio: (settings.mutation_size.1 / settings.mutation_size.0).ln(),
            film_log_ratio_x: (hi_x / lo_x).ln(),
            film_log_ratio_y: (hi_y / lo_y).ln(),
            film_lo_x: lo_x,
            film_hi_x: hi_x,
            film_lo_y: lo_y,
            film_hi_y: hi_y,
            lens_step: settings.lens_step,
            large_weighting: settings.large_weighting as u32,
            lum_scale: 1.0,
            tally_scale: 1.0 / scene.splat_radiance,
            epoch: 0,
            time_hi,
            time_log_ratio: (time_hi / time_lo).ln(),
            direct_emission: if direct { settings.direct_depth.clamp(1, frame.max_depth) } else { 0 },
            bootstrap_scale: 0.0,
            bootstrap_first_pixel: (pixels * (1 + direct as u64)) as u32,
        };
        let (slots, vertex_bytes) = match settings.sampler {
            MltSampler::Bdpt => crate::pt::bdpt_dispatch_size(
                ctx,
                scene,
                frame.max_depth,
                (settings.chains as u64).max(BOOTSTRAP_BATCH as u64),
            ),
            MltSampler::Path => (u32::MAX, crate::pt::BDPT_VERTEX_BYTES),
        };
        let vertices = crate::pt::vertex_image(ctx, scene, "mlt subpath vertices", vertex_bytes)?;
        let frame = GpuFrame { vertex_capacity: crate::pt::vertex_capacity(&vertices), ..*frame };
        let frame_buf = scene.frame_buffer(ctx, &frame)?;
        // The chains' film, then direct emission's short paths (MODE_DIRECT), then the epoch's
        // bootstrap (lengths.rs).
        let film_pixels = pixels * (1 + direct as u64 + settings.renders_bootstrap() as u64);
        let film = Buffer::new(ctx, BufferDesc::gpu_only("mlt film", film_pixels * 24))?;
        let length_count = length_count(settings.sampler, frame.max_depth);
        let counter_words = lengths::COUNTER_TOTALS + lengths::LENGTH_WORDS * length_count;
        let counters = Buffer::new(ctx, BufferDesc::gpu_only("mlt counters", counter_words as u64 * 4))?;
        // The parameters, then the weights of each length (mlt.wgsl MltParams::lengths).
        let weights_bytes = length_count * std::mem::size_of::<GpuLengthWeights>();
        let params_size = (std::mem::size_of::<GpuMltParams>() + weights_bytes) as u64;
        let mut params_buf = Buffer::new(ctx, BufferDesc::constants("mlt params", params_size))?;
        params_buf.write_mapped(bytemuck::bytes_of(&params))?;
        let chains = Buffer::new(
            ctx,
            BufferDesc::gpu_only("chains", settings.chains as u64 * std::mem::size_of::<GpuChain>() as u64),
        )?;
        let chain_texels = settings.chains as u64 * settings::texels_per_chain(state_dims);
        let chain_samples = DataImage::scratch(ctx, "chain samples", chain_texels, scene.data_layout())?;
        // Contributions, then chain starts, at 0; the bootstrap paths' strategies after both.
        let strategies = settings.bootstrap.max(settings.chains);
        let resampling_words = strategies as u64 + settings.bootstrap as u64;
        let resampling = Buffer::new(
            ctx,
            BufferDesc::gpu_only("bootstrap contributions and strategies, chain starts", resampling_words * 4),
        )?;

        let step_compile = ctx.compile_ahead("mlt_step", constants.clone());
        let kernel = ctx.kernel("mlt_start", &constants)?;
        ctx.run("clear mlt buffers", |rec| {
            rec.fill(&film, 0);
            rec.fill(&counters, 0);
        })?;
        Ok(MltStart {
            ctx: ctx.clone(),
            settings: settings.clone(),
            constants,
            kernel,
            _step_compile: step_compile,
            bindings: None,
            film,
            counters,
            chains,
            chain_samples,
            resampling,
            strategies,
            seed: frame.seed,
            max_depth: frame.max_depth,
            frame: frame_buf,
            params: params_buf,
            gpu_params: params,
            vertices,
            slots,
            scene: scene.clone(),
            width: frame.width,
            height: frame.height,
            state_dims,
            done: 0,
            direct_samples: 0,
            direct_tally: lengths::Tallies::new(1, 1.0 / params.tally_scale as f64),
            rays: 0,
            guarded: 0,
            tallies: lengths::Tallies::new(length_count, 1.0 / params.tally_scale as f64),
            gpu: KernelSeconds::default(),
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// The images the kernels bind: the scene's and the subpath vertices.
    fn images(&self) -> Vec<(&str, ImageBinding<'_>)> {
        let mut all = self.scene.images();
        all.push(("path_vertices", self.vertices.binding()));
        all.push(("chain_samples", self.chain_samples.binding()));
        all
    }

    /// Every buffer a Metropolis kernel may bind, by its WGSL name.
    fn named(&self) -> Vec<(&str, &Buffer)> {
        let mut all: Vec<(&str, &Buffer)> = self.scene.bindings();
        all.extend([
            ("frame", &self.frame),
            ("mlt", &self.params),
            ("resampling", &self.resampling),
            ("counters", &self.counters),
            ("splat_film", &self.film),
            ("chains", &self.chains),
        ]);
        all
    }

    /// Orders chain starts by path length, so that chains of one length lie side by side and a
    /// workgroup's invocations do the same work (a chain's index only keys its random numbers);
    /// returns their lengths.
    fn order_by_length(&self, starts: &mut [u32]) -> GpuResult<Vec<u32>> {
        let (sampler, depth) = (self.settings.sampler, self.max_depth);
        // The multiplexed chains take their bootstrap path's chosen strategy's length, the others
        // the bootstrap path's own (shaders/mlt_start.wgsl).
        let strategies: Option<Vec<u32>> = if sampler == MltSampler::Bdpt && !self.settings.target_1d() {
            let bytes = self.settings.bootstrap as u64 * 4;
            Some(bytemuck::cast_slice(&self.resampling.download_range(self.strategies as u64 * 4, bytes)?).to_vec())
        } else {
            None
        };
        let length = |i: u32| match &strategies {
            Some(words) => strategy_length(words[i as usize]),
            None => bootstrap_segments(sampler, depth, i as usize) as u32,
        };
        starts.sort_by_key(|&i| length(i));
        Ok(starts.iter().map(|&i| length(i)).collect())
    }

    /// Makes the start kernel's bindings once (they bind the buffers above).
    fn make_bindings(&mut self) -> GpuResult<()> {
        if self.bindings.is_none() {
            self.bindings = Some(Bindings::with_images(&self.ctx, &self.kernel, &self.named(), &self.images())?);
        }
        Ok(())
    }

    /// Bootstrap paths still to run.
    pub fn remaining(&self) -> u32 {
        self.settings.bootstrap - self.done
    }

    /// The bootstrap's size: the settings', or what `cut_bootstrap` left.
    pub fn total(&self) -> u32 {
        self.settings.bootstrap
    }

    /// Cuts a default bootstrap (this one and the restarts'; one asked for is kept) to `paths`,
    /// at least those already run and at most its size, so that it fits a time budget; a
    /// default restart interval follows the new size. b stays unbiased: the size comes from how
    /// fast the first paths ran, not from what they found.
    pub fn cut_bootstrap(&mut self, paths: u32) {
        let s = &mut self.settings;
        if !s.bootstrap_follows_time {
            return;
        }
        s.bootstrap = paths.clamp(self.done.max(1), s.bootstrap);
        if s.restart_follows_bootstrap {
            s.restart_iterations = settings::default_restart(s.bootstrap, s.chains);
        }
    }

    /// Cuts a default bootstrap (as `cut_bootstrap`) to the paths done and what `seconds` more
    /// fit at `paths_per_second`.
    pub fn cut_bootstrap_to_time(&mut self, paths_per_second: f64, seconds: f64) {
        let paths = self.done as f64 + paths_per_second * seconds.max(0.0);
        self.cut_bootstrap(paths.min(u32::MAX as f64) as u32);
    }

    /// Runs up to `paths` more bootstrap paths (at least one while any remain).
    pub fn bootstrap(&mut self, paths: u32) -> GpuResult<()> {
        let start = Instant::now();
        self.make_bindings()?;
        let bindings = self.bindings.as_ref().unwrap();
        let end = self.done + paths.clamp(1, self.remaining().max(1)).min(self.remaining());
        while self.done < end {
            let (first, count) = (self.done, BOOTSTRAP_BATCH.min(self.slots).min(end - self.done));
            let groups = groups_for(count, self.kernel.group_width(), self.ctx.info.max_workgroup_count[0]);
            let pass = StartPass { first, count, mode: START_BOOTSTRAP, sample: 0, strategies: self.strategies };
            let t = self.ctx.run_timed(&format!("bootstrap paths {first}..{}", first + count), 2, |rec| {
                rec.fill(&self.counters, 0);
                rec.barrier();
                rec.timestamp();
                rec.dispatch(&self.kernel, bindings, bytemuck::bytes_of(&pass), groups);
                rec.timestamp();
            })?;
            self.gpu.bootstrap += t.iter().sum::<f64>();
            let c: Vec<u32> = bytemuck::cast_slice(&self.counters.download()?).to_vec();
            self.rays += c[0] as u64;
            self.guarded += c[1] as u64;
            self.tallies.add(&c[lengths::BOOTSTRAP_TOTALS..]);
            self.done += count;
        }
        self.seconds += start.elapsed().as_secs_f64();
        Ok(())
    }

    /// Runs what remains of the bootstrap, estimates b and starts the chains.
    pub fn finish(mut self) -> GpuResult<Mlt> {
        if self.remaining() > 0 {
            self.bootstrap(self.remaining())?;
        }
        let start = Instant::now();
        let ctx = self.ctx.clone();
        let contrib = self.contributions()?;
        let mut lengths = Lengths::new(length_count(self.settings.sampler, self.max_depth), &self.settings);
        lengths.direct_depth = self.gpu_params.direct_emission as usize;
        self.add_bootstrap(&contrib, &mut lengths);
        let b = lengths.b0;
        let step = ctx.kernel("mlt_step", &self.constants)?;
        let mut step_bindings = None;
        if b > 0.0 {
            self.gpu_params.lum_scale = (1.0 / b) as f32;
            self.params.write_mapped(bytemuck::bytes_of(&self.gpu_params))?;
            // Without chains (all of b in the paths rendered apart) direct emission is the image.
            if self.start_chains(&contrib, &mut lengths)? {
                step_bindings = Some(Bindings::with_images(&ctx, &step, &self.named(), &self.images())?);
            }
        }
        self.direct_samples_to(settings::DIRECT_SAMPLES_FIRST)?;
        lengths.set_direct_samples(&self.direct_tally, self.direct_paths());
        let stats = MltStats {
            rays: self.rays,
            bootstrap_guarded: self.guarded,
            bootstrap_seconds: self.seconds + start.elapsed().as_secs_f64(),
            gpu: self.gpu,
            ..Default::default()
        };
        Ok(Mlt {
            ctx,
            step,
            step_bindings,
            chains_per_dispatch: self.slots,
            restart_due: false,
            deadline: None,
            width: self.width,
            height: self.height,
            chain_count: self.settings.chains,
            sweep: Sweep::new(self.settings.chains),
            state_dims: self.state_dims,
            sampler: self.settings.sampler,
            b: lengths.b(),
            b_error: lengths.b_error(),
            lengths,
            stats,
            epoch_start_mutations: 0,
            chain_runs: Default::default(),
            start: self,
        })
    }

    /// Adds this epoch's bootstrap to the per-length estimates.
    fn add_bootstrap(&self, contrib: &[f32], lengths: &mut Lengths) {
        let (sampler, depth) = (self.settings.sampler, self.max_depth);
        // The bootstrap's full bidirectional samples (not run for the 1D test target).
        let full = sampler == MltSampler::Bdpt && !self.settings.target_1d();
        lengths.add_bootstrap(contrib, |i| bootstrap_segments(sampler, depth, i), full.then_some(&self.tallies));
    }

    /// The bootstrap's contributions, per path.
    fn contributions(&self) -> GpuResult<Vec<f32>> {
        let words = self.resampling.download()?;
        Ok(bytemuck::cast_slice::<u8, f32>(&words)[..self.settings.bootstrap as usize].to_vec())
    }

    /// Direct emission's samples so far, of all pixels.
    fn direct_paths(&self) -> u64 {
        self.direct_samples as u64 * self.width as u64 * self.height as u64
    }

    /// Whether direct emission renders the short paths apart (mlt_start.wgsl MODE_DIRECT).
    fn direct_emission(&self) -> bool {
        self.gpu_params.direct_emission != 0
    }

    /// Direct emission: runs samples until every pixel has `samples`.
    fn direct_samples_to(&mut self, samples: u32) -> GpuResult<()> {
        if !self.direct_emission() || samples <= self.direct_samples {
            return Ok(());
        }
        self.make_bindings()?;
        let bindings = self.bindings.as_ref().unwrap();
        let pixels = self.width * self.height;
        let t =
            self.ctx.run_timed(&format!("direct emission samples {}..{samples}", self.direct_samples), 2, |rec| {
                rec.fill(&self.counters, 0);
                rec.barrier();
                rec.timestamp();
                for sample in self.direct_samples..samples {
                    let mut first = 0;
                    while first < pixels {
                        let count = self.slots.min(pixels - first);
                        let groups = groups_for(count, self.kernel.group_width(), self.ctx.info.max_workgroup_count[0]);
                        let pass = StartPass { first, count, mode: START_DIRECT, sample, strategies: self.strategies };
                        rec.dispatch(&self.kernel, bindings, bytemuck::bytes_of(&pass), groups);
                        rec.barrier();
                        first += count;
                    }
                }
                rec.timestamp();
            })?;
        self.gpu.direct += t.iter().sum::<f64>();
        // The rays (64-bit), then the tally of the paths past direct_emission's segments.
        let c: Vec<u32> = bytemuck::cast_slice(&self.counters.download_range(0, 24)?).to_vec();
        self.rays += c[0] as u64 | (c[1] as u64) << 32;
        self.direct_tally.add(&c[2..]);
        self.direct_samples = samples;
        Ok(())
    }

    /// Writes the per-length weights the kernels read (after the parameters in their buffer).
    fn write_weights(&mut self, weights: &[GpuLengthWeights]) -> GpuResult<()> {
        let mut bytes = bytemuck::bytes_of(&self.gpu_params).to_vec();
        bytes.extend_from_slice(bytemuck::cast_slice(weights));
        self.params.write_mapped(&bytes)
    }

    /// Adds the epoch's bootstrap film, times `weight` (the fraction of the epoch's mutations
    /// run, see `Mlt::bootstrap_film`), to the chains' film and clears it: on the GPU where the
    /// epoch ran as planned (MODE_FOLD), else on the host.
    fn fold_bootstrap_film(&mut self, weight: f64) -> GpuResult<()> {
        if weight != 1.0 {
            let mut words: Vec<[u32; crate::film::FILM_WORDS]> = bytemuck::cast_slice(&self.film.download()?).to_vec();
            let (first, pixels) = (self.gpu_params.bootstrap_first_pixel as usize, (self.width * self.height) as usize);
            let (chains, bootstrap) = words.split_at_mut(first);
            crate::shard::add_scaled_words(&mut chains[..pixels], &bootstrap[..pixels], weight);
            bootstrap[..pixels].fill([0; crate::film::FILM_WORDS]);
            return self.film.upload(bytemuck::cast_slice(&words));
        }
        self.make_bindings()?;
        let bindings = self.bindings.as_ref().unwrap();
        let pixels = self.width * self.height;
        let groups = groups_for(pixels, self.kernel.group_width(), self.ctx.info.max_workgroup_count[0]);
        let pass = StartPass { first: 0, count: pixels, mode: START_FOLD, sample: 0, strategies: self.strategies };
        let t = self.ctx.run_timed("fold the bootstrap's film into the chains'", 2, |rec| {
            rec.timestamp();
            rec.dispatch(&self.kernel, bindings, bytemuck::bytes_of(&pass), groups);
            rec.timestamp();
        })?;
        self.gpu.bootstrap += t.iter().sum::<f64>();
        Ok(())
    }

    /// Resamples the chains' starts from this epoch's bootstrap, starts them, orders them by
    /// length, and gives `lengths` their counts and the kernels their weights. Returns false,
    /// leaving the chains as they were, where no bootstrap path has a contribution the chains
    /// sample.
    fn start_chains(&mut self, contrib: &[f32], lengths: &mut Lengths) -> GpuResult<bool> {
        let (sampler, depth, chains) = (self.settings.sampler, self.max_depth, self.settings.chains);
        let weights = lengths.resampling_weights(contrib, |i| bootstrap_segments(sampler, depth, i));
        if !weights.iter().any(|&w| w > 0.0) {
            return Ok(false);
        }
        let epoch_seed = self.seed ^ self.gpu_params.epoch.wrapping_mul(0x9e37_79b9);
        let mut starts = resample::systematic(&weights, chains, resample::offset(epoch_seed));
        let start_lengths = self.order_by_length(&mut starts)?;
        self.resampling.upload(bytemuck::cast_slice(&starts))?;
        self.make_bindings()?;
        let bindings = self.bindings.as_ref().unwrap();
        let mut first = 0;
        while first < chains {
            let count = self.slots.min(chains - first);
            let groups = groups_for(count, self.kernel.group_width(), self.ctx.info.max_workgroup_count[0]);
            let pass = StartPass { first, count, mode: START_CHAINS, sample: 0, strategies: self.strategies };
            let t = self.ctx.run_timed(&format!("start chains {first}..{}", first + count), 2, |rec| {
                rec.timestamp();
                rec.dispatch(&self.kernel, bindings, bytemuck::bytes_of(&pass), groups);
                rec.timestamp();
            })?;
            self.gpu.init += t.iter().sum::<f64>();
            first += count;
        }
        lengths.set_chains(start_lengths.iter().map(|&k| k as usize));
        self.write_weights(&lengths.weights(chains))?;
        Ok(true)
    }
}

impl Mlt {
    /// Runs the bootstrap and starts the chains.
    pub fn new(
        ctx: &Arc<Context>,
        scene: &Arc<SceneBuffers>,
        frame: &GpuFrame,
        features: &Features,
        settings: &MltSettings,
    ) -> GpuResult<Self> {
        MltStart::new(ctx, scene, frame, features, settings)?.finish()
    }

    /// GPU memory each chain takes, bytes.
    pub fn bytes_per_chain(&self) -> u64 {
        settings::bytes_per_chain(self.state_dims)
    }

    /// Runs `iterations` Metropolis iterations on every chain (first finishing an iteration in
    /// progress), refreshing the per-length weights where lengths.rs says.
    pub fn iterate(&mut self, iterations: u32) -> GpuResult<()> {
        if self.sweep.done > 0 {
            self.slice(self.chain_count - self.sweep.done)?;
        }
        let end = self.stats.iterations + iterations;
        while self.stats.iterations < end {
            let n = self.iterations_to_next_event(end - self.stats.iterations);
            self.dispatch(n, 0, self.chain_count)?;
            self.iterations_done(n)?;
        }
        Ok(())
    }

    /// Counts `n` whole iterations done; refreshes the weights at a refresh, and marks a restart
    /// due when it is.
    fn iterations_done(&mut self, n: u32) -> GpuResult<()> {
        self.stats.iterations += n;
        if self.step_bindings.is_none() {
            return Ok(());
        }
        if lengths::is_refresh(self.stats.iterations) {
            self.lengths.refresh();
            self.start.write_weights(&self.lengths.weights(self.chain_count))?;
        }
        let every = self.start.settings.restart_iterations;
        if every > 0 && self.stats.iterations % every == 0 {
            self.restart_due = true;
        }
        Ok(())
    }

    /// The iterations to run before the next refresh or restart, at most `left`.
    fn iterations_to_next_event(&self, left: u32) -> u32 {
        let i = self.stats.iterations;
        let mut n = lengths::next_refresh(i) - i;
        let every = self.start.settings.restart_iterations;
        if every > 0 {
            n = n.min(every - i % every);
        }
        n.min(left)
    }

    /// Starts every chain again from a fresh bootstrap (a new epoch of keys); the film, the
    /// per-length estimates and the counts go on.
    fn restart(&mut self) -> GpuResult<()> {
        let clock = std::time::Instant::now();
        if let Some(records) = self.runs_in_progress()? {
            let threshold = self.stuck_threshold();
            self.chain_runs.add(&records, threshold);
        }
        let mutations = self.epoch_mutations();
        let fold = self.bootstrap_film().map(|(_, weight)| weight);
        let s = &mut self.start;
        let (rays, guarded, seconds) = (s.rays, s.guarded, s.seconds);
        if let Some(weight) = fold {
            s.fold_bootstrap_film(weight)?;
        }
        s.gpu_params.epoch += 1;
        if s.settings.renders_bootstrap() {
            s.gpu_params.bootstrap_scale = self.lengths.begin_epoch(s.settings.bootstrap as u64, mutations) as f32;
            // The parameters with the weights.
            s.write_weights(&self.lengths.weights(self.chain_count))?;
        } else {
            s.params.write_mapped(bytemuck::bytes_of(&s.gpu_params))?;
        }
        s.done = 0;
        s.tallies = lengths::Tallies::new(self.lengths.lengths.len(), s.tallies.unit);
        s.bootstrap(s.settings.bootstrap)?;
        let contrib = s.contributions()?;
        s.add_bootstrap(&contrib, &mut self.lengths);
        s.start_chains(&contrib, &mut self.lengths)?;
        self.stats.rays += s.rays - rays;
        self.stats.bootstrap_guarded += s.guarded - guarded;
        self.stats.gpu.bootstrap = s.gpu.bootstrap;
        self.stats.gpu.init = s.gpu.init;
        self.stats.bootstrap_seconds += s.seconds - seconds;
        self.stats.restarts += 1;
        self.epoch_start_mutations = self.stats.mutations;
        self.b = self.lengths.b();
        self.b_error = self.lengths.b_error();
        self.stats.restart_seconds += clock.elapsed().as_secs_f64();
        Ok(())
    }

    /// Whether a restart would end before the deadline, judged by the last bootstrap's time.
    fn restart_fits(&self) -> bool {
        let Some(deadline) = self.deadline else { return true };
        let last = match self.stats.restarts {
            0 => self.stats.bootstrap_seconds,
            n => self.stats.restart_seconds / n as f64,
        };
        seconds_until(deadline) >= last
    }

    /// Paths of each bootstrap (the first and the restarts').
    pub fn bootstrap_paths(&self) -> u32 {
        self.start.total()
    }

    /// Iterations between restarts (0: never).
    pub fn restart_iterations(&self) -> u32 {
        self.start.settings.restart_iterations
    }

    /// Restarts every chain now, as a due restart would (`bench --throughput` prices the
    /// restarts its window did not reach).
    pub fn restart_now(&mut self) -> GpuResult<()> {
        self.restart_due = false;
        self.restart()
    }

    /// Runs up to `mutations` mutations: one iteration of the next chains of the iteration in
    /// progress, or whole iterations when starting one and `mutations` covers them. Each chain
    /// keys its random numbers by its own iteration count, so the image does not depend on the
    /// split. Returns the mutations run (at least one).
    pub fn slice(&mut self, mutations: u32) -> GpuResult<u32> {
        match self.sweep.plan(mutations) {
            Slice::Steps(iterations) => {
                self.iterate(iterations)?;
                Ok(iterations * self.chain_count)
            }
            Slice::Items { first, count } => {
                self.dispatch(1, first, count)?;
                if self.sweep.advance(count) {
                    self.iterations_done(1)?;
                }
                Ok(count)
            }
        }
    }

    /// Runs chains first..first + count for `iterations` iterations, in dispatches of at most
    /// `chains_per_dispatch` chains.
    fn dispatch(&mut self, iterations: u32, first: u32, count: u32) -> GpuResult<()> {
        if self.restart_due {
            self.restart_due = false;
            if self.restart_fits() {
                self.restart()?;
            }
        }
        self.stats.mutations += iterations as u64 * count as u64;
        // Without chains direct emission renders all there is, in proportion to the mutations
        // as always (without light, b = 0, nothing: the image stays black).
        let Some(bindings) = &self.step_bindings else { return self.direct_samples_to_mutations() };
        let it = self.stats.iterations;
        let mut totals = [0u64; lengths::COUNTER_TOTALS];
        let mut done = 0;
        while done < count {
            let (first_chain, chain_count) = (first + done, self.chains_per_dispatch.min(count - done));
            let groups = groups_for(chain_count, self.step.group_width(), self.ctx.info.max_workgroup_count[0]);
            let what = format!(
                "Metropolis iterations {it}..{} of chains {first_chain}..{}",
                it + iterations,
                first_chain + chain_count
            );
            let t = self.ctx.run_timed(&what, 2, |rec| {
                rec.fill(&self.start.counters, 0);
                rec.barrier();
                rec.timestamp();
                for (_, n) in self.ctx.info.dispatch_steps(iterations) {
                    rec.dispatch(
                        &self.step,
                        bindings,
                        bytemuck::bytes_of(&StepPass { iterations: n, first_chain, chain_count }),
                        groups,
                    );
                    rec.barrier();
                }
                rec.timestamp();
            })?;
            self.stats.gpu.step += t.iter().sum::<f64>();
            let c: Vec<u32> = bytemuck::cast_slice(&self.start.counters.download()?).to_vec();
            for (sum, &w) in totals.iter_mut().zip(&c) {
                *sum += w as u64;
            }
            self.lengths.add_counters(&c[lengths::COUNTER_TOTALS..]);
            done += chain_count;
        }
        self.stats.rays += totals[0];
        self.stats.guarded += totals[1];
        self.stats.accepted += totals[2];
        self.b = self.lengths.b();
        self.b_error = self.lengths.b_error();
        self.direct_samples_to_mutations()
    }

    /// Direct emission: samples per pixel in proportion to the mutations so far and to the
    /// share of b in the paths it renders (see DIRECT_SAMPLES_PER_MUTATION).
    fn direct_samples_to_mutations(&mut self) -> GpuResult<()> {
        let per_pixel = self.stats.mutations as f64 / self.pixels() as f64;
        let share = self.lengths.direct_b() / self.b.max(f64::MIN_POSITIVE);
        let samples = (per_pixel * share * settings::DIRECT_SAMPLES_PER_MUTATION).ceil().min(u32::MAX as f64) as u32;
        let (rays, seconds) = (self.start.rays, self.start.gpu.direct);
        self.start.direct_samples_to(samples)?;
        self.lengths.set_direct_samples(&self.start.direct_tally, self.start.direct_paths());
        (self.b, self.b_error) = (self.lengths.b(), self.lengths.b_error());
        self.stats.rays += self.start.rays - rays;
        self.stats.gpu.direct += self.start.gpu.direct - seconds;
        Ok(())
    }

    /// Scale from the fixed-point film sums to pixel values: b_0 * pixels / (mutations * FILM_SCALE)
    /// (the splats carry each length's b_k / b_0, see lengths.rs).
    pub fn film_scale(&self) -> f64 {
        let pixels = self.width as f64 * self.height as f64;
        if self.stats.mutations > 0 {
            self.lengths.b0 * pixels / (self.stats.mutations as f64 * FILM_SCALE)
        } else {
            0.0
        }
    }

    /// Scale from the fixed-point sums of direct emission to pixel values (the sums
    /// of the samples, in units of 1 / tally_scale); None where the chains take those paths.
    pub fn direct_scale(&self) -> Option<f64> {
        let unit = 1.0 / self.start.gpu_params.tally_scale as f64;
        self.start.direct_emission().then(|| unit / (self.start.direct_samples.max(1) as f64 * FILM_SCALE))
    }

    /// Mutations of all chains in one epoch (between restarts).
    fn epoch_mutations(&self) -> u64 {
        self.chain_count as u64 * self.start.settings.restart_iterations as u64
    }

    /// Whether restarts' bootstraps join the image (`MltSettings::bootstrap_in_image`).
    pub fn bootstrap_in_image(&self) -> bool {
        self.start.settings.renders_bootstrap()
    }

    /// The epoch's bootstrap film, where it joins the image: its first pixel in the film, and
    /// its weight in the image so far (the fraction of the epoch's mutations done; its splats
    /// are scaled as a whole epoch's, see lengths.rs). Above 1 where the epoch ran past its
    /// restart (one skipped by the deadline): the chains' part has those mutations too.
    pub fn bootstrap_film(&self) -> Option<(u32, f64)> {
        let s = &self.start;
        if s.gpu_params.bootstrap_scale <= 0.0 {
            return None;
        }
        let done = (self.stats.mutations - self.epoch_start_mutations) as f64 / self.epoch_mutations() as f64;
        Some((s.gpu_params.bootstrap_first_pixel, done))
    }

    /// The longest paths (segments) direct emission renders apart from the chains; 0: none.
    pub fn direct_depth(&self) -> u32 {
        self.start.gpu_params.direct_emission
    }

    /// Direct emission's samples per pixel so far; None where the chains take those paths.
    pub fn direct_samples(&self) -> Option<u32> {
        self.start.direct_emission().then_some(self.start.direct_samples)
    }

    /// Pixels of the image.
    pub fn pixels(&self) -> u32 {
        self.width * self.height
    }

    /// The fixed-point film (per pixel and channel a 64-bit sum as two u32 words), on the GPU:
    /// the chains' pixels, then with `direct_scale` as many of direct emission, then
    /// with `bootstrap_film` the epoch's bootstrap.
    pub fn film(&self) -> &Buffer {
        &self.start.film
    }

    /// The image so far: splat sums * b_0 * pixels / mutations, plus direct emission.
    pub fn image(&self) -> GpuResult<Image> {
        Ok(self.partial_film()?.image(self.width, self.height))
    }

    /// The film's raw sums and their scale (a shard's part of a render; `image` is made from them).
    pub fn partial_film(&self) -> GpuResult<crate::shard::PartialFilm> {
        let mut words: Vec<[u32; 6]> = bytemuck::cast_slice(&self.start.film.download()?).to_vec();
        let pixels = self.pixels() as usize;
        if let Some((first, weight)) = self.bootstrap_film() {
            let bootstrap = words.split_off(first as usize);
            crate::shard::add_scaled_words(&mut words[..pixels], &bootstrap, weight);
        }
        let direct =
            self.direct_scale().map(|scale| crate::shard::DirectFilm { words: words.split_off(pixels), scale });
        Ok(crate::shard::PartialFilm::Chains {
            words,
            scale: self.film_scale(),
            mutations: self.stats.mutations,
            direct,
        })
    }

    /// One pixel so far (reads back that pixel only).
    pub fn pixel(&self, index: u32) -> GpuResult<[f32; 3]> {
        let read = |pixel: u64| -> GpuResult<[u32; 6]> {
            Ok(bytemuck::pod_read_unaligned(&self.start.film.download_range(pixel * 24, 24)?))
        };
        let mut words = read(index as u64)?;
        if let Some((first, weight)) = self.bootstrap_film() {
            crate::shard::add_scaled_words(
                std::slice::from_mut(&mut words),
                &[read(first as u64 + index as u64)?],
                weight,
            );
        }
        let mut p = crate::shard::chain_pixel(&words, self.film_scale());
        if let Some(scale) = self.direct_scale() {
            crate::shard::add_splats(&mut p, &read(self.pixels() as u64 + index as u64)?, scale);
        }
        Ok(p)
    }

    /// Replaces every chain's state: its record and its stored samples (dimension-major:
    /// `samples[d * chains + c]`, of which a chain keeps its record's `stored_dims`). Tests use it
    /// to start chains from a chosen state.
    pub fn set_chains(&mut self, records: &[GpuChain], samples: &[f32]) -> GpuResult<()> {
        let (n, dims) = (self.chain_count as usize, self.state_dims as usize);
        if records.len() != n || samples.len() != n * dims {
            return Err(GpuError::Limit(format!("set_chains needs {n} records and {} samples", n * dims)));
        }
        self.start.chains.upload(bytemuck::cast_slice(records))?;
        let texels = settings::texels_per_chain(dims as u32) as usize;
        let mut words = vec![[0u32; 4]; n * texels];
        for (d, dim) in samples.chunks(n).enumerate() {
            for (c, u) in dim.iter().enumerate() {
                words[d / 4 * n + c][d % 4] = u.to_bits();
            }
        }
        self.start.chain_samples.write("chain samples", &words)
    }

    /// The chains' current records (for diagnostics).
    pub fn chain_records(&self) -> GpuResult<Vec<GpuChain>> {
        Ok(bytemuck::cast_slice(&self.start.chains.download()?).to_vec())
    }
}

/// Seconds from now to `t` (0 once it has passed).
pub fn seconds_until(t: Instant) -> f64 {
    t.saturating_duration_since(Instant::now()).as_secs_f64()
}
