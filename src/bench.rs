//! Jittered batches for `torsim bench` and `crosscheck`: deterministic per-index perturbations
//! of a resolved train.
//!
//! Sample `i` draws from a ChaCha8 stream selected by `i`, so any sample can be regenerated
//! alone. The Monte-Carlo samplers of the studies are separate; this is only a load generator.

use crate::error::Result;
use crate::model::{ElementKind, Rubber, Train};
use crate::scenario::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` trains around `base`, each varied quantity multiplied by an independent uniform factor
/// in `[1 - rel, 1 + rel]`, drawn in this order: every node inertia; per coupling its rubber
/// hardness (stiffness, or the whole polynomial curve and its linearised stiffness) and its
/// dynamic magnifier; the stiffness, inertia and damping of all rings together (the built ring
/// as fitted, not redesigned); then every shaft's and gear mesh's stiffness.
pub fn jittered_trains(base: &Scenario, n: usize, rel: f64, seed: u64) -> Result<Vec<Train>> {
    let nominal = base.resolve()?;
    Ok((0..n)
        .map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(i as u64);
            let mut f = || 1.0 + rel * (2.0 * rng.random::<f64>() - 1.0);
            let mut t = nominal.clone();
            for node in &mut t.nodes {
                node.inertia_kgm2 *= f();
            }
            for e in &mut t.elements {
                if let ElementKind::Coupling(c) = &mut e.kind {
                    let h = f();
                    match &mut c.rubber {
                        Rubber::Linear {
                            stiffness_nm_per_rad,
                        } => *stiffness_nm_per_rad *= h,
                        Rubber::Polynomial {
                            scale,
                            linearised_stiffness_nm_per_rad,
                            ..
                        } => {
                            *scale *= h;
                            *linearised_stiffness_nm_per_rad *= h;
                        }
                    }
                    c.dynamic_magnifier *= f();
                    e.stiffness_nm_per_rad = c.equivalent_stiffness();
                }
            }
            let (sk, sj, sc) = (f(), f(), f());
            for r in &mut t.rings {
                r.stiffness_nm_per_rad *= sk;
                r.inertia_kgm2 *= sj;
                r.damping_nms_per_rad *= sc;
            }
            for e in &mut t.elements {
                if !matches!(e.kind, ElementKind::Coupling(_)) {
                    e.stiffness_nm_per_rad *= f();
                }
            }
            t
        })
        .collect())
}
