"""Shared helpers for the peer benchmarks: one-thread settings, timing, the output line.

Import this module before numpy, jax or torch: it pins every math library to one thread.
Each script prints lines of the form `name value unit`, one per measured figure, where value is the
median over several timed repeats.
"""
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault(
    "XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
)
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import statistics
import time


def median_rate(run, count, repeats=7, warmup=1):
    """Median of `count / seconds` over `repeats` calls of `run()` (after `warmup` untimed calls)."""
    for _ in range(warmup):
        run()
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        rates.append(count / (time.perf_counter() - start))
    return statistics.median(rates)


def report(name, value, unit):
    """Prints the one machine-readable line for a figure."""
    print(f"{name} {value:.6g} {unit}", flush=True)
