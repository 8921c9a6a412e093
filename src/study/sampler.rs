//! Unit-hypercube samplers, each a pure function of `(seed, n, index, dimension)`, so any
//! subset of sample indices can be regenerated anywhere (a shard, a resumed chunk, a test).
//!
//! - `random`: ChaCha8 seeded by `seed`, one stream per sample index.
//! - `lhs`: Latin hypercube. Dimension `d` puts sample `i` in stratum `perm_d(i)` of `n`, where
//!   `perm_d` is a keyed bijection of `0..n` (a 4-round Feistel network on the next even power
//!   of two, cycle-walked into `0..n`), and jitters it uniformly inside the stratum. Every
//!   stratum of every dimension holds exactly one of the `n` samples, without storing a
//!   permutation.
//! - `sobol`: Owen-scrambled Sobol (Burley 2020, crate `sobol_burley`). That crate's sequence
//!   has 2^16 points per seed; index `i` uses point `i mod 2^16` of the sequence seeded by
//!   `hash(seed, i div 2^16)`, so a study of more than 65,536 samples is a set of independent
//!   randomised QMC replicates of 65,536 points each (the padding-by-seed of the crate's docs).
//!   At most 256 dimensions.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Points per Sobol seed in `sobol_burley`.
pub const SOBOL_BLOCK: u64 = 1 << 16;
/// Largest number of Sobol dimensions.
pub const SOBOL_MAX_DIMS: usize = 256;

/// A sampler of the unit hypercube.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sampler {
    /// Independent uniform draws.
    Random,
    /// Latin hypercube.
    Lhs,
    /// Owen-scrambled Sobol.
    Sobol,
}

impl Sampler {
    /// Parses `random`, `lhs` or `sobol`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "random" => Some(Self::Random),
            "lhs" => Some(Self::Lhs),
            "sobol" => Some(Self::Sobol),
            _ => None,
        }
    }

    /// The name used in files.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Random => "random",
            Self::Lhs => "lhs",
            Self::Sobol => "sobol",
        }
    }

    /// Coordinates in `[0, 1)` of sample `index` of an `n`-sample design in `dims` dimensions.
    pub fn unit(self, seed: u64, n: u64, index: u64, dims: usize) -> Vec<f64> {
        match self {
            Self::Random => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(index);
                (0..dims).map(|_| rng.random::<f64>()).collect()
            }
            Self::Lhs => {
                let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, 0x4c48_5300));
                rng.set_stream(index);
                (0..dims)
                    .map(|d| {
                        let stratum = permute(index, n, mix(seed, d as u64 + 1));
                        (stratum as f64 + rng.random::<f64>()) / n as f64
                    })
                    .collect()
            }
            Self::Sobol => {
                let block = index / SOBOL_BLOCK;
                let i = (index % SOBOL_BLOCK) as u32;
                let s = mix(seed, block) as u32;
                (0..dims)
                    .map(|d| sobol_burley::sample(i, d as u32, s) as f64)
                    .collect()
            }
        }
    }
}

/// SplitMix64 finaliser of `a` combined with `b`.
pub fn mix(a: u64, b: u64) -> u64 {
    let mut z = a ^ b.wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(17);
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A keyed bijection of `0..n`: `i`'s image under a Feistel permutation of `0..4^h`
/// (`4^h >= n`), cycle-walked until it lands in `0..n`.
pub fn permute(i: u64, n: u64, key: u64) -> u64 {
    assert!(i < n, "index {i} outside 0..{n}");
    let bits = 64 - (n.max(4) - 1).leading_zeros();
    let h = bits.div_ceil(2);
    let mask = (1u64 << h) - 1;
    let mut x = i;
    loop {
        let (mut l, mut r) = (x >> h, x & mask);
        for round in 0..4u64 {
            let f = mix(key ^ round.wrapping_mul(0xa076_1d64_78bd_642f), r) & mask;
            (l, r) = (r, l ^ f);
        }
        x = (l << h) | r;
        if x < n {
            return x;
        }
    }
}
