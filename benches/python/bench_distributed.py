"""The overhead of a sweep on Dask: two local worker processes against ``threads=2``.

The same variants (short single-channel closed-loop runs, as bench_python.py's sweep) go
through ``vlm.sweep`` three ways, median of ``--repeats`` each, printed as Markdown rows:

1. locally, ``threads=2`` (one rayon pool of two threads);
2. on a ``LocalCluster(n_workers=2, threads_per_worker=1, processes=True)`` at 127.0.0.1,
   one thread per chunk (``threads=1``), for each ``--chunk-sizes``;
3. the same into a Parquet store (a new directory each repetition);
4. a sweep whose store already holds every chunk (it only reads them back).

The overhead per variant is (wall on the cluster - wall locally) / variants, the median over
repetitions of the difference within each repetition (the configurations are timed in turn,
so that the load of a shared machine falls on all alike); the spread (min-max) of each is
printed. The cluster's start-up (process spawns, imports) is timed apart and left out: it is
paid once per cluster, not per sweep.

Run: ``.venv/bin/python benches/python/bench_distributed.py`` (``make bench``);
``--quick`` (``make test``'s smoke run): 16 variants, one repetition, chunks of 4.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import vlm

WALL_CLOCK = {"wall_time_s", "real_time_factor"}


def same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a if k not in WALL_CLOCK)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=21)
    parser.add_argument("--chunk-sizes", type=int, nargs="+", default=[1, 8, 32, 128])
    parser.add_argument("--duration", type=float, default=0.5, help="simulated s per run")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    if args.quick:
        args.runs, args.repeats, args.chunk_sizes = 16, 1, [4]
    from distributed import Client, LocalCluster

    sc = vlm.Scenario.paper().with_overrides(
        {
            "duration_s": args.duration,
            "commands": [{"kind": "thrust", "at_s": 0.0, "thrust_n": [0.5e-3, 0.0, 0.0, 0.0]}],
        }
    )
    overrides = {"thruster.alpha1": np.linspace(0.046, 0.05, args.runs)}
    n = args.runs
    reference = vlm.sweep(sc, overrides, threads=2, progress=False)
    assert np.all(reference["error"] == "")
    t0 = time.perf_counter()
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
        tempfile.TemporaryDirectory() as tmp,
    ):
        client.wait_for_workers(2)
        client.run(lambda: __import__("vlm") and None)  # the workers import vlm once
        startup = time.perf_counter() - t0
        store_cs = args.chunk_sizes[-1]
        stores = iter(range(10**6))
        configs: dict[str, Callable[[], dict[str, Any]]] = {
            "local": lambda: vlm.sweep(sc, overrides, threads=2, progress=False),
        }
        for cs in args.chunk_sizes:
            configs[f"dask {cs}"] = lambda cs=cs: vlm.sweep(
                sc, overrides, client=client, chunk_size=cs, threads=1, progress=False
            )
        configs["store"] = lambda: vlm.sweep(
            sc, overrides, client=client, chunk_size=store_cs, threads=1, progress=False,
            store=Path(tmp) / f"s{next(stores)}",
        )
        # A store that holds every chunk: the sweep only reads it back.
        configs["resume"] = lambda: vlm.sweep(
            sc, overrides, chunk_size=store_cs, threads=2, progress=False, store=Path(tmp) / "full"
        )
        for f in configs.values():  # warm-up: first tasks, pyarrow's import, the full store
            assert same(f(), reference)
        # Interleaved: each repetition times every configuration in turn, so that the load of
        # the shared machine falls on all alike; the overhead is the median of the paired
        # differences with the local sweep of the same repetition.
        times: dict[str, list[float]] = {k: [] for k in configs}
        for _ in range(args.repeats):
            for k, f in configs.items():
                t = time.perf_counter()
                f()
                times[k].append(time.perf_counter() - t)
    local = times["local"]

    def row(label: str, k: str) -> str:
        t = times[k]
        over = statistics.median((a - b) / n * 1e3 for a, b in zip(t, local))
        ratio = statistics.median(a / b for a, b in zip(t, local))
        return (f"| {label} | {statistics.median(t):.3f} s ({min(t):.3f}-{max(t):.3f}) | "
                f"overhead {over:+.2f} ms per variant ({ratio:.2f}x) |")

    print(f"| local sweep, {n} runs of {args.duration} s, `threads=2` | {statistics.median(local):.3f} s "
          f"({min(local):.3f}-{max(local):.3f}) | {statistics.median(local) / n * 1e3:.2f} ms per variant |")
    for cs in args.chunk_sizes:
        print(row(f"Dask, 2 workers x 1 thread, chunks of {cs} ({-(-n // cs)} tasks)", f"dask {cs}"))
    print(row(f"same, chunks of {store_cs}, into a Parquet store", "store"))
    print(row(f"a store that holds all {n} variants read back (nothing to run)", "resume"))
    print(f"| cluster start-up (2 worker processes, vlm imported) | {startup:.2f} s | once per cluster, not timed above |")

if __name__ == "__main__":
    main()
