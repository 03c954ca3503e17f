//! Metropolis settings, with their defaults and units in one place.

/// Defaults of `MltSettings`.
/// Chains on a GPU, where many are needed to fill the device (see `default_chains`).
pub const DEFAULT_CHAINS: u32 = 65536;
/// Chains on a CPU device (lavapipe), which a few thousand fill: fewer, longer chains leave
/// bright peaks sooner (caustic-sphere at 512x512, 60 s: relMSE 0.55 with 16384 chains, 1.95
/// with 65536).
pub const DEFAULT_CPU_CHAINS: u32 = 16384;

/// The default chain count for a device.
pub fn default_chains(device: &crate::gpu::DeviceInfo) -> u32 {
    if device.kind == ash::vk::PhysicalDeviceType::CPU {
        DEFAULT_CPU_CHAINS
    } else {
        DEFAULT_CHAINS
    }
}
/// Bootstrap paths per image pixel by default. Where no chain leaves a bright, rare path during
/// a render (a caustic firefly), its pixel keeps that path's bootstrap weight, pixels / paths:
/// at one path per pixel, as much as one path-traced sample per pixel would give it. Four cut
/// that to a quarter (relMSE of caustic-sphere at 512x512 after 60 s on lavapipe: 19.5 with one
/// path per pixel, 0.22 with eight).
pub const DEFAULT_BOOTSTRAP_PER_PIXEL: u64 = 4;
/// The bootstrap of the settings' default (tests and small images).
pub const DEFAULT_BOOTSTRAP: u32 = 1 << 18;
/// Bounds of the default bootstrap, paths (its buffers take 8 bytes per path).
pub const BOOTSTRAP_RANGE: (u64, u64) = (1 << 16, 1 << 24);

/// The default bootstrap for an image of `pixels` pixels.
pub fn default_bootstrap(pixels: u64) -> u32 {
    (pixels * DEFAULT_BOOTSTRAP_PER_PIXEL).clamp(BOOTSTRAP_RANGE.0, BOOTSTRAP_RANGE.1) as u32
}
/// Probability of a large step by default. The chains restart from a fresh bootstrap every few
/// dozen iterations (RESTART_MUTATIONS_PER_BOOTSTRAP_PATH), which explores the path space as
/// large steps would, so fewer large steps leave more small ones where a chain has found light.
/// Equal mutations, relMSE of seeds 1 and 2 at 0.3 / 0.15 / 0.1 / 0.05 (lavapipe, defaults
/// otherwise): door-ajar 128x128 depth 12, 256 per pixel, 1.90-1.96 / 1.72-1.82 / 1.68-1.78 /
/// 1.63-1.73e-3; Cornell box 256x256 depth 8, 64 per pixel, 3.36-3.39 / 3.01-3.11 / 2.98-3.04 /
/// 2.91-2.95e-3; caustic-sphere 128x128 depth 12, 256 per pixel, 3.45/2.74 / 3.28/2.64 /
/// 3.23/2.62 / 2.84/2.61e-2. glass-light, whose b rests on rare large steps through the glass,
/// did worse: RMSE 6.5/3.3 at 0.3, 7.9/4.1 at 0.15 (mean 7%/2.5% and 10%/4.5% low; relMSE 12
/// and 1.8 either way, its fireflies'). 0.15 keeps most of the gain with twice 0.05's large
/// steps for that b.
pub const DEFAULT_LARGE_STEP: f32 = 0.15;
/// Mutations per bootstrap path between restarts by default. At 128x128, 20 s on lavapipe
/// (16384 chains, 65536 bootstrap paths): caustic-sphere's relMSE 1.56 without restarts, 0.58
/// with one every 24 iterations (6 per path), 0.64 every 64 (16 per path); at 6 per path the
/// bootstraps (full bidirectional samples) took over half the time and the Cornell box's relMSE
/// doubled (8.1e-3 to 1.5e-2), so 16.
pub const RESTART_MUTATIONS_PER_BOOTSTRAP_PATH: u64 = 16;

/// A time-budgeted render's first bootstrap takes at most this share of the time left when it
/// starts (`MltStart::cut_bootstrap`): without a cap, a hard scene's default bootstrap outlasted
/// the budget (glass-light at 64x64, `--time 20`: 65536 full bidirectional samples took 21-25 s,
/// leaving the chains one iteration), and the first bootstrap only estimates b and starts the
/// chains, it adds nothing to the image. door-ajar at 256x256, `--time 30`, seeds 1 and 2,
/// relMSE against 2 x 150 s of pt: 3.1e-2 and 9.4e-2 uncut (262144 paths, 24-30 s), 1.58e-2 and
/// 1.51e-2 with 163840 paths (about half the time), 1.35e-2 and 1.45e-2 at this share (79-85k
/// paths), 1.37e-2 and 1.52e-2 with 32768.
pub const BOOTSTRAP_TIME_SHARE: f64 = 0.25;

/// Iterations between restarts by default (see RESTART_MUTATIONS_PER_BOOTSTRAP_PATH).
pub fn default_restart(bootstrap: u32, chains: u32) -> u32 {
    (RESTART_MUTATIONS_PER_BOOTSTRAP_PATH * bootstrap as u64).div_ceil(chains.max(1) as u64).min(u32::MAX as u64) as u32
}
pub const DEFAULT_MUTATION_SIZE: (f32, f32) = (1.0 / 1024.0, 1.0 / 64.0);
/// Small steps of the path's time, fractions of the shutter interval.
pub const DEFAULT_TIME_MUTATION_SIZE: (f32, f32) = (1.0 / 1024.0, 1.0 / 16.0);
/// Small steps of the film position, in pixels.
pub const DEFAULT_FILM_STEP_PIXELS: (f32, f32) = (0.5, 16.0);
/// Paths of at most this many segments are rendered apart from the chains (`direct_depth`), as
/// Mitsuba's PSSMLT does with direct illumination (`separateDirect`). 256x256, 30 s, seed 1
/// (and 2), relMSE against 2 x 100-150 s references: the Cornell box 1.42e-2 (1.56e-2) with
/// 1, 8.9e-3 (1.02e-2) with 2, 6.6e-3 with 3; caustic-sphere outside the glass sphere (whose
/// caustics seen through it are stuck chains' and vary 5x between seeds) 6.1e-2 (5.3e-2) with
/// 1, 2.4e-2 (2.2e-2) with 2; door-ajar, lit through the door, 1.03e-2 with 1, 1.15e-2 with 2.
/// Three makes the Cornell box a path tracer's scene; two keeps every caustic with the chains.
/// Up to two segments the direct samples are path-traced (shaders/shared/mlt.wgsl
/// PATH_DIRECT_DEPTH): at 128x128 and 20 s the Cornell box's relMSE went from 3.21e-3 (3.30e-3)
/// with full bidirectional samples to 2.14e-3 (2.33e-3). Path-traced, they do not count the
/// camera's leading delta bounces (`rendered_apart` there): emitters seen through glass alone,
/// on glass-light (128x128, depth 12, 20 s, seeds 1-6), took the mean's error from -11% ..
/// +2.8% to -0.6% .. +2.7% and the RMSE from 2.4-9.0 to 2.2-4.5.
pub const DEFAULT_DIRECT_DEPTH: u32 = 2;
/// Direct emission (`MltSettings::direct_emission`): its samples per pixel are this times the
/// mutations per pixel the chains would have spent on the paths it renders (the mutations per
/// pixel times (b_1 + .. + b_depth) / b), and at least DIRECT_SAMPLES_FIRST from the start.
/// Measured with emitters seen directly alone (depth 1): their rays cost far less than a
/// mutation's, and where no emitter is seen they cost almost nothing (at 128x128
/// and 128 mutations per pixel: the Cornell box's relMSE 1.21e-2 with chains, 5.8e-3 with half a
/// sample per mutation for 7% of the time, about what 1.0 here gives; door-ajar's light is out
/// of view, and half a sample per mutation cost it 13% of its mutations for nothing). At depth 2
/// half a sample per mutation measured within the seeds' noise of one (Cornell box 8.0e-3,
/// door-ajar 1.25e-2, caustic-sphere outside the sphere 2.2e-2, as above).
pub const DIRECT_SAMPLES_PER_MUTATION: f64 = 1.0;
pub const DIRECT_SAMPLES_FIRST: u32 = 1;
/// Restarts' bootstraps in the image (`MltSettings::bootstrap_in_image`): the factor on the
/// bootstrap's density in the balance heuristic against the chains' (src/mlt/lengths.rs). The
/// chains' mutations are correlated (their effective sample size on the Cornell box is about 2%
/// of the mutations), so the bootstrap's independent samples are worth more than the balance
/// heuristic's count says. At 128x128, 20 s on lavapipe, mean relMSE over seeds: the Cornell
/// box (seeds 2, 3) 3.79e-3 without the bootstraps, 3.36e-3 at 1, 3.16e-3 at 4, 3.72e-3 at 16;
/// caustic-sphere (seeds 1-3) 2.21e-2, 2.19e-2, 1.98e-2 (without, 1, 4); door-ajar (seeds 1-3)
/// 2.01e-3, 2.07e-3, 2.04e-3 (the same within its noise).
pub const BOOTSTRAP_WEIGHT: f64 = 4.0;
/// Path segments whose primary samples a chain stores.
pub const DEFAULT_STATE_DEPTH: u32 = 16;
/// Probability that a small step of the bidirectional sampler is a lens step.
pub const DEFAULT_LENS_STEP: f32 = 0.1;
/// The acceptance of small steps that `--mutation-size adaptive` aims at (Roberts, Gelman and
/// Gilks 1997; the seed lecture's adaptive MLT).
pub const DEFAULT_TARGET_ACCEPTANCE: f32 = 0.234;

/// What the chains sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum MltSampler {
    /// Multiplexed MLT over the bidirectional sampler: each chain one path length, each
    /// proposal one strategy (Hachisuka, Kaplanyan and Dachsbacher 2014).
    #[default]
    Bdpt,
    /// The path sampler (next-event estimation), every length in one chain.
    Path,
}

#[derive(Clone, Debug)]
pub struct MltSettings {
    /// Chains run in parallel, one per GPU invocation.
    pub chains: u32,
    /// Independent paths of the bootstrap that estimates b and seeds the chains.
    pub bootstrap: u32,
    /// Probability in [0,1] that a proposal is a large step (all samples fresh).
    pub large_step: f32,
    /// Kelemen's smallest and largest small-step size, in units of a primary sample ([0,1)).
    pub mutation_size: (f32, f32),
    /// Smallest and largest small step of the film position, in pixels.
    pub film_step_pixels: (f32, f32),
    /// A chain stores the primary samples of its paths' first `state_depth` segments; the
    /// samples of later segments are drawn fresh for every proposal (an independence proposal
    /// for those dimensions, which keeps the mutation symmetric). Bounds the memory per chain.
    pub state_depth: u32,
    pub sampler: MltSampler,
    /// Kelemen et al.'s weighting: a large step's proposal also counts as an independent sample.
    pub large_weighting: bool,
    /// Probability that a small step moves only the camera stream (bidirectional sampler).
    pub lens_step: f32,
    /// Tune the small-step size per path length toward this acceptance (None: fixed sizes).
    pub adaptive_acceptance: Option<f32>,
    /// Restart every chain from a fresh bootstrap after this many iterations (0: never), so a
    /// chain stuck on a rare bright start leaves it; every restart's bootstrap joins b.
    pub restart_iterations: u32,
    /// Whether a time budget may cut the bootstrap (its size is the default, not one asked for).
    pub bootstrap_follows_time: bool,
    /// Whether `restart_iterations` is the default for the bootstrap's size (`default_restart`),
    /// and so follows the bootstrap when a time budget cuts it.
    pub restart_follows_bootstrap: bool,
    /// Smallest and largest small step of the path's time in moving scenes, as fractions of the
    /// shutter interval (the seed lecture's exponential time mutation); None: small steps keep
    /// the time, which only large steps change.
    pub time_mutation_size: Option<(f32, f32)>,
    /// Bidirectional sampler: the paths of at most `direct_depth` segments (emitters seen
    /// directly, direct lighting) are rendered with independent samples stratified per pixel
    /// (path-traced up to two segments, not counting the camera's leading delta bounces; full
    /// bidirectional samples beyond), and the chains sample the other paths
    /// (shaders/mlt_start.wgsl MODE_DIRECT); false: chains take them as any other length.
    pub direct_emission: bool,
    /// With `direct_emission`, the paths of at most this many segments are rendered apart
    /// (1: emitters seen directly; 2: also direct lighting).
    pub direct_depth: u32,
    /// From the second epoch on (with restarts), each restart's bootstrap is also a sampler of
    /// the image beside the chains, weighted by the balance heuristic (src/mlt/lengths.rs
    /// `Lengths::begin_epoch`); false: bootstraps only estimate b and start the chains.
    pub bootstrap_in_image: bool,
    /// Extra `override` constants for the Metropolis kernels; tests of the Metropolis machinery
    /// set TARGET_1D, TARGET_TIME_1D and SMALL_STEP_UNIFORM (shaders/shared/mlt.wgsl). Empty
    /// for renders.
    pub kernel_constants: Vec<(&'static str, f64)>,
}

impl Default for MltSettings {
    fn default() -> Self {
        MltSettings {
            chains: DEFAULT_CHAINS,
            bootstrap: DEFAULT_BOOTSTRAP,
            large_step: DEFAULT_LARGE_STEP,
            mutation_size: DEFAULT_MUTATION_SIZE,
            film_step_pixels: DEFAULT_FILM_STEP_PIXELS,
            state_depth: DEFAULT_STATE_DEPTH,
            sampler: MltSampler::default(),
            large_weighting: true,
            lens_step: DEFAULT_LENS_STEP,
            adaptive_acceptance: None,
            restart_iterations: 0,
            bootstrap_follows_time: false,
            restart_follows_bootstrap: false,
            time_mutation_size: Some(DEFAULT_TIME_MUTATION_SIZE),
            direct_emission: true,
            direct_depth: DEFAULT_DIRECT_DEPTH,
            bootstrap_in_image: true,
            kernel_constants: Vec::new(),
        }
    }
}

/// Primary samples of the camera segment (the film position): shaders/shared/path.wgsl
/// CAMERA_DIMS (checked by a test).
pub const CAMERA_DIMS: u32 = 2;
/// Primary samples per surface vertex: shaders/shared/path.wgsl DIMS_PER_VERTEX.
pub const DIMS_PER_VERTEX: u32 = 7;

/// Primary samples of a path's time, in moving scenes only (shaders/shared/motion.wgsl
/// time_dims): after the film position, in the camera stream of the bidirectional sampler.
pub fn time_dims(motion: bool) -> u32 {
    motion as u32
}

/// Primary-sample dimensions of a path of `segments` segments.
pub fn dims_for_depth(segments: u32, motion: bool) -> u32 {
    CAMERA_DIMS + time_dims(motion) + DIMS_PER_VERTEX * segments.saturating_sub(1)
}

impl MltSettings {
    /// Checks the settings; the message says which one is wrong and why.
    pub fn validate(&self) -> Result<(), String> {
        if self.chains == 0 {
            return Err("--chains must be at least 1".into());
        }
        if self.bootstrap == 0 {
            return Err("--bootstrap must be at least 1".into());
        }
        if !(0.0..=1.0).contains(&self.large_step) {
            return Err(format!("--large-step must lie in [0, 1], not {}", self.large_step));
        }
        let (lo, hi) = self.mutation_size;
        if !(lo > 0.0 && lo <= hi && hi < 1.0) {
            return Err(format!("--mutation-size LO,HI needs 0 < LO <= HI < 1, not {lo},{hi}"));
        }
        let (lo, hi) = self.film_step_pixels;
        if !(lo > 0.0 && lo <= hi) {
            return Err(format!("film step sizes need 0 < LO <= HI pixels, not {lo},{hi}"));
        }
        if self.state_depth == 0 {
            return Err("the state depth must be at least 1 segment".into());
        }
        if let Some((lo, hi)) = self.time_mutation_size {
            if !(lo > 0.0 && lo <= hi && hi < 1.0) {
                return Err(format!("--time-mutation-size LO,HI needs 0 < LO <= HI < 1, not {lo},{hi}"));
            }
        }
        if !(0.0..=1.0).contains(&self.lens_step) {
            return Err(format!("--lens-step must lie in [0, 1], not {}", self.lens_step));
        }
        if let Some(a) = self.adaptive_acceptance {
            if !(a > 0.0 && a < 1.0) {
                return Err(format!("--target-acceptance must lie in (0, 1), not {a}"));
            }
        }
        Ok(())
    }

    /// Dimensions each chain stores for paths of at most `max_depth` segments (with a time
    /// dimension in moving scenes).
    pub fn state_dims(&self, max_depth: u32, motion: bool) -> u32 {
        let depth = self.state_depth.min(max_depth);
        match self.sampler {
            MltSampler::Path => dims_for_depth(depth, motion),
            MltSampler::Bdpt => streams::dims_for_depth(depth, motion),
        }
    }

    /// Whether the chains sample a 1D test target (the seed lecture's example in x, or the
    /// pulse in time).
    pub fn target_1d(&self) -> bool {
        self.kernel_constants.iter().any(|&(k, v)| (k == "TARGET_1D" || k == "TARGET_TIME_1D") && v != 0.0)
    }

    /// Whether the short paths are rendered apart from the chains (`direct_emission`).
    pub fn renders_direct_emission(&self) -> bool {
        self.direct_emission && self.sampler == MltSampler::Bdpt && !self.target_1d()
    }

    /// Whether restarts' bootstraps join the image (`bootstrap_in_image`; without restarts there
    /// is only the first, whose weights could not be fixed before it ran).
    pub fn renders_bootstrap(&self) -> bool {
        self.bootstrap_in_image && self.restart_iterations > 0
    }

    /// The override constants of the Metropolis kernels for these settings.
    pub fn constants(&self) -> Vec<(&'static str, f64)> {
        let mut c = self.kernel_constants.clone();
        c.push(("BIDIRECTIONAL", if self.sampler == MltSampler::Bdpt { 1.0 } else { 0.0 }));
        c
    }
}

/// Data-image texels of a chain's stored samples: four dimensions per texel
/// (shaders/shared/mlt.wgsl `chain_samples`).
pub fn texels_per_chain(state_dims: u32) -> u64 {
    (state_dims as u64).div_ceil(4)
}

/// Bytes of GPU memory per chain: the stored samples and the chain record.
pub fn bytes_per_chain(state_dims: u32) -> u64 {
    texels_per_chain(state_dims) * crate::gpu::TEXEL_BYTES + std::mem::size_of::<crate::layout::GpuChain>() as u64
}

/// The bidirectional sampler's primary-sample layout: three interleaved streams (camera, light,
/// connection); index i of stream k is dimension STREAMS * i + k. The twins of
/// shaders/shared/samples.wgsl (checked by a test).
pub mod streams {
    pub const STREAMS: u32 = 3;
    /// Film position at the start of the camera stream.
    pub const FILM_DIMS: u32 = 2;
    /// Per camera surface vertex: lobe, direction (2), Russian roulette.
    pub const CAMERA_VERTEX_DIMS: u32 = 4;
    /// The emitter: pick, point (2), direction (2), side.
    pub const LIGHT_START_DIMS: u32 = 6;
    /// Per light surface vertex: lobe, direction (2), Russian roulette.
    pub const LIGHT_VERTEX_DIMS: u32 = 4;
    /// The strategy of a multiplexed Metropolis proposal, at the start of the connection stream.
    pub const STRATEGY_DIMS: u32 = 1;
    /// Per camera vertex, its light sample: pick, point (2).
    pub const CONNECT_DIMS: u32 = 3;

    /// Primary-sample dimensions of every strategy of a path of `segments` segments: each
    /// stream as long as its longest use (the camera's with s = 0 scatters at its vertices
    /// 1..segments - 1, the light's with t = 1 at 1..segments - 2, and s = 1 connects at camera
    /// vertex segments - 1). shaders/shared/samples.wgsl `dims_for_length` is its twin: a chain
    /// writes back only those of its own length.
    pub fn dims_for_depth(segments: u32, motion: bool) -> u32 {
        let camera = FILM_DIMS + super::time_dims(motion) + CAMERA_VERTEX_DIMS * segments.saturating_sub(1);
        let light = LIGHT_START_DIMS + LIGHT_VERTEX_DIMS * segments.saturating_sub(2);
        let connect = STRATEGY_DIMS + CONNECT_DIMS * segments.saturating_sub(1);
        STREAMS * camera.max(light).max(connect)
    }
}
