"""The overhead of a sweep on Dask: two local worker processes against ``threads=2``.

The same variants (short single-channel closed-loop runs, as bench_python.py's sweep) go
through ``vlm.sweep`` three ways, median of ``--repeats`` each, printed as Markdown rows:

1. locally, ``threads=2`` (one rayon pool of two threads);
2. on a ``LocalCluster(n_workers=2, threads_per_worker=1, processes=True)`` at 127.0.0.1,
   one thread per chunk (``threads=1``), for each ``--chunk-sizes``;
3. the same into a Parquet store (a new directory each repetition).

The overhead per variant is (wall on the cluster - wall locally) / variants. The cluster's
start-up (process spawns, imports) is timed apart and left out: it is paid once per cluster,
not per sweep. The machine is shared: medians, and the spread (min-max) is printed.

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


def timed(repeats: int, f: Callable[[], dict[str, Any]]) -> tuple[float, float, float, dict[str, Any]]:
    times = []
    result: dict[str, Any] = {}
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), max(times), result


def same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a if k not in WALL_CLOCK)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--chunk-sizes", type=int, nargs="+", default=[8, 32, 128])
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
    local, lo, hi, reference = timed(args.repeats, lambda: vlm.sweep(sc, overrides, threads=2, progress=False))
    assert np.all(reference["error"] == "")
    print(f"| local sweep, {n} runs of {args.duration} s, `threads=2` | {local:.3f} s ({lo:.3f}-{hi:.3f}) | "
          f"{local / n * 1e3:.2f} ms per variant |")
    t0 = time.perf_counter()
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        client.wait_for_workers(2)
        client.run(lambda: __import__("vlm") and None)  # the workers import vlm once
        print(f"| cluster start-up (2 worker processes, vlm imported) | {time.perf_counter() - t0:.2f} s | once per cluster |")
        for cs in args.chunk_sizes:
            d, lo, hi, r = timed(
                args.repeats, lambda: vlm.sweep(sc, overrides, client=client, chunk_size=cs, threads=1, progress=False)
            )
            assert same(r, reference)
            print(f"| Dask, 2 workers x 1 thread, chunks of {cs} ({-(-n // cs)} tasks) | {d:.3f} s ({lo:.3f}-{hi:.3f}) | "
                  f"overhead {(d - local) / n * 1e3:+.2f} ms per variant ({d / local:.2f}x) |")
        cs = args.chunk_sizes[-1]
        with tempfile.TemporaryDirectory() as tmp:
            stores = iter(range(args.repeats))
            d, lo, hi, r = timed(
                args.repeats,
                lambda: vlm.sweep(
                    sc, overrides, client=client, chunk_size=cs, threads=1, progress=False,
                    store=Path(tmp) / f"s{next(stores)}",
                ),
            )
            assert same(r, reference)
            print(f"| same, chunks of {cs}, into a Parquet store | {d:.3f} s ({lo:.3f}-{hi:.3f}) | "
                  f"overhead {(d - local) / n * 1e3:+.2f} ms per variant ({d / local:.2f}x) |")


if __name__ == "__main__":
    main()
