//! Raw command-line flags (clap derive). Validation of values happens in the commands.

use crate::backend::Choice;
use crate::bench::Against;
use crate::error::Named;
use crate::gpu::Precision;
use crate::risk::reliability::Method;
use crate::risk::SensMethod;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// Start-up torsional vibration of synchronous-motor-driven compressors with tuned absorbers.
#[derive(Debug, Parser)]
#[command(name = "torsim", version, about)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// The clap value parser of a library option ([`Named`]): its values, their help lines and its
/// error come from the library's own type, so the CLI, Python and the reports share one list.
#[derive(Clone, Copy, Debug)]
pub struct NamedParser<T>(std::marker::PhantomData<T>);

/// [`NamedParser`] for `T`.
pub fn named<T: Named>() -> NamedParser<T> {
    NamedParser(std::marker::PhantomData)
}

impl<T: Named> clap::builder::TypedValueParser for NamedParser<T> {
    type Value = T;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<T, clap::Error> {
        use clap::error::{ContextKind, ContextValue, ErrorKind};
        let text = value.to_string_lossy();
        T::parse(&text).map_err(|_| {
            let mut e = clap::Error::new(ErrorKind::InvalidValue).with_cmd(cmd);
            let name = arg.map_or_else(|| T::FIELD.to_string(), ToString::to_string);
            e.insert(ContextKind::InvalidArg, ContextValue::String(name));
            e.insert(
                ContextKind::InvalidValue,
                ContextValue::String(text.into_owned()),
            );
            let valid = T::VALUES.iter().map(|(_, n, _)| n.to_string()).collect();
            e.insert(ContextKind::ValidValue, ContextValue::Strings(valid));
            e
        })
    }

    fn possible_values(
        &self,
    ) -> Option<Box<dyn Iterator<Item = clap::builder::PossibleValue> + '_>> {
        Some(Box::new(T::VALUES.iter().map(|(_, name, help)| {
            clap::builder::PossibleValue::new(*name).help(*help)
        })))
    }
}

/// `--backend` (default `auto`) and `--precision` of the commands that run start-ups in bulk.
#[derive(Clone, Copy, Debug, clap::Args)]
pub struct Device {
    /// Backend.
    #[arg(long, value_parser = named::<Choice>(), default_value = "auto")]
    pub backend: Choice,
    /// GPU precision.
    #[arg(long, value_parser = named::<Precision>(), default_value = "f32")]
    pub precision: Precision,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// List the built-in scenarios.
    Scenarios {
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Natural frequencies, mode shapes, absorber design, crossing speeds, API 617 separation.
    Modes {
        /// Preset name or path to a scenario TOML file.
        scenario: String,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Also draw the interference (Campbell) diagram, every mode below 2.2 x line
        /// frequency, to this PNG.
        #[arg(long)]
        plot: Option<std::path::PathBuf>,
    },
    /// Campbell diagram of a drive-fed train (`[drive]`): every mode against every drive
    /// component's line over the speed range, each crossing, each separation margin against
    /// the required one, and a verdict.
    Campbell {
        /// Preset name or path to a scenario TOML file (with a `[drive]`).
        scenario: String,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Also draw the diagram to this PNG.
        #[arg(long)]
        plot: Option<std::path::PathBuf>,
    },
    /// Steady vibratory torque of every element and deflection of every ring over a drive's
    /// operating range (`[drive]`), each component through the linearised train, against
    /// `T_KW` and the endurance limit; the worst speed named.
    Vibratory {
        /// Preset name or path to a scenario TOML file (with a `[drive]`).
        scenario: String,
        /// Grid speeds, evenly spaced over the operating range (2 to 100000).
        #[arg(long, default_value_t = 401)]
        points: usize,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Also draw the amplitudes against speed to this PNG.
        #[arg(long)]
        plot: Option<std::path::PathBuf>,
    },
    /// Frequency response to a unit per-unit motor torque.
    Frf {
        /// Preset name or path to a scenario TOML file.
        scenario: String,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Write the response as CSV to this file.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Draw the response to this PNG file.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Lowest frequency [Hz].
        #[arg(long, default_value_t = 0.5)]
        f_min_hz: f64,
        /// Highest frequency [Hz] (default: twice the line frequency).
        #[arg(long)]
        f_max_hz: Option<f64>,
        /// Frequency step [Hz].
        #[arg(long, default_value_t = 0.05)]
        df_hz: f64,
    },
    /// The motor in both its models: the windings' parameters (standard and circuit), rated
    /// current and torque, and the average and pulsating torque against speed at locked slips
    /// beside the torque-speed curves.
    Motor {
        /// Preset name or path to a scenario TOML file.
        scenario: String,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Draw the average and pulsating torque and the stator current against speed to this
        /// PNG file.
        #[arg(long)]
        plot: Option<PathBuf>,
    },
    /// Integrate one start-up and print its metrics.
    Simulate {
        /// Preset name or path to a scenario TOML file.
        scenario: String,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Write a decimated time history to this CSV file.
        #[arg(long)]
        trace: Option<PathBuf>,
        /// Time between trace rows [s] (rounded to a whole number of steps).
        #[arg(long, default_value_t = 1e-3)]
        trace_dt_s: f64,
        /// Draw the paper-style panels to this PNG file.
        #[arg(long)]
        plot: Option<PathBuf>,
    },
    /// Reproduce the paper's figures and reference values.
    Paper {
        /// Output folder.
        #[arg(long, default_value = "reports/paper")]
        out: PathBuf,
        /// Print one JSON object (the files written).
        #[arg(long)]
        json: bool,
    },
    /// Run the same jittered samples on a backend and on the CPU f64 reference and compare.
    Crosscheck {
        /// Preset name or path to a scenario TOML file.
        scenario: String,
        /// Number of jittered samples.
        #[arg(long, default_value_t = 1000)]
        samples: usize,
        /// Relative jitter half-width of the varied inputs.
        #[arg(long, default_value_t = 0.1)]
        jitter: f64,
        /// Seed of the jitter.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Backend compared with the reference.
        #[arg(long, value_parser = named::<Choice>(), default_value = "gpu")]
        backend: Choice,
        /// GPU precision.
        #[arg(long, value_parser = named::<Precision>(), default_value = "f32")]
        precision: Precision,
        /// The reference: `cpu` (the CPU f64 path with the scenario's own steps, under the
        /// cross-check tolerances) or `fine` (the CPU f64 path by Newmark at a fixed fine
        /// step: 0.0625 ms, or an eighth of the scenario's step per solve where smaller, under
        /// the accuracy targets: peaks 0.1 %, t_cross_s 3 ms, damage 2 %, t_pullin_s by its
        /// distribution).
        #[arg(long, value_parser = named::<Against>(), default_value = "cpu")]
        against: Against,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Benchmark a jittered batch of the linear-dual and non-linear-dual presets.
    Bench {
        /// Only these backends, in this order (repeatable; default: every available backend
        /// on the same batch).
        #[arg(long, value_parser = named::<Choice>())]
        backend: Vec<Choice>,
        /// Only these presets (repeatable; default: paper-fig15, paper-fig17,
        /// general-gearbox-2casing).
        #[arg(long)]
        preset: Vec<String>,
        /// Step control for every preset (default: each preset's own).
        #[arg(long, value_parser = ["fixed", "adaptive"])]
        step_control: Option<String>,
        /// Integrator for every preset (default: each preset's own; checked as
        /// simulation.integrator).
        #[arg(long)]
        integrator: Option<String>,
        /// Time step for every preset [s] (default: each preset's own; checked as
        /// simulation.dt_s).
        #[arg(long)]
        dt_s: Option<f64>,
        /// GPU precision.
        #[arg(long, value_parser = named::<Precision>(), default_value = "f32")]
        precision: Precision,
        /// Samples per preset.
        #[arg(long, default_value_t = 4096)]
        samples: usize,
        /// Relative jitter half-width of the varied inputs.
        #[arg(long, default_value_t = 0.1)]
        jitter: f64,
        /// Seed of the jitter.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Timed rounds, interleaved (each runs every preset once); a preset's rate is the
        /// median of its rounds (1 to 100).
        #[arg(long, default_value_t = 1)]
        rounds: usize,
        /// Accepted for symmetry with the other commands: bench always prints JSON.
        #[arg(long)]
        json: bool,
    },
    /// Run the scenario's Monte-Carlo study ([study]) and write Parquet summaries.
    Study {
        /// Preset name (e.g. paper-fig15-study) or path to a scenario TOML file with [study].
        scenario: String,
        /// Output folder (samples.parquet, summary.parquet, exceedance.parquet, manifest.json).
        #[arg(long)]
        out: PathBuf,
        /// Number of samples (default: study.samples).
        #[arg(long)]
        samples: Option<u64>,
        /// Backend and precision.
        #[command(flatten)]
        device: Device,
        /// Run only shard I of N (0-based), e.g. --shard "$SLURM_ARRAY_TASK_ID/16".
        #[arg(long)]
        shard: Option<String>,
        /// Continue an interrupted study from its completed chunks.
        #[arg(long)]
        resume: bool,
        /// Samples per chunk (one Parquet row group; the unit of --resume).
        #[arg(long, default_value_t = crate::study::DEFAULT_CHUNK)]
        chunk: u64,
        /// Print one JSON object (the manifest and the headline numbers).
        #[arg(long)]
        json: bool,
        /// Design gate LIMIT_NAME>P (repeatable): exit 3 when the upper 95 % bound of that
        /// limit's exceedance probability per start-up is above P, e.g.
        /// elem_hub_coupling_max_torque_rating>1e-3 (the limit names: exceedance.parquet's
        /// limit_name).
        #[arg(long = "fail-on", value_name = "LIMIT_NAME>P")]
        fail_on: Vec<String>,
    },
    /// Run one start-up per row of a given design (CSV or Parquet) and write every metric.
    Evaluate {
        /// Preset name or path to a scenario TOML file (its [study] is not read).
        scenario: String,
        /// The design: a column per scenario key (a name with a `.`, e.g.
        /// coupling.rubber_stiffness_scale), any other column carried through.
        #[arg(long)]
        inputs: PathBuf,
        /// Output Parquet file (the inputs, then the samples.parquet columns, in input order).
        #[arg(long)]
        out: PathBuf,
        /// Backend and precision.
        #[command(flatten)]
        device: Device,
        /// Rows per chunk (one Parquet row group).
        #[arg(long, default_value_t = crate::study::DEFAULT_CHUNK)]
        chunk: u64,
        /// Keep rows whose inputs do not resolve (status invalid_input) instead of refusing
        /// the design.
        #[arg(long)]
        keep_invalid: bool,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Merge study shards into the files a single run writes.
    Merge {
        /// Shard output folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Rows per row group of the merged samples.parquet.
        #[arg(long, default_value_t = crate::study::DEFAULT_CHUNK)]
        chunk: u64,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Global sensitivity (Saltelli S1/ST, Morris mu*/sigma, or given-data SRC/PRCC).
    Sensitivity {
        /// Preset or scenario file (its [study] entries, or the default tolerances).
        #[arg(required_unless_present = "from")]
        scenario: Option<String>,
        /// Output folder (default: the --from folder, else sensitivity-SCENARIO).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Given-data SRC/PRCC on an existing study folder's samples.parquet.
        #[arg(long, conflicts_with = "scenario")]
        from: Option<PathBuf>,
        /// `saltelli` (N (k + 2) runs) or `morris` (N (k + 1) runs).
        #[arg(long, value_parser = named::<SensMethod>(), default_value = "saltelli")]
        method: SensMethod,
        /// Base rows N (Saltelli) or trajectories (Morris).
        #[arg(long, default_value_t = 512)]
        samples: usize,
        /// Backend and precision.
        #[command(flatten)]
        device: Device,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Absorber mistuning map: stiffness scale x damping scale, each cell a small Monte-Carlo.
    Mistuning {
        /// Preset or scenario file with an absorber.
        scenario: String,
        /// Output folder (mistuning.parquet, mistuning.json, mistuning.png; default
        /// mistuning-SCENARIO).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Stiffness-scale range `lo,hi`.
        #[arg(long, default_value = "0.7,1.3")]
        k_range: String,
        /// Stiffness-scale grid points.
        #[arg(long, default_value_t = 13)]
        k_points: usize,
        /// Damping-scale range `lo,hi` (log-spaced).
        #[arg(long, default_value = "0.25,4")]
        c_range: String,
        /// Damping-scale grid points.
        #[arg(long, default_value_t = 9)]
        c_points: usize,
        /// Samples of the other tolerances per cell.
        #[arg(long, default_value_t = 64)]
        samples_per_cell: u64,
        /// The rings detuned: `all` (the common [absorber] scales) or ring names `a,b`
        /// (`motor_ring`, `compressor_ring` for the paper shorthand).
        #[arg(long, default_value = "all")]
        rings: String,
        /// Coupling peak torque rating [% rated] for P(exceed) (default: limits of the scenario).
        #[arg(long)]
        coupling_limit_pct: Option<f64>,
        /// Peak-to-peak deflection limit [deg] for P(exceed) (default: limits of the scenario).
        #[arg(long)]
        pp_limit_deg: Option<f64>,
        /// Backend and precision.
        #[command(flatten)]
        device: Device,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Probability per start of exceeding limits: subset simulation (rare events) or crude
    /// Monte-Carlo in the standard normal space of the study's inputs.
    Reliability {
        /// Preset or scenario file (its [study] inputs; default tolerances without one).
        scenario: String,
        /// Failure limit `COLUMN>VALUE` on a metric column of the samples (repeatable: the
        /// start-up fails when any limit is exceeded), e.g. `max_coupling_torque_pct>150`, or
        /// a limit of the scenario by name, e.g. `elem_coupling_max_torque_rating` (T_Kmax).
        #[arg(long = "limit", required = true)]
        limits: Vec<String>,
        /// Method.
        #[arg(long, value_parser = named::<Method>(), default_value = "subset")]
        method: Method,
        /// Start-ups per level (subset) or in all (mc).
        #[arg(long, default_value_t = 2000)]
        level_samples: usize,
        /// Conditional probability of each subset level (1/p0 a whole number).
        #[arg(long, default_value_t = 0.1)]
        p0: f64,
        /// Most subset levels (level 0 included).
        #[arg(long, default_value_t = 12)]
        max_levels: usize,
        /// Repeat independent subset runs until the combined coefficient of variation is at
        /// most this (default: one run).
        #[arg(long)]
        target_cov: Option<f64>,
        /// Independent subset runs side by side, one backend batch per chain step of all of
        /// them (fills a GPU's lanes; the estimate is their mean), and with --target-cov the
        /// runs of its first round.
        #[arg(long, default_value_t = 1)]
        runs: usize,
        /// Seed (default: the study's seed).
        #[arg(long)]
        seed: Option<u64>,
        /// Output folder (reliability.json, samples.parquet, checkpoint.json; default
        /// reliability-SCENARIO).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue the subset run saved in the output folder's checkpoint.json.
        #[arg(long)]
        resume: bool,
        /// Backend and precision.
        #[command(flatten)]
        device: Device,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Robust absorber design: the ring factors (stiffness, damping, inertia) that minimise a
    /// statistic of the start-up under the study's tolerances, verified on fresh samples
    /// against the scenario's ring (Kelly's design).
    Tune {
        /// Preset or scenario file with an absorber (its [study] tolerances; default
        /// tolerances without one).
        scenario: String,
        /// The rings designed: `all` (one common factor per quantity) or ring names `a,b`
        /// (each its own factors; `motor_ring`, `compressor_ring` for the paper shorthand).
        #[arg(long, default_value = "all")]
        rings: String,
        /// The quantities designed: a list of `stiffness`, `damping`, `inertia`.
        #[arg(long, default_value = "stiffness,damping")]
        vary: String,
        /// What to minimise: `pQ:COLUMN` (a quantile), `mean:COLUMN`, or
        /// `exceedance:COLUMN>VALUE[,...]` (P(any exceeded) per start).
        #[arg(long, default_value = "p95:max_coupling_torque_pct")]
        objective: String,
        /// Study samples every candidate is evaluated on (common random numbers).
        #[arg(long, default_value_t = 256)]
        samples_per_eval: u64,
        /// Fresh samples of the verification and the detuning tolerance.
        #[arg(long, default_value_t = 1024)]
        verify_samples: u64,
        /// Bounds `lo,hi` of the stiffness factor.
        #[arg(long, default_value = "0.5,2")]
        stiffness_range: String,
        /// Bounds `lo,hi` of the damping factor.
        #[arg(long, default_value = "0.25,4")]
        damping_range: String,
        /// Bounds `lo,hi` of the inertia factor.
        #[arg(long, default_value = "0.5,2")]
        inertia_range: String,
        /// Space-filling candidates before Nelder-Mead (default: the power of two at or above
        /// 4 per variable).
        #[arg(long)]
        explore: Option<usize>,
        /// Most candidates of the search (default: 1 + explore + variables + 20 per variable).
        #[arg(long)]
        max_evals: Option<usize>,
        /// Evaluate each Nelder-Mead step's candidates (reflection, expansion, contractions)
        /// as one batch: the same search in fewer, larger batches (for a GPU).
        #[arg(long)]
        speculate: bool,
        /// Seed (default: the study's seed).
        #[arg(long)]
        seed: Option<u64>,
        /// Output folder (tune.json, evaluations.parquet; default tune-SCENARIO).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Backend and precision.
        #[command(flatten)]
        device: Device,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Fleet risk: one study per unit, ranked.
    Fleet {
        /// Fleet file (.csv or .parquet), one row per unit.
        file: PathBuf,
        /// Output folder (fleet.parquet; default fleet-out).
        #[arg(long, default_value = "fleet-out")]
        out: PathBuf,
        /// Backend and precision.
        #[command(flatten)]
        device: Device,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Write report.md and its figures from study, sensitivity, mistuning, fleet or reliability
    /// folders, and a start-up assessment page per study folder.
    Report {
        /// Output folders of `study`, `sensitivity`, `mistuning`, `fleet`, `reliability`.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Report folder (default: the first folder).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Starts a year of the unit, for the assessment page's per-year figures.
        #[arg(long, default_value_t = 12.0)]
        starts_per_year: f64,
    },
}
