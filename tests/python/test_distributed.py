"""vlm.sweep on a Dask cluster, into a resumable Parquet store, with progress.

The truth is the local sweep (the extension's own, ``vlm._vlm.sweep``): every run is
deterministic, so a sweep split into chunks, run on other processes, interrupted, killed
or resumed must give the same values bit for bit (only the wall-clock fields differ).
The cluster is a ``LocalCluster`` of two worker processes on 127.0.0.1, one thread each.
Nothing here waits on time: a worker is killed from inside its chunk (os._exit) on the
chunk's first attempt, a sweep is interrupted by its own progress callback, and a killed
caller is killed once it has said so.
"""

from __future__ import annotations

import importlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from distributed import Client, LocalCluster, WorkerPlugin

import vlm
from vlm import _sweep
from vlm._vlm import sweep as local_sweep

# Neither ships type information (pandas-stubs is not installed).
pd: Any = importlib.import_module("pandas")
cloudpickle: Any = importlib.import_module("cloudpickle")

ROOT = Path(__file__).resolve().parents[2]
WALL_CLOCK = {"wall_time_s", "real_time_factor"}
N = 12
CHUNK = 3  # 4 chunks
# Deadlines for things that take a second (a Python start-up, one chunk) on a loaded machine.
LIMIT_S = 120.0


def scenario() -> vlm.Scenario:
    """scenarios/single_thruster_step.json: one channel, 4 s, 0.5 mN from 0.5 s, 1 mN from 2 s
    (some 10 ms a run here)."""
    return vlm.Scenario.from_file(ROOT / "scenarios" / "single_thruster_step.json")


def variants() -> dict[str, Any]:
    """N variants: a float column with one invalid value (run 4 fails), an int-like column,
    a str column (the runs' names)."""
    turns = np.linspace(900.0, 1100.0, N)
    turns[4] = -1.0
    return {
        "valve.turns": turns,
        "commands[1].thrust_n[0]": list(np.linspace(0.3e-3, 0.8e-3, N)),
        "name": [f"variant-{i}" for i in range(N)],
    }


def assert_same(a: dict[str, npt.NDArray[Any]], b: dict[str, npt.NDArray[Any]]) -> None:
    assert set(a) == set(b)
    for k in a:
        assert a[k].dtype.kind == b[k].dtype.kind, k
        assert len(a[k]) == len(b[k]) == N, k
        if k not in WALL_CLOCK:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.fixture(scope="module")
def reference() -> dict[str, npt.NDArray[Any]]:
    r = local_sweep(scenario(), variants(), threads=2)
    assert r["error"][4].startswith("ScenarioError: valve.turns = -1")
    assert np.count_nonzero(r["error"] != "") == 1
    return r


@pytest.fixture(scope="module")
def client() -> Iterator[Client]:
    with (
        # distributed's constructors are not annotated.
        LocalCluster(  # type: ignore[no-untyped-call]
            n_workers=2,
            processes=True,
            threads_per_worker=1,
            host="127.0.0.1",
            dashboard_address=None,
            worker_dashboard_address=None,
        ) as cluster,
        Client(cluster) as c,  # type: ignore[no-untyped-call]
    ):
        yield c


def test_cluster_sweep_equals_the_local_sweep(client: Client, reference: dict[str, npt.NDArray[Any]]) -> None:
    seen: list[tuple[int, int, int]] = []
    r = vlm.sweep(scenario(), variants(), client=client, chunk_size=CHUNK, progress=lambda *c: seen.append(c))
    assert_same(r, reference)
    # Progress on a cluster: chunk by chunk, from (0, 0) to all runs with the one failure.
    assert seen[0] == (0, 0, N) and seen[-1] == (N, 1, N)
    assert [d for d, _, _ in seen] == list(range(0, N + 1, CHUNK))
    # The chunks ran on both workers' processes (the names are the runs' own).
    assert len(client.scheduler_info()["workers"]) == 2


class KillFirstChunk(WorkerPlugin):
    """Kills its worker process from inside the first chunk that any worker runs, once
    runs of it are done (the chunk's first progress report), on its first attempt: the
    marker file, created exclusively, says which worker did. The retry finds it and runs."""

    name = "vlm-test-kill-first-chunk"

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def setup(self, worker: Any) -> None:
        marker = self.marker
        self.original = original = _sweep._vlm_sweep

        def killing(*args: Any, **kwargs: Any) -> Any:
            def progress(done: int, failed: int) -> None:
                try:
                    fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
                except FileExistsError:
                    return
                os.write(fd, json.dumps({"pid": os.getpid(), "done": done}).encode())
                os.close(fd)
                os._exit(1)

            return original(*args, **{**kwargs, "progress": progress})

        _sweep._vlm_sweep = killing

    def teardown(self, worker: Any) -> None:
        _sweep._vlm_sweep = self.original


def test_a_worker_killed_mid_chunk_gives_complete_identical_results(
    client: Client, reference: dict[str, npt.NDArray[Any]], tmp_path: Path
) -> None:
    # The plugin is defined here, in a module the workers cannot import: sent by value.
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    marker = tmp_path / "killed"
    pids = set(client.run(os.getpid).values())
    client.register_plugin(KillFirstChunk(str(marker)))
    try:
        r = vlm.sweep(scenario(), variants(), client=client, chunk_size=CHUNK, store=tmp_path / "store")
    finally:
        client.unregister_worker_plugin(KillFirstChunk.name)  # type: ignore[no-untyped-call]
    killed = json.loads(marker.read_text())
    # One of the two workers died inside a chunk, with some of its runs done (1 of 3 here).
    assert killed["pid"] in pids and 1 <= killed["done"] <= CHUNK
    assert_same(r, reference)
    assert sorted(p.name for p in (tmp_path / "store").glob("chunk-*.parquet")) == [
        f"chunk-{k:06d}.parquet" for k in range(N // CHUNK)
    ]
    assert_same(vlm.sweep(scenario(), variants(), chunk_size=CHUNK, store=tmp_path / "store"), reference)
    # The nanny started a new worker in place of the dead one.
    client.wait_for_workers(2, timeout=LIMIT_S)


class Stop(Exception):
    pass


def scheduler_tasks(dask_scheduler: Any) -> list[str]:
    return [str(k) for k in dask_scheduler.tasks if str(k).startswith("vlm-sweep-")]


def test_an_interrupted_cluster_sweep_resumes_and_skips_what_is_written(
    client: Client, reference: dict[str, npt.NDArray[Any]], tmp_path: Path
) -> None:
    store = tmp_path / "store"

    def stop_after_first_chunk(done: int, failed: int, total: int) -> None:
        if done > 0:
            raise Stop  # as Ctrl-C would, once one chunk is written

    with pytest.raises(Stop):
        vlm.sweep(scenario(), variants(), client=client, chunk_size=CHUNK, store=store, progress=stop_after_first_chunk)
    written = {p.name: p.stat().st_mtime_ns for p in store.glob("chunk-*.parquet")}
    assert len(written) == 1
    # Nothing of the stopped sweep stays on the cluster: its futures are cancelled and
    # released, and the scheduler forgets a task no client holds (waited for, not timed).
    on_scheduler: Any = client.run_on_scheduler  # not annotated in distributed
    deadline = time.monotonic() + LIMIT_S
    while left := on_scheduler(scheduler_tasks):
        assert time.monotonic() < deadline, left
        time.sleep(0.01)
    seen: list[tuple[int, int, int]] = []
    r = vlm.sweep(scenario(), variants(), client=client, chunk_size=CHUNK, store=store, progress=lambda *c: seen.append(c))
    assert_same(r, reference)
    # The written chunk was read, not run again (its runs count as done from the start, and
    # its file is untouched); the others were run.
    assert seen[0][0] == CHUNK
    assert {p.name: p.stat().st_mtime_ns for p in store.glob("chunk-*.parquet") if p.name in written} == written
    assert len(list(store.glob("chunk-*.parquet"))) == N // CHUNK
    assert not list(store.glob(".*"))  # no temporary files left


KILLED_CHILD = r"""
import sys, threading
from pathlib import Path
sys.path.insert(0, sys.argv[2])
import test_distributed as t
import vlm

def progress(done, failed, total):
    if any(Path(sys.argv[1]).glob("chunk-*.parquet")):  # a chunk is written: say so, hang
        print("written", flush=True)
        threading.Event().wait()

vlm.sweep(t.scenario(), t.variants(), chunk_size=t.CHUNK, store=sys.argv[1], threads=1, progress=progress)
"""


def test_a_killed_local_sweep_resumes(reference: dict[str, npt.NDArray[Any]], tmp_path: Path) -> None:
    store = tmp_path / "store"
    child = subprocess.Popen(
        [sys.executable, "-c", KILLED_CHILD, str(store), str(Path(__file__).parent)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "written"
        child.send_signal(signal.SIGKILL)
        assert child.wait(timeout=LIMIT_S) == -signal.SIGKILL
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert [p.name for p in store.glob("chunk-*.parquet")] == ["chunk-000000.parquet"]
    assert_same(vlm.sweep(scenario(), variants(), chunk_size=CHUNK, store=store), reference)


def test_the_store_reads_back_with_pandas(reference: dict[str, npt.NDArray[Any]], tmp_path: Path) -> None:
    store = tmp_path / "store"
    vlm.sweep(scenario(), variants(), chunk_size=5, store=store)  # chunks of 5, 5, 2
    df = pd.read_parquet(store).sort_values("run", ignore_index=True)
    assert len(df) == N
    np.testing.assert_array_equal(df["run"], np.arange(N))
    v = variants()
    np.testing.assert_array_equal(df["input.valve.turns"], v["valve.turns"])
    np.testing.assert_array_equal(df["input.commands[1].thrust_n[0]"], v["commands[1].thrust_n[0]"])
    assert list(df["input.name"]) == v["name"]
    for k, col in reference.items():
        if k in WALL_CLOCK:
            continue
        if col.dtype.kind == "U":
            assert list(df[k]) == list(col), k
        else:
            np.testing.assert_array_equal(df[k].to_numpy(), col, err_msg=k)
    assert df["error"][4].startswith("ScenarioError: valve.turns = -1")
    manifest = json.loads((store / "_vlm_sweep.json").read_text())
    assert manifest["n_runs"] == N and manifest["n_chunks"] == 3 and manifest["chunk_size"] == 5


def test_inputs_that_are_not_numbers_or_text_are_stored_as_json(tmp_path: Path) -> None:
    sc = scenario()
    thrusts = [[1e-4, 0.0, 0.0, 0.0], [2e-4, 0.0, 0.0, 0.0]]
    vlm.sweep(sc, {"commands[1].thrust_n": thrusts}, store=tmp_path / "s")
    df = pd.read_parquet(tmp_path / "s")
    assert [json.loads(x) for x in df["input.commands[1].thrust_n"]] == thrusts


def test_resuming_with_other_inputs_is_an_error_naming_them(tmp_path: Path) -> None:
    store = tmp_path / "store"
    sc = scenario()
    vlm.sweep(sc, {"valve.turns": [1000.0, 1010.0]}, store=store)
    with pytest.raises(ValueError, match=r"holds another sweep .*: overrides differ"):
        vlm.sweep(sc, {"valve.turns": [1000.0, 1011.0]}, store=store)
    with pytest.raises(ValueError, match=r": scenario differ"):
        vlm.sweep(sc.with_overrides({"duration_s": 0.9}), {"valve.turns": [1000.0, 1010.0]}, store=store)
    with pytest.raises(ValueError, match=r": chunk_size differ"):
        vlm.sweep(sc, {"valve.turns": [1000.0, 1010.0]}, store=store, chunk_size=1)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "chunk-000000.parquet").write_bytes(b"")
    with pytest.raises(ValueError, match="not a vlm sweep store"):
        vlm.sweep(sc, {"valve.turns": [1000.0]}, store=tmp_path / "other")


def test_argument_errors_are_the_local_sweeps() -> None:
    sc = scenario()
    with pytest.raises(vlm.ScenarioError, match="unknown path 'valve.turnz'"):
        vlm.sweep(sc, {"valve.turnz": [1.0]}, chunk_size=2, store="unused")
    with pytest.raises(ValueError, match="same length"):
        vlm.sweep(sc, {"valve.turns": [1.0, 2.0], "valve.damping_n_s_m": [1.0]}, chunk_size=2, store="unused")
    with pytest.raises(TypeError, match="sequence"):
        vlm.sweep(sc, {"name": "abc"}, chunk_size=2, store="unused")
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="chunk_size"):
            vlm.sweep(sc, {"valve.turns": [1.0]}, chunk_size=bad, store="unused")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="only used with client= or store="):
        vlm.sweep(sc, {"valve.turns": [1.0]}, chunk_size=2)
    with pytest.raises(TypeError, match="progress: expected"):
        vlm.sweep(sc, {"valve.turns": [1000.0]}, progress="yes")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="overrides: expected a mapping"):
        vlm.sweep(sc, [("valve.turns", [1.0])], store="unused")  # type: ignore[arg-type]
    assert not Path("unused").exists()


def test_generators_and_empty_sweeps_in_chunks(tmp_path: Path) -> None:
    sc = scenario().with_overrides({"duration_s": 0.5})
    turns = [950.0, 1000.0, 1050.0]
    a = vlm.sweep(sc, {"valve.turns": (t for t in turns)}, chunk_size=2, store=tmp_path / "g")  # type: ignore[dict-item]
    b = local_sweep(sc, {"valve.turns": turns})
    np.testing.assert_array_equal(a["total_impulse_n_s"], b["total_impulse_n_s"])
    empty = vlm.sweep(sc, {"valve.turns": []}, store=tmp_path / "e")
    assert all(len(v) == 0 for v in empty.values()) and set(empty) == set(b)
    assert empty["error"].dtype.kind == "U" and empty["total_impulse_n_s"].dtype == np.float64


def test_local_progress_goes_run_by_run(reference: dict[str, npt.NDArray[Any]]) -> None:
    seen: list[tuple[int, int, int]] = []
    r = vlm.sweep(scenario(), variants(), threads=2, progress=lambda *c: seen.append(c))
    assert_same(r, reference)
    assert seen[-1] == (N, 1, N)
    assert all(a[0] <= b[0] and a[1] <= b[1] for a, b in zip(seen, seen[1:]))
    assert all(0 <= f <= d <= N for d, f, _ in seen)


def test_an_exception_from_progress_stops_the_local_sweep() -> None:
    def fail(done: int, failed: int) -> None:
        raise Stop

    with pytest.raises(Stop):
        local_sweep(scenario(), variants(), threads=1, progress=fail)
    with pytest.raises(TypeError, match="progress: expected a callable"):
        local_sweep(scenario(), variants(), progress=3)  # type: ignore[arg-type]


def test_the_progress_bar(capsys: pytest.CaptureFixture[str], reference: dict[str, npt.NDArray[Any]], tmp_path: Path) -> None:
    # Forced on: tqdm writes to stderr (here captured, not a terminal).
    assert_same(vlm.sweep(scenario(), variants(), progress=True), reference)
    err = capsys.readouterr().err
    assert f"{N}/{N}" in err and "failed=1" in err and "run/s" in err
    # By default, off when stderr is not a terminal.
    assert_same(vlm.sweep(scenario(), variants(), chunk_size=CHUNK, store=tmp_path / "s"), reference)
    assert capsys.readouterr().err == ""


def test_the_default_bar_is_on_for_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    """On a terminal the default is a bar that shows itself after 1 s (tqdm's delay), so that
    short sweeps print nothing; elsewhere no bar (and tqdm is not even imported)."""

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    report, bar = _sweep._reporter(None, 10)
    assert bar is not None and report is bar
    assert not bar.bar.disable and bar.bar.delay == 1.0
    bar(10, 2, 10)
    bar.bar.refresh()  # as tqdm does once the delay has passed
    bar.close()
    assert "10/10" in terminal.getvalue() and "failed=2" in terminal.getvalue()
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert _sweep._reporter(None, 10) == (None, None)


def test_a_missing_optional_dependency_names_the_extra(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    cases: list[tuple[str, dict[str, Any], str]] = [
        ("tqdm", {"progress": True}, "progress"),
        ("pyarrow", {"store": tmp_path / "s"}, "parquet"),
        ("distributed", {"client": object()}, "dask"),
    ]
    for module, kwargs, extra in cases:
        with monkeypatch.context() as m:
            m.setitem(sys.modules, module, None)  # import raises ImportError
            with pytest.raises(ImportError, match=rf"pip install 'vlm-propulsion\[{extra}\]'"):
                vlm.sweep(scenario(), {"valve.turns": [1000.0]}, **kwargs)
