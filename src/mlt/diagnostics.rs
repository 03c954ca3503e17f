//! What the chains say about how well they mixed: acceptance and its spread, stuck chains, the
//! confidence of b, an effective sample size, and GPU time per kernel. The per-chain figures
//! cover every chain run (a chain between restarts): a restart starts the chain records again,
//! so it first folds the runs it ends into [`ChainRuns`].

use super::{KernelSeconds, Mlt};
use crate::gpu::GpuResult;
use crate::layout::GpuChain;

/// A chain run is stuck once it rejected this many proposals in a row (or as many as a run
/// has iterations, when runs are shorter).
pub const STUCK_REJECTIONS: u32 = 256;
/// Per-run acceptance rates are binned to 1/RATE_BINS, so that the memory the runs take stays
/// fixed however long a render runs.
const RATE_BINS: usize = 1000;

#[derive(Clone, Debug, Default)]
pub struct Diagnostics {
    pub acceptance: f64,
    /// Per-chain acceptance rate: 5th, 50th and 95th percentile.
    pub acceptance_p05: f64,
    pub acceptance_p50: f64,
    pub acceptance_p95: f64,
    /// Chain runs stuck, of `chain_runs`.
    pub stuck_chains: u64,
    pub chain_runs: u64,
    /// The run of rejections that made a chain stuck here.
    pub stuck_threshold: u32,
    pub b: f64,
    /// 95% confidence interval of b (normal approximation over the bootstrap paths).
    pub b_ci95: (f64, f64),
    /// Effective sample size of I along the chains, summed over chain runs (lag-1
    /// autocorrelation per run: n (1 - rho) / (1 + rho)).
    pub ess: f64,
    pub mutations: u64,
    pub gpu: KernelSeconds,
    /// Per path length with chains (bidirectional sampler): (segments, chains, b_k, small-step
    /// size factor).
    pub lengths: Vec<(usize, u32, f64, f64)>,
    /// The fraction of b in path lengths that got no chain (missing from the image).
    pub missing_share: f64,
    /// The fraction of b that direct emission renders apart from the chains.
    pub direct_share: f64,
}

/// What the chain runs so far say: their summed effective sample size, how many were stuck,
/// and their acceptance rates weighted by their iterations (a run cut short by the end of a
/// render weighs as little as it ran).
#[derive(Clone, Debug)]
pub(super) struct ChainRuns {
    ess: f64,
    runs: u64,
    stuck: u64,
    /// Iterations of the runs whose acceptance rate rounds to i / RATE_BINS, at i.
    rate_iterations: Vec<u64>,
}

impl Default for ChainRuns {
    fn default() -> Self {
        ChainRuns { ess: 0.0, runs: 0, stuck: 0, rate_iterations: vec![0; RATE_BINS + 1] }
    }
}

impl ChainRuns {
    /// Adds the runs of these chain records; a run is stuck once it rejected `threshold`
    /// proposals in a row.
    pub(super) fn add(&mut self, records: &[GpuChain], threshold: u32) {
        for c in records.iter().filter(|c| c.iteration > 0) {
            self.ess += chain_ess(c);
            self.runs += 1;
            self.stuck += (c.longest_rejected_run >= threshold) as u64;
            let rate = c.accepted as f64 / c.iteration as f64;
            self.rate_iterations[(rate * RATE_BINS as f64).round().min(RATE_BINS as f64) as usize] +=
                c.iteration as u64;
        }
    }

    /// The acceptance rate below which a fraction q of the runs' iterations lie.
    fn percentile(&self, q: f64) -> f64 {
        let total: u64 = self.rate_iterations.iter().sum();
        let mut below = 0;
        for (i, &n) in self.rate_iterations.iter().enumerate() {
            below += n;
            if n > 0 && below as f64 >= q * total as f64 {
                return i as f64 / RATE_BINS as f64;
            }
        }
        0.0
    }
}

/// Effective sample size of one chain's I from its running sums.
fn chain_ess(c: &GpuChain) -> f64 {
    let n = c.iteration as f64;
    if n < 2.0 {
        return n;
    }
    let mean = c.lum_sum as f64 / n;
    let var = c.lum_sq_sum as f64 / n - mean * mean;
    if var <= 1e-9 * mean * mean.max(1e-30) {
        // I never changed: a chain that never moved has one sample; one that moved over a
        // constant function has all of them.
        return if c.accepted == 0 { 1.0 } else { n };
    }
    let rho = ((c.lum_lag_sum as f64 / n - mean * mean) / var).clamp(-0.99, 0.999);
    (n * (1.0 - rho) / (1.0 + rho)).clamp(1.0, n)
}

impl Mlt {
    /// The rejections in a row that make a chain run stuck: STUCK_REJECTIONS, or a whole run
    /// where runs are shorter (between restarts, or the render so far).
    pub fn stuck_threshold(&self) -> u32 {
        let every = self.restart_iterations();
        let run = if every > 0 { every.min(self.stats.iterations) } else { self.stats.iterations };
        STUCK_REJECTIONS.min(run.max(1))
    }

    /// The chain records of the runs in progress; none before chains have run (a render
    /// whose b is 0 or lies wholly in direct emission starts no chain).
    pub(super) fn runs_in_progress(&self) -> GpuResult<Option<Vec<GpuChain>>> {
        if self.step_bindings.is_none() || self.stats.iterations == 0 {
            return Ok(None);
        }
        self.chain_records().map(Some)
    }

    pub fn diagnostics(&self) -> GpuResult<Diagnostics> {
        // The runs that restarts ended, and those in progress.
        let threshold = self.stuck_threshold();
        let mut runs = self.chain_runs.clone();
        if let Some(records) = self.runs_in_progress()? {
            runs.add(&records, threshold);
        }
        let z = 1.96 * self.b_error;
        Ok(Diagnostics {
            acceptance: self.stats.acceptance(),
            acceptance_p05: runs.percentile(0.05),
            acceptance_p50: runs.percentile(0.5),
            acceptance_p95: runs.percentile(0.95),
            stuck_chains: runs.stuck,
            chain_runs: runs.runs,
            stuck_threshold: threshold,
            b: self.b,
            b_ci95: (self.b - z, self.b + z),
            ess: runs.ess,
            mutations: self.stats.mutations,
            gpu: self.stats.gpu,
            lengths: self
                .lengths
                .per_length_b()
                .iter()
                .enumerate()
                .map(|(k, &b)| (k, self.lengths.lengths[k].chains, b, self.lengths.lengths[k].small_scale))
                // The lengths direct emission renders apart, with no chains.
                .filter(|l| l.1 > 0 || (1..=self.lengths.direct_depth).contains(&l.0))
                .collect(),
            missing_share: self.lengths.missing_share(),
            direct_share: if self.b > 0.0 { self.lengths.direct_b() / self.b } else { 0.0 },
        })
    }
}

impl Diagnostics {
    pub fn metadata(&self) -> Vec<(String, String)> {
        vec![
            (
                "acceptance_p05_p50_p95".into(),
                format!("{:.4} {:.4} {:.4}", self.acceptance_p05, self.acceptance_p50, self.acceptance_p95),
            ),
            (
                "stuck_chains".into(),
                format!(
                    "{} of {} chain runs (>= {} rejections in a row)",
                    self.stuck_chains, self.chain_runs, self.stuck_threshold
                ),
            ),
            ("b_ci95".into(), format!("{:.6e} {:.6e}", self.b_ci95.0, self.b_ci95.1)),
            ("b_missing_share".into(), format!("{:.3e}", self.missing_share)),
            ("b_direct_share".into(), format!("{:.3e}", self.direct_share)),
            ("lengths".into(), self.length_table()),
            ("effective_sample_size".into(), format!("{:.0}", self.ess)),
            (
                "gpu_seconds".into(),
                format!(
                    "bootstrap {:.4} init {:.4} iterations {:.4} direct {:.4}",
                    self.gpu.bootstrap, self.gpu.init, self.gpu.step, self.gpu.direct
                ),
            ),
        ]
    }

    /// Per path length with chains: "segments:chains:b_k:size factor", space-separated.
    pub fn length_table(&self) -> String {
        let row = |&(k, chains, b, scale): &(usize, u32, f64, f64)| format!("{k}:{chains}:{b:.4e}:{scale:.3}");
        self.lengths.iter().map(row).collect::<Vec<_>>().join(" ")
    }

    /// Lines for the end of a render.
    pub fn report(&self) -> String {
        format!(
            "acceptance {:.3} (per chain run: 5% {:.3}, median {:.3}, 95% {:.3}); stuck chain runs {} of {} (>= {} rejections in a row)\n\
             b {:.5} (95% CI {:.5} .. {:.5}; {:.3} of it rendered apart by direct emission, {:.2e} in path lengths without chains); effective sample size {:.0} of {} mutations ({:.1}%)\n\
             path lengths (segments:chains:b_k:size factor): {}\n\
             GPU time: bootstrap {:.3} s, chain starts {:.3} s, iterations {:.3} s, direct emission {:.3} s",
            self.acceptance,
            self.acceptance_p05,
            self.acceptance_p50,
            self.acceptance_p95,
            self.stuck_chains,
            self.chain_runs,
            self.stuck_threshold,
            self.b,
            self.b_ci95.0,
            self.b_ci95.1,
            self.direct_share,
            self.missing_share,
            self.ess,
            self.mutations,
            100.0 * self.ess / self.mutations.max(1) as f64,
            self.length_table(),
            self.gpu.bootstrap,
            self.gpu.init,
            self.gpu.step,
            self.gpu.direct
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(iteration: u32, accepted: u32, longest_rejected_run: u32) -> GpuChain {
        GpuChain { iteration, accepted, longest_rejected_run, ..Default::default() }
    }

    #[test]
    fn chain_runs_add_up_over_restarts() {
        let mut runs = ChainRuns::default();
        // Two epochs of 64 iterations, then one of a single iteration (the render's end).
        runs.add(&[run(64, 32, 8), run(64, 0, 64)], 64);
        runs.add(&[run(64, 16, 64), run(64, 48, 3)], 64);
        runs.add(&[run(1, 1, 0), run(1, 0, 1), run(0, 0, 0)], 64);
        assert_eq!(runs.runs, 6, "a record that ran no iteration is no run");
        assert_eq!(runs.stuck, 2);
        // A run that never accepted is one sample; the one-iteration runs are one each.
        assert!(runs.ess >= 4.0 && runs.ess <= 4.0 * 64.0 + 2.0, "ess {}", runs.ess);
        // Rates 0, 0.25, 0.5, 0.75 with 64 iterations each, and 0 and 1 with one: weighted by
        // iterations the median lies at 0.25, and the lone accepting iteration at the top.
        assert_eq!(runs.percentile(0.0), 0.0);
        assert_eq!(runs.percentile(0.5), 0.25);
        assert_eq!(runs.percentile(0.95), 0.75);
        assert_eq!(runs.percentile(1.0), 1.0);
    }
}
