"""A torsim study spread over a Dask cluster, checked against the same study in one process.

Each Dask worker runs shards of the study by the study's own sample indices
(`torsim.study_sharded`: shard I of N computes samples [I n / N, (I + 1) n / N), resumable);
the driver merges them with `torsim.merge`, the Python form of `torsim merge`, which checks
that the shards' manifests agree and their files match their hashes. On the CPU backend
(f64) the merged `samples.parquet`, `summary.parquet` and `exceedance.parquet` hold the same
rows, bit for bit, as `torsim.study` writes in one process: the check compares every column
of the three tables and the manifests' scenario hash, seed, sampler and sample count.

The cluster here is a `distributed.LocalCluster` (worker processes on this machine). On a
real cluster, pass its `Client` instead: the workers need the torsim wheel and a shared
folder for `shard_dir` (or copy the shard folders to the driver before the merge).

Run: python examples/python/dask_study.py [SAMPLES] [SHARDS]   (default 96 start-ups, 4 shards)
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

import pyarrow.parquet as pq
from dask.distributed import Client, LocalCluster

import torsim

SCENARIO = "paper-fig15-study"
TABLES = ("samples.parquet", "summary.parquet", "exceedance.parquet")
SHARED_KEYS = ("scenario_sha256", "seed", "sampler", "samples", "backend", "precision")


def main(samples: int = 96, shards: int = 4, out=None, workers: int = 2) -> dict:
    out = Path(out if out is not None else tempfile.mkdtemp(prefix="torsim-dask-"))
    # A small chunk, so every shard spans several chunks (row groups) and the merge re-cuts
    # them: the merged file must still be the single run's.
    chunk = max(1, samples // (2 * shards))
    single = torsim.study(
        SCENARIO, out / "single", samples=samples, backend="cpu", chunk=chunk, progress=False
    )
    # Worker processes, one thread each: a worker's start-ups run on torsim's own thread
    # pool (rayon), so Dask's threads would only queue behind it.
    with LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, Client(cluster) as client:
        merged = torsim.study_sharded(
            SCENARIO, out / "merged", shards, client, samples=samples, backend="cpu", chunk=chunk
        )
    tables = {}
    for name in TABLES:
        a = pq.read_table(out / "single" / name)
        b = pq.read_table(out / "merged" / name)
        tables[name] = {
            "rows": a.num_rows,
            "equal": a.schema.equals(b.schema) and a.equals(b),
        }
    keys = {k: (single["manifest"][k], merged["manifest"][k]) for k in SHARED_KEYS}
    return {
        "samples": samples,
        "shards": [s["shard"] for s in merged["shards"]],
        # The processes that ran the shards: the cluster's workers, not this one.
        "worker_pids": sorted({s["pid"] for s in merged["shards"]}),
        "driver_pid": os.getpid(),
        "tables": tables,
        "manifest": keys,
        "equal": all(t["equal"] for t in tables.values())
        and all(a == b for a, b in keys.values())
        and merged["manifest"]["shard"]["count"] == 1,
    }


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:3]]
    result = main(*args)
    print(json.dumps(result, indent=2))
    sys.exit(0 if result["equal"] else 1)
