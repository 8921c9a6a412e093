//! Design gates for a user's own CI: `torsim study ... --fail-on LIMIT_NAME>P`.
//!
//! A gate fails when the Clopper-Pearson upper 95 % bound of the study's exceedance
//! probability of limit `LIMIT_NAME` (a row of `exceedance.parquet`, [`Study::limit_names`])
//! is above `P`: the study must show, at 95 % confidence, that the probability is at most `P`.
//! A study too small to show it fails the gate (the bound of 0 exceedances in `n` start-ups is
//! `1 - 0.025^(1/n)`, about `3.7 / n`): a gate of 1e-3 needs at least 3,689 start-ups that all
//! pass. A limit whose every row was excluded (count 0) has bound 1 and fails.

use super::folder::Exceedance;
use super::Study;
use crate::error::{invalid, Result};

/// One `--fail-on` gate.
#[derive(Clone, Debug, PartialEq)]
pub struct Gate {
    /// The limit's name (`exceedance.parquet`'s `limit_name`).
    pub limit: String,
    /// The largest allowed upper 95 % bound of its probability per start-up.
    pub p: f64,
}

/// A gate against the study's exceedance row.
#[derive(Clone, Debug)]
pub struct Verdict {
    /// The gate.
    pub gate: Gate,
    /// The exceedance row of its limit.
    pub exceedance: Exceedance,
    /// Whether the upper bound is above `P`.
    pub failed: bool,
}

impl Gate {
    /// Parses `LIMIT_NAME>P` against the limits of `study` (before anything runs, so a typo
    /// costs nothing).
    pub fn parse(s: &str, study: &Study) -> Result<Self> {
        let names = study.limit_names();
        let allowed = || {
            format!(
                "LIMIT_NAME>P with LIMIT_NAME one of the scenario's limits ({}) and P in (0, 1], e.g. {}>1e-3",
                names.join(", "),
                names.first().map_or("coupling_peak_torque_pct", |n| n.as_str())
            )
        };
        let Some((name, p)) = s.split_once('>') else {
            return Err(invalid("--fail-on", s, &allowed()));
        };
        let name = name.trim();
        if !names.iter().any(|n| n == name) {
            return Err(invalid("--fail-on", s, &allowed()));
        }
        let p: f64 = p
            .trim()
            .parse()
            .ok()
            .filter(|p: &f64| *p > 0.0 && *p <= 1.0)
            .ok_or_else(|| invalid("--fail-on", s, &allowed()))?;
        Ok(Self {
            limit: name.to_string(),
            p,
        })
    }
}

/// Each gate against `exceedance` (a study's rows), in gate order; a gate whose limit has no
/// row is an error (a study of another scenario).
pub fn check(gates: &[Gate], exceedance: &[Exceedance]) -> Result<Vec<Verdict>> {
    gates
        .iter()
        .map(|g| {
            let e = exceedance
                .iter()
                .find(|e| e.limit == g.limit)
                .ok_or_else(|| {
                    invalid(
                        "--fail-on",
                        &g.limit,
                        "a limit of the study's exceedance.parquet",
                    )
                })?;
            Ok(Verdict {
                gate: g.clone(),
                exceedance: e.clone(),
                failed: e.probability_hi.is_nan() || e.probability_hi > g.p,
            })
        })
        .collect()
}
