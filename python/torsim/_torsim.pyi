"""Type stubs of ``torsim._torsim``, the Rust half of the package (see ``torsim``)."""

from typing import Dict, List, Optional, Tuple

__version__: str

class ScenarioError(ValueError):
    """A scenario or input value torsim refuses (the CLI's exit status 2)."""

    key: Optional[str]
    """The dotted scenario key, or the input's row and column (None for a parse error)."""
    value: Optional[str]
    """The refused value as written."""
    allowed: Optional[str]
    """The allowed range or set."""

class TorsimError(RuntimeError):
    """A run-time failure (numerical, GPU)."""

def presets() -> List[Tuple[str, str]]: ...
def scenario(scenario: str, kind: str, frozen: bool) -> str: ...
def study_inputs(scenario: str, kind: str) -> str: ...
def simulate(scenario: str, kind: str) -> str: ...
def trace(scenario: str, kind: str, dt_s: float) -> Tuple[bytes, str]: ...
def modes(scenario: str, kind: str) -> str: ...
def motor(scenario: str, kind: str) -> str: ...
def frf(
    scenario: str, kind: str, f_min_hz: float, f_max_hz: Optional[float], df_hz: float
) -> str: ...
def mistuning(
    scenario: str,
    kind: str,
    out: str,
    k_range: Tuple[float, float],
    k_points: int,
    c_range: Tuple[float, float],
    c_points: int,
    samples_per_cell: int,
    rings: str,
    coupling_limit_pct: Optional[float],
    pp_limit_deg: Optional[float],
    backend: str,
    precision: str,
) -> Tuple[str, List[str]]: ...
def fleet(file: str, out: str, backend: str, precision: str) -> str: ...
def folder_files() -> Dict[str, str]: ...
def crosscheck(
    scenario: str,
    kind: str,
    samples: int,
    jitter: float,
    seed: int,
    backend: str,
    precision: str,
    against: str,
) -> str: ...
def evaluate(
    scenario: str,
    kind: str,
    inputs: bytes,
    backend: str,
    precision: str,
    chunk: int,
    keep_invalid: bool,
    progress: bool,
) -> Tuple[bytes, str]: ...
def study(
    scenario: str,
    kind: str,
    out: str,
    samples: Optional[int],
    backend: str,
    precision: str,
    chunk: int,
    resume: bool,
    shard: Optional[str],
    progress: bool,
) -> str: ...
def merge(dirs: List[str], out: str, chunk: int) -> str: ...
def cli(argv: List[str]) -> int: ...
