//! Chain starts by systematic resampling of the bootstrap, on the host in f64: chain c starts
//! from the first bootstrap path whose inclusive prefix sum of contributions exceeds
//! (c + offset) / chains of the total, so path j gets floor or ceil of chains * I_j / sum(I)
//! chains. Exact at every bootstrap size: the earlier GPU scan, in f32 and one workgroup, held a
//! 16M-entry running sum to a few bits per entry and was cut short by lavapipe's loop limiter
//! (a 2^24-path bootstrap gave a per-block error 2000 times that of 2^16). The host reads the
//! contributions back anyway, to estimate b.

/// The bootstrap path each of `chains` chains starts from, for `offset` in [0, 1).
/// Contributions are finite and >= 0 (the bootstrap guard zeroes the others) with a positive
/// total; paths with zero contribution are never chosen.
pub fn systematic(contributions: &[f32], chains: u32, offset: f64) -> Vec<u32> {
    let total: f64 = contributions.iter().map(|&x| x as f64).sum();
    let last_positive = contributions.iter().rposition(|&x| x > 0.0).unwrap_or(0);
    let mut starts = Vec::with_capacity(chains as usize);
    let (mut j, mut before) = (0usize, 0.0f64);
    for c in 0..chains {
        let target = (c as f64 + offset) / chains as f64 * total;
        // Advance past every path whose prefix sum does not exceed the target.
        while j < last_positive && before + contributions[j] as f64 <= target {
            before += contributions[j] as f64;
            j += 1;
        }
        starts.push(j as u32);
    }
    starts
}

/// The offset shared by all chains, uniform in [0, 1), from the render's seed (splitmix64).
pub fn offset(seed: u32) -> f64 {
    let mut z = (seed as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each path gets within one chain of its expected share, at the largest bootstrap.
    #[test]
    fn every_path_gets_its_share_at_2_to_the_24() {
        let n = 1usize << 24;
        let chains = 1u32 << 20;
        // Mostly small values, some zeros, a few fireflies 1e6 times brighter.
        let mut state = 12345u32;
        let contributions: Vec<f32> = (0..n)
            .map(|i| {
                state = state.wrapping_mul(1664525).wrapping_add(1013904223);
                let u = (state >> 8) as f32 / (1u32 << 24) as f32;
                match i % 1000 {
                    0 => 0.0,
                    1 if i % 7_000_000 == 1 => 1e5 * u,
                    _ => u * 0.2,
                }
            })
            .collect();
        let starts = systematic(&contributions, chains, offset(9));
        assert_eq!(starts.len(), chains as usize);
        assert!(starts.windows(2).all(|w| w[0] <= w[1]), "systematic resampling is ordered");
        let mut counts = vec![0u32; n];
        for &s in &starts {
            counts[s as usize] += 1;
        }
        let total: f64 = contributions.iter().map(|&x| x as f64).sum();
        for (j, (&count, &x)) in counts.iter().zip(&contributions).enumerate() {
            let expected = chains as f64 * x as f64 / total;
            // floor or ceil of the expected count; 1e-6 for the rounding of the f64 sums.
            assert!((count as f64 - expected).abs() < 1.0 + 1e-6, "path {j}: {count} chains, expected {expected}");
            if x == 0.0 {
                assert_eq!(count, 0, "path {j} has no contribution");
            }
        }
    }

    #[test]
    fn the_offset_is_uniform_and_depends_on_the_seed() {
        let offsets: Vec<f64> = (0..10000).map(offset).collect();
        assert!(offsets.iter().all(|o| (0.0..1.0).contains(o)));
        let mean = offsets.iter().sum::<f64>() / offsets.len() as f64;
        // The mean of 10^4 uniform values has standard deviation 0.0029; 5 of them.
        assert!((mean - 0.5).abs() < 0.015, "mean {mean}");
        assert_ne!(offset(1), offset(2));
    }
}
