//! The commands behind each subcommand.

mod linear;
mod risk;
mod startup;
mod study;

use linear::*;
use risk::*;
use startup::*;
pub use study::GateFailed;
use study::*;

use super::args::{Cli, Command, Device};
use crate::analysis::{modes, separation_check, LinearModel};
use crate::backend::Choice;
use crate::backend::{select, Backend, Progress};
use crate::error::{invalid, Error};
use crate::model::Train;
use crate::report::paper::write_paper;
use crate::scenario::{Scenario, PRESETS};
use crate::study::folder::{FLEET, SENSITIVITY};
use anyhow::{Context, Result};
use serde_json::json;
use std::path::Path;

/// The chosen backend, with its one-line notice (which adapter, or the CPU fallback) on stderr.
fn select_noticed(backend: Choice, precision: crate::gpu::Precision) -> Result<Box<dyn Backend>> {
    let (b, notice) = select(backend, precision)?;
    eprintln!("{notice}");
    Ok(b)
}

use crate::api::load_scenario;

fn load_train(arg: &str) -> Result<Train> {
    let s = load_scenario(arg)?;
    s.resolve().with_context(|| format!("scenario {arg}"))
}

fn print_json(v: &serde_json::Value) -> Result<()> {
    println!("{}", serde_json::to_string_pretty(v)?);
    Ok(())
}

/// A cross-check whose tolerance was exceeded (exit status 3).
#[derive(Debug, thiserror::Error)]
#[error("cross-check tolerance exceeded")]
pub struct CrosscheckFailed;

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Scenarios { json } => scenarios(json),
        Command::Motor {
            scenario,
            json,
            plot,
        } => cmd_motor(&scenario, json, plot.as_deref()),
        Command::Modes {
            scenario,
            json,
            plot,
        } => cmd_modes(&scenario, json, plot.as_deref()),
        Command::Vibratory {
            scenario,
            points,
            json,
            plot,
        } => cmd_vibratory(&scenario, points, json, plot.as_deref()),
        Command::Campbell {
            scenario,
            json,
            plot,
        } => cmd_campbell(&scenario, json, plot.as_deref()),
        Command::Frf {
            scenario,
            json,
            csv,
            plot,
            f_min_hz,
            f_max_hz,
            df_hz,
        } => cmd_frf(
            &scenario,
            json,
            csv.as_deref(),
            plot.as_deref(),
            f_min_hz,
            f_max_hz,
            df_hz,
        ),
        Command::Simulate {
            scenario,
            json,
            trace,
            trace_dt_s,
            plot,
        } => cmd_simulate(
            &scenario,
            json,
            trace.as_deref(),
            trace_dt_s,
            plot.as_deref(),
        ),
        Command::Paper { out, json } => {
            let files = write_paper(&out)?;
            if json {
                print_json(&json!({ "out": out, "files": files }))
            } else {
                println!("wrote {} files to {}", files.len(), out.display());
                for f in files {
                    println!("  {f}");
                }
                Ok(())
            }
        }
        Command::Study {
            scenario,
            out,
            samples,
            device,
            shard,
            resume,
            chunk,
            json,
            fail_on,
        } => cmd_study(
            &scenario,
            &out,
            samples,
            device,
            shard.as_deref(),
            resume,
            chunk,
            json,
            &fail_on,
        ),
        Command::Evaluate {
            scenario,
            inputs,
            out,
            device,
            chunk,
            keep_invalid,
            json,
        } => cmd_evaluate(&scenario, &inputs, &out, device, chunk, keep_invalid, json),
        Command::Merge {
            dirs,
            out,
            chunk,
            json,
        } => cmd_merge(&dirs, &out, chunk, json),
        Command::Sensitivity {
            scenario,
            out,
            from,
            method,
            samples,
            device,
            json,
        } => cmd_sensitivity(
            scenario.as_deref(),
            out.as_deref(),
            from.as_deref(),
            method,
            samples,
            device,
            json,
        ),
        Command::Mistuning {
            scenario,
            out,
            k_range,
            k_points,
            c_range,
            c_points,
            samples_per_cell,
            rings,
            coupling_limit_pct,
            pp_limit_deg,
            device,
            json,
        } => {
            let out = out.unwrap_or_else(|| default_out("mistuning", &scenario));
            cmd_mistuning(
                &scenario,
                &out,
                (&k_range, k_points),
                (&c_range, c_points),
                (samples_per_cell, &rings),
                (coupling_limit_pct, pp_limit_deg),
                device,
                json,
            )
        }
        Command::Reliability {
            scenario,
            limits,
            method,
            level_samples,
            p0,
            max_levels,
            target_cov,
            runs,
            seed,
            out,
            resume,
            device,
            json,
        } => {
            let out = out.unwrap_or_else(|| default_out("reliability", &scenario));
            cmd_reliability(
                &scenario,
                &limits,
                method,
                (level_samples, p0, max_levels, seed),
                (target_cov, runs),
                (&out, resume),
                device,
                json,
            )
        }
        Command::Tune {
            scenario,
            rings,
            vary,
            objective,
            samples_per_eval,
            verify_samples,
            stiffness_range,
            damping_range,
            inertia_range,
            explore,
            max_evals,
            speculate,
            seed,
            out,
            device,
            json,
        } => {
            let out = out.unwrap_or_else(|| default_out("tune", &scenario));
            let range = |name: &str, v: &str| -> Result<(f64, f64)> {
                let p: Vec<f64> = v
                    .split(',')
                    .map(|x| x.trim().parse::<f64>())
                    .collect::<std::result::Result<_, _>>()
                    .map_err(|_| invalid(name, v, "lo,hi with two numbers"))?;
                match p[..] {
                    [lo, hi] => Ok((lo, hi)),
                    _ => Err(invalid(name, v, "lo,hi with two numbers").into()),
                }
            };
            let options = crate::risk::tune::Options {
                rings,
                vary,
                bounds: [
                    range("--stiffness-range", &stiffness_range)?,
                    range("--damping-range", &damping_range)?,
                    range("--inertia-range", &inertia_range)?,
                ],
                samples_per_eval,
                verify_samples,
                explore,
                max_evals,
                speculate,
                seed,
                ..Default::default()
            };
            cmd_tune(&scenario, &objective, options, &out, device, json)
        }
        Command::Fleet {
            file,
            out,
            device,
            json,
        } => cmd_fleet(&file, &out, device, json),
        Command::Report {
            dirs,
            out,
            starts_per_year,
        } => cmd_report(&dirs, out.as_deref(), starts_per_year),
        Command::Crosscheck {
            scenario,
            samples,
            jitter,
            seed,
            backend,
            precision,
            against,
            json,
        } => {
            if cmd_crosscheck(
                &scenario,
                (samples, jitter, seed),
                (backend, precision),
                against,
                json,
            )? {
                Ok(())
            } else {
                Err(CrosscheckFailed.into())
            }
        }
        Command::Bench {
            backend,
            preset,
            step_control,
            integrator,
            dt_s,
            precision,
            samples,
            jitter,
            seed,
            rounds,
            json: _,
        } => cmd_bench(
            &backend,
            crate::bench::Selection {
                presets: preset,
                step_control,
                integrator,
                dt_s,
                rounds,
            },
            precision,
            (samples, jitter, seed),
        ),
    }
}
