"""Benchmark: how soon a Ctrl-C stops a running batch (`torsim.evaluate`).

A batch of N start-ups (paper-fig15, about 4 ms each on two cores) is interrupted after
`delay` seconds with `_thread.interrupt_main` (what Ctrl-C does); the figure is the time from
the interrupt to the `KeyboardInterrupt` in Python: one work unit at most (a CPU chunk of
2048 start-ups, a GPU dispatch) plus the 20 ms signal poll. The test suite checks that the
interrupt stops the batch and that the GIL is free meanwhile; the latency lives here, not in
a timed test.

Run (after building the wheel into the venv, see scripts/test.sh):
    target/py-venv/bin/python python/benches/interrupt_latency.py [N] [backend] [delay_s]
"""

from __future__ import annotations

import _thread
import json
import sys
import threading
import time

import numpy as np

import torsim


def main(n: int, backend: str, delay: float) -> dict:
    d = {"coupling.rubber_stiffness_scale": np.linspace(0.9, 1.1, n)}
    fired = {}

    def interrupt():
        fired["t"] = time.perf_counter()
        _thread.interrupt_main()

    timer = threading.Timer(delay, interrupt)
    t0 = time.perf_counter()
    timer.start()
    try:
        torsim.evaluate("paper-fig15", d, backend=backend, progress=False)
        stopped = False
    except KeyboardInterrupt:
        stopped = True
    t1 = time.perf_counter()
    timer.cancel()
    return {
        "rows": n,
        "backend": backend,
        "interrupted_after_s": round(fired.get("t", t1) - t0, 3),
        "stopped_by_interrupt": stopped,
        "latency_s": round(t1 - fired["t"], 3) if "t" in fired else None,
        "wall_s": round(t1 - t0, 3),
    }


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 40_000
    backend = sys.argv[2] if len(sys.argv) > 2 else "cpu"
    delay = float(sys.argv[3]) if len(sys.argv) > 3 else 2.0
    print(json.dumps(main(n, backend, delay), indent=2))
