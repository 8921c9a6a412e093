"""Sobol indices of the paper-fig15-study inputs with SALib driving torsim.evaluate, checked
against `torsim sensitivity` on the same inputs.

SALib builds the problem from the study's own `[[study.vary]]` entries (torsim.study_inputs:
the nominal values and distributions in SI units), generates its Saltelli design
(`SALib.sample.sobol`, N (k + 2) rows without second-order terms), torsim.evaluate integrates
one start-up per row, and `SALib.analyze.sobol` gives S1 and ST with 95 % bootstrap
intervals. `torsim sensitivity` computes the same indices with its own Saltelli design
(Owen-scrambled Sobol base, Saltelli 2010 S1 centred, Jansen ST, percentile bootstrap). The two
agree when, for every input, the two 95 % intervals of S1 overlap and those of ST overlap.

Two points a reviewer would ask about:
- Variance-based indices assume independent inputs: both designs ignore the study's
  `[[study.correlate]]` (hardness against magnifier), so they estimate the same quantities.
- SALib's first-order estimator, mean(f_B (f_AB - f_A)) / V, is not shift-invariant in its
  variance: with a peak torque near 120 % and a spread of a few %, its intervals are +-1. The
  output is centred before the analysis (f - mean f), which changes no index (the estimator's
  expectation is the same for any shift) and gives it the variance of torsim's centred form.

Run: python examples/python/salib_sobol.py [N]   (N a power of two, default 256: 2,304 start-ups)
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from SALib.analyze import sobol as sobol_analyze
from SALib.sample import sobol as sobol_sample

import torsim

SCENARIO = "paper-fig15-study"
METRIC = "max_coupling_torque_pct"


def salib_problem(inputs):
    """A SALib problem from torsim's resolved `[[study.vary]]` entries."""
    names, bounds, dists = [], [], []
    for i in inputs:
        d = i["dist"]
        names.append(i["key"])
        if d["dist"] == "uniform":
            bounds.append([d["lo"], d["hi"]])
            dists.append("unif")
        elif d["dist"] == "truncnormal":
            # SALib's truncnorm: [lower, upper, mean, sd] of the parent normal.
            bounds.append([d["lo"], d["hi"], d["mean"], d["sd"]])
            dists.append("truncnorm")
        elif d["dist"] == "normal":
            bounds.append([d["mean"], d["sd"]])
            dists.append("norm")
        elif d["dist"] == "lognormal":
            bounds.append([d["mu_ln"], d["sigma_ln"]])
            dists.append("lognorm")
        else:
            raise ValueError(f"{i['key']}: no SALib equivalent for {d['dist']} in this example")
    return {"num_vars": len(names), "names": names, "bounds": bounds, "dists": dists}


def design_table(inputs, x):
    """The design as evaluate's columns: each entry's key, then its `also` keys moved by the
    same factor (value / nominal), as a study sets them."""
    cols = {}
    for j, i in enumerate(inputs):
        cols[i["key"]] = x[:, j]
    for j, i in enumerate(inputs):
        for key, nominal in i["also"]:
            cols[key] = nominal * (x[:, j] / i["nominal"])
    return cols


def torsim_sensitivity(n, out):
    """`torsim sensitivity` (the CLI, in-process through python -m torsim) on N base rows."""
    subprocess.run(
        [sys.executable, "-m", "torsim", "sensitivity", SCENARIO, "--out", str(out),
         "--samples", str(n), "--backend", "cpu", "--json"],
        check=True,
        capture_output=True,
    )
    t = pq.read_table(Path(out) / "sensitivity.parquet").to_pylist()
    return {r["input"]: r for r in t if r["metric"] == METRIC and r["method"] == "saltelli"}


def main(n=256, out=None):
    out = Path(out or tempfile.mkdtemp(prefix="torsim-salib-"))
    inputs = torsim.study_inputs(SCENARIO)
    problem = salib_problem(inputs)
    x = sobol_sample.sample(problem, n, calc_second_order=False, seed=11)
    table = torsim.evaluate(SCENARIO, design_table(inputs, x), backend="cpu", progress=False)
    status = np.array(table.column("status").to_pylist())
    assert (status == "ok").all(), "every start-up of the design must succeed"
    y = table.column(METRIC).to_numpy()
    s = sobol_analyze.analyze(problem, y - y.mean(), calc_second_order=False,
                              conf_level=0.95, num_resamples=500, seed=12)
    ref = torsim_sensitivity(n, out / "sensitivity")
    rows, agree = [], True
    for j, name in enumerate(problem["names"]):
        r = ref[name]
        row = {"input": name}
        for idx in ("S1", "ST"):
            lo, hi = s[idx][j] - s[f"{idx}_conf"][j], s[idx][j] + s[f"{idx}_conf"][j]
            tlo, thi = r[f"{idx.lower()}_lo"], r[f"{idx.lower()}_hi"]
            ok = lo <= thi and tlo <= hi
            agree &= ok
            row[idx] = (round(float(s[idx][j]), 4), round(float(lo), 4), round(float(hi), 4))
            row[f"torsim_{idx}"] = (round(r[idx.lower()], 4), round(tlo, 4), round(thi, 4))
            row[f"{idx}_overlap"] = ok
        rows.append(row)
    return {"agree": bool(agree), "rows": rows, "runs": int(len(y))}


if __name__ == "__main__":
    res = main(int(sys.argv[1]) if len(sys.argv) > 1 else 256)
    print(f"{res['runs']} start-ups; {METRIC}: SALib S1/ST [95 %] against torsim sensitivity")
    for r in res["rows"]:
        print(f"  {r['input']:<38} S1 {r['S1']}  torsim {r['torsim_S1']}   "
              f"ST {r['ST']}  torsim {r['torsim_ST']}")
    print("agree within the intervals" if res["agree"] else "DISAGREE")
    sys.exit(0 if res["agree"] else 1)
