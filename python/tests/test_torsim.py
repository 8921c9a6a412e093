"""Tests of the torsim Python package (run by `.ci/run` with pytest after `cargo test`).

The package is thin over the Rust library, so most references here are the library's own
other front end, the `torsim` command line (`python -m torsim`, the same code in-process, and
the binary): a number must cross the Python boundary unchanged. The study / evaluate identity
is bit for bit on the CPU backend; the SALib example (examples/python) is checked against
`torsim sensitivity`'s independent estimators and intervals.
"""

import _thread
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import torsim

ROOT = Path(__file__).resolve().parents[2]
PRESET_FILE = ROOT / "scenarios" / "paper-fig15.toml"


def cli_json(*args):
    """`python -m torsim ARGS --json` in a subprocess, parsed."""
    out = subprocess.run(
        [sys.executable, "-m", "torsim", *args, "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout)


def test_presets_list_the_cli_scenarios():
    names = [n for n, _ in torsim.presets()]
    assert "paper-fig15" in names and "paper-fig15-study" in names
    cli = cli_json("scenarios")
    assert [s["name"] for s in cli["scenarios"]] == names


def test_simulate_equals_the_cli_and_every_scenario_form():
    ref = cli_json("simulate", "paper-fig15")
    got = torsim.simulate("paper-fig15")
    assert got == ref
    assert got["status"] == "ok"
    assert set(got) == {"scenario", "metrics", "elements", "rings", "status", "solver"}
    # A path, the TOML text, and the dict form give the same start-up.
    assert torsim.simulate(PRESET_FILE)["metrics"] == got["metrics"]
    assert torsim.simulate(PRESET_FILE.read_text())["metrics"] == got["metrics"]
    d = torsim.scenario("paper-fig15")
    assert d["name"] == "paper-fig15"
    assert torsim.simulate(d)["metrics"] == got["metrics"]


def test_trace_is_the_recorded_history():
    r = torsim.simulate("paper-fig15")
    t = torsim.trace("paper-fig15", dt_s=1e-9)  # every step
    assert t.num_rows == r["solver"]["steps"] + 1
    assert t.column_names[0] == "time_s"
    meta = json.loads(t.schema.metadata[b"torsim.result"])
    assert meta["metrics"] == r["metrics"]
    # The largest coupling torque of the steps is the metric's, which also takes the
    # in-step peak of the cubic interpolant: at most the metric, within 0.5 % of it.
    tq = np.abs(t.column("coupling_torque_pct").to_numpy(zero_copy_only=False))
    peak = r["metrics"]["max_coupling_torque_pct"]
    assert tq.max() <= peak * (1 + 1e-12)
    assert tq.max() >= peak * 0.995
    # Decimated: a row every 10 ms (20 steps of 0.5 ms) and the last one.
    t10 = torsim.trace("paper-fig15", dt_s=0.01)
    dt = np.diff(t10.column("time_s").to_numpy())
    assert np.allclose(dt[:-1], 0.01, rtol=1e-9)


def test_modes_equal_the_cli():
    m = torsim.modes("paper-fig15")
    assert m == cli_json("modes", "paper-fig15")
    assert m["natural_frequencies_hz"][0] == pytest.approx(0.0, abs=1e-6)
    assert len(m["separation"]) >= 1


def test_campbell_equals_the_cli(tmp_path):
    toml = (
        'name = "lci"\n[coupling]\nrubber = "linear"\nrubber_stiffness_nm_per_rad = 0.47e6\n'
        '[absorber]\nplacement = "none"\n[drive]\nkind = "lci"\npulses_rectifier = 6\n'
        "pulses_inverter = 6\nspeed_min_rpm = 1000.0\nspeed_max_rpm = 1800.0\n"
        '[[drive.component]]\nname = "6fs-6fm"\nrule = "lci"\nk = 1\nm = 1\nsign = -1\n'
        "amplitude_pct = 1.0\n"
    )
    path = tmp_path / "lci.toml"
    path.write_text(toml)
    c = torsim.campbell(toml)
    assert c == cli_json("campbell", str(path))
    # |300 - 6 f_m| = f_n with f_m = n / 30 (4 poles): n = 5 (300 -+ f_n), both in the range.
    f_n = c["campbell"]["modes"][0][1]
    speeds = [x["speed_rpm"] for x in c["campbell"]["crossings"]]
    assert speeds == pytest.approx([5 * (300 - f_n), 5 * (300 + f_n)], rel=1e-12)
    assert c["campbell"]["pass"] is False
    with pytest.raises(torsim.ScenarioError, match="drive"):
        torsim.campbell("paper-fig15")
    v = torsim.vibratory(toml, points=21)
    assert v == cli_json("vibratory", str(path), "--points", "21")
    # The coupling's worst amplitude is the largest of its grid values refined between the
    # grid speeds either side of it: at least the grid's, within one grid cell (40 rpm) of a
    # grid speed that attains it (the two crossings, 1440 and 1560 rpm on this grid, tie:
    # both give |300 - 6 f_m| = 12 Hz).
    e = v["steady"]["element_summary"][0]
    top = max(p["element_sum_nm"][0] for p in v["steady"]["points"])
    at = [p["speed_rpm"] for p in v["steady"]["points"] if p["element_sum_nm"][0] == top]
    assert e["worst_sum_nm"] >= top
    assert min(abs(e["worst_speed_rpm"] - n) for n in at) <= 40.0
    with pytest.raises(torsim.ScenarioError, match="points"):
        torsim.vibratory(toml, points=1)


def test_motor_equals_the_cli():
    toml = (
        'name = "sm"\n[motor]\nmodel = "synchronous"\nrated_apparent_power_va = 2.6e6\n'
        "rated_voltage_v = 6600.0\nx_d = 1.8\nx_q = 1.2\nx_l = 0.15\nx_d_t = 0.3\n"
        "x_d_st = 0.2\nx_q_st = 0.25\nT_d0_t_s = 5.0\nT_d0_st_s = 0.03\nT_q0_st_s = 0.05\n"
        "r_s = 0.005\n"
    )
    m = torsim.motor(toml)
    path = os.path.join(tempfile.mkdtemp(), "sm.toml")
    with open(path, "w") as f:
        f.write(toml)
    assert m == cli_json("motor", path)
    assert m["model"] == "synchronous" and len(m["points"]) == 100
    # The curves model alone: no windings, the Table 1 curves.
    c = torsim.motor("paper-fig15")
    assert c["windings"] is None and c["points"][0]["curves_average_pct"] == pytest.approx(30.0)
    with pytest.raises(torsim.ScenarioError, match="motor.x_d_t"):
        torsim.motor(toml.replace("x_d_t = 0.3", "x_d_t = 0.1"))


def test_frf_equals_the_cli():
    f = torsim.frf("paper-fig15", f_max_hz=20.0)
    assert f == cli_json("frf", "paper-fig15", "--f-max-hz", "20")
    # 0.5 .. 20 Hz by 0.05 Hz: 391 points; the coupling peak is one of them.
    assert len(f["points"]) == 391
    peak = f["peaks"]["coupling_twist"]
    assert peak["deg_per_pu"] == max(p["coupling_twist_deg_per_pu"] for p in f["points"])
    with pytest.raises(torsim.ScenarioError, match="df_hz"):
        torsim.frf("paper-fig15", df_hz=0.0)


def test_crosscheck_equals_the_cli():
    args = dict(samples=3, jitter=0.05, seed=7, backend="cpu-f32")
    got = torsim.crosscheck("paper-fig15", **args)
    ref = cli_json(
        "crosscheck", "paper-fig15", "--samples", "3", "--jitter", "0.05", "--seed", "7",
        "--backend", "cpu-f32",
    )
    # The same numbers; only the wall times differ.
    for d in (got, ref):
        d.pop("wall_s")
    assert got.pop("notice").startswith("CPU f32")
    assert got == ref
    assert got["report"]["pass"] is True
    with pytest.raises(torsim.ScenarioError, match="backend"):
        torsim.crosscheck("paper-fig15", samples=1, backend="tpu")


def test_mistuning_equals_the_cli(tmp_path):
    args = dict(k_points=2, c_points=2, samples_per_cell=2, backend="cpu")
    got = torsim.mistuning("paper-fig15", tmp_path / "py", **args)
    ref = cli_json(
        "mistuning", "paper-fig15", "--out", str(tmp_path / "cli"), "--k-points", "2",
        "--c-points", "2", "--samples-per-cell", "2", "--backend", "cpu",
    )
    for d in (got, ref):
        d.pop("wall_s")
    assert got == ref
    assert (tmp_path / "py" / "mistuning.png").exists()
    assert got["stiffness_scales"] == [0.7, 1.3]


def test_fleet_equals_the_cli(tmp_path):
    csv = tmp_path / "fleet.csv"
    csv.write_text(
        "unit_id,scenario,coupling_rating_pct,samples,simulation.dt_s\n"
        "007,paper-fig15,150,2,1e-3\n"
        "U2,paper-fig09,10,2,1e-3\n"
    )
    got = torsim.fleet(csv, tmp_path / "py", backend="cpu")
    ref = cli_json("fleet", str(csv), "--out", str(tmp_path / "cli"), "--backend", "cpu")
    for d in (got, ref):
        d.pop("wall_s")
        d.pop("out")
    assert got == ref
    assert [u["unit_id"] for u in got["units"]] == ["U2", "007"]
    back = torsim.read_fleet(tmp_path / "py")
    assert sorted(back.column("unit_id").to_pylist()) == ["007", "U2"]


def design(n=6, seed=3):
    rng = np.random.default_rng(seed)
    return {
        "unit": np.array([f"K-{i:03d}" for i in range(n)]),
        "coupling.rubber_stiffness_scale": rng.uniform(0.85, 1.15, n),
        "weight": rng.uniform(0, 1, n),
        "coupling.dynamic_magnifier": rng.uniform(2.0, 3.0, n),
        "batch": np.arange(n, dtype=np.int64) + 10,
    }


def test_evaluate_on_pandas_polars_pyarrow_and_dict_gives_identical_tables():
    import pandas as pd
    import polars as pl

    d = design()
    tables = {
        "dict": torsim.evaluate("paper-fig15", d, backend="cpu"),
        "pandas": torsim.evaluate("paper-fig15", pd.DataFrame(d), backend="cpu"),
        "polars": torsim.evaluate("paper-fig15", pl.DataFrame(d), backend="cpu"),
        "pyarrow": torsim.evaluate("paper-fig15", pa.table(d), backend="cpu"),
    }
    ref = tables["dict"].replace_schema_metadata(None)
    for name, t in tables.items():
        assert t.replace_schema_metadata(None).equals(ref), name
    t = tables["dict"]
    # The inputs first, in their order and unchanged; every output column after them.
    assert t.column_names[:5] == list(d)
    for k, v in d.items():
        assert t.column(k).to_pylist() == v.tolist(), k
    assert "max_coupling_torque_pct" in t.column_names and "status" in t.column_names
    report = json.loads(t.schema.metadata[b"torsim.report"])
    assert report["rows"] == 6 and report["ok"] == 6
    assert report["keys"] == ["coupling.rubber_stiffness_scale", "coupling.dynamic_magnifier"]
    # Each row is its own start-up: row 4 against simulate() of that scenario with the ring
    # frozen at the nominal design (the ring as built, as evaluate and a study do).
    base = torsim.scenario("paper-fig15", frozen=True)
    base["coupling"]["rubber_stiffness_scale"] = float(d["coupling.rubber_stiffness_scale"][4])
    base["coupling"]["dynamic_magnifier"] = float(d["coupling.dynamic_magnifier"][4])
    one = torsim.simulate(base)
    # To rounding (1e-12 relative): the frozen scenario's dict and the design applied to the
    # preset build the same start-up by two routes, which agreed bit for bit before
    # this session (CI at 08cad27) and differ by 5e-16 relative at a06b838 (the batch equals the scalar path
    # bit for bit on these rows, so the routes' parameters differ in their last bits).
    got = t.column("max_coupling_torque_pct")[4].as_py()
    want = one["metrics"]["max_coupling_torque_pct"]
    assert abs(got - want) <= 1e-12 * abs(want), (got, want)


def test_evaluate_equals_study_on_its_own_sample_values(tmp_path):
    res = torsim.study("paper-fig15-study", tmp_path / "s", samples=48, backend="cpu", progress=False)
    assert set(res["files"]) == {"samples.parquet", "summary.parquet", "exceedance.parquet", "manifest.json"}
    samples = torsim.read_samples(tmp_path / "s")
    keys = [c for c in samples.column_names if "." in c]
    assert keys == [i["key"] for i in res["manifest"]["inputs"]] + [
        a[0] for i in res["manifest"]["inputs"] for a in i["also"]
    ]
    out = torsim.evaluate(
        "paper-fig15-study", samples.select(["sample_index", *keys]), backend="cpu", chunk=20
    )
    # Same rows, same columns, bit for bit (pyarrow's equality compares the float bits' values).
    assert out.column_names == samples.column_names
    assert out.replace_schema_metadata(None).equals(samples.replace_schema_metadata(None))
    # The readers.
    pl_samples = torsim.read_samples(tmp_path / "s", as_="polars")
    assert pl_samples.height == 48
    ex = torsim.read_exceedance(tmp_path / "s", as_="pandas")
    assert list(ex["limit_name"]) == [e["limit"] for e in res["exceedance"]]
    assert torsim.read_summary(tmp_path / "s").num_rows > 10
    assert torsim.read_manifest(tmp_path / "s")["rows"] == 48
    # Resuming the finished study checks it and runs nothing.
    again = torsim.study("paper-fig15-study", tmp_path / "s", samples=48, backend="cpu", resume=True)
    assert again["already_complete"] and again["exceedance"] == res["exceedance"]


def test_bad_inputs_raise_scenario_error_naming_the_key():
    d = design()
    d["train.motor_inertia_kgm2"] = np.full(6, 3000.0)
    d["train.motor_inertia_kgm2"][2] = -1.0
    with pytest.raises(torsim.ScenarioError) as e:
        torsim.evaluate("paper-fig15", d, backend="cpu")
    assert isinstance(e.value, ValueError)
    assert e.value.key == "inputs row 2 column train.motor_inertia_kgm2"
    assert e.value.value == "-1" and "> 0" in e.value.allowed
    with pytest.raises(torsim.ScenarioError) as e:
        torsim.evaluate("paper-fig15", {"train.motor_inertia_kgmm2": [3000.0]})
    assert e.value.key == "inputs column train.motor_inertia_kgmm2"
    with pytest.raises(torsim.ScenarioError) as e:
        torsim.evaluate("paper-fig15", {"coupling.rubber_stiffness_scale": [1.0, float("nan")]})
    assert e.value.key == "inputs row 1 column coupling.rubber_stiffness_scale"
    with pytest.raises(torsim.ScenarioError) as e:
        torsim.simulate("[train]\nmotor_inertia_kgm2 = 0.0\n")
    assert e.value.key == "train.motor_inertia_kgm2" and e.value.value == "0"
    with pytest.raises(torsim.ScenarioError) as e:
        torsim.simulate({"name": "x", "train": {"motor_inertia_kgmm2": 3000.0}})
    assert "motor_inertia_kgmm2" in str(e.value)
    with pytest.raises(torsim.ScenarioError):
        torsim.simulate("no-such-preset")
    with pytest.raises(torsim.ScenarioError) as e:
        torsim.evaluate("paper-fig15", design(), backend="quantum")
    assert e.value.key == "backend"
    with pytest.raises(TypeError):
        torsim.evaluate("paper-fig15", [1, 2, 3])


def test_a_failed_start_up_keeps_its_row():
    # A motor of 1e-6 kg m^2 on Fig. 17's non-linear rubber overflows in its first steps: a
    # valid input whose integration fails. Under Newmark: the preset's explicit step refuses
    # that train as an input (its 130 kHz mode).
    sc = torsim.scenario("paper-fig17")
    sc["simulation"]["integrator"] = "newmark"
    sc["simulation"]["dt_s"] = 5e-4
    j1 = sc["train"]["motor_inertia_kgm2"]
    d = {"id": ["a", "b", "c"], "train.motor_inertia_kgm2": [j1, 1e-6, j1]}
    t = torsim.evaluate(sc, d, backend="cpu")
    assert t.column("status").to_pylist() == ["ok", "non_finite", "ok"]
    assert t.column("id").to_pylist() == ["a", "b", "c"]
    assert t.column("steps")[1].as_py() is not None  # its statistics stay (0 accepted steps)
    d = {"train.motor_inertia_kgm2": [3000.0, -1.0]}
    t = torsim.evaluate("paper-fig15", d, backend="cpu", keep_invalid=True)
    assert t.column("status").to_pylist() == ["ok", "invalid_input"]
    assert t.column("max_coupling_torque_pct")[1].as_py() is None


def test_evaluate_releases_the_gil_and_stops_on_keyboard_interrupt():
    n = 40000  # about 160 s on two cores: far longer than the interrupt's delay
    d = {"coupling.rubber_stiffness_scale": np.linspace(0.9, 1.1, n)}
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.01)

    counter = threading.Thread(target=count)
    counter.start()
    # interrupt_main does nothing where SIGINT is not Python's (a process started in the
    # background by a shell without job control inherits it ignored): Python's own handler
    # for the test's duration.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(2.0, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            torsim.evaluate("paper-fig15", d, backend="cpu", progress=False)
    finally:
        stop.set()
        counter.join()
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    # How soon it stops (one work unit: a CPU chunk of 2048 start-ups) is measured by
    # python/benches/interrupt_latency.py, not asserted here.
    # The other Python thread ran while the batch held no GIL.
    assert len(ticks) > 50, len(ticks)


def test_python_dash_m_runs_the_cli(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "torsim", "simulate", "paper-fig15", "--json"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0
    bad = subprocess.run(
        [sys.executable, "-m", "torsim", "simulate", "no-such-preset"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "unknown scenario" in bad.stderr


def test_salib_example_agrees_with_torsim_sensitivity(tmp_path):
    sys.path.insert(0, str(ROOT / "examples" / "python"))
    import salib_sobol

    result = salib_sobol.main(n=256, out=tmp_path)
    assert result["agree"], result["rows"]


def test_importance_sampling_example_agrees_with_subset_simulation(tmp_path):
    sys.path.insert(0, str(ROOT / "examples" / "python"))
    import importance_sampling

    result = importance_sampling.main(out=tmp_path)
    assert result["agree"], result


def test_dask_example_merges_shards_into_the_single_process_study(tmp_path):
    """Four shards over a two-worker Dask LocalCluster, merged: every table equal to the one
    process's study (CPU f64, bit for bit), the manifests' scenario hash, seed, sampler and
    sample count the same."""
    sys.path.insert(0, str(ROOT / "examples" / "python"))
    import dask_study

    result = dask_study.main(samples=48, shards=4, out=tmp_path)
    assert result["equal"], result
    assert result["tables"]["samples.parquet"]["rows"] == 48
    assert sorted(result["shards"]) == ["0/4", "1/4", "2/4", "3/4"]
    assert result["worker_pids"] and result["driver_pid"] not in result["worker_pids"]


def test_merge_refuses_an_incomplete_set_of_shards(tmp_path):
    """Shards 0 and 2 of 3 (1 missing): the merge names what is missing and writes nothing."""
    for i in (0, 2):
        torsim.study(
            "paper-fig15-study", tmp_path / str(i), samples=9, backend="cpu",
            shard=f"{i}/3", progress=False,
        )
    with pytest.raises(torsim.ScenarioError) as e:
        torsim.merge([tmp_path / "0", tmp_path / "2"], tmp_path / "out")
    assert e.value.key == "merge" and "[0, 2]" in e.value.value
    assert "0..3 exactly once" in e.value.allowed
    assert not (tmp_path / "out" / "samples.parquet").exists()
    with pytest.raises(torsim.ScenarioError) as e:
        torsim.study_sharded("paper-fig15-study", tmp_path / "none", 0, None)
    assert e.value.key == "shards"
