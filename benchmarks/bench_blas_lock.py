"""Stacked small matrix products from two threads at once, against one after the other.

numpy runs ``a @ b`` on stacks of small matrices as one BLAS call per matrix; from two
threads at once this machine's OpenBLAS serialised them (docs/speed.md, session 16), so
the face stage makes such a stack one product wherever an operand is shared. This
prints, for each kind of work, the time of two calls in a row over the time of the same
two calls in two threads at once (2.0 is perfect scaling on two cores, below 1.0 the
threads cost more than they save):

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_blas_lock.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np


def _repeat(work: Callable[[], object], times: int) -> Callable[[], None]:
    def run() -> None:
        for _ in range(times):  # results dropped at once: no memory held between calls
            work()
    return run


def _jobs() -> dict[str, Callable[[], None]]:
    rng = np.random.default_rng(0)
    a, b = rng.random((256 * 40, 3, 3)), rng.random((256 * 40, 3, 6))
    shared = rng.random((3, 6))
    big = rng.random((300, 300))
    x = np.linspace(0.1, 1.0, 20_000, dtype=np.float32)
    return {
        "stacked 3x3 @ 3x6, one BLAS call a matrix (10,240)": _repeat(lambda: a @ b, 30),
        "the same as einsum (numpy's own loop)": _repeat(
            lambda: np.einsum("nij,njk->nik", a, b), 30),
        "the same rows by a shared 3x6, one product": _repeat(
            lambda: a.reshape(-1, 3) @ shared, 30),
        "one 300x300 product": _repeat(lambda: big @ big, 100),
        "float32 arctan on 20,000 (no BLAS)": _repeat(lambda: np.arctan(x), 500),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    pool = ThreadPoolExecutor(2)
    print("| work | two in a row (ms) | two threads at once (ms) | in a row / at once |")
    print("|---|---|---|---|")
    for name, job in _jobs().items():
        job()  # warm
        serial, threaded = [], []
        for _ in range(args.repeats):
            t = time.perf_counter()
            job()
            job()
            serial.append(time.perf_counter() - t)
            t = time.perf_counter()
            list(pool.map(lambda _, run=job: run(), range(2)))
            threaded.append(time.perf_counter() - t)
        s, p = min(serial), min(threaded)
        print(f"| {name} | {s * 1e3:.1f} | {p * 1e3:.1f} | {s / p:.2f} |")


if __name__ == "__main__":
    main()
