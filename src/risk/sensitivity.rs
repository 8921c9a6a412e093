//! Global sensitivity of the start-up metrics to the study's inputs.
//!
//! - Variance-based (Saltelli design): base matrices `A`, `B` (`N x k`) are the two halves of a
//!   `2k`-dimensional Owen-scrambled Sobol sequence; `AB_i` is `A` with column `i` from `B`;
//!   `N (k + 2)` runs. First-order `S1_i = mean((f_B - mean f) (f_AB_i - f_A)) / V` (Saltelli et
//!   al. 2010, their eq. b, centred: same expectation, far smaller variance for a large mean)
//!   and total `ST_i = mean((f_A - f_AB_i)^2) / (2 V)` (Jansen 1999), `V` the variance of `f_A`
//!   and `f_B` pooled. 95 % intervals by a percentile bootstrap over the `N`
//!   base rows (the rows of `A`, `B`, `AB_i` resampled together).
//! - Morris elementary effects (`--method morris`): `r` one-at-a-time trajectories on a 4-level
//!   grid of the unit coordinates, levels at `u = 1/8, 3/8, 5/8, 7/8` (cell midpoints, so an
//!   unbounded distribution is never evaluated at its 1e-9 tail), step `Delta = 1/2`;
//!   `EE_i = (f(u + Delta e_i) - f(u)) / Delta` in unit-coordinate space, `mu* = mean |EE_i|`,
//!   `sigma = sd(EE_i)`, bootstrap interval of `mu*` over trajectories.
//! - Given data (`--from DIR`, any `samples.parquet`): standardised regression coefficients
//!   (SRC, least squares on standardised inputs and output, with the fit's `R^2`: SRC ranks
//!   inputs only where `R^2` is near 1) and partial rank correlation coefficients (PRCC: the
//!   correlation of the residuals of `rank(x_i)` and `rank(y)` after regressing both on the other
//!   ranks), each with a bootstrap interval.
//!
//! Variance-based indices are defined for independent inputs: the designs sample each entry's
//! marginal independently and ignore `[[study.correlate]]` (the command says so). Every
//! estimator takes plain arrays in design order, so the tests drive the very same functions with
//! the Ishigami function and a linear model.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::study::sampler::{mix, Sampler};

/// Bootstrap replicates of every interval.
pub const BOOTSTRAP: usize = 500;

/// The Saltelli design in unit coordinates, in run order: for each base row `j`, `A_j`,
/// `B_j`, then `AB_1j .. AB_kj` (`N (k + 2)` points).
pub fn saltelli_design(seed: u64, n: usize, k: usize) -> Vec<Vec<f64>> {
    let mut out = Vec::with_capacity(n * (k + 2));
    for j in 0..n as u64 {
        let u = Sampler::Sobol.unit(seed, n as u64, j, 2 * k);
        let (a, b) = (u[..k].to_vec(), u[k..].to_vec());
        out.push(a.clone());
        out.push(b.clone());
        for i in 0..k {
            let mut ab = a.clone();
            ab[i] = b[i];
            out.push(ab);
        }
    }
    out
}

/// First-order and total indices from model values `f` in [`saltelli_design`] order, on the
/// base rows `rows` (all rows, or a bootstrap resample).
fn indices_on(f: &[f64], k: usize, rows: &[usize]) -> (Vec<f64>, Vec<f64>) {
    let w = k + 2;
    let n = rows.len() as f64;
    let (mut s, mut s2) = (0.0, 0.0);
    for &j in rows {
        for v in [f[j * w], f[j * w + 1]] {
            s += v;
            s2 += v * v;
        }
    }
    let mean = s / (2.0 * n);
    let var = s2 / (2.0 * n) - mean * mean;
    let mut s1 = vec![0.0; k];
    let mut st = vec![0.0; k];
    for i in 0..k {
        let (mut a1, mut at) = (0.0, 0.0);
        for &j in rows {
            let (fa, fb, fab) = (f[j * w], f[j * w + 1], f[j * w + 2 + i]);
            // Centred: E[(f_B - c)(f_AB - f_A)] = E[f_B (f_AB - f_A)] for any constant c, and
            // c = mean(f) removes the variance a large mean would add (a peak torque of
            // 120 % with a spread of 8 % otherwise gives S1 intervals of +-1).
            a1 += (fb - mean) * (fab - fa);
            at += (fa - fab).powi(2);
        }
        s1[i] = a1 / n / var;
        st[i] = at / (2.0 * n) / var;
    }
    (s1, st)
}

/// An estimate with its 95 % bootstrap interval.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Est {
    /// Point estimate.
    pub value: f64,
    /// 2.5 % bootstrap percentile.
    pub lo: f64,
    /// 97.5 % bootstrap percentile.
    pub hi: f64,
}

fn percentile(mut v: Vec<f64>, p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    crate::study::stats::quantile_sorted(&v, p)
}

fn bootstrap<F: Fn(&[usize]) -> Vec<f64>>(n: usize, seed: u64, est: F) -> Vec<Est> {
    bootstrap_n(n, seed, BOOTSTRAP, est)
}

/// `S1` and `ST` of each input with bootstrap intervals, from `f` in design order (`N` base
/// rows of `k + 2` runs). Base rows with a non-finite value are dropped; the count used is
/// returned.
pub fn saltelli_indices(f: &[f64], k: usize, seed: u64) -> (Vec<Est>, Vec<Est>, usize) {
    let w = k + 2;
    let rows: Vec<usize> = (0..f.len() / w)
        .filter(|&j| f[j * w..(j + 1) * w].iter().all(|v| v.is_finite()))
        .collect();
    let g: Vec<f64> = rows
        .iter()
        .flat_map(|&j| f[j * w..(j + 1) * w].iter().copied())
        .collect();
    let n = rows.len();
    let both = bootstrap(n, seed, |r| {
        let (a, b) = indices_on(&g, k, r);
        a.into_iter().chain(b).collect()
    });
    (both[..k].to_vec(), both[k..].to_vec(), n)
}

/// Morris levels in unit coordinates and the step.
pub const MORRIS_LEVELS: [f64; 4] = [0.125, 0.375, 0.625, 0.875];
/// Morris step in unit coordinates (two levels).
pub const MORRIS_DELTA: f64 = 0.5;

/// The steps of one Morris trajectory: the input moved and the direction (+1 or -1).
pub type Moves = Vec<(usize, f64)>;

/// `r` Morris trajectories of `k + 1` points each, in run order, and for each trajectory the
/// input moved at each step (`k` entries) with its sign.
pub fn morris_design(seed: u64, r: usize, k: usize) -> (Vec<Vec<f64>>, Vec<Moves>) {
    let mut pts = Vec::with_capacity(r * (k + 1));
    let mut moves = Vec::with_capacity(r);
    for t in 0..r as u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, 0x4d0e));
        rng.set_stream(t);
        // Start at a random level per coordinate; a step goes up from the two lower levels
        // and down from the two upper ones, so every point stays on the grid.
        let mut x: Vec<f64> = (0..k)
            .map(|_| MORRIS_LEVELS[rng.random_range(0..4)])
            .collect();
        let mut order: Vec<usize> = (0..k).collect();
        for i in (1..k).rev() {
            order.swap(i, rng.random_range(0..=i));
        }
        pts.push(x.clone());
        let mut mv = Vec::with_capacity(k);
        for &i in &order {
            let sign = if x[i] < 0.5 { 1.0 } else { -1.0 };
            x[i] += sign * MORRIS_DELTA;
            pts.push(x.clone());
            mv.push((i, sign));
        }
        moves.push(mv);
    }
    (pts, moves)
}

/// `mu*` (with bootstrap interval over trajectories) and `sigma` of each input's elementary
/// effects, from `f` in [`morris_design`] order. Trajectories with a non-finite value are
/// dropped; the count used is returned.
pub fn morris_effects(
    f: &[f64],
    moves: &[Moves],
    k: usize,
    seed: u64,
) -> (Vec<Est>, Vec<f64>, usize) {
    let w = k + 1;
    let mut ee: Vec<Vec<f64>> = Vec::new(); // per trajectory, per input
    for (t, mv) in moves.iter().enumerate() {
        let ft = &f[t * w..(t + 1) * w];
        if !ft.iter().all(|v| v.is_finite()) {
            continue;
        }
        let mut e = vec![0.0; k];
        for (s, &(i, sign)) in mv.iter().enumerate() {
            e[i] = (ft[s + 1] - ft[s]) / (sign * MORRIS_DELTA);
        }
        ee.push(e);
    }
    let r = ee.len();
    let mu = bootstrap(r, seed, |idx| {
        (0..k)
            .map(|i| idx.iter().map(|&t| ee[t][i].abs()).sum::<f64>() / idx.len() as f64)
            .collect()
    });
    let sigma = (0..k)
        .map(|i| {
            let m = ee.iter().map(|e| e[i]).sum::<f64>() / r as f64;
            (ee.iter().map(|e| (e[i] - m).powi(2)).sum::<f64>() / (r as f64 - 1.0).max(1.0)).sqrt()
        })
        .collect();
    (mu, sigma, r)
}

fn ranks(x: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..x.len()).collect();
    idx.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut r = vec![0.0; x.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && x[idx[j + 1]] == x[idx[i]] {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0;
        for &t in &idx[i..=j] {
            r[t] = avg;
        }
        i = j + 1;
    }
    r
}

/// Correlation matrix of the columns (`k + 1` of them, the output last) on `rows`.
fn corr_matrix(cols: &[&[f64]], rows: &[usize]) -> nalgebra::DMatrix<f64> {
    let p = cols.len();
    let n = rows.len() as f64;
    let means: Vec<f64> = cols
        .iter()
        .map(|c| rows.iter().map(|&r| c[r]).sum::<f64>() / n)
        .collect();
    let mut m = nalgebra::DMatrix::<f64>::zeros(p, p);
    for &r in rows {
        for a in 0..p {
            let da = cols[a][r] - means[a];
            for b in a..p {
                m[(a, b)] += da * (cols[b][r] - means[b]);
            }
        }
    }
    for a in 0..p {
        for b in 0..a {
            m[(a, b)] = m[(b, a)];
        }
    }
    let d: Vec<f64> = (0..p).map(|a| m[(a, a)].sqrt()).collect();
    nalgebra::DMatrix::from_fn(p, p, |a, b| m[(a, b)] / (d[a] * d[b]))
}

/// SRC (`R_xx^-1 r_xy`, the regression on standardised variables) and its `R^2`.
fn src_on(x: &[Vec<f64>], y: &[f64], rows: &[usize]) -> (Vec<f64>, f64) {
    let k = x.len();
    let mut cols: Vec<&[f64]> = x.iter().map(|c| c.as_slice()).collect();
    cols.push(y);
    let r = corr_matrix(&cols, rows);
    let rxx = r.view((0, 0), (k, k)).into_owned();
    let rxy = r.view((0, k), (k, 1)).into_owned();
    match rxx.lu().solve(&rxy) {
        Some(b) => {
            let r2 = (rxy.transpose() * &b)[(0, 0)];
            (b.iter().copied().collect(), r2)
        }
        None => (vec![f64::NAN; k], f64::NAN),
    }
}

/// PRCC: partial correlations of the ranks, `-P_iy / sqrt(P_ii P_yy)` with `P` the inverse of
/// the rank correlation matrix.
fn prcc_on(x: &[Vec<f64>], y: &[f64], rows: &[usize]) -> Vec<f64> {
    let k = x.len();
    let mut rk: Vec<Vec<f64>> = x
        .iter()
        .map(|c| ranks(&rows.iter().map(|&r| c[r]).collect::<Vec<_>>()))
        .collect();
    rk.push(ranks(&rows.iter().map(|&r| y[r]).collect::<Vec<_>>()));
    let cols: Vec<&[f64]> = rk.iter().map(|c| c.as_slice()).collect();
    let all: Vec<usize> = (0..rows.len()).collect();
    match corr_matrix(&cols, &all).try_inverse() {
        Some(p) => (0..k)
            .map(|i| -p[(i, k)] / (p[(i, i)] * p[(k, k)]).sqrt())
            .collect(),
        None => vec![f64::NAN; k],
    }
}

/// Given-data indices of each input column `x[i]` for output `y`: SRC and PRCC with bootstrap
/// intervals (200 replicates), and the `R^2` of the linear fit behind SRC.
pub fn given_data(x: &[Vec<f64>], y: &[f64], seed: u64) -> (Vec<Est>, Vec<Est>, f64) {
    let n = y.len();
    let all: Vec<usize> = (0..n).collect();
    let (_, r2) = src_on(x, y, &all);
    let src = bootstrap_n(n, seed, 200, |r| src_on(x, y, r).0);
    let prcc = bootstrap_n(n, seed ^ 1, 200, |r| prcc_on(x, y, r));
    (src, prcc, r2)
}

fn bootstrap_n<F: Fn(&[usize]) -> Vec<f64>>(
    n: usize,
    seed: u64,
    reps_n: usize,
    est: F,
) -> Vec<Est> {
    let all: Vec<usize> = (0..n).collect();
    let point = est(&all);
    let mut reps: Vec<Vec<f64>> = vec![Vec::with_capacity(reps_n); point.len()];
    let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, 0xb007));
    let mut idx = vec![0usize; n];
    for _ in 0..reps_n {
        for r in idx.iter_mut() {
            *r = rng.random_range(0..n);
        }
        for (k, v) in est(&idx).into_iter().enumerate() {
            if v.is_finite() {
                reps[k].push(v);
            }
        }
    }
    point
        .into_iter()
        .zip(reps)
        .map(|(value, r)| Est {
            value,
            lo: percentile(r.clone(), 0.025),
            hi: percentile(r, 0.975),
        })
        .collect()
}
