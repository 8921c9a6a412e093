#!/usr/bin/env bash
# The test command of the README (and of CI, through .ci/run): the Rust tests of both crates,
# then the Python package built as a wheel into a virtual environment and its tests with pytest.
#
#   bash scripts/test.sh            # everything
#   TORSIM_SKIP_PYTHON=1 bash scripts/test.sh   # the Rust tests only
#
# The virtual environment is target/py-venv (made on first use; PyPI packages: maturin,
# pytest, numpy, scipy, pyarrow, pandas, polars, SALib, dask, distributed). The wheel is built with the same
# release profile and target folder as `cargo test --release` and resolves the same features
# (Cargo.toml's build-dependency pins), so it reuses that build: it compiles pyo3 and the
# extension only.
set -euo pipefail
cd "$(dirname "$0")/.."

# The workspace's default members: the application (tests/it, the binary), the engine and its
# test package (engine/tests, the binary `engine`): every target with `test = true`, which is
# the two integration binaries (no library or binary has unit tests: a unit-test harness
# compiles its crate a second time), then the doc tests. The
# examples are profiling tools that `cargo clippy --all-targets` (.ci/run) already compiles in
# check mode; building them here in the release profile would cost minutes (each instantiates
# the integrator with its own observers).
cargo test --release --tests
cargo test --release --doc

if [ "${TORSIM_SKIP_PYTHON:-0}" = 1 ]; then
    echo "TORSIM_SKIP_PYTHON=1: Python tests skipped"
    exit 0
fi
python="${PYTHON:-python3}"
venv="${TORSIM_VENV:-target/py-venv}"
if [ ! -x "$venv/bin/python" ]; then
    "$python" -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check \
    "maturin>=1.9.4,<2" pytest numpy scipy pyarrow pandas polars SALib dask distributed
rm -rf target/wheels
# The wheel's build must reuse the Rust tests' (see above): a shared dependency resolved with
# other features compiles the engine and the library again, minutes of CI. Fail loudly then.
"$venv/bin/maturin" build --release -m python/Cargo.toml --out target/wheels 2>&1 | tee target/maturin.log
if grep -q "Compiling torsim-engine " target/maturin.log; then
    echo "error: the Python wheel's build compiled torsim-engine again: a dependency shared with" >&2
    echo "the test build resolves other features (compare cargo tree -e features -p torsim-python" >&2
    echo "with --workspace, and pin the feature in Cargo.toml)" >&2
    exit 1
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check --force-reinstall --no-deps target/wheels/torsim-*.whl
"$venv/bin/python" -m pytest -v python/tests
