//! What the chains say about how well they mixed: acceptance and its spread, stuck chains, the
//! confidence of b, an effective sample size, and GPU time per kernel.

use super::{KernelSeconds, Mlt};
use crate::gpu::GpuResult;
use crate::layout::GpuChain;

/// A chain is stuck once it rejected this many proposals in a row (or all of its iterations,
/// when it ran fewer).
pub const STUCK_REJECTIONS: u32 = 256;

#[derive(Clone, Debug, Default)]
pub struct Diagnostics {
    pub acceptance: f64,
    /// Per-chain acceptance rate: 5th, 50th and 95th percentile.
    pub acceptance_p05: f64,
    pub acceptance_p50: f64,
    pub acceptance_p95: f64,
    pub stuck_chains: u64,
    /// The run of rejections that made a chain stuck here.
    pub stuck_threshold: u32,
    pub b: f64,
    /// 95% confidence interval of b (normal approximation over the bootstrap paths).
    pub b_ci95: (f64, f64),
    /// Effective sample size of I along the chains, summed over chains (lag-1 autocorrelation
    /// per chain: n (1 - rho) / (1 + rho)).
    pub ess: f64,
    pub mutations: u64,
    pub gpu: KernelSeconds,
    /// Per path length with chains (bidirectional sampler): (segments, chains, b_k, small-step
    /// size factor).
    pub lengths: Vec<(usize, u32, f64, f64)>,
    /// The fraction of b in path lengths that got no chain (missing from the image).
    pub missing_share: f64,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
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
    pub fn diagnostics(&self) -> GpuResult<Diagnostics> {
        let chains = if self.stats.iterations > 0 && self.b > 0.0 { self.chain_records()? } else { Vec::new() };
        let mut rates: Vec<f64> = chains.iter().map(|c| c.accepted as f64 / c.iteration.max(1) as f64).collect();
        rates.sort_by(f64::total_cmp);
        let threshold = STUCK_REJECTIONS.min(self.stats.iterations.max(1));
        let z = 1.96 * self.b_error;
        Ok(Diagnostics {
            acceptance: self.stats.acceptance(),
            acceptance_p05: percentile(&rates, 0.05),
            acceptance_p50: percentile(&rates, 0.5),
            acceptance_p95: percentile(&rates, 0.95),
            stuck_chains: chains.iter().filter(|c| c.longest_rejected_run >= threshold).count() as u64,
            stuck_threshold: threshold,
            b: self.b,
            b_ci95: (self.b - z, self.b + z),
            ess: chains.iter().map(chain_ess).sum(),
            mutations: self.stats.mutations,
            gpu: self.stats.gpu,
            lengths: self
                .lengths
                .per_length_b()
                .iter()
                .enumerate()
                .map(|(k, &b)| (k, self.lengths.lengths[k].chains, b, self.lengths.lengths[k].small_scale))
                // Length 1 with direct emission: rendered apart, with no chains.
                .filter(|l| l.1 > 0 || (l.0 == 1 && self.lengths.direct_emission))
                .collect(),
            missing_share: self.lengths.missing_share(),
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
            ("stuck_chains".into(), format!("{} (>= {} rejections in a row)", self.stuck_chains, self.stuck_threshold)),
            ("b_ci95".into(), format!("{:.6e} {:.6e}", self.b_ci95.0, self.b_ci95.1)),
            ("b_missing_share".into(), format!("{:.3e}", self.missing_share)),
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
            "acceptance {:.3} (per chain: 5% {:.3}, median {:.3}, 95% {:.3}); stuck chains {} (>= {} rejections in a row)\n\
             b {:.5} (95% CI {:.5} .. {:.5}; {:.2e} of it in path lengths without chains); effective sample size {:.0} of {} mutations ({:.1}%)\n\
             path lengths (segments:chains:b_k:size factor): {}\n\
             GPU time: bootstrap {:.3} s, chain starts {:.3} s, iterations {:.3} s, direct emission {:.3} s",
            self.acceptance,
            self.acceptance_p05,
            self.acceptance_p50,
            self.acceptance_p95,
            self.stuck_chains,
            self.stuck_threshold,
            self.b,
            self.b_ci95.0,
            self.b_ci95.1,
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
