"""Benchmark: torsim.evaluate (Python) against `torsim study` (the CLI) on the same start-ups.

1. `torsim study SCENARIO --samples N` (the binary, a subprocess: its wall time);
2. the same N start-ups' input values (samples.parquet's key columns) through
   `torsim.evaluate` from Python (the wall time of the call: the table to Parquet, the
   boundary, the batch, the result back to a pyarrow Table);
3. the same design through `torsim evaluate` (the binary).

Each evaluate output must equal the study's samples (every column; bit for bit on the CPU
backend; on the GPU the same kernel and the same chunks give the same f32 results), so the
three times are for one accuracy. Prints the three walls and the ratios.

Run (after building the wheel into the venv, see scripts/test.sh):
    target/py-venv/bin/python python/benches/evaluate_vs_study.py [N] [backend]
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq

import torsim

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TORSIM_BIN", ROOT / "target" / "release" / "torsim"))
SCENARIO = "paper-fig15-study"


def main(n: int, backend: str) -> dict:
    work = Path(tempfile.mkdtemp(prefix="torsim-bench-"))
    try:
        t0 = time.perf_counter()
        subprocess.run(
            [str(BIN), "study", SCENARIO, "--samples", str(n), "--out", str(work / "s"),
             "--backend", backend, "--json"],
            check=True, capture_output=True,
        )
        study_s = time.perf_counter() - t0
        manifest = json.loads((work / "s" / "manifest.json").read_text())
        samples = pq.read_table(work / "s" / "samples.parquet")
        keys = [c for c in samples.column_names if "." in c]
        design = samples.select(["sample_index", *keys])
        pq.write_table(design, work / "design.parquet")

        t0 = time.perf_counter()
        out = torsim.evaluate(SCENARIO, design, backend=backend, progress=False)
        py_s = time.perf_counter() - t0
        report = json.loads(out.schema.metadata[b"torsim.report"])
        same = out.replace_schema_metadata(None).equals(samples.replace_schema_metadata(None))

        t0 = time.perf_counter()
        subprocess.run(
            [str(BIN), "evaluate", SCENARIO, "--inputs", str(work / "design.parquet"),
             "--out", str(work / "e.parquet"), "--backend", backend, "--json"],
            check=True, capture_output=True,
        )
        cli_s = time.perf_counter() - t0
        same_cli = pq.read_table(work / "e.parquet").replace_schema_metadata(None).equals(
            samples.replace_schema_metadata(None))
        return {
            "rows": n,
            "backend": report["adapter"],
            "study_cli_s": round(study_s, 2),
            "study_integrate_s": round(manifest["timing_s"]["integrate"], 2),
            "evaluate_python_s": round(py_s, 2),
            "evaluate_python_integrate_s": round(report["integrate_s"], 2),
            "evaluate_python_check_s": round(report["check_s"], 2),
            "evaluate_cli_s": round(cli_s, 2),
            "python_over_study": round(py_s / study_s, 4),
            "cli_over_study": round(cli_s / study_s, 4),
            "python_equals_study": bool(same),
            "cli_equals_study": bool(same_cli),
        }
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    backend = sys.argv[2] if len(sys.argv) > 2 else "auto"
    print(json.dumps(main(n, backend), indent=2))
