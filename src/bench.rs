//! Jittered batches for `torsim bench`: deterministic per-index perturbations of a scenario.
//!
//! Sample `i` draws from a ChaCha8 stream selected by `i`, so any sample can be regenerated
//! alone. The Monte-Carlo samplers of the studies are separate; this is only a load generator.

use crate::error::Result;
use crate::model::Train;
use crate::scenario::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` trains around `base`, each varied input multiplied by an independent uniform factor in
/// `[1 - rel, 1 + rel]`: both inertias, the rubber hardness, the dynamic magnifier and the
/// absorber stiffness, inertia and damping scales.
pub fn jittered_trains(base: &Scenario, n: usize, rel: f64, seed: u64) -> Result<Vec<Train>> {
    (0..n)
        .map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(i as u64);
            let mut f = || 1.0 + rel * (2.0 * rng.random::<f64>() - 1.0);
            let mut s = base.clone();
            s.train.motor_inertia_kgm2 *= f();
            s.train.compressor_inertia_kgm2 *= f();
            s.coupling.rubber_stiffness_scale *= f();
            s.coupling.dynamic_magnifier *= f();
            s.absorber.stiffness_scale *= f();
            s.absorber.inertia_scale *= f();
            s.absorber.damping_scale *= f();
            s.resolve()
        })
        .collect()
}
