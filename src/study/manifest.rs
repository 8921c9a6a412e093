//! `manifest.json`, the record of a finished study folder: what was sampled, on which backend,
//! which files it holds (with their SHA-256) and how long it took. Read and written by serde;
//! the keys and values are those torsim has always written, so older study folders still read.
//!
//! The file is written through [`serde_json::Value`], whose maps sort their keys: the keys of
//! every object appear in alphabetical order, as they did when the manifest was built as a
//! `Value`.

use super::sampler::Sampler;
use super::{Input, Limits};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The manifest of a study folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// torsim's version (`CARGO_PKG_VERSION`).
    pub torsim_version: String,
    /// The git commit torsim was built from, when known.
    pub git_commit: Option<String>,
    /// The scenario's name.
    pub scenario_name: String,
    /// SHA-256 of the scenario's canonical TOML.
    pub scenario_sha256: String,
    /// The scenario's canonical TOML (with its `[study]`).
    pub scenario_toml: String,
    /// The study's seed.
    pub seed: u64,
    /// The sampler.
    pub sampler: Sampler,
    /// Samples of the whole study (all shards).
    pub samples: u64,
    /// Rows in this folder's `samples.parquet`.
    pub rows: u64,
    /// Rows with a status other than ok.
    pub excluded: u64,
    /// Newmark steps of all rows.
    pub steps: u64,
    /// The varied inputs, in column order.
    pub inputs: Vec<Input>,
    /// The ratings the exceedances were counted against.
    pub limits: Limits,
    /// SHA-256 of each file of the folder, by file name.
    pub files: BTreeMap<String, String>,
    /// The run's plan (what a resume must match), or `{"merged": true}`.
    pub plan: Plan,
    /// Backend name.
    pub backend: String,
    /// Backend description (the adapter).
    pub adapter: String,
    /// Float precision of the backend.
    pub precision: String,
    /// The index range of this folder.
    pub shard: ShardRange,
    /// Chunks of a run (absent after a merge).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chunks: Option<Chunks>,
    /// Wall time of the run [s] (absent after a merge).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_s: Option<f64>,
    /// Where the run's time went [s] (absent after a merge).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing_s: Option<Timing>,
    /// Steps integrated by this run (not the resumed chunks').
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps_computed_now: Option<u64>,
    /// Steps per second of integration time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps_per_s: Option<f64>,
    /// GPU lane utilisation of the run: useful lane steps over dispatched lane steps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lane_utilisation: Option<f64>,
    /// The shard folders a merge read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub merged_from: Option<Vec<MergedFrom>>,
    /// Sum of the shards' wall times [s] (a merge).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_s_shards_sum: Option<f64>,
}

/// A run's plan: the settings a `--resume` must match.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunPlan {
    /// SHA-256 of the scenario.
    pub scenario_sha256: String,
    /// Seed.
    pub seed: u64,
    /// Sampler.
    pub sampler: Sampler,
    /// Samples of the whole study.
    pub samples: u64,
    /// `[index, count]`.
    pub shard: [u64; 2],
    /// Samples per chunk.
    pub chunk: u64,
    /// Backend name.
    pub backend: String,
    /// Backend precision.
    pub precision: String,
}

/// The `plan` of a manifest.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Plan {
    /// A run's own plan.
    Run(RunPlan),
    /// A merge of shards: `{"merged": true}`.
    Merged {
        /// Always true.
        merged: bool,
    },
}

/// The index range of a folder.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardRange {
    /// 0-based shard index.
    pub index: u64,
    /// Number of shards.
    pub count: u64,
    /// First sample index.
    pub first: u64,
    /// One past the last sample index.
    pub end: u64,
}

/// The chunks of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Chunks {
    /// Samples per chunk.
    pub size: u64,
    /// Chunks of the shard.
    pub count: u64,
    /// Chunks computed by this run.
    pub computed_now: u64,
    /// Chunks reused from an interrupted run.
    pub resumed: u64,
}

/// Where a run's time went [s].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Integration on the backend.
    pub integrate: f64,
    /// Writing the chunk files.
    pub write_chunks: f64,
    /// `samples.parquet`, the summaries and the manifest.
    pub finalize: f64,
}

/// One shard folder of a merge.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct MergedFrom {
    /// Its shard index.
    pub shard: u64,
    /// The folder.
    pub dir: String,
    /// SHA-256 of its `samples.parquet`.
    pub samples_sha256: Option<String>,
}

impl Manifest {
    /// Reads `path`.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.display().to_string(),
            cause: source,
        })?;
        serde_json::from_str(&text).map_err(|e| super::table::pq_err(path, e))
    }

    /// The manifest as JSON (keys sorted, see the module doc).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("a manifest is plain data")
    }

    /// Writes `path` atomically: pretty JSON, keys sorted, a final newline.
    pub fn write(&self, path: &Path) -> Result<()> {
        super::run::write_json(path, &self.to_json())
    }
}
