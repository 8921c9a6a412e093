"""A rare exceedance by importance sampling written in plain NumPy around torsim.evaluate,
checked against torsim's own subset simulation (`torsim reliability`).

The event: the start-up peak coupling torque of paper-fig15-study above 140 % of rated
torque (T_Kmax of the study's illustrative coupling is 140.4 %), of the order of 1e-4 per
start: crude Monte-Carlo would need some 400,000 start-ups for a CoV of 0.1.

The inputs' standard normal space is the one torsim's reliability uses: independent standard
normals z, one per `[[study.vary]]` entry; the study's rank correlation (Gaussian copula,
Pearson r = 2 sin(pi rho_s / 6)) couples the correlated entries through the Cholesky factor,
u = Phi(L z); each entry's value is its distribution's quantile at u (scipy), and each `also`
key moves by the entry's factor. Importance sampling by the cross-entropy method: a pilot
sample from N(0, I), the proposal N(mu, I) moved to the weighted mean of the samples above an
intermediate threshold (two steps), then N samples from the final proposal with weights
phi(z) / phi(z - mu) = exp(-mu.z + |mu|^2 / 2). The estimate's CoV is the sample CoV of the
weighted indicators / sqrt(N); its 95 % interval is +-1.96 standard errors.

Run: python examples/python/importance_sampling.py
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy import stats

import torsim

SCENARIO = "paper-fig15-study"
METRIC = "max_coupling_torque_pct"
THRESHOLD = 140.0


def space(scenario):
    """The map z -> the design columns of evaluate, as torsim's reliability builds it."""
    inputs = torsim.study_inputs(scenario)
    keys = [i["key"] for i in inputs]
    correlate = torsim.scenario(scenario).get("study", {}).get("correlate", [])
    dims = sorted({keys.index(k) for c in correlate for k in c["keys"]})
    r = np.eye(len(dims))
    for c in correlate:
        a, b = (dims.index(keys.index(k)) for k in c["keys"])
        r[a, b] = r[b, a] = 2.0 * math.sin(math.pi * c["rank"] / 6.0)
    chol = np.linalg.cholesky(r) if dims else None

    def quantile(d, u):
        if d["dist"] == "uniform":
            return d["lo"] + u * (d["hi"] - d["lo"])
        if d["dist"] == "truncnormal":
            a, b = (d["lo"] - d["mean"]) / d["sd"], (d["hi"] - d["mean"]) / d["sd"]
            return stats.truncnorm.ppf(u, a, b, loc=d["mean"], scale=d["sd"])
        if d["dist"] == "normal":
            return d["mean"] + d["sd"] * stats.norm.ppf(u)
        if d["dist"] == "lognormal":
            return np.exp(d["mu_ln"] + d["sigma_ln"] * stats.norm.ppf(u))
        raise ValueError(f"{d['dist']}: not in this example")

    def columns(z):
        u = stats.norm.cdf(z)
        if dims:
            u[:, dims] = stats.norm.cdf(z[:, dims] @ chol.T)
        cols = {}
        for j, i in enumerate(inputs):
            cols[i["key"]] = quantile(i["dist"], u[:, j])
        for j, i in enumerate(inputs):
            for key, nominal in i["also"]:
                cols[key] = nominal * (cols[i["key"]] / i["nominal"])
        return cols

    return len(inputs), columns


def response(columns, z):
    t = torsim.evaluate(SCENARIO, columns(z), backend="cpu", progress=False)
    y = t.column(METRIC).to_numpy(zero_copy_only=False).astype(float)
    ok = np.array(t.column("status").to_pylist()) == "ok"
    return np.where(ok, y, np.nan)


def importance_sampling(n_pilot=1000, n_final=2000, rho=0.1, seed=5):
    k, columns = space(SCENARIO)
    rng = np.random.default_rng(seed)
    mu = np.zeros(k)
    runs = 0
    # Cross-entropy steps: move the proposal to the weighted mean of the top rho fraction,
    # until the intermediate threshold reaches the limit (at most three steps).
    for _ in range(3):
        z = mu + rng.standard_normal((n_pilot, k))
        y = response(columns, z)
        runs += n_pilot
        level = min(THRESHOLD, np.nanquantile(y, 1.0 - rho))
        w = np.exp(-z @ mu + mu @ mu / 2.0)
        top = np.nan_to_num(y, nan=-np.inf) >= level
        mu = (w[top, None] * z[top]).sum(axis=0) / w[top].sum()
        if level >= THRESHOLD:
            break
    z = mu + rng.standard_normal((n_final, k))
    y = response(columns, z)
    runs += n_final
    w = np.exp(-z @ mu + mu @ mu / 2.0)
    h = np.where(np.nan_to_num(y, nan=-np.inf) > THRESHOLD, w, 0.0)
    p = h.mean()
    se = h.std(ddof=1) / math.sqrt(n_final)
    return {
        "p": float(p),
        "cov": float(se / p) if p > 0 else float("inf"),
        "ci95": [float(max(p - 1.96 * se, 0.0)), float(p + 1.96 * se)],
        "runs": runs,
        "shift_sd": float(np.linalg.norm(mu)),
    }


def subset_simulation(out):
    res = subprocess.run(
        [sys.executable, "-m", "torsim", "reliability", SCENARIO,
         "--limit", f"{METRIC}>{THRESHOLD}", "--backend", "cpu", "--out", str(out), "--json"],
        check=True,
        capture_output=True,
        text=True,
    )
    s = json.loads(res.stdout)
    return {"p": s["p_f"], "cov": s["cov"], "ci95": s["ci95"]}


def main(out=None):
    out = Path(out or tempfile.mkdtemp(prefix="torsim-is-"))
    is_ = importance_sampling()
    ss = subset_simulation(out / "subset")
    agree = is_["ci95"][0] <= ss["ci95"][1] and ss["ci95"][0] <= is_["ci95"][1]
    return {"importance_sampling": is_, "subset_simulation": ss, "agree": bool(agree)}


if __name__ == "__main__":
    r = main()
    i, s = r["importance_sampling"], r["subset_simulation"]
    print(f"P({METRIC} > {THRESHOLD}) per start")
    print(f"  importance sampling: {i['p']:.3e} (CoV {i['cov']:.2f}, 95 % {i['ci95'][0]:.3e} to "
          f"{i['ci95'][1]:.3e}; {i['runs']} start-ups, proposal shifted {i['shift_sd']:.2f} sd)")
    print(f"  subset simulation:   {s['p']:.3e} (CoV {s['cov']:.2f}, 95 % {s['ci95'][0]:.3e} to "
          f"{s['ci95'][1]:.3e})")
    print("agree within the intervals" if r["agree"] else "DISAGREE")
    sys.exit(0 if r["agree"] else 1)
