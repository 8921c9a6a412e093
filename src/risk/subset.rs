//! Rare-event probabilities: subset simulation (Au and Beck 2001) and crude Monte-Carlo, in the
//! standard normal space of a model's inputs, for any batch limit state.
//!
//! The model is a batch function from points `z` (independent standard normals, one per
//! input) to a response `y`; the failure event is `y > y_f`. [`subset`] writes the small
//! probability `P(y > y_f)` as a product of larger conditional ones,
//! `P = P(F_1) prod P(F_i | F_i-1)`, `F_i = {y > b_i}`, with the intermediate thresholds `b_i`
//! chosen so that each conditional probability is `p0` (0.1 by default):
//!
//! 1. Level 0: `N` independent samples of `z`; `b_1` is the `1 - p0` quantile of their
//!    responses (midway between the `N p0`-th and the next largest).
//! 2. Level `i`: the `N p0` samples above `b_i` seed as many Markov chains, each run
//!    `1 / p0 - 1` steps (the seed is its chain's first state), so the level holds `N` samples
//!    of `z` conditional on `F_i`; `b_i+1` is again their `1 - p0` quantile. Stop at the first
//!    level whose quantile is at or above `y_f`: there `P(F | F_m-1)` is the fraction of its
//!    samples above `y_f`.
//!
//! **Sampler.** The component-wise (modified) Metropolis algorithm of Au and Beck: from the
//! chain's state `z`, each component gets a candidate `xi_k = z_k + s_k e` (`e` standard
//! normal) accepted with probability `min(1, phi(xi_k) / phi(z_k))`, else it stays `z_k`; the
//! candidate point is then evaluated and becomes the chain's next state if it lies in `F_i`
//! (else the chain repeats its state). One step of every chain of a level is one batch of the
//! model, so a level costs `1 / p0 - 1` batches of `N p0` evaluations. The spread is adaptive
//! (Papaioannou, Betz, Zwirglmaier and Straub 2015, Probabilistic Engineering Mechanics 41):
//! `s_k = min(1, lambda sd_k)`, with `sd_k` the standard deviation of the level's seeds in
//! component `k`, and `lambda` (0.6 at the first level, each level starting from the last
//! value of the one before) moved after each batch by `exp((a - a*) / sqrt(j))`, `a` the
//! batch's acceptance rate, `a*` = 0.44, `j` the batch number in the level.
//!
//! **Coefficient of variation** (Au and Beck 2001, eqs. 27-29): level 0 is plain Monte-Carlo,
//! `delta_0^2 = (1 - p) / (p N)`; a chain level adds the correlation of the indicator along
//! the chains, `delta_i^2 = (1 - p_i) / (p_i N) (1 + gamma_i)`, `gamma_i = 2 sum_k (1 - k/N_s)
//! rho_i(k)` with `rho_i(k)` the indicator's estimated autocorrelation at lag `k`. The levels
//! are taken as uncorrelated, `delta^2 = sum delta_i^2` (Au and Beck's own working
//! assumption: the seeds of a level are its predecessor's, so the true value lies somewhat
//! above; the tests measure the estimate against the spread of repeated runs). The 95 %
//! interval is log-normal, `P exp(+-1.96 sqrt(ln(1 + delta^2)))`: a positive quantity whose
//! error is relative.
//!
//! **Importance.** The samples of the last level that fail are draws from the failure domain;
//! their mean in `z` points from the origin towards where failures happen. Its normalised
//! components are the importance factors (`alpha_k`, signed: positive where a larger input
//! makes failure likelier), and the failing sample nearest the origin is the most likely
//! failure point found.
//!
//! [`importance_sampling`] re-estimates the probability from draws centred on a failure point
//! (the design point of FORM, here the failing sample nearest the origin that subset simulation
//! found): an estimator independent of the chains, and the sharper one when the failure domain
//! is concentrated about that point.
//!
//! **Failed runs.** A point whose response is not a number (a start-up that did not finish)
//! counts as above every threshold, a failure: a run that diverges in the tail is no
//! evidence of safety. Each level reports how many it had.
//!
//! Each level's draws come from a ChaCha8 stream keyed by the seed and the level number, so a
//! run is reproducible from its seed, and a run resumed from a saved level (its samples and
//! `lambda`) continues exactly as the uninterrupted run.

use crate::error::{invalid, Error, Result};
use crate::study::sampler::mix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Acceptance rate the spread is steered to (Papaioannou et al. 2015).
pub const TARGET_ACCEPTANCE: f64 = 0.44;
/// The spread factor `lambda` at the first chain level.
pub const LAMBDA0: f64 = 0.6;
/// The normal quantile of a two-sided 95 % interval.
pub const Z95: f64 = 1.959_963_984_540_054;

/// Options of a subset simulation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Options {
    /// Samples per level `N` (`N p0` and `1 / p0` whole numbers).
    pub level_samples: usize,
    /// Conditional probability of each intermediate level `p0`, in [0.01, 0.5].
    pub p0: f64,
    /// At most this many levels (level 0 included): the run reports the last threshold reached
    /// when the failure threshold is beyond them.
    pub max_levels: usize,
    /// Seed of every draw.
    pub seed: u64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            level_samples: 2000,
            p0: 0.1,
            max_levels: 12,
            seed: 1,
        }
    }
}

impl Options {
    /// Checks the options; errors name the option and its range.
    pub fn validate(&self) -> Result<()> {
        if !(self.p0 >= 0.01 && self.p0 <= 0.5) {
            return Err(invalid("p0", self.p0, "[0.01, 0.5]"));
        }
        let inv = 1.0 / self.p0;
        if (inv - inv.round()).abs() > 1e-9 {
            return Err(invalid(
                "p0",
                self.p0,
                "1 / p0 a whole number (0.1, 0.2, 0.25, 0.5, ...)",
            ));
        }
        let nc = self.level_samples as f64 * self.p0;
        if self.level_samples < 100 || (nc - nc.round()).abs() > 1e-9 {
            return Err(invalid(
                "level-samples",
                self.level_samples,
                "at least 100, and level-samples x p0 a whole number",
            ));
        }
        if !(1..=40).contains(&self.max_levels) {
            return Err(invalid("max-levels", self.max_levels, "1 to 40"));
        }
        Ok(())
    }

    fn chains(&self) -> usize {
        (self.level_samples as f64 * self.p0).round() as usize
    }

    fn chain_length(&self) -> usize {
        (1.0 / self.p0).round() as usize
    }
}

/// One level of a subset simulation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Level {
    /// Level number (0: Monte-Carlo).
    pub level: usize,
    /// The threshold this level's samples are conditioned on (`None` at level 0).
    pub conditioned_on: Option<f64>,
    /// The next threshold `b_i+1` (the `1 - p0` quantile of this level's responses), or the
    /// failure threshold at the last level.
    pub threshold: f64,
    /// The conditional probability of `y > threshold` estimated from this level.
    pub p_cond: f64,
    /// The chain correlation factor `gamma_i` (0 at level 0).
    pub gamma: f64,
    /// This level's coefficient of variation `delta_i`.
    pub cov: f64,
    /// The product of the conditional probabilities so far: `P(y > threshold)`.
    pub p_cumulative: f64,
    /// Acceptance rate of the level's chain steps (`None` at level 0).
    pub acceptance: Option<f64>,
    /// The spread factor `lambda` at the end of the level (`None` at level 0).
    pub lambda: Option<f64>,
    /// Model evaluations this level spent.
    pub evaluations: u64,
    /// Samples whose response was not a number (a failed start-up), counted as above every
    /// threshold (module docs).
    pub nan_responses: u64,
}

/// A subset simulation's result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// `P(y > y_f)`.
    pub p_f: f64,
    /// Its coefficient of variation (module docs).
    pub cov: f64,
    /// 95 % interval (log-normal, module docs).
    pub ci95: (f64, f64),
    /// Whether the failure threshold was reached within `max_levels` (else `p_f` is
    /// `P(y > last threshold)`, an upper bound).
    pub reached: bool,
    /// Every level.
    pub levels: Vec<Level>,
    /// Model evaluations in all.
    pub evaluations: u64,
    /// The last level's samples (`z`) and responses.
    pub samples: Vec<Vec<f64>>,
    /// Their responses.
    pub responses: Vec<f64>,
    /// Importance factors: the normalised mean of the failing samples in `z` (empty when no
    /// sample fails).
    pub importance: Vec<f64>,
    /// The failing sample nearest the origin of `z` (the most likely failure point found).
    pub design_point: Option<Vec<f64>>,
}

/// A saved level to resume from: the level's samples and responses, `lambda`, and the levels
/// so far.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The options of the run (a resumed run must use the same, `max_levels` aside).
    pub options: Options,
    /// The failure threshold of the run.
    pub failure_at: f64,
    /// Levels done.
    pub levels: Vec<Level>,
    /// The last level's samples.
    pub samples: Vec<Vec<f64>>,
    /// Their responses.
    pub responses: Vec<f64>,
    /// The spread factor to continue with.
    pub lambda: f64,
}

/// The batch model: responses of the points, in order.
pub type Model<'a> = dyn FnMut(&[Vec<f64>]) -> Result<Vec<f64>> + 'a;

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    // Box-Muller, one value per pair of uniforms (simple and exact; speed is the model's).
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn level_rng(seed: u64, level: usize) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(mix(seed, 0x5u64 << 32 | level as u64))
}

/// A response as ranked: NaN (a model run that failed) above every number, so it counts as
/// a failure (module docs).
fn key(y: f64) -> f64 {
    if y.is_nan() {
        f64::INFINITY
    } else {
        y
    }
}

/// Plain Monte-Carlo in `z`: `n` independent samples, `P(y > failure_at)` with its CoV and the
/// Clopper-Pearson 95 % interval.
pub fn monte_carlo(
    dims: usize,
    failure_at: f64,
    n: usize,
    seed: u64,
    model: &mut Model,
) -> Result<Estimate> {
    if n == 0 {
        return Err(invalid("level-samples", n, "at least 1"));
    }
    let mut rng = level_rng(seed, 0);
    let z: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..dims).map(|_| normal(&mut rng)).collect())
        .collect();
    let y = model(&z)?;
    let k = y.iter().filter(|&&v| key(v) > failure_at).count();
    let p = k as f64 / n as f64;
    let cov = if k > 0 {
        ((1.0 - p) / (p * n as f64)).sqrt()
    } else {
        f64::INFINITY
    };
    let ci95 = crate::study::stats::clopper_pearson(k as u64, n as u64);
    Ok(single_level(failure_at, z, y, p, cov, ci95))
}

/// Importance sampling of `P(y > failure_at)` centred on `center` (a failure point, e.g. the
/// one subset simulation found): `n` draws of `z ~ N(center, I)`, each failing one weighted by
/// the density ratio `phi(z) / phi(z - center) = exp(|c|^2 / 2 - z.c)`; the CoV from the
/// weighted indicators' sample variance, the interval log-normal (module docs). Centred on the
/// origin it is crude Monte-Carlo.
pub fn importance_sampling(
    failure_at: f64,
    center: &[f64],
    n: usize,
    seed: u64,
    model: &mut Model,
) -> Result<Estimate> {
    if n < 2 {
        return Err(invalid("level-samples", n, "at least 2"));
    }
    let mut rng = level_rng(seed, 1000);
    let c2: f64 = center.iter().map(|c| c * c).sum();
    let z: Vec<Vec<f64>> = (0..n)
        .map(|_| center.iter().map(|c| c + normal(&mut rng)).collect())
        .collect();
    let y = model(&z)?;
    let w: Vec<f64> = z
        .iter()
        .zip(&y)
        .map(|(z, &v)| {
            if key(v) > failure_at {
                let zc: f64 = z.iter().zip(center).map(|(a, b)| a * b).sum();
                (0.5 * c2 - zc).exp()
            } else {
                0.0
            }
        })
        .collect();
    let p = w.iter().sum::<f64>() / n as f64;
    let var = w.iter().map(|x| (x - p).powi(2)).sum::<f64>() / (n as f64 - 1.0);
    let cov = if p > 0.0 {
        (var / n as f64).sqrt() / p
    } else {
        f64::INFINITY
    };
    Ok(single_level(
        failure_at,
        z,
        y,
        p,
        cov,
        lognormal_interval(p, cov),
    ))
}

/// The estimate of a one-batch method (Monte-Carlo, importance sampling): one level.
fn single_level(
    failure_at: f64,
    z: Vec<Vec<f64>>,
    y: Vec<f64>,
    p: f64,
    cov: f64,
    ci95: (f64, f64),
) -> Estimate {
    let n = z.len() as u64;
    let nan = y.iter().filter(|v| v.is_nan()).count() as u64;
    let (importance, design_point) = importance(&z, &y, failure_at);
    Estimate {
        p_f: p,
        cov,
        ci95,
        reached: true,
        levels: vec![Level {
            level: 0,
            conditioned_on: None,
            threshold: failure_at,
            p_cond: p,
            gamma: 0.0,
            cov,
            p_cumulative: p,
            acceptance: None,
            lambda: None,
            evaluations: n,
            nan_responses: nan,
        }],
        evaluations: n,
        samples: z,
        responses: y,
        importance,
        design_point,
    }
}

/// Importance factors and the most likely failing sample (module docs).
pub fn importance(z: &[Vec<f64>], y: &[f64], failure_at: f64) -> (Vec<f64>, Option<Vec<f64>>) {
    let failing: Vec<&Vec<f64>> = z
        .iter()
        .zip(y)
        .filter(|(_, &v)| key(v) > failure_at)
        .map(|(z, _)| z)
        .collect();
    let Some(first) = failing.first() else {
        return (vec![], None);
    };
    let d = first.len();
    let mut mean = vec![0.0; d];
    for z in &failing {
        for k in 0..d {
            mean[k] += z[k] / failing.len() as f64;
        }
    }
    let norm = mean.iter().map(|m| m * m).sum::<f64>().sqrt();
    let alpha = if norm > 0.0 {
        mean.iter().map(|m| m / norm).collect()
    } else {
        mean
    };
    let r2 = |z: &Vec<f64>| z.iter().map(|x| x * x).sum::<f64>();
    let best = failing
        .iter()
        .min_by(|a, b| r2(a).total_cmp(&r2(b)))
        .map(|z| (*z).clone());
    (alpha, best)
}

/// The `1 - p0` quantile of `y` for `nc` seeds: midway between the `nc`-th largest response
/// and the next; the indices of the `nc` largest.
fn next_threshold(y: &[f64], nc: usize) -> (f64, Vec<usize>) {
    let mut order: Vec<usize> = (0..y.len()).collect();
    order.sort_by(|&a, &b| key(y[b]).total_cmp(&key(y[a])));
    let hi = key(y[order[nc - 1]]);
    let lo = key(y[order[nc]]);
    // Midway, unless one of the two is a failed run's (infinite) rank.
    let b = if lo.is_finite() && hi.is_finite() {
        0.5 * (hi + lo)
    } else if lo.is_finite() {
        lo
    } else {
        f64::MAX
    };
    (b, order[..nc].to_vec())
}

/// Au and Beck's `gamma` of the indicator `I[j][l]` (chain `j`, state `l`) with mean `p`: the
/// correlation factor of a level's estimate along its Markov chains (`0` for independent
/// states, `Ns - 1` for chains that never move).
pub fn chain_gamma(ind: &[Vec<bool>], p: f64) -> f64 {
    let nc = ind.len();
    let ns = ind.first().map_or(0, Vec::len);
    let n = (nc * ns) as f64;
    let r0 = p * (1.0 - p);
    if r0 <= 0.0 || ns < 2 {
        return 0.0;
    }
    let mut gamma = 0.0;
    for k in 1..ns {
        let mut s = 0.0;
        for chain in ind {
            for l in 0..ns - k {
                if chain[l] && chain[l + k] {
                    s += 1.0;
                }
            }
        }
        let rk = s / (n - (k * nc) as f64) - p * p;
        gamma += 2.0 * (1.0 - k as f64 / ns as f64) * rk / r0;
    }
    gamma.max(0.0)
}

fn level_cov(p: f64, n: usize, gamma: f64) -> f64 {
    if p <= 0.0 {
        return f64::INFINITY;
    }
    ((1.0 - p) / (p * n as f64) * (1.0 + gamma)).sqrt()
}

/// `P exp(+-1.96 sqrt(ln(1 + delta^2)))`.
pub fn lognormal_interval(p: f64, cov: f64) -> (f64, f64) {
    if p.is_nan() || p <= 0.0 {
        return (0.0, 0.0);
    }
    if !cov.is_finite() {
        return (0.0, f64::INFINITY);
    }
    let s = (1.0 + cov * cov).ln().sqrt();
    (p * (-Z95 * s).exp(), p * (Z95 * s).exp())
}

/// Subset simulation of `P(y > failure_at)` in `dims` standard normal inputs (module docs).
/// `on_level` sees every finished level with the checkpoint to resume from after it; `resume`
/// continues a saved run.
pub fn subset(
    dims: usize,
    failure_at: f64,
    opts: &Options,
    model: &mut Model,
    on_level: &mut dyn FnMut(&Level, &Checkpoint) -> Result<()>,
    resume: Option<Checkpoint>,
) -> Result<Estimate> {
    let mut each = |done: &[LevelDone]| -> Result<()> {
        for d in done {
            on_level(&d.level, &d.checkpoint)?;
        }
        Ok(())
    };
    let mut v = subset_runs(
        dims,
        failure_at,
        std::slice::from_ref(opts),
        model,
        &mut each,
        vec![resume],
    )?;
    Ok(v.pop().expect("one run"))
}

/// A level one of the runs of [`subset_runs`] finished, with the checkpoint to resume that run
/// from.
#[derive(Clone, Debug)]
pub struct LevelDone {
    /// Which run (index into the options).
    pub run: usize,
    /// The level.
    pub level: Level,
    /// The run's checkpoint after it.
    pub checkpoint: Checkpoint,
}

/// Independent subset simulations (one per entry of `opts`, typically the same options with
/// different seeds) advanced in lockstep: every chain step of every run that is still going is
/// one batch of `model`, so `R` runs cost the batches of one (`1 / p0 - 1` a level) with
/// `R` times the start-ups in each, and a GPU's lanes fill `R` times as far. Each run draws
/// from its own streams and the model's response to a point does not depend on what else is
/// in its batch, so each estimate is bit for bit the one [`subset`] gives alone.
///
/// All runs start at level 0 together and every level takes the same number of batches, so
/// the runs that are still going finish their levels in the same batch: `on_levels` sees, once
/// per such batch, every level finished in it with its run's checkpoint. `resume` holds one
/// optional checkpoint per run (or is empty); a resumed run that had finished stays finished.
pub fn subset_runs(
    dims: usize,
    failure_at: f64,
    opts: &[Options],
    model: &mut Model,
    on_levels: &mut dyn FnMut(&[LevelDone]) -> Result<()>,
    resume: Vec<Option<Checkpoint>>,
) -> Result<Vec<Estimate>> {
    if dims == 0 {
        return Err(invalid("inputs", 0, "at least one varied input"));
    }
    if opts.is_empty() {
        return Err(invalid("runs", 0, "at least one"));
    }
    if !resume.is_empty() && resume.len() != opts.len() {
        return Err(invalid(
            "--resume",
            format!("checkpoints of {} runs", resume.len()),
            &format!("the checkpoints of the {} runs asked for", opts.len()),
        ));
    }
    let mut resume = resume;
    resume.resize(opts.len(), None);
    let mut runs = opts
        .iter()
        .zip(resume)
        .map(|(o, ck)| Run::new(dims, failure_at, o, ck))
        .collect::<Result<Vec<_>>>()?;
    loop {
        let live: Vec<usize> = (0..runs.len()).filter(|&r| !runs[r].finished()).collect();
        if live.is_empty() {
            break;
        }
        let mut points: Vec<Vec<f64>> = Vec::new();
        let mut counts = Vec::with_capacity(live.len());
        for &r in &live {
            let p = runs[r].propose();
            counts.push(p.len());
            points.extend(p);
        }
        let ys = if points.is_empty() {
            vec![]
        } else {
            model(&points)?
        };
        if ys.len() != points.len() {
            return Err(Error::Numerical(format!(
                "the model returned {} responses for {} points",
                ys.len(),
                points.len()
            )));
        }
        let mut done = Vec::new();
        let mut at = 0;
        for (&r, &c) in live.iter().zip(&counts) {
            if let Some((level, checkpoint)) = runs[r].accept(&ys[at..at + c]) {
                done.push(LevelDone {
                    run: r,
                    level,
                    checkpoint,
                });
            }
            at += c;
        }
        if !done.is_empty() {
            on_levels(&done)?;
        }
    }
    runs.into_iter().map(Run::estimate).collect()
}

/// One subset run, advanced one batch at a time: [`Run::propose`] gives the points of its next
/// batch, [`Run::accept`] takes their responses.
struct Run {
    opts: Options,
    dims: usize,
    failure_at: f64,
    levels: Vec<Level>,
    z: Vec<Vec<f64>>,
    y: Vec<f64>,
    lambda: f64,
    evaluations: u64,
    /// The level in progress.
    step: Option<LevelState>,
}

/// A level in progress: its draws, its chains so far, and the candidates of the batch out.
struct LevelState {
    rng: ChaCha8Rng,
    level: usize,
    /// The threshold the level is conditioned on (`None` at level 0).
    b: Option<f64>,
    /// The seeds' spread per component.
    sd: Vec<f64>,
    new_z: Vec<Vec<f64>>,
    new_y: Vec<f64>,
    chain_idx: Vec<Vec<usize>>,
    current: Vec<usize>,
    accepted: u64,
    steps: u64,
    /// The chain step out (1 to `1 / p0 - 1`).
    j: usize,
    level_evals: u64,
    cand: Vec<Vec<f64>>,
    to_eval: Vec<usize>,
}

impl Run {
    fn new(
        dims: usize,
        failure_at: f64,
        opts: &Options,
        resume: Option<Checkpoint>,
    ) -> Result<Self> {
        opts.validate()?;
        let (levels, z, y, lambda) = match resume {
            Some(c) => {
                // `max_levels` may grow: a run that ran out of levels continues.
                let same = Options {
                    max_levels: opts.max_levels,
                    ..c.options
                } == *opts;
                if !same || c.failure_at != failure_at {
                    return Err(invalid(
                        "--resume",
                        "a checkpoint of other options",
                        "the options (level-samples, p0, seed; max-levels may grow) and limits of the run that wrote it",
                    ));
                }
                (c.levels, c.samples, c.responses, c.lambda)
            }
            None => (vec![], vec![], vec![], LAMBDA0),
        };
        let evaluations = levels.iter().map(|l: &Level| l.evaluations).sum();
        Ok(Self {
            opts: *opts,
            dims,
            failure_at,
            levels,
            z,
            y,
            lambda,
            evaluations,
            step: None,
        })
    }

    /// No level in progress and none to start: the failure threshold reached, the levels
    /// spent, or a level with no sample above its threshold.
    fn finished(&self) -> bool {
        self.step.is_none()
            && (self.levels.len() >= self.opts.max_levels
                || self
                    .levels
                    .last()
                    .is_some_and(|l| l.threshold >= self.failure_at || l.p_cond == 0.0))
    }

    /// The points of the next batch (possibly none: a chain step in which no candidate moved).
    fn propose(&mut self) -> Vec<Vec<f64>> {
        let (n, nc, dims) = (self.opts.level_samples, self.opts.chains(), self.dims);
        let st = match self.step.as_mut() {
            Some(st) => st,
            None => {
                let level = self.levels.len();
                let mut rng = level_rng(self.opts.seed, level);
                if level == 0 {
                    self.z = (0..n)
                        .map(|_| (0..dims).map(|_| normal(&mut rng)).collect())
                        .collect();
                    self.step = Some(LevelState {
                        rng,
                        level,
                        b: None,
                        sd: vec![],
                        new_z: vec![],
                        new_y: vec![],
                        chain_idx: vec![],
                        current: vec![],
                        accepted: 0,
                        steps: 0,
                        j: 0,
                        level_evals: 0,
                        cand: vec![],
                        to_eval: vec![],
                    });
                    return self.z.clone();
                }
                let (_, seeds) = next_threshold(&self.y, nc);
                let (z, y) = (&self.z, &self.y);
                let sd: Vec<f64> = (0..dims)
                    .map(|k| {
                        let m = seeds.iter().map(|&i| z[i][k]).sum::<f64>() / nc as f64;
                        let v = seeds.iter().map(|&i| (z[i][k] - m).powi(2)).sum::<f64>()
                            / (nc as f64 - 1.0).max(1.0);
                        v.sqrt()
                    })
                    .collect();
                self.step.insert(LevelState {
                    rng,
                    level,
                    b: Some(self.levels[level - 1].threshold),
                    sd,
                    new_z: seeds.iter().map(|&i| z[i].clone()).collect(),
                    new_y: seeds.iter().map(|&i| y[i]).collect(),
                    chain_idx: (0..nc).map(|j| vec![j]).collect(),
                    current: (0..nc).collect(),
                    accepted: 0,
                    steps: 0,
                    j: 1,
                    level_evals: 0,
                    cand: vec![],
                    to_eval: vec![],
                })
            }
        };
        // A chain step: a candidate per chain, component by component (module docs).
        let lambda = self.lambda;
        let spread: Vec<f64> = st.sd.iter().map(|s| (lambda * s).min(1.0)).collect();
        st.cand.clear();
        st.to_eval.clear();
        for c in 0..nc {
            let x = &st.new_z[st.current[c]];
            let mut xi = x.clone();
            let mut moved = false;
            for k in 0..dims {
                let prop = x[k] + spread[k] * normal(&mut st.rng);
                let ratio = (-0.5 * (prop * prop - x[k] * x[k])).exp();
                let u: f64 = st.rng.random();
                if u < ratio {
                    xi[k] = prop;
                    moved = true;
                }
            }
            if moved {
                st.to_eval.push(c);
            }
            st.cand.push(xi);
        }
        st.to_eval.iter().map(|&c| st.cand[c].clone()).collect()
    }

    /// Takes the responses of the points [`Run::propose`] gave; at the end of a level, the
    /// level and the checkpoint after it.
    fn accept(&mut self, ys: &[f64]) -> Option<(Level, Checkpoint)> {
        let (n, nc, ns) = (
            self.opts.level_samples,
            self.opts.chains(),
            self.opts.chain_length(),
        );
        let mut st = self.step.take().expect("a level in progress");
        let chains: Vec<Vec<usize>> = if st.level == 0 {
            self.y = ys.to_vec();
            st.level_evals += n as u64;
            (0..n).map(|i| vec![i]).collect()
        } else {
            let b = st.b.expect("a chain level's condition");
            st.level_evals += ys.len() as u64;
            let mut yc: Vec<Option<f64>> = vec![None; nc];
            for (&c, &v) in st.to_eval.iter().zip(ys) {
                yc[c] = Some(v);
            }
            let mut acc_now = 0u64;
            for (c, yc) in yc.iter().enumerate() {
                let idx = st.new_z.len();
                match *yc {
                    Some(v) if key(v) > b => {
                        st.new_z.push(st.cand[c].clone());
                        st.new_y.push(v);
                        acc_now += 1;
                    }
                    _ => {
                        st.new_z.push(st.new_z[st.current[c]].clone());
                        st.new_y.push(st.new_y[st.current[c]]);
                    }
                }
                st.current[c] = idx;
                st.chain_idx[c].push(idx);
            }
            st.accepted += acc_now;
            st.steps += nc as u64;
            let a = acc_now as f64 / nc as f64;
            self.lambda *= ((a - TARGET_ACCEPTANCE) / (st.j as f64).sqrt()).exp();
            st.j += 1;
            if st.j < ns {
                self.step = Some(st);
                return None;
            }
            self.z = std::mem::take(&mut st.new_z);
            self.y = std::mem::take(&mut st.new_y);
            std::mem::take(&mut st.chain_idx)
        };
        Some(self.finish_level(&st, &chains))
    }

    /// The level's estimate (module docs), recorded with its checkpoint.
    fn finish_level(&mut self, st: &LevelState, chains: &[Vec<usize>]) -> (Level, Checkpoint) {
        let (n, nc) = (self.opts.level_samples, self.opts.chains());
        let y = &self.y;
        self.evaluations += st.level_evals;
        let nan = y.iter().filter(|v| v.is_nan()).count() as u64;
        // The next threshold, or the failure threshold when this level's quantile reaches it.
        let (b_next, _) = next_threshold(y, nc);
        let (threshold, p_cond) = if b_next >= self.failure_at {
            let k = y.iter().filter(|&&v| key(v) > self.failure_at).count();
            (self.failure_at, k as f64 / n as f64)
        } else {
            (b_next, nc as f64 / n as f64)
        };
        let gamma = if st.level == 0 {
            0.0
        } else {
            let ind: Vec<Vec<bool>> = chains
                .iter()
                .map(|c| c.iter().map(|&i| key(y[i]) > threshold).collect())
                .collect();
            chain_gamma(&ind, p_cond)
        };
        let cov = level_cov(p_cond, n, gamma);
        let p_cumulative = self.levels.last().map_or(1.0, |l| l.p_cumulative) * p_cond;
        let chain_level = st.level > 0;
        let lv = Level {
            level: st.level,
            conditioned_on: st.b,
            threshold,
            p_cond,
            gamma,
            cov,
            p_cumulative,
            acceptance: chain_level.then(|| st.accepted as f64 / st.steps.max(1) as f64),
            lambda: chain_level.then_some(self.lambda),
            evaluations: st.level_evals,
            nan_responses: nan,
        };
        self.levels.push(lv.clone());
        let ck = Checkpoint {
            options: self.opts,
            failure_at: self.failure_at,
            levels: self.levels.clone(),
            samples: self.z.clone(),
            responses: self.y.clone(),
            lambda: self.lambda,
        };
        (lv, ck)
    }

    /// The run's estimate from its levels (module docs).
    fn estimate(self) -> Result<Estimate> {
        let (levels, z, y, n) = (self.levels, self.z, self.y, self.opts.level_samples);
        let last = levels
            .last()
            .cloned()
            .ok_or_else(|| invalid("levels", 0, "at least one"))?;
        let reached = last.threshold >= self.failure_at;
        let p_f = last.p_cumulative;
        let cov = levels.iter().map(|l| l.cov * l.cov).sum::<f64>().sqrt();
        let (importance, design_point) = importance(&z, &y, self.failure_at);
        // No failing sample at the last level: the Clopper-Pearson bound of 0 in N there, times
        // the probability of the level's condition.
        let ci95 = if p_f > 0.0 {
            lognormal_interval(p_f, cov)
        } else {
            let before = levels
                .len()
                .checked_sub(2)
                .map_or(1.0, |i| levels[i].p_cumulative);
            (
                0.0,
                before * crate::study::stats::clopper_pearson(0, n as u64).1,
            )
        };
        Ok(Estimate {
            p_f,
            cov,
            ci95,
            reached,
            levels,
            evaluations: self.evaluations,
            samples: z,
            responses: y,
            importance,
            design_point,
        })
    }
}
