"""``vlm.sweep``: the local sweep of the extension module, and the same sweep in chunks on a
Dask cluster, streamed to a resumable Parquet dataset, with a progress bar.

Without ``client`` and ``store`` a sweep is one call of the extension's sweep (rayon, GIL
released), exactly as before; the progress bar reads its counters. With either, the variants
are split into chunks of ``chunk_size`` consecutive variants, each chunk is one local sweep
(on a Dask worker with ``client``, else here, one after the other), and the chunks' results
are put back together in input order: the same dict of arrays, the same values (every run is
deterministic and independent of the others, of the chunking and of the thread count).

The store (``store=DIR``) is a directory:

- ``_vlm_sweep.json``: the manifest, with the sweep's fingerprint (a SHA-256 of the
  scenario, the override columns, ``window_start_s``, ``chunk_size`` and the vlm version)
  and its parts, so that resuming with other inputs is an error naming what differs;
- ``chunk-000000.parquet``, ...: chunk ``k`` holds variants ``k * chunk_size`` to
  ``(k + 1) * chunk_size - 1``, one row per variant: ``run`` (its index), ``input.<path>``
  (each override; numbers and str as they are, anything else as JSON text), the outputs of
  the sweep (``error`` and ``warning`` among them). Each is written to a hidden temporary
  file and renamed into place (atomic on POSIX), so a file that is there is whole.

``pandas.read_parquet(DIR)`` reads the dataset: pyarrow skips names that start with ``_`` or
``.`` (the manifest, the temporary files). A sweep given an existing store runs only the
chunks that are missing and reads the others back.

The chunks' results come back to the calling process, which writes the files: the workers
need no access to the store, a worker that dies takes only unwritten work with it (Dask
reruns its chunks elsewhere), and a killed caller leaves whole files only.

dask.distributed, pyarrow and tqdm are optional and imported only when used.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import math
import os
import sys
import uuid
from collections.abc import Callable, Generator, Mapping, Sequence
from pathlib import Path
from typing import Any, Union

import numpy as np
import numpy.typing as npt

import vlm._vlm as _ext
from vlm._extras import require
from vlm._vlm import Scenario, __version__

# The extension's sweep, which every chunk runs (a module attribute: the tests wrap it in the
# workers to kill one from inside a chunk).
_vlm_sweep = _ext.sweep

Result = dict[str, npt.NDArray[Any]]
Progress = Union[bool, None, Callable[[int, int, int], object]]

MANIFEST = "_vlm_sweep.json"
FORMAT = "vlm-sweep-parquet/1"
# Variants per chunk unless given. Fixed (not derived from the cluster's size) so that a
# sweep resumed on another cluster has the same chunks. 64 variants of the 600 s paper
# scenario are some 6 minutes of one core; a 10^5-variant study is 1563 tasks, far within
# what a Dask scheduler handles (about 1 ms of overhead each).
DEFAULT_CHUNK_SIZE = 64
INPUT_PREFIX = "input."


# ---- progress ---------------------------------------------------------------------------


class _Bar:
    """A tqdm bar over the runs: done / total, the failures, the rate and the time left."""

    def __init__(self, total: int, *, auto: bool) -> None:
        tqdm: Any = require("tqdm", "progress", "vlm.sweep(progress=True)").tqdm
        # Auto: tqdm's own test for a terminal (disable=None: off when stderr is not a
        # TTY), and nothing for sweeps done within a second.
        self.bar: Any = tqdm(
            total=total,
            unit="run",
            desc="vlm.sweep",
            disable=None if auto else False,
            delay=1.0 if auto else 0.0,
            dynamic_ncols=True,
        )
        self.failed = 0

    def __call__(self, done: int, failed: int, total: int) -> None:
        if failed != self.failed:
            self.failed = failed
            self.bar.set_postfix(failed=failed, refresh=False)
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        self.bar.close()


def _reporter(progress: Progress, total: int) -> tuple[Callable[[int, int, int], object] | None, _Bar | None]:
    if progress is None:
        if not sys.stderr.isatty():
            return None, None
        try:
            importlib.import_module("tqdm")
        except ImportError:  # optional: no bar then
            return None, None
        bar = _Bar(total, auto=True)
        return bar, bar
    if progress is True:
        bar = _Bar(total, auto=False)
        return bar, bar
    if progress is False:
        return None, None
    if callable(progress):
        return progress, None
    raise TypeError(
        f"progress: expected True, False, None (a bar on a terminal) or a callable "
        f"progress(done, failed, total), got {type(progress).__name__}"
    )


# ---- the variants -------------------------------------------------------------------------


def _materialised(values: Any) -> Any:
    if isinstance(values, (np.ndarray, list, str, bytes)) or not hasattr(values, "__iter__"):
        return values
    return list(values)


def _head(values: Any) -> Any:
    """An empty slice of an override column, for the extension to check paths and types;
    anything that is no sliceable sequence as it is (the extension names the error)."""
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
        return values
    try:
        return values[:0]
    except TypeError:
        return values


def _columns(scenario: Scenario, overrides: Mapping[str, Any], threads: int | None, window_start_s: float | None) -> tuple[dict[str, Any], Result]:
    """The override columns (sequences of equal length), checked by the extension on an
    empty sweep, whose result is the template of the output columns (names, dtypes)."""
    if not isinstance(overrides, Mapping):
        _vlm_sweep(scenario, overrides, threads=threads)  # raises the extension's TypeError
        raise TypeError(f"overrides: expected a mapping of dotted paths to values, got {type(overrides).__name__}")
    # Iterables (a generator) as lists, read once; anything else stays for the extension to
    # name in its error.
    columns = {k: _materialised(v) for k, v in overrides.items()}
    template = _vlm_sweep(
        scenario, {k: _head(v) for k, v in columns.items()}, threads=threads, window_start_s=window_start_s
    )
    lengths = {k: len(v) for k, v in columns.items()}
    first = next(iter(lengths))
    for k, n in lengths.items():
        if n != lengths[first]:
            raise ValueError(
                f"overrides: every sequence must have the same length; '{k}' has {n}, "
                f"'{first}' has {lengths[first]}"
            )
    return columns, template


def _plain(value: Any) -> Any:
    """A JSON-serialisable form of an override value (numpy scalars and arrays included)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON-like: {type(value).__name__}")


def _json(value: Any) -> str:
    return json.dumps(value, default=_plain, sort_keys=True, allow_nan=True, separators=(",", ":"))


def _input_array(values: Any) -> npt.NDArray[Any] | list[str]:
    """A column as Parquet stores it: numbers, bools and str as they are, else JSON text."""
    try:
        a = np.asarray(values)
    except ValueError:  # ragged nested lists
        a = np.asarray([None])
    if a.ndim == 1 and a.dtype.kind in "biuf":
        return a
    if a.ndim == 1 and a.dtype.kind == "U" and all(isinstance(v, str) for v in values):
        return a
    return [_json(v) for v in values]


def _chunk(columns: Mapping[str, Any], lo: int, hi: int) -> dict[str, Any]:
    return {k: v[lo:hi] for k, v in columns.items()}


def _ranges(n_runs: int, chunk_size: int) -> list[tuple[int, int]]:
    return [(lo, min(lo + chunk_size, n_runs)) for lo in range(0, n_runs, chunk_size)]


# ---- one chunk (on a worker or here) ----------------------------------------------------


def _run_chunk(
    scenario: Scenario, overrides: dict[str, Any], threads: int | None, window_start_s: float | None
) -> Result:
    """One chunk: a local sweep (the task a Dask worker runs)."""
    return _vlm_sweep(scenario, overrides, threads=threads, window_start_s=window_start_s)


def _concat(template: Result, parts: Sequence[Result]) -> Result:
    if not parts:
        return {k: v.copy() for k, v in template.items()}
    return {k: np.concatenate([template[k], *(p[k] for p in parts)]) for k in template}


# ---- the store ----------------------------------------------------------------------------


class _Store:
    """The Parquet dataset of one sweep (see the module's docstring for the layout)."""

    def __init__(self, path: str | os.PathLike[str], manifest: dict[str, Any]) -> None:
        self.pa: Any = require("pyarrow", "parquet", "vlm.sweep(store=...)")
        self.pq: Any = importlib.import_module("pyarrow.parquet")
        self.dir = Path(path)
        self.manifest = manifest
        self.dir.mkdir(parents=True, exist_ok=True)
        own = self.dir / MANIFEST
        if own.exists():
            self._check(json.loads(own.read_text()))
        elif any(p.name.startswith("chunk-") for p in self.dir.iterdir()):
            raise ValueError(f"store '{self.dir}': holds chunk files but no {MANIFEST}: not a vlm sweep store")
        else:
            self._atomic(own, (json.dumps(manifest, indent=1) + "\n").encode())

    def _check(self, theirs: dict[str, Any]) -> None:
        if theirs.get("format") != FORMAT:
            raise ValueError(f"store '{self.dir}': format {theirs.get('format')!r}, this vlm reads {FORMAT!r}")
        if theirs.get("fingerprint") == self.manifest["fingerprint"]:
            return
        differ = [k for k, v in self.manifest["parts"].items() if theirs.get("parts", {}).get(k) != v]
        raise ValueError(
            f"store '{self.dir}' holds another sweep (fingerprint {theirs.get('fingerprint', '?')[:12]}, "
            f"this one {self.manifest['fingerprint'][:12]}): {', '.join(differ) or 'the fingerprint'} "
            f"differ(s); resume with the same scenario, overrides, window_start_s, chunk_size and "
            f"vlm version, or give a new store"
        )

    def _atomic(self, target: Path, data: bytes) -> None:
        tmp = self.dir / f".{target.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp"
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)

    def file(self, k: int) -> Path:
        return self.dir / f"chunk-{k:06d}.parquet"

    def has(self, k: int) -> bool:
        return self.file(k).exists()

    def write(self, k: int, lo: int, inputs: Mapping[str, Any], result: Result) -> None:
        pa = self.pa
        n = len(result["error"])
        cols: dict[str, Any] = {"run": pa.array(np.arange(lo, lo + n, dtype=np.int64))}
        for path, values in inputs.items():
            cols[INPUT_PREFIX + path] = pa.array(values[lo : lo + n])
        for name, values in result.items():
            cols[name] = pa.array(values.tolist(), type=pa.string()) if values.dtype.kind == "U" else pa.array(values)
        sink = pa.BufferOutputStream()
        self.pq.write_table(pa.table(cols), sink)
        self._atomic(self.file(k), sink.getvalue().to_pybytes())

    def read(self, k: int, lo: int, hi: int, template: Result) -> Result:
        table = self.pq.read_table(self.file(k))
        runs = table.column("run").to_numpy()
        if not np.array_equal(runs, np.arange(lo, hi)):
            raise ValueError(f"store '{self.dir}': {self.file(k).name} holds runs other than {lo}..{hi - 1}")
        out: Result = {}
        for name, t in template.items():
            col = table.column(name)
            out[name] = np.array(col.to_pylist(), dtype=np.str_) if t.dtype.kind == "U" else col.to_numpy().astype(t.dtype)
        return out


def _manifest(
    scenario: Scenario, columns: Mapping[str, Any], window_start_s: float | None, chunk_size: int, n_runs: int
) -> dict[str, Any]:
    def sha(text: str) -> str:
        return hashlib.sha256(text.encode()).hexdigest()

    overrides = hashlib.sha256()
    for path, values in columns.items():
        overrides.update(_json(path).encode())
        for v in values:
            overrides.update(b"\0" + _json(v).encode())
        overrides.update(b"\1")
    parts = {
        "scenario": sha(scenario.to_json()),
        "overrides": overrides.hexdigest(),
        "window_start_s": _json(window_start_s),
        "chunk_size": str(chunk_size),
        "vlm version": __version__,
    }
    return {
        "format": FORMAT,
        "fingerprint": sha(_json(parts)),
        "parts": parts,
        "n_runs": n_runs,
        "chunk_size": chunk_size,
        "n_chunks": math.ceil(n_runs / chunk_size),
        "inputs": list(columns),
    }


# ---- the sweep --------------------------------------------------------------------------


def _local_chunks(
    scenario: Scenario,
    columns: Mapping[str, Any],
    todo: list[tuple[int, int, int]],
    threads: int | None,
    window_start_s: float | None,
    counts: list[int],
    report: Callable[[int, int], None],
) -> Generator[tuple[int, Result], None, None]:
    """The missing chunks here, one after the other, with the runs' progress inside each."""
    for k, lo, hi in todo:
        base = (counts[0], counts[1])

        def within(done: int, failed: int, base: tuple[int, int] = base) -> None:
            report(base[0] + done, base[1] + failed)

        result = _vlm_sweep(
            scenario, _chunk(columns, lo, hi), threads=threads, window_start_s=window_start_s, progress=within
        )
        yield k, result


def _dask_chunks(
    client: Any,
    scenario: Scenario,
    columns: Mapping[str, Any],
    todo: list[tuple[int, int, int]],
    threads: int | None,
    window_start_s: float | None,
) -> Generator[tuple[int, Result], None, None]:
    """The missing chunks on the cluster, as they complete; cancelled if the caller stops."""
    distributed: Any = require("distributed", "dask", "vlm.sweep(client=...)")
    tag = uuid.uuid4().hex[:12]
    futures: dict[Any, int] = {}
    for k, lo, hi in todo:
        f = client.submit(
            _run_chunk, scenario, _chunk(columns, lo, hi), threads, window_start_s, key=f"vlm-sweep-{tag}-{k}", pure=False
        )
        futures[f] = k
    try:
        for f in distributed.as_completed(list(futures)):
            yield futures[f], f.result()
    finally:
        pending = [f for f in futures if not f.done()]
        if pending:
            client.cancel(pending)


def sweep(
    scenario: Scenario,
    overrides: Mapping[str, Sequence[Any] | npt.NDArray[Any]],
    *,
    threads: int | None = None,
    window_start_s: float | None = None,
    progress: Progress = None,
    client: Any = None,
    store: str | os.PathLike[str] | None = None,
    chunk_size: int | None = None,
    signals: Sequence[str] | None = None,
    log_rate_hz: float | None = None,
) -> Result:
    """Runs one variant of ``scenario`` per element of the override sequences.

    ``overrides`` maps dotted paths (as ``Scenario.with_overrides`` takes them) to
    equal-length sequences; run ``i`` uses element ``i`` of each (a SALib matrix ``X``:
    ``dict(zip(problem["names"], X.T))``). Returns a dict of numpy arrays in input order:
    one per scalar field of the run summary (NaN where a run failed), ``error`` ("" or the
    exception class and message), ``warning`` ("" or the variant's ``Scenario.warnings()``
    joined by "; "), and with ``window_start_s`` the means from there to the end
    (``window.thrust_n``, ...). Only the wall-clock fields (``wall_time_s``,
    ``real_time_factor``) differ between identical runs; nothing depends on ``threads``,
    ``client``, ``store`` or ``chunk_size``.

    - ``threads``: threads of each local sweep (default: one per CPU here; on a cluster one
      per chunk, the cluster's worker threads being the parallelism: give more to workers
      started with fewer threads than cores).
    - ``progress``: ``None`` (default) a tqdm bar when stderr is a terminal, tqdm is
      installed and the sweep takes over a second; ``True`` always a bar (needs tqdm);
      ``False`` none; or a callable ``progress(done, failed, total)``. It shows the runs
      done, the failures, the rate and the time left; locally it advances run by run, on a
      cluster chunk by chunk. An exception raised by the callable stops the sweep.
    - ``client``: a ``dask.distributed.Client``: each chunk of ``chunk_size`` variants is one
      task, a local sweep on a worker (GIL released). A worker that dies has its chunks run
      again elsewhere (Dask's rescheduling; a chunk that has killed more
      workers than ``distributed.scheduler.allowed-failures``, 3 by default, raises
      ``KilledWorker``); Ctrl-C cancels what is left.
    - ``store``: a directory for a Parquet dataset (pyarrow), one file per chunk written as
      each chunk completes, one row per variant (``run``, ``input.<path>``, the outputs). A
      sweep given a store that already holds some of its chunks (interrupted or killed)
      runs only the others; a store of another sweep is a ``ValueError``. Read it with
      ``pandas.read_parquet(store)``.
    - ``chunk_size``: variants per chunk (default 64; only with ``client`` or ``store``).
    - ``signals``: names of ``Run.signals`` to record in each run, at ``log_rate_hz``
      (default 100 Hz, at most the PWM frequency): ``signal.time_s`` and ``signal.<name>``,
      2-D arrays of one row per run (NaN after a shorter run's end and in a failed run's
      row). Local sweeps only (not with ``client`` or ``store``).

    Raises what the local sweep raises for bad arguments (``ScenarioError`` for an unknown
    path, ``ValueError`` for unequal lengths, ``TypeError`` for values that are not
    sequences), ``ImportError`` naming the extra for a missing optional dependency, and
    ``KeyboardInterrupt`` on Ctrl-C (the chunks written so far stay in the store).
    """
    if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1):
        raise ValueError(f"chunk_size = {chunk_size!r}: must be an int >= 1 (or None for {DEFAULT_CHUNK_SIZE})")
    if chunk_size is not None and client is None and store is None:
        raise ValueError("chunk_size: only used with client= or store= (a local sweep is one chunk)")
    recorded: dict[str, Any] = {}
    if signals is not None or log_rate_hz is not None:
        if client is not None or store is not None:
            raise ValueError("signals: recorded signals are returned by local sweeps only (not with client= or store=)")
        recorded = {"signals": None if signals is None else list(signals), "log_rate_hz": log_rate_hz}
    if client is None and store is None:
        n_runs = _n_runs(overrides)
        report, bar = _reporter(progress, n_runs)
        try:
            if report is None:
                return _vlm_sweep(scenario, overrides, threads=threads, window_start_s=window_start_s, **recorded)
            call = report
            return _vlm_sweep(
                scenario,
                overrides,
                threads=threads,
                window_start_s=window_start_s,
                progress=lambda done, failed: call(done, failed, n_runs),
                **recorded,
            )
        finally:
            if bar is not None:
                bar.close()
    return _chunked(scenario, overrides, threads, window_start_s, progress, client, store, chunk_size or DEFAULT_CHUNK_SIZE)


def _n_runs(overrides: Any) -> int:
    """The number of runs, for the bar (0 when unknown: the extension names the error)."""
    try:
        return len(next(iter(overrides.values())))
    except (AttributeError, StopIteration, TypeError):
        return 0


def _chunked(
    scenario: Scenario,
    overrides: Mapping[str, Any],
    threads: int | None,
    window_start_s: float | None,
    progress: Progress,
    client: Any,
    store_path: str | os.PathLike[str] | None,
    chunk_size: int,
) -> Result:
    columns, template = _columns(scenario, overrides, threads, window_start_s)
    n_runs = len(next(iter(columns.values())))
    ranges = _ranges(n_runs, chunk_size)
    store = None
    if store_path is not None:
        store = _Store(store_path, _manifest(scenario, columns, window_start_s, chunk_size, n_runs))
    inputs = {k: _input_array(v) for k, v in columns.items()} if store is not None else {}
    parts: list[Result | None] = [None] * len(ranges)
    counts = [0, 0]
    for k, (lo, hi) in enumerate(ranges):
        if store is not None and store.has(k):
            part = store.read(k, lo, hi, template)
            parts[k] = part
            counts[0] += hi - lo
            counts[1] += int(np.count_nonzero(part["error"] != ""))
    todo = [(k, lo, hi) for k, (lo, hi) in enumerate(ranges) if parts[k] is None]
    report_total, bar = _reporter(progress, n_runs)

    def report(done: int, failed: int) -> None:
        if report_total is not None:
            report_total(done, failed, n_runs)

    try:
        report(counts[0], counts[1])
        if client is None:
            chunks = _local_chunks(scenario, columns, todo, threads, window_start_s, counts, report)
        else:
            chunks = _dask_chunks(client, scenario, columns, todo, threads, window_start_s)
        # closing: an exception here (from `report`) cancels the cluster's pending chunks now,
        # not when the traceback is freed.
        with contextlib.closing(chunks):
            for k, result in chunks:
                lo, hi = ranges[k]
                if store is not None:
                    store.write(k, lo, inputs, result)
                parts[k] = result
                counts[0] += hi - lo
                counts[1] += int(np.count_nonzero(result["error"] != ""))
                report(counts[0], counts[1])
    finally:
        if bar is not None:
            bar.close()
    return _concat(template, [p for p in parts if p is not None])
