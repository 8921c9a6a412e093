"""torsim: start-up torsional vibration of synchronous-motor-driven compressors with tuned
absorbers (Al-Bedoor, Moustafa and Al-Hussain 1999), from Python.

The package is a thin layer over the torsim Rust library (the same code as the ``torsim``
command line): a scenario goes in, SI results come out.

- :func:`simulate` one start-up, :func:`trace` its time history, :func:`modes` the linear
  analysis (natural frequencies, absorber design, API 617 separation);
- :func:`evaluate` one start-up per row of *your* design (a SALib Saltelli matrix, an
  OpenTURNS sample, a DOE from a spreadsheet): the columns named by dotted scenario keys set
  the scenario, every other column is carried through; the result has every metric column of
  a study's ``samples.parquet``, in input order;
- :func:`study` a Monte-Carlo study from the scenario's ``[study]`` section, and
  :func:`read_samples`, :func:`read_summary`, :func:`read_exceedance`,
  :func:`read_manifest` to open what it wrote;
- :func:`study_sharded` the same study spread over the workers of any executor (a Dask
  ``distributed.Client``, a ``concurrent.futures`` pool), one shard each by the study's own
  sample indices, and :func:`merge` the shards into the files a single run writes.

A ``scenario`` is a preset name (see :func:`presets`), a path to a scenario TOML file, the
TOML text itself, or a ``dict`` of the same keys. Bad input raises :class:`ScenarioError`
(a ``ValueError``) with ``key``, ``value`` and ``allowed`` attributes, as the CLI names them.
"""

from __future__ import annotations

import json
import warnings
import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import pyarrow as pa
import pyarrow.parquet as pq

from . import _torsim
from ._torsim import ScenarioError, TorsimError

__version__: str = _torsim.__version__

__all__ = [
    "ScenarioError",
    "TorsimError",
    "presets",
    "scenario",
    "study_inputs",
    "simulate",
    "trace",
    "modes",
    "campbell",
    "vibratory",
    "frf",
    "crosscheck",
    "mistuning",
    "fleet",
    "evaluate",
    "study",
    "merge",
    "study_sharded",
    "read_samples",
    "read_summary",
    "read_exceedance",
    "read_manifest",
    "read_fleet",
    "main",
]

ScenarioLike = Union[str, "os.PathLike[str]", Mapping[str, Any]]

def _scenario(scenario: ScenarioLike) -> Tuple[str, str]:
    """The scenario as the Rust side takes it: ``(text, kind)``."""
    if isinstance(scenario, Mapping):
        try:
            return json.dumps(scenario, allow_nan=False), "json"
        except (TypeError, ValueError) as e:
            err = ScenarioError(f"scenario dict: not a TOML-representable value ({e})")
            err.key, err.value, err.allowed = "scenario", repr(e), "TOML values (no None, NaN)"
            raise err from None
    if isinstance(scenario, os.PathLike):
        return os.fspath(scenario), "any"
    if isinstance(scenario, str):
        return scenario, "any"
    raise TypeError(
        "scenario must be a preset name, a path, TOML text or a dict, not "
        f"{type(scenario).__name__}"
    )


def presets() -> List[Tuple[str, str]]:
    """The built-in scenarios as ``(name, description)`` pairs."""
    return _torsim.presets()


def scenario(scenario: ScenarioLike, frozen: bool = False) -> Dict[str, Any]:
    """The scenario as a dict in its normalised form (every default filled in): the form
    every function takes back as ``scenario``. ``frozen=True`` gives the scenario every row
    of :func:`evaluate` and every sample of :func:`study` starts from: the absorber rings
    frozen at their nominal design (explicit inertia, stiffness and damping), without
    ``[study]`` and ``[limits]``."""
    text, kind = _scenario(scenario)
    return json.loads(_torsim.scenario(text, kind, bool(frozen)))


def study_inputs(scenario: ScenarioLike) -> List[Dict[str, Any]]:
    """The scenario's ``[[study.vary]]`` entries as the study resolves them: per entry
    ``key``, ``nominal``, ``dist`` (``{"dist": "uniform", "lo": .., "hi": ..}``,
    ``truncnormal`` with ``mean``, ``sd``, ``lo``, ``hi``, ``normal``, ``lognormal`` with
    ``mu_ln``, ``sigma_ln``, ``triangular``), in the key's own units, and ``also`` (the keys
    that move by the same factor, with their nominal values). What a SALib problem or an
    OpenTURNS distribution is built from."""
    text, kind = _scenario(scenario)
    return json.loads(_torsim.study_inputs(text, kind))


def simulate(scenario: ScenarioLike) -> Dict[str, Any]:
    """One start-up from rest to pull-in on the CPU f64 reference path.

    Returns a dict: ``scenario`` (its name), ``metrics`` (SPEC.md section 5 metrics of the
    main coupling: ``max_coupling_torque_pct``, ``max_pp_deflection_deg``, ``fatigue_damage``,
    ...), ``elements`` and ``rings`` (per element and per ring, by name), ``status``
    (``"ok"``, ``"newton_not_converged"``, ``"non_finite"``) and ``solver`` (step control,
    steps, rejected steps, Newton iterations). The same JSON as ``torsim simulate --json``.
    """
    text, kind = _scenario(scenario)
    return json.loads(_torsim.simulate(text, kind))


def trace(scenario: ScenarioLike, dt_s: float = 1e-3) -> pa.Table:
    """One start-up's time history as a ``pyarrow.Table``.

    A row every ``dt_s`` seconds (rounded to whole steps of the scenario's ``dt_s``) and the
    last step; the columns of ``torsim simulate --trace`` (``t_s``, the motor speed, coupling
    deflection and torque, every element's twist and torque, every ring's deflection) in
    output units, null where a column does not apply. The run's result (as :func:`simulate`
    returns it) is in the table's schema metadata under ``torsim.result``.
    """
    text, kind = _scenario(scenario)
    buf, result = _torsim.trace(text, kind, float(dt_s))
    table = pq.read_table(pa.BufferReader(buf))
    return table.replace_schema_metadata({"torsim.result": result})


def modes(scenario: ScenarioLike) -> Dict[str, Any]:
    """The linear analysis (``torsim modes --json``): ``dofs``, ``natural_frequencies_hz``,
    ``mode_shapes`` (by DOF), ``modal_inertia_kgm2``, ``modal_stiffness_nm_per_rad``,
    ``absorber`` (the Kelly design), ``rings``, ``crossing_speeds_pu`` (interference
    diagram) and ``separation`` (API 617, every mode below 2.2 x line frequency)."""
    text, kind = _scenario(scenario)
    return json.loads(_torsim.modes(text, kind))


def campbell(scenario: ScenarioLike) -> Dict[str, Any]:
    """The Campbell diagram of a drive-fed train (``torsim campbell --json``): ``drive`` (the
    resolved ``[drive]``) and ``campbell``: ``modes`` ([index, Hz] below the cut-off),
    ``lines`` (each component's formula and points), ``crossings`` (speed, mode, component,
    whether in the operating range), ``separations`` (each mode's API 617 margin from each
    component over the range, smallest first) and ``pass``."""
    text, kind = _scenario(scenario)
    return json.loads(_torsim.campbell(text, kind))


def vibratory(scenario: ScenarioLike, points: int = 401) -> Dict[str, Any]:
    """The steady vibratory response over a drive's operating range (``torsim vibratory
    --json``): ``drive`` and ``steady``: ``points`` (per speed: each component's frequency
    and amplitude, each element's torque amplitude per component, summed and RSS, each ring's
    deflection), ``element_summary`` (each element's worst against ``T_KW`` and its endurance
    limit), ``ring_summary``, ``worst`` and ``pass``."""
    text, kind = _scenario(scenario)
    return json.loads(_torsim.vibratory(text, kind, points))


def motor(scenario: ScenarioLike) -> Dict[str, Any]:
    """The motor in both its models (``torsim motor --json``): ``model``, ``rated_torque_nm``,
    ``rated_current_a``, ``windings`` (the circuit in SI, the standard parameters where
    given, the field settings), ``circuit_pu``, ``short_circuit`` (classical time
    constants) and ``points``: per speed the windings' mean and twice-slip
    torque [% T_r] and stator current [p.u.] at a locked slip (0 to 0.99 p.u.), beside the curves model's."""
    text, kind = _scenario(scenario)
    return json.loads(_torsim.motor(text, kind))


def frf(
    scenario: ScenarioLike,
    f_min_hz: float = 0.5,
    f_max_hz: Optional[float] = None,
    df_hz: float = 0.05,
) -> Dict[str, Any]:
    """The frequency response to a unit per-unit motor torque (``torsim frf --json``):
    ``peaks`` (``coupling_twist``, ``motor_ring``, ``compressor_ring``: ``frequency_hz`` and
    ``deg_per_pu``, or None) and ``points``, every ``df_hz`` from ``f_min_hz`` to ``f_max_hz``
    (default twice the line frequency)."""
    text, kind = _scenario(scenario)
    return json.loads(_torsim.frf(text, kind, f_min_hz, f_max_hz, df_hz))


def crosscheck(
    scenario: ScenarioLike,
    samples: int = 1000,
    jitter: float = 0.1,
    seed: int = 1,
    backend: str = "gpu",
    precision: str = "f32",
    against: str = "cpu",
) -> Dict[str, Any]:
    """The same jittered samples on ``backend`` and on the CPU f64 reference, compared
    (``torsim crosscheck --json``): ``report`` (per metric: ``max``, ``p999``,
    ``worst_sample``, ``tolerance``, ``pass``; and ``pass``), ``wall_s``, ``adapter``, and
    the backend's ``notice``. ``against="fine"`` compares with the fixed 0.0625 ms reference
    under the accuracy targets."""
    text, kind = _scenario(scenario)
    return json.loads(
        _torsim.crosscheck(text, kind, samples, jitter, seed, backend, precision, against)
    )


def mistuning(
    scenario: ScenarioLike,
    out: Union[str, "os.PathLike[str]"],
    k_range: Tuple[float, float] = (0.7, 1.3),
    k_points: int = 13,
    c_range: Tuple[float, float] = (0.25, 4.0),
    c_points: int = 9,
    samples_per_cell: int = 64,
    rings: str = "all",
    coupling_limit_pct: Optional[float] = None,
    pp_limit_deg: Optional[float] = None,
    backend: str = "auto",
    precision: str = "f32",
) -> Dict[str, Any]:
    """The absorber-mistuning map (``torsim mistuning --json``), written to ``out``
    (``mistuning.parquet``, ``mistuning.json``, ``mistuning.png``): the returned dict is
    ``mistuning.json`` (baseline, design cell, the p95 bands, backend, wall time). Samples
    that did not reach pull-in are reported with ``warnings.warn``."""
    text, kind = _scenario(scenario)
    meta, warns = _torsim.mistuning(
        text, kind, os.fspath(out), tuple(k_range), k_points, tuple(c_range), c_points,
        samples_per_cell, rings, coupling_limit_pct, pp_limit_deg, backend, precision,
    )
    for w in warns:
        warnings.warn(w)
    return json.loads(meta)


def fleet(
    file: Union[str, "os.PathLike[str]"],
    out: Union[str, "os.PathLike[str]"],
    backend: str = "auto",
    precision: str = "f32",
) -> Dict[str, Any]:
    """Fleet risk (``torsim fleet FILE --out OUT --json``): every unit of the fleet file
    (CSV or Parquet) in one batch, ranked, written to ``out/fleet.parquet``; the returned
    dict has ``units`` (ranked rows), ``backend``, ``wall_s``, ``startups`` and
    ``warnings``."""
    return json.loads(_torsim.fleet(os.fspath(file), os.fspath(out), backend, precision))


def _as_table(inputs: Any) -> pa.Table:
    """A pandas or polars DataFrame, a pyarrow Table or RecordBatch, or a mapping of column
    names to arrays, as a ``pyarrow.Table`` (columns in their order)."""
    if isinstance(inputs, pa.Table):
        return inputs
    if isinstance(inputs, pa.RecordBatch):
        return pa.Table.from_batches([inputs])
    mod = type(inputs).__module__.split(".")[0]
    if mod == "polars":
        return inputs.to_arrow()
    if mod == "pandas":
        return pa.Table.from_pandas(inputs, preserve_index=False)
    if isinstance(inputs, Mapping):
        import numpy as np

        return pa.table({str(k): np.asarray(v) for k, v in inputs.items()})
    raise TypeError(
        "inputs must be a pandas or polars DataFrame, a pyarrow Table or a dict of arrays, "
        f"not {type(inputs).__name__}"
    )


def evaluate(
    scenario: ScenarioLike,
    inputs: Any,
    backend: str = "auto",
    *,
    precision: str = "f32",
    chunk: int = 16384,
    keep_invalid: bool = False,
    progress: bool = True,
) -> pa.Table:
    """One start-up per row of a given design; the outputs as a ``pyarrow.Table``.

    ``inputs`` is a pandas or polars DataFrame, a pyarrow Table or a dict of NumPy arrays.
    A column whose name contains a ``.`` is a scenario key (the keys a ``[[study.vary]]``
    entry takes, e.g. ``coupling.rubber_stiffness_scale``,
    ``train.element.hs_shaft.stiffness_nm_per_rad``, ``absorber.motor.stiffness_scale``),
    set to the row's value on the scenario with its absorber rings frozen at the nominal
    design; every other column (an id, a weight) is carried through unchanged.

    The result has the input columns in their order, then every metric column of a study's
    ``samples.parquet`` (``max_coupling_torque_pct``, ``fatigue_damage``, per element
    ``elem_NAME_*`` and per ring ``ring_NAME_*``), ``status``, ``steps``,
    ``rejected_steps``, ``newton_iters_max``, ``nat_freq_K_hz``,
    ``min_separation_margin_pct`` and ``separation_violation``, in input order. Its schema
    metadata ``torsim.report`` holds the run's report (rows ok / failed / invalid, backend,
    timings) as JSON.

    ``backend`` is ``"auto"`` (a GPU adapter when there is one: Vulkan, Metal or DX12; else
    the CPU), ``"cpu"``, ``"cpu-scalar"``, ``"cpu-f32"`` or ``"gpu"``; ``precision`` the
    GPU's float (``"f32"``, or ``"f64"`` where the adapter has it). The batch runs with the
    GIL released; Ctrl-C (``KeyboardInterrupt``) stops it at its next work unit.

    Raises :class:`ScenarioError` naming the row and the column of a bad value (a missing or
    non-finite key value, a row whose scenario does not resolve) before anything runs; with
    ``keep_invalid=True`` such rows are kept with ``status == "invalid_input"`` instead. A row
    whose start-up fails keeps its row with its status.
    """
    text, kind = _scenario(scenario)
    table = _as_table(inputs)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="none")
    buf, report = _torsim.evaluate(
        text,
        kind,
        sink.getvalue().to_pybytes(),
        backend,
        precision,
        int(chunk),
        bool(keep_invalid),
        bool(progress),
    )
    out = pq.read_table(pa.BufferReader(buf))
    return out.replace_schema_metadata({"torsim.report": report})


def _study_files(out: Union[str, "os.PathLike[str]"]) -> Dict[str, str]:
    """The paths of a study folder's files (what :func:`study` and :func:`merge` write)."""
    return {
        name: os.path.join(os.fspath(out), name)
        for name in ("samples.parquet", "summary.parquet", "exceedance.parquet", "manifest.json")
    }


def study(
    scenario: ScenarioLike,
    out: Union[str, "os.PathLike[str]"],
    samples: Optional[int] = None,
    *,
    backend: str = "auto",
    precision: str = "f32",
    chunk: int = 16384,
    resume: bool = False,
    shard: Optional[str] = None,
    progress: bool = True,
) -> Dict[str, Any]:
    """A Monte-Carlo study of the scenario's ``[study]`` section (``torsim study``).

    Writes ``samples.parquet``, ``summary.parquet``, ``exceedance.parquet`` and
    ``manifest.json`` into the folder ``out``; ``samples`` overrides ``study.samples``,
    ``shard="I/N"`` runs one shard, ``resume=True`` continues an interrupted run (or checks a
    finished one). Returns a dict: ``files`` (name to path), ``manifest``, ``exceedance``
    (one dict per limit: probability and its Clopper-Pearson 95 % interval), ``notice``
    (which backend ran it) and ``already_complete``. Open the tables with
    :func:`read_samples`, :func:`read_summary` and :func:`read_exceedance`.
    """
    text, kind = _scenario(scenario)
    res = json.loads(
        _torsim.study(
            text,
            kind,
            os.fspath(out),
            None if samples is None else int(samples),
            backend,
            precision,
            int(chunk),
            bool(resume),
            shard,
            bool(progress),
        )
    )
    res["files"] = _study_files(out)
    return res


def merge(
    shards: Sequence[Union[str, "os.PathLike[str]"]],
    out: Union[str, "os.PathLike[str]"],
    chunk: int = 16384,
) -> Dict[str, Any]:
    """Merges the shard folders of one study (``torsim merge``) into the folder ``out``.

    ``shards`` are the folders that :func:`study` wrote with ``shard="I/N"``, every one of
    ``0/N`` to ``N-1/N`` once, in any order. Their manifests must agree (scenario hash, seed,
    sampler, samples, shard count, backend, precision) and their files must match the hashes
    their manifests record; anything else raises :class:`ScenarioError` naming the folder and
    the key. ``out`` receives the files of a single run (``samples.parquet`` in ``chunk``
    rows per row group, ``summary.parquet``, ``exceedance.parquet``, ``manifest.json``):
    the same rows, bit for bit on the CPU backends, as one process's study. Returns what
    :func:`study` returns.
    """
    res = json.loads(_torsim.merge([os.fspath(d) for d in shards], os.fspath(out), int(chunk)))
    res["files"] = _study_files(out)
    return res


def _shard(text: str, kind: str, out: str, shard: str, samples, backend, precision, chunk):
    """One shard of :func:`study_sharded`, as a worker runs it (no progress bar, resumable)."""
    res = json.loads(
        _torsim.study(
            text, kind, out, samples, backend, precision, int(chunk), True, shard, False
        )
    )
    return {"out": out, "shard": shard, "wall_s": res["manifest"].get("wall_s"), "pid": os.getpid()}


def study_sharded(
    scenario: ScenarioLike,
    out: Union[str, "os.PathLike[str]"],
    shards: int,
    executor: Any,
    samples: Optional[int] = None,
    *,
    shard_dir: Optional[Union[str, "os.PathLike[str]"]] = None,
    backend: str = "cpu",
    precision: str = "f32",
    chunk: int = 16384,
) -> Dict[str, Any]:
    """A Monte-Carlo study spread over ``shards`` shards, run by ``executor``, then merged.

    ``executor`` is anything with ``submit(fn, *args)`` returning futures with ``result()``:
    a Dask ``distributed.Client`` (a ``LocalCluster`` or a real cluster) or a
    ``concurrent.futures.ProcessPoolExecutor``. Shard ``I`` of ``N`` computes the study's
    samples ``[I n / N, (I + 1) n / N)`` by their own indices (the sampler is indexed, not
    sequential), so the merged files equal a single process's study whatever ran each shard.

    - The scenario is resolved here and sent to the workers in its normalised form: a path
      need not exist on the workers, and the manifests' scenario hash is the single run's.
    - Each shard writes into ``shard_dir/I`` (default: ``out`` + ``".shards"``) with
      ``resume=True``: calling this again after a worker died recomputes only the chunks
      that are missing, and a finished shard is checked, not recomputed. The shard folders
      are kept (the merged manifest names them).
    - ``backend`` defaults to ``"cpu"`` (f64; bit-identical merges); ``"auto"`` or ``"gpu"``
      give each worker the adapter it finds, and a merge refuses shards whose backend or
      precision differ.

    Returns :func:`merge`'s dict with ``shards`` added (each shard's folder, ``"I/N"``, wall
    time and the process id of the worker that ran it).
    """
    n = int(shards)
    if n < 1:
        err = ScenarioError(f"invalid scenario value `shards` = {shards}: allowed at least 1")
        err.key, err.value, err.allowed = "shards", repr(shards), "at least 1"
        raise err
    text = _torsim.scenario(*_scenario(scenario), False)
    base = os.fspath(shard_dir) if shard_dir is not None else os.fspath(out) + ".shards"
    os.makedirs(base, exist_ok=True)
    futures = [
        executor.submit(
            _shard,
            text,
            "json",
            os.path.join(base, str(i)),
            f"{i}/{n}",
            None if samples is None else int(samples),
            backend,
            precision,
            int(chunk),
        )
        for i in range(n)
    ]
    done = [f.result() for f in futures]
    res = merge([d["out"] for d in done], out, chunk=chunk)
    res["shards"] = done
    return res


# The file names of torsim's folders, from the library's one schema (torsim::study::folder).
_FILES = _torsim.folder_files()


def _read(out: Union[str, "os.PathLike[str]"], role: str, as_: str, columns: Optional[Sequence[str]]):
    path = os.path.join(os.fspath(out), _FILES[role])
    if as_ == "pyarrow":
        return pq.read_table(path, columns=None if columns is None else list(columns))
    if as_ == "polars":
        import polars as pl

        return pl.read_parquet(path, columns=None if columns is None else list(columns))
    if as_ == "pandas":
        return pq.read_table(path, columns=None if columns is None else list(columns)).to_pandas()
    raise ValueError(f"as_ must be 'pyarrow', 'polars' or 'pandas', not {as_!r}")


def read_samples(out, as_: str = "pyarrow", columns: Optional[Sequence[str]] = None):
    """A study folder's ``samples.parquet`` (one row per start-up) as a pyarrow Table, or a
    polars / pandas DataFrame with ``as_="polars"`` / ``"pandas"``."""
    return _read(out, "samples", as_, columns)


def read_summary(out, as_: str = "pyarrow"):
    """A study folder's ``summary.parquet``: per column, mean, standard deviation, quantiles
    with their 95 % intervals, and the maximum."""
    return _read(out, "summary", as_, None)


def read_exceedance(out, as_: str = "pyarrow"):
    """A study folder's ``exceedance.parquet``: per limit, the exceedances, the count and the
    probability with its Clopper-Pearson 95 % interval."""
    return _read(out, "exceedance", as_, None)


def read_manifest(out) -> Dict[str, Any]:
    """A study folder's ``manifest.json`` (scenario hash, sampler, backend, timings, file
    hashes)."""
    with open(os.path.join(os.fspath(out), _FILES["manifest"]), encoding="utf-8") as f:
        return json.load(f)


def read_fleet(out, as_: str = "pyarrow"):
    """A fleet folder's ``fleet.parquet``: one row per unit, ranked (``torsim fleet``)."""
    return _read(out, "fleet", as_, None)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """The ``torsim`` command line in this process (``python -m torsim ARGS``)."""
    import signal
    import sys

    args = list(sys.argv[1:] if argv is None else argv)
    # The CLI handles its own output and exit status; Ctrl-C ends it as it ends the binary.
    old = signal.signal(signal.SIGINT, signal.SIG_DFL)
    try:
        return int(_torsim.cli(["torsim", *args]))
    finally:
        signal.signal(signal.SIGINT, old)
