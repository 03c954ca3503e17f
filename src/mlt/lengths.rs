//! Per path length k (index `segments`; one entry, 0, for the path sampler's chains, which have
//! every length): b_k pooled from the bootstrap and every large step so far, the chains' share,
//! the splat weights the kernels read (shaders/shared/mlt.wgsl `LengthWeights`) and the adaptive
//! small-step size.
//!
//! b_k has two estimates: the mean of I over the length's independent samples of the chains'
//! target (its bootstrap paths and its large-step proposals, each a uniform sample of
//! primary-sample space), and, on the bidirectional sampler, the bootstrap's full bidirectional
//! samples (every strategy of every length of one pair of subpaths; `Tallies`), which estimate
//! every b_k at once with far less noise. They are combined with weights fixed by the sample
//! counts (`Lengths::estimate`).
//!
//! The estimator. Chains of length k sample I_k / b_k; each iteration splats F w with Kelemen's
//! weights w (mlt.wgsl), so the image is sum_k b_k / (share_k M) sum(splats of length k) with
//! M the mutations of all chains and share_k the fraction of chains of length k (the chains run
//! the same iterations, so share_k M of them are of length k; after a restart, share_k is the
//! new start's). Normalizing each length by its own b_k and share_k keeps the resampling's
//! allocation of chains to lengths out of the image; a length that got no chain (b_k / b below
//! 1 / chains) is missing from it, and `missing_share` says how much. With direct emission,
//! lengths 1 to `direct_depth` are rendered apart (shaders/mlt_start.wgsl MODE_DIRECT): they
//! have no chain and are not missing. Nor is index 0 of the bidirectional sampler, whose
//! tallies hold the longer paths direct emission also renders apart (seen through delta lobes,
//! shaders/shared/mlt.wgsl `rendered_apart`): it is part of b, no length's b_k.
//!
//! Restarts' bootstraps in the image. From the second epoch on, the epoch's bootstrap (B full
//! samples, or paths of the path sampler, each a uniform sample of primary-sample space) is a
//! third sampler of the image beside the chains' mutations and their large steps, combined by
//! the balance heuristic: for length k the densities are M_k I / b_k (the chains, M_k of the
//! epoch's mutations in that length), M_k p_large (their large steps) and B (the bootstrap), so
//! a path's weight in the bootstrap is q_k / (I + p_large b_k + q_k), q_k = b_k B / M_k (times
//! BOOTSTRAP_WEIGHT, since a chain's mutations are not independent samples), and the chains'
//! Kelemen weights gain q_k in their denominators (`large_density`). Any q_k fixed
//! before the bootstrap runs keeps both parts unbiased (their weights sum to one at every path),
//! so q_k takes M_k from the chains' shares of the epoch before and b_k from the estimates so far
//! (`begin_epoch`); a length that had no chain gets the bootstrap alone. A strategy of a full
//! sample stands for 1 / n of the n strategies a large step would pick from (its I is n times its
//! luminance). The bootstrap's splats are scaled as one epoch of mutations (`bootstrap_scale`)
//! and kept in their own part of the film until the epoch ends (then folded into the chains'
//! film); an image taken during the epoch counts them by the epoch's fraction done.
//!
//! b_k changes as large steps and restarts' bootstraps arrive; the kernels read it at refreshes
//! (`is_refresh`: at iterations 1, 2, 4, 8 and every 16th) and restarts, so a render's image
//! does not depend on how its iterations are split into dispatches, and each splat uses the b_k
//! of the iterations before it.

use super::settings::BOOTSTRAP_WEIGHT;
use crate::layout::GpuLengthWeights;

/// Words per length in the step kernel's counters (shaders/mlt_step.wgsl LENGTH_WORDS), after
/// the three totals: small steps proposed, accepted, large steps, and two 64-bit sums.
pub const LENGTH_WORDS: usize = 7;
pub const COUNTER_TOTALS: usize = 3;
/// Words before the per-length sums in the bootstrap kernel's counters (rays, guarded).
pub const BOOTSTRAP_TOTALS: usize = 2;
/// Units of the large steps' sums of I / b_0 and of its square (mlt_step.wgsl FILM_SCALE and
/// SQUARE_SCALE).
const SUM_SCALE: f64 = crate::film::FILM_SCALE;
const SQUARE_SCALE: f64 = 256.0;
/// Robbins-Monro gain of the adaptive size at refresh r: 1 / (r + 1)^ADAPT_DECAY, a diminishing
/// adaptation (Roberts and Rosenthal 2007), so the chains stay valid samplers.
const ADAPT_DECAY: f64 = 0.6;
/// Bounds of the adaptive factor on the small-step size.
const SCALE_RANGE: (f64, f64) = (1.0 / 64.0, 32.0);
/// q_k of a length whose chains are expected to be none: the bootstrap's weight is then 1.
const BOOTSTRAP_ALONE: f64 = 1e30;

/// The bootstrap's full bidirectional samples, per length: sums of the length's luminance and of
/// its square (shaders/mlt_start.wgsl; exact 64-bit sums, added in any order).
#[derive(Clone, Debug, Default)]
pub struct Tallies {
    sums: Vec<u128>,
    squares: Vec<u128>,
    /// Luminance per unit of tally_scale (the counters hold luminance / unit).
    pub unit: f64,
}

impl Tallies {
    pub fn new(lengths: usize, unit: f64) -> Self {
        Tallies { sums: vec![0; lengths], squares: vec![0; lengths], unit }
    }

    /// Adds another bootstrap's sums (same unit).
    fn merge(&mut self, other: &Tallies) {
        for k in 0..self.sums.len() {
            self.sums[k] += other.sums[k];
            self.squares[k] += other.squares[k];
        }
    }

    /// Adds one bootstrap dispatch's counters past its two totals.
    pub fn add(&mut self, words: &[u32]) {
        for (k, w) in words.chunks_exact(4).take(self.sums.len()).enumerate() {
            self.sums[k] += wide(w[0], w[1]);
            self.squares[k] += wide(w[2], w[3]);
        }
    }

    /// Length k's sums of luminance and of its square.
    fn sums(&self, k: usize) -> (f64, f64) {
        (self.sums[k] as f64 / SUM_SCALE * self.unit, self.squares[k] as f64 / SQUARE_SCALE * self.unit * self.unit)
    }

    /// Mean and squared standard error of length k's luminance over `n` samples.
    fn estimate(&self, k: usize, n: u64) -> (f64, f64) {
        let (sum, squares) = self.sums(k);
        mean_and_variance(sum, squares, n as f64)
    }
}

fn wide(lo: u32, hi: u32) -> u128 {
    ((hi as u128) << 32) | lo as u128
}

/// Mean and squared standard error of the mean from a sum and a sum of squares of n samples.
fn mean_and_variance(sum: f64, squares: f64, n: f64) -> (f64, f64) {
    if n == 0.0 {
        return (0.0, 0.0);
    }
    let mean = sum / n;
    let var = ((squares / n - mean * mean) * n / (n - 1.0).max(1.0)).max(0.0);
    (mean, var / n)
}

#[derive(Clone, Debug, Default)]
pub struct Length {
    pub chains: u32,
    bootstrap_paths: u64,
    bootstrap_sum: f64,
    bootstrap_square_sum: f64,
    large_steps: u64,
    /// Sums of I / b_0 and (I / b_0)^2 over the large steps, fixed point (exact, in any order).
    large_sum: u128,
    large_square_sum: u128,
    /// Small steps since the last refresh, and of them accepted.
    small_proposed: u64,
    small_accepted: u64,
    /// Factor on the small-step size of the path dimensions.
    pub small_scale: f64,
}

pub struct Lengths {
    pub lengths: Vec<Length>,
    /// The bootstrap's full bidirectional samples (one per bootstrap path), if it ran them.
    tallies: Option<(Tallies, u64)>,
    /// Direct emission's samples of index 0 (see the module's comment), and their count: a
    /// tally of one length.
    direct_samples: Option<(Tallies, u64)>,
    /// The bootstrap's b, the unit of the splat weights.
    pub b0: f64,
    large_step: f64,
    large_weighting: bool,
    target_acceptance: Option<f64>,
    /// Lengths 1 to this (emitters seen directly, direct lighting) are rendered apart and no
    /// chain takes them; 0: none.
    pub direct_depth: usize,
    /// The largest factor that keeps the small steps below half the unit interval.
    max_scale: f64,
    refreshes: u32,
    /// Per length, the epoch's q_k (0: the bootstrap is not in the image); see the module's
    /// comment.
    bootstrap_density: Vec<f64>,
}

/// Whether the weights are refreshed once `iterations` iterations are done.
pub fn is_refresh(iterations: u32) -> bool {
    iterations > 0 && (iterations <= 8 && iterations.is_power_of_two() || iterations % 16 == 0)
}

/// The first refresh after `iterations`.
pub fn next_refresh(iterations: u32) -> u32 {
    (iterations + 1..).find(|&i| is_refresh(i)).unwrap()
}

impl Lengths {
    /// No samples yet, `count` lengths.
    pub fn new(count: usize, settings: &super::MltSettings) -> Self {
        Lengths {
            lengths: vec![Length { small_scale: 1.0, ..Default::default() }; count],
            tallies: None,
            direct_samples: None,
            b0: 0.0,
            large_step: settings.large_step as f64,
            large_weighting: settings.large_weighting,
            target_acceptance: settings.adaptive_acceptance.map(f64::from),
            direct_depth: 0,
            max_scale: (0.5 / settings.mutation_size.1 as f64).min(SCALE_RANGE.1),
            refreshes: 0,
            bootstrap_density: vec![0.0; count],
        }
    }

    /// Adds a bootstrap (the first, or a restart's): its contributions, path i of length
    /// `segments_of(i)`, or with `tallies` full bidirectional samples. The first sets b_0.
    pub fn add_bootstrap(
        &mut self,
        contributions: &[f32],
        segments_of: impl Fn(usize) -> usize,
        tallies: Option<&Tallies>,
    ) {
        match tallies {
            // Full bidirectional samples have every length: the tallies hold their lengths' shares.
            Some(t) => {
                let n = contributions.len() as u64;
                match &mut self.tallies {
                    Some((pooled, pooled_n)) => {
                        pooled.merge(t);
                        *pooled_n += n;
                    }
                    None => self.tallies = Some((t.clone(), n)),
                }
            }
            None => {
                for (i, &x) in contributions.iter().enumerate() {
                    let l = &mut self.lengths[segments_of(i)];
                    l.bootstrap_paths += 1;
                    l.bootstrap_sum += x as f64;
                    l.bootstrap_square_sum += x as f64 * x as f64;
                }
            }
        }
        if self.b0 == 0.0 {
            self.b0 = self.b();
        }
    }

    /// Direct emission's samples of the longer paths it renders apart (index 0), all so far:
    /// `samples` of them, summed in `tally`.
    pub fn set_direct_samples(&mut self, tally: &Tallies, samples: u64) {
        self.direct_samples = Some((tally.clone(), samples));
    }

    /// The chains' lengths, after a start.
    pub fn set_chains(&mut self, segments: impl Iterator<Item = usize>) {
        self.lengths.iter_mut().for_each(|l| l.chains = 0);
        for k in segments {
            self.lengths[k].chains += 1;
        }
    }

    /// Each bootstrap path's weight in the resampling of chain starts, its share of b: I_i over
    /// the paths of its length (full bidirectional samples: I_i itself, all have every length).
    pub fn resampling_weights(&self, contributions: &[f32], segments_of: impl Fn(usize) -> usize) -> Vec<f32> {
        if self.tallies.is_some() {
            return contributions.to_vec();
        }
        let n: Vec<f64> = self.lengths.iter().map(|l| l.bootstrap_paths.max(1) as f64).collect();
        contributions.iter().enumerate().map(|(i, &x)| (x as f64 / n[segments_of(i)]) as f32).collect()
    }

    /// b_k and its squared standard error: the mean of I over the length's independent samples,
    /// combined with the full bidirectional samples' estimate where there is one. The weights
    /// are fixed by the sample counts, never by the samples' own spread (weighting by estimated
    /// inverse variance favours the estimate that has not yet met its rare bright paths, and
    /// measured 4% low on caustic-sphere): a full sample weighs 1, a sample of one strategy
    /// 1 / (the length's strategy count), whose variance it roughly multiplies.
    fn estimate(&self, k: usize) -> (f64, f64) {
        let (mean, independent, shared) = self.estimate_parts(k);
        (mean, independent * independent + shared * shared)
    }

    /// b_k, and the standard errors of its two parts: the samples of one strategy (independent
    /// across lengths) and the full samples (one sample adds to every length: not independent).
    fn estimate_parts(&self, k: usize) -> (f64, f64, f64) {
        let l = &self.lengths[k];
        let mut n = (l.bootstrap_paths + l.large_steps) as f64;
        let mut sum = l.bootstrap_sum + l.large_sum as f64 / SUM_SCALE * self.b0;
        let mut squares = l.bootstrap_square_sum + l.large_square_sum as f64 / SQUARE_SCALE * self.b0 * self.b0;
        // Direct emission's samples stratified per pixel (their spread counted as if they were
        // not: a conservative error).
        if let (0, Some((tally, samples))) = (k, &self.direct_samples) {
            let (s, q) = tally.sums(0);
            (n, sum, squares) = (n + *samples as f64, sum + s, squares + q);
        }
        let (mean, var) = mean_and_variance(sum, squares, n);
        let Some((tallies, full_n)) = &self.tallies else { return (mean, var.sqrt(), 0.0) };
        let (full_mean, full_var) = tallies.estimate(k, *full_n);
        let strategies = if k > 1 { k + 1 } else { 1 } as f64;
        let (w, full_w) = (n / strategies, *full_n as f64);
        if w + full_w == 0.0 {
            return (0.0, 0.0, 0.0);
        }
        let total = w + full_w;
        ((w * mean + full_w * full_mean) / total, w * var.sqrt() / total, full_w * full_var.sqrt() / total)
    }

    /// b_k of every length.
    pub fn per_length_b(&self) -> Vec<f64> {
        (0..self.lengths.len()).map(|k| self.estimate(k).0).collect()
    }

    /// The part of b that direct emission renders: lengths 1 to `direct_depth` and the longer
    /// paths of index 0 (see the module's comment); 0 without direct emission.
    pub fn direct_b(&self) -> f64 {
        if self.direct_depth == 0 {
            return 0.0;
        }
        (0..=self.direct_depth.min(self.lengths.len() - 1)).map(|k| self.estimate(k).0).sum()
    }

    /// The pooled b: the sum of the lengths' b_k.
    pub fn b(&self) -> f64 {
        (0..self.lengths.len()).map(|k| self.estimate(k).0).sum()
    }

    /// The standard error of the pooled b: the parts from samples of one strategy add as
    /// independent; the full samples' parts of all lengths come from the same samples, whose
    /// per-length products the sums do not keep, so they add as if perfectly correlated (an
    /// upper bound: the interval is conservative where the lengths' estimates are not).
    pub fn b_error(&self) -> f64 {
        let parts: Vec<(f64, f64, f64)> = (0..self.lengths.len()).map(|k| self.estimate_parts(k)).collect();
        let independent: f64 = parts.iter().map(|p| p.1 * p.1).sum();
        let shared: f64 = parts.iter().map(|p| p.2).sum();
        (independent + shared * shared).sqrt()
    }

    /// The fraction of b in lengths without a chain (missing from the image).
    pub fn missing_share(&self) -> f64 {
        let b = self.b();
        // A length without chains is rendered by direct emission, or by the bootstrap where it
        // alone has the length this epoch.
        let rendered = |k: usize| {
            self.lengths[k].chains > 0
                || self.direct_depth > 0 && k <= self.direct_depth
                || self.bootstrap_density[k] >= BOOTSTRAP_ALONE
        };
        let missing = (0..self.lengths.len()).filter(|&k| !rendered(k)).fold(0.0, |m, k| m + self.estimate(k).0);
        if b > 0.0 {
            missing / b
        } else {
            0.0
        }
    }

    /// Adds one dispatch's counters (shaders/mlt_step.wgsl) past the three totals.
    pub fn add_counters(&mut self, words: &[u32]) {
        for (l, w) in self.lengths.iter_mut().zip(words.chunks_exact(LENGTH_WORDS)) {
            l.small_proposed += w[0] as u64;
            l.small_accepted += w[1] as u64;
            l.large_steps += w[2] as u64;
            l.large_sum += wide(w[3], w[4]);
            l.large_square_sum += wide(w[5], w[6]);
        }
    }

    /// Fixes the weights of an epoch whose bootstrap of `paths` paths joins the image beside
    /// `mutations` mutations of all chains, before the bootstrap runs: per length q_k =
    /// BOOTSTRAP_WEIGHT b_k paths / (share_k mutations), with the chains' shares of the epoch
    /// before. Returns the factor of the bootstrap's splats, mutations / (paths b_0): one epoch
    /// of the chains' film units.
    pub fn begin_epoch(&mut self, paths: u64, mutations: u64) -> f64 {
        let chains: u64 = self.lengths.iter().map(|l| l.chains as u64).sum();
        for k in 0..self.lengths.len() {
            let share = self.lengths[k].chains as f64 / chains.max(1) as f64;
            self.bootstrap_density[k] = if share > 0.0 {
                (BOOTSTRAP_WEIGHT * self.estimate(k).0 * paths as f64 / (share * mutations as f64)).min(BOOTSTRAP_ALONE)
            } else {
                BOOTSTRAP_ALONE
            };
        }
        if self.b0 > 0.0 && paths > 0 {
            mutations as f64 / (paths as f64 * self.b0)
        } else {
            0.0
        }
    }

    /// At a refresh: the adaptive sizes take a Robbins-Monro step toward the target acceptance,
    /// log(scale) += gain (acceptance - target), from the small steps since the last refresh.
    pub fn refresh(&mut self) {
        self.refreshes += 1;
        let gain = 1.0 / (self.refreshes as f64 + 1.0).powf(ADAPT_DECAY);
        for l in &mut self.lengths {
            if let (Some(target), true) = (self.target_acceptance, l.small_proposed > 0) {
                let acceptance = l.small_accepted as f64 / l.small_proposed as f64;
                let log_scale = l.small_scale.ln() + gain * (acceptance - target);
                l.small_scale = log_scale.exp().clamp(SCALE_RANGE.0, self.max_scale);
            }
            l.small_proposed = 0;
            l.small_accepted = 0;
        }
    }

    /// What the kernels read: per length b_k / (share_k b_0), p_large b_k + q_k, the size factor
    /// and q_k.
    pub fn weights(&self, chains: u32) -> Vec<GpuLengthWeights> {
        (0..self.lengths.len())
            .map(|k| {
                let l = &self.lengths[k];
                let b = self.estimate(k).0;
                let share = l.chains as f64 / chains as f64;
                let large = if self.large_weighting { self.large_step * b } else { 0.0 };
                let q = self.bootstrap_density[k];
                GpuLengthWeights {
                    splat_weight: if l.chains > 0 && self.b0 > 0.0 { (b / (share * self.b0)) as f32 } else { 0.0 },
                    large_density: (large + q) as f32,
                    small_scale: l.small_scale as f32,
                    bootstrap_density: q as f32,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refreshes_come_early_then_every_sixteenth_iteration() {
        let r: Vec<u32> = (0..50).filter(|&i| is_refresh(i)).collect();
        assert_eq!(r, [1, 2, 4, 8, 16, 32, 48]);
        assert_eq!(next_refresh(0), 1);
        assert_eq!(next_refresh(8), 16);
        assert_eq!(next_refresh(16), 32);
    }

    #[test]
    fn large_steps_pool_with_the_bootstrap() {
        let settings = super::super::MltSettings::default();
        // Two lengths, bootstrap I = 1 and 3 for length 0, 2 for length 1: b0 = 2 + 2 = 4.
        let mut l = Lengths::new(2, &settings);
        l.add_bootstrap(&[1.0, 2.0, 3.0, 2.0], |i| i % 2, None);
        assert_eq!(l.b0, 4.0);
        // Two large steps of length 0 with I = 2 and 6 (I / b0 = 0.5, 1.5): b_0 = 12 / 4 = 3.
        let mut words = vec![0u32; 2 * LENGTH_WORDS];
        words[2] = 2;
        words[3] = (2.0 * SUM_SCALE) as u32;
        words[5] = (2.5 * SQUARE_SCALE) as u32;
        l.add_counters(&words);
        assert_eq!(l.per_length_b(), [3.0, 2.0]);
        assert_eq!(l.b(), 5.0);
        // Length 0's samples 1, 3, 2, 6: variance 14/3, standard error^2 14/12; length 1's: 0.
        assert!((l.b_error() - (14.0f64 / 12.0).sqrt()).abs() < 1e-12, "{}", l.b_error());
    }

    #[test]
    fn an_epoch_weighs_its_bootstrap_by_the_chains_shares_before_it() {
        let settings = super::super::MltSettings::default();
        // b_0 = 1, b_1 = 2, b_2 = 1 (b = 4); three chains of length 1, one of length 2.
        let mut l = Lengths::new(3, &settings);
        l.add_bootstrap(&[1.0, 2.0, 1.0], |i| i, None);
        l.set_chains([1, 1, 1, 2].into_iter());
        assert_eq!(l.missing_share(), 0.25);
        // 8 bootstrap paths beside 16 mutations: q_k = BOOTSTRAP_WEIGHT b_k 8 / (share_k 16).
        let scale = l.begin_epoch(8, 16);
        assert_eq!(scale, 16.0 / (8.0 * 4.0));
        let w = l.weights(4);
        let q1 = BOOTSTRAP_WEIGHT * 2.0 * 8.0 / (0.75 * 16.0);
        assert!((w[1].bootstrap_density as f64 - q1).abs() < 1e-5 * q1);
        // p_large b_1 + q_1.
        let p_large = settings.large_step as f64;
        assert!((w[1].large_density as f64 - (p_large * 2.0 + q1)).abs() < 1e-5 * q1);
        let q2 = BOOTSTRAP_WEIGHT * 8.0 / (0.25 * 16.0);
        assert!((w[2].bootstrap_density as f64 - q2).abs() < 1e-5 * q2);
        // Length 0 had no chain: the bootstrap alone renders it, and it is not missing.
        assert_eq!(w[0].bootstrap_density, BOOTSTRAP_ALONE as f32);
        assert_eq!(l.missing_share(), 0.0);
    }

    #[test]
    fn full_samples_combine_with_large_steps_by_sample_counts() {
        let settings = super::super::MltSettings::default();
        // Length 2 (3 strategies); full samples 1.5 and 2.5 (unit 2: the sums are in
        // half-luminance units): mean 2, squared standard error 1/4.
        let mut t = Tallies::new(3, 2.0);
        t.add(&[
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            (2.0 * SUM_SCALE) as u32,
            0,
            ((0.75f64.powi(2) + 1.25f64.powi(2)) * SQUARE_SCALE) as u32,
            0,
        ]);
        let mut l = Lengths::new(3, &settings);
        l.add_bootstrap(&[1.5, 2.5], |_| 0, Some(&t));
        assert_eq!(l.b0, 2.0);
        assert_eq!(l.estimate(2), (2.0, 0.25));
        // 6 large steps of length 2, I = 1 (I / b0 = 0.5) and 7 (3.5) three times each: mean 4,
        // variance 9 * 6 / 5, squared error 9 / 5; weight 6 / 3 = 2 against the full samples' 2.
        let mut words = vec![0u32; 3 * LENGTH_WORDS];
        let w = &mut words[2 * LENGTH_WORDS..];
        w[2] = 6;
        w[3] = (12.0 * SUM_SCALE) as u32;
        w[5] = (3.0 * (0.25 + 12.25) * SQUARE_SCALE) as u32;
        l.add_counters(&words);
        let (b, e2) = l.estimate(2);
        assert!((b - 3.0).abs() < 1e-9, "{b}");
        assert!((e2 - (4.0 * 1.8 + 4.0 * 0.25) / 16.0).abs() < 1e-9, "{e2}");
    }
}
