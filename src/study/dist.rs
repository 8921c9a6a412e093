//! The marginal distributions of `[[study.vary]]` entries, by their quantile function.
//!
//! A sample value is `quantile(u)` of a unit coordinate `u` from the sampler, so every sampler
//! (random, LHS, Sobol) and the rank correlation act on `u` only.
//!
//! Decisions where SPEC.md is silent:
//! - `u` is clamped to `[U_MIN, 1 - U_MIN]` (`U_MIN` = 1e-9, about +-6 sd of a normal), and
//!   an entry is accepted only when both ends of that range give a scenario that resolves:
//!   a `normal` on an inertia is fine at 3 % sd, but one that reaches zero or a negative value
//!   within 6 sd is refused with a message that suggests `truncnormal` or `lognormal`. So the
//!   study never produces a value the check did not see.
//! - `lognormal` is parameterised by its arithmetic mean (default: the nominal) and its
//!   standard deviation (`sd`, or `rel_sd` as the coefficient of variation):
//!   `sigma_ln^2 = ln(1 + cv^2)`, `mu_ln = ln(mean) - sigma_ln^2 / 2`.
//! - `truncnormal` takes the parent normal's `mean`/`sd` and the bounds `lo`/`hi` (or their
//!   `rel_` factors), both required: it is the distribution to use when a tolerance band is a
//!   hard limit.

use crate::error::{invalid, Result};
use crate::scenario::VarySpec;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

/// Smallest unit coordinate used (and `1 - U_MIN` the largest).
pub const U_MIN: f64 = 1e-9;

/// A resolved marginal distribution.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "dist", rename_all = "lowercase")]
pub enum Dist {
    /// Normal `N(mean, sd^2)`.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sd: f64,
    },
    /// Log-normal: `ln X ~ N(mu_ln, sigma_ln^2)`.
    Lognormal {
        /// Mean of `ln X`.
        mu_ln: f64,
        /// Standard deviation of `ln X`.
        sigma_ln: f64,
    },
    /// Uniform on `[lo, hi]`.
    Uniform {
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// A normal `N(mean, sd^2)` truncated to `[lo, hi]`.
    Truncnormal {
        /// Parent mean.
        mean: f64,
        /// Parent standard deviation.
        sd: f64,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// Triangular on `[lo, hi]` with mode `mode`.
    Triangular {
        /// Lower bound.
        lo: f64,
        /// Mode.
        mode: f64,
        /// Upper bound.
        hi: f64,
    },
}

fn std_normal() -> Normal {
    Normal::standard()
}

/// The standard normal quantile.
pub fn phi_inv(u: f64) -> f64 {
    std_normal().inverse_cdf(u)
}

/// The standard normal CDF.
pub fn phi(z: f64) -> f64 {
    std_normal().cdf(z)
}

impl Dist {
    /// Builds the distribution of entry `field` (`study.vary[i]`, for messages) around the
    /// key's `nominal` value.
    pub fn from_spec(field: &str, v: &VarySpec, nominal: f64) -> Result<Self> {
        let pos = |name: &str, x: f64| -> Result<f64> {
            if x.is_finite() && x > 0.0 {
                Ok(x)
            } else {
                Err(invalid(
                    &format!("{field}.{name}"),
                    x,
                    "a finite number > 0",
                ))
            }
        };
        let fin = |name: &str, x: f64| -> Result<f64> {
            if x.is_finite() {
                Ok(x)
            } else {
                Err(invalid(&format!("{field}.{name}"), x, "a finite number"))
            }
        };
        let one_of = |a: Option<f64>, b: Option<f64>, na: &str, nb: &str| -> Result<Option<f64>> {
            match (a, b) {
                (Some(_), Some(_)) => Err(invalid(
                    &format!("{field}.{na}"),
                    "given together with ".to_string() + nb,
                    &format!("either `{na}` or `{nb}`, not both"),
                )),
                (Some(x), None) => Ok(Some(fin(na, x)?)),
                (None, Some(r)) => Ok(Some(fin(nb, r)? * nominal)),
                (None, None) => Ok(None),
            }
        };
        let sd = || -> Result<f64> {
            match (v.sd, v.rel_sd) {
                (Some(_), Some(_)) => Err(invalid(
                    &format!("{field}.sd"),
                    "given together with rel_sd",
                    "either `sd` or `rel_sd`, not both",
                )),
                (Some(s), None) => pos("sd", s),
                (None, Some(r)) => pos("rel_sd", r).map(|r| r * nominal.abs()),
                (None, None) => Err(invalid(
                    &format!("{field}.sd"),
                    "missing",
                    "`sd` or `rel_sd` for this distribution",
                )),
            }
        };
        let bound = |abs: Option<f64>, rel: Option<f64>, na: &str, nb: &str| -> Result<f64> {
            one_of(abs, rel, na, nb)?.ok_or_else(|| {
                invalid(
                    &format!("{field}.{na}"),
                    "missing",
                    &format!("`{na}` or `{nb}` for this distribution"),
                )
            })
        };
        let mean = fin("mean", v.mean.unwrap_or(nominal))?;
        let unused = |names: &[(&str, bool)]| -> Result<()> {
            for (n, given) in names {
                if *given {
                    return Err(invalid(
                        &format!("{field}.{n}"),
                        "given",
                        &format!("not a parameter of `{}`", v.dist),
                    ));
                }
            }
            Ok(())
        };
        let lohi = |lo: f64, hi: f64| -> Result<()> {
            if lo < hi {
                Ok(())
            } else {
                Err(invalid(
                    &format!("{field}.lo"),
                    lo,
                    &format!("lo < hi (hi = {hi})"),
                ))
            }
        };
        let has_bounds =
            v.lo.is_some() || v.hi.is_some() || v.rel_lo.is_some() || v.rel_hi.is_some();
        let has_sd = v.sd.is_some() || v.rel_sd.is_some();
        let has_mode = v.mode.is_some() || v.rel_mode.is_some();
        match v.dist.as_str() {
            "normal" => {
                unused(&[("lo/hi", has_bounds), ("mode", has_mode)])?;
                Ok(Dist::Normal { mean, sd: sd()? })
            }
            "lognormal" => {
                unused(&[("lo/hi", has_bounds), ("mode", has_mode)])?;
                let m = pos("mean", mean)?;
                let cv = sd()? / m;
                let s2 = (1.0 + cv * cv).ln();
                Ok(Dist::Lognormal {
                    mu_ln: m.ln() - 0.5 * s2,
                    sigma_ln: s2.sqrt(),
                })
            }
            "uniform" => {
                unused(&[
                    ("sd", has_sd),
                    ("mode", has_mode),
                    ("mean", v.mean.is_some()),
                ])?;
                let lo = bound(v.lo, v.rel_lo, "lo", "rel_lo")?;
                let hi = bound(v.hi, v.rel_hi, "hi", "rel_hi")?;
                lohi(lo, hi)?;
                Ok(Dist::Uniform { lo, hi })
            }
            "truncnormal" => {
                unused(&[("mode", has_mode)])?;
                let sd = sd()?;
                let lo = bound(v.lo, v.rel_lo, "lo", "rel_lo")?;
                let hi = bound(v.hi, v.rel_hi, "hi", "rel_hi")?;
                lohi(lo, hi)?;
                let (a, b) = ((lo - mean) / sd, (hi - mean) / sd);
                if phi(b) - phi(a) < 1e-6 {
                    return Err(invalid(
                        &format!("{field}.lo"),
                        format!("[{lo}, {hi}]"),
                        "an interval that holds at least 1e-6 of the parent normal's mass",
                    ));
                }
                Ok(Dist::Truncnormal { mean, sd, lo, hi })
            }
            "triangular" => {
                unused(&[("sd", has_sd), ("mean", v.mean.is_some())])?;
                let lo = bound(v.lo, v.rel_lo, "lo", "rel_lo")?;
                let hi = bound(v.hi, v.rel_hi, "hi", "rel_hi")?;
                lohi(lo, hi)?;
                let mode = one_of(v.mode, v.rel_mode, "mode", "rel_mode")?.unwrap_or(nominal);
                if !(lo..=hi).contains(&mode) {
                    return Err(invalid(
                        &format!("{field}.mode"),
                        mode,
                        &format!("[{lo}, {hi}]"),
                    ));
                }
                Ok(Dist::Triangular { lo, mode, hi })
            }
            other => Err(invalid(
                &format!("{field}.dist"),
                format!("\"{other}\""),
                "\"normal\", \"lognormal\", \"uniform\", \"truncnormal\" or \"triangular\"",
            )),
        }
    }

    /// The distribution of `f X` for `f > 0`: every family here is closed under a positive
    /// scale, and `scaled(f).quantile(u)` is `f * quantile(u)` to rounding for every `u` (the same unit
    /// coordinate maps to the scaled value: a design scale keeps a study's common random
    /// numbers, `Study::with_scaled`).
    pub fn scaled(&self, f: f64) -> Self {
        match *self {
            Dist::Normal { mean, sd } => Dist::Normal {
                mean: mean * f,
                sd: sd * f,
            },
            Dist::Lognormal { mu_ln, sigma_ln } => Dist::Lognormal {
                mu_ln: mu_ln + f.ln(),
                sigma_ln,
            },
            Dist::Uniform { lo, hi } => Dist::Uniform {
                lo: lo * f,
                hi: hi * f,
            },
            Dist::Truncnormal { mean, sd, lo, hi } => Dist::Truncnormal {
                mean: mean * f,
                sd: sd * f,
                lo: lo * f,
                hi: hi * f,
            },
            Dist::Triangular { lo, mode, hi } => Dist::Triangular {
                lo: lo * f,
                mode: mode * f,
                hi: hi * f,
            },
        }
    }

    /// The quantile function at `u` (clamped to `[U_MIN, 1 - U_MIN]`).
    pub fn quantile(&self, u: f64) -> f64 {
        let u = u.clamp(U_MIN, 1.0 - U_MIN);
        match *self {
            Dist::Normal { mean, sd } => mean + sd * phi_inv(u),
            Dist::Lognormal { mu_ln, sigma_ln } => (mu_ln + sigma_ln * phi_inv(u)).exp(),
            Dist::Uniform { lo, hi } => lo + (hi - lo) * u,
            Dist::Truncnormal { mean, sd, lo, hi } => {
                let (pa, pb) = (phi((lo - mean) / sd), phi((hi - mean) / sd));
                (mean + sd * phi_inv(pa + u * (pb - pa))).clamp(lo, hi)
            }
            Dist::Triangular { lo, mode, hi } => {
                let f = (mode - lo) / (hi - lo);
                if u < f {
                    lo + ((hi - lo) * (mode - lo) * u).sqrt()
                } else {
                    hi - ((hi - lo) * (hi - mode) * (1.0 - u)).sqrt()
                }
            }
        }
    }

    /// The cumulative distribution function (for tests and reports).
    pub fn cdf(&self, x: f64) -> f64 {
        match *self {
            Dist::Normal { mean, sd } => phi((x - mean) / sd),
            Dist::Lognormal { mu_ln, sigma_ln } => {
                if x <= 0.0 {
                    0.0
                } else {
                    phi((x.ln() - mu_ln) / sigma_ln)
                }
            }
            Dist::Uniform { lo, hi } => ((x - lo) / (hi - lo)).clamp(0.0, 1.0),
            Dist::Truncnormal { mean, sd, lo, hi } => {
                let (pa, pb) = (phi((lo - mean) / sd), phi((hi - mean) / sd));
                ((phi((x.clamp(lo, hi) - mean) / sd) - pa) / (pb - pa)).clamp(0.0, 1.0)
            }
            Dist::Triangular { lo, mode, hi } => {
                if x <= lo {
                    0.0
                } else if x >= hi {
                    1.0
                } else if x <= mode {
                    (x - lo).powi(2) / ((hi - lo) * (mode - lo))
                } else {
                    1.0 - (hi - x).powi(2) / ((hi - lo) * (hi - mode))
                }
            }
        }
    }

    /// The smallest and largest value the study can produce.
    pub fn support(&self) -> (f64, f64) {
        (self.quantile(U_MIN), self.quantile(1.0 - U_MIN))
    }
}
