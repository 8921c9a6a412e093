//! Summary statistics of a study: quantiles with distribution-free confidence intervals and
//! exceedance probabilities with exact binomial intervals.
//!
//! - Quantiles are Hyndman-Fan type 7 (linear interpolation between order statistics, the
//!   default of numpy, R and polars).
//! - The 95 % interval of the `p` quantile is the order-statistic interval `[x_(l), x_(u)]`
//!   with `P(l <= B < u) >= 0.95`, `B ~ Binomial(n, p)`, split evenly between the tails; it holds
//!   for any continuous distribution, needs no resampling and is exactly reproducible. A bound
//!   that would need an order statistic beyond the sample is reported as null.
//! - Exceedance probabilities carry the Clopper-Pearson (exact) 95 % interval, which never
//!   covers less than its nominal level, also for the rare events (zero exceedances give the
//!   upper bound `1 - 0.025^(1/n)`) a rating study is about.

use serde::Serialize;
use statrs::distribution::{Beta, ContinuousCDF};
use statrs::function::beta::beta_reg;

/// Confidence level of every interval.
pub const CONFIDENCE: f64 = 0.95;

/// Quantile levels of the summary.
pub const QUANTILES: [(&str, f64); 5] = [
    ("p01", 0.01),
    ("p05", 0.05),
    ("p50", 0.50),
    ("p95", 0.95),
    ("p99", 0.99),
];

/// Type-7 quantile of sorted data.
pub fn quantile_sorted(x: &[f64], p: f64) -> f64 {
    let n = x.len();
    if n == 0 {
        return f64::NAN;
    }
    let h = (n - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    x[lo] + (h - lo as f64) * (x[hi] - x[lo])
}

/// `P(B <= k)` for `B ~ Binomial(n, p)`.
pub fn binomial_cdf(k: i64, n: u64, p: f64) -> f64 {
    if k < 0 {
        0.0
    } else if k as u64 >= n {
        1.0
    } else {
        let k = k as f64;
        beta_reg(n as f64 - k, k + 1.0, 1.0 - p)
    }
}

/// 1-based ranks `(l, u)` of the order-statistic interval of the `p` quantile, or `None` for a
/// bound outside `1..=n`.
pub fn quantile_ci_ranks(n: u64, p: f64) -> (Option<u64>, Option<u64>) {
    let a = (1.0 - CONFIDENCE) / 2.0;
    // l: the largest rank with P(B <= l - 1) <= a.
    let (mut lo, mut hi) = (0i64, n as i64);
    while lo < hi {
        let mid = (lo + hi + 1) / 2;
        if binomial_cdf(mid - 1, n, p) <= a {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    let l = (lo >= 1).then_some(lo as u64);
    // u: the smallest rank with P(B <= u - 1) >= 1 - a.
    let (mut lo2, mut hi2) = (1i64, n as i64 + 1);
    while lo2 < hi2 {
        let mid = (lo2 + hi2) / 2;
        if binomial_cdf(mid - 1, n, p) >= 1.0 - a {
            hi2 = mid;
        } else {
            lo2 = mid + 1;
        }
    }
    let u = (lo2 as u64 <= n).then_some(lo2 as u64);
    (l, u)
}

/// Clopper-Pearson interval of a binomial proportion `k / n`.
pub fn clopper_pearson(k: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let a = (1.0 - CONFIDENCE) / 2.0;
    let (kf, nf) = (k as f64, n as f64);
    let lo = if k == 0 {
        0.0
    } else {
        Beta::new(kf, nf - kf + 1.0)
            .map(|b| b.inverse_cdf(a))
            .unwrap_or(0.0)
    };
    let hi = if k == n {
        1.0
    } else {
        Beta::new(kf + 1.0, nf - kf)
            .map(|b| b.inverse_cdf(1.0 - a))
            .unwrap_or(1.0)
    };
    (lo, hi)
}

/// A quantile with its interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Quantile {
    /// The estimate.
    pub value: f64,
    /// Lower 95 % bound (null when the sample is too small).
    pub lo: Option<f64>,
    /// Upper 95 % bound.
    pub hi: Option<f64>,
}

/// The distribution summary of one metric.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Values summarised (finite, non-null, from samples with status `ok`).
    pub count: u64,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n - 1).
    pub sd: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
    /// The [`QUANTILES`], in order.
    pub quantiles: Vec<Quantile>,
}

/// Summarises `x` (sorted in place).
pub fn summarize(x: &mut [f64]) -> Summary {
    x.sort_by(f64::total_cmp);
    let n = x.len();
    let nan = f64::NAN;
    if n == 0 {
        return Summary {
            count: 0,
            mean: nan,
            sd: nan,
            min: nan,
            max: nan,
            quantiles: QUANTILES
                .iter()
                .map(|_| Quantile {
                    value: nan,
                    lo: None,
                    hi: None,
                })
                .collect(),
        };
    }
    // Two-pass mean and variance (exact enough for 1e6 values, order-independent given sorting).
    let mean = x.iter().sum::<f64>() / n as f64;
    let var = if n > 1 {
        x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64
    } else {
        0.0
    };
    let quantiles = QUANTILES
        .iter()
        .map(|&(_, p)| {
            let (l, u) = quantile_ci_ranks(n as u64, p);
            Quantile {
                value: quantile_sorted(x, p),
                lo: l.map(|r| x[r as usize - 1]),
                hi: u.map(|r| x[r as usize - 1]),
            }
        })
        .collect();
    Summary {
        count: n as u64,
        mean,
        sd: var.sqrt(),
        min: x[0],
        max: x[n - 1],
        quantiles,
    }
}
