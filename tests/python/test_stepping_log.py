"""The MCAP log of a stepped run (``vlm.Simulation(..., log=...)``): the log of ``vlm run``,
written by the same code (``vlm_cli::run_log``), with the caller's commands on ``/log``, and
kept as a partial log when the run fails or is closed before its end.

The truth is ``vlm run`` of the same scenario (the CLI, run as a program): every message of
every topic must be the same, bit for bit in its JSON, but for what says who wrote the log
(the ``file`` field of ``/log``, which names the scenario's source) and the wall-clock
metadata.
"""

from __future__ import annotations

import gc
import json
from pathlib import Path
from typing import Any

import pytest
from test_cli import EXIT_FAILED, Log, read_log, short_scenario, vlm

import vlm as vlm_py

#: Metadata that differs between two runs of one scenario: the wall clock and who ran it.
WALL = {"wall_time_s", "real_time_factor", "end_time_utc", "start_time_utc", "start_time_unix_ns"}


def messages(log: Log, *, skip_first_log: bool = False) -> dict[str, list[tuple[int, int, dict[str, Any]]]]:
    """Per topic, the (log time, sequence, data) of each message, ``/log``'s ``file`` left out."""
    out: dict[str, list[tuple[int, int, dict[str, Any]]]] = {}
    for m in log.messages:
        data = {k: v for k, v in m.data.items() if not (m.topic == "/log" and k == "file")}
        out.setdefault(m.topic, []).append((m.log_time, m.sequence, data))
    if skip_first_log:
        out["/log"] = out["/log"][1:]
    return out


def cli_log(tmp_path: Path, scenario: dict[str, Any], name: str = "cli.mcap") -> Log:
    (tmp_path / "s.json").write_text(json.dumps(scenario))
    p = vlm("run", "s.json", "-o", name, "--quiet", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    return read_log(tmp_path / name)


def test_a_stepped_run_writes_the_log_of_vlm_run(tmp_path: Path) -> None:
    scenario = short_scenario(2.0)
    cli = cli_log(tmp_path, scenario)
    sim = vlm_py.Simulation(vlm_py.Scenario.from_json(json.dumps(scenario)), log=tmp_path / "py.mcap")
    while not sim.finished:
        sim.step()
    assert sim.log_note is not None and sim.log_note.startswith(f"log: {tmp_path / 'py.mcap'}")
    py = read_log(tmp_path / "py.mcap")
    assert messages(py) == messages(cli)
    assert py.schemas == cli.schemas and py.attachments == cli.attachments
    assert py.record_types == cli.record_types
    py_summary, cli_summary = (
        {k: v for k, v in log.metadata["vlm.summary"].items() if k not in WALL} for log in (py, cli)
    )
    assert py_summary == cli_summary and py_summary["status"] == "completed"
    run_meta = py.metadata["vlm.run"]
    assert run_meta["scenario_source"] == "vlm.Simulation (short)"
    assert {k: v for k, v in run_meta.items() if k not in WALL | {"scenario_source", "command_line"}} == {
        k: v for k, v in cli.metadata["vlm.run"].items() if k not in WALL | {"scenario_source", "command_line"}
    }
    assert not list(tmp_path.glob(".py.mcap.*.tmp")), "the temporary file is renamed"


def test_the_callers_commands_are_logged_as_the_scheduled_ones(tmp_path: Path) -> None:
    """Commands given at run time give the log of the same commands as a schedule (but for
    the opening line, which counts the scenario's commands, and the scenario attachment)."""
    scenario = short_scenario(2.0)
    schedule = scenario.pop("commands")
    scenario["commands"] = []  # (left out, the paper's own)
    sim = vlm_py.Simulation(vlm_py.Scenario.from_json(json.dumps(scenario)), log=tmp_path / "py.mcap")
    while not sim.finished:
        for c in schedule:
            if abs(c["at_s"] - sim.time_s) < 1e-9:
                sim.command({k: v for k, v in c.items() if k != "at_s"})
        sim.step()
    cli = cli_log(tmp_path, {**scenario, "commands": schedule})
    py = read_log(tmp_path / "py.mcap")
    assert messages(py, skip_first_log=True) == messages(cli, skip_first_log=True)
    events = [m.data["message"] for m in py.topic("/log") if m.data["name"] == "scenario"]
    assert len(events) == len(schedule) and "attitude" in events[1], events


def test_a_run_closed_before_its_end_keeps_a_partial_log(tmp_path: Path) -> None:
    sc = vlm_py.Scenario.paper().with_overrides({"duration_s": 2.0})
    with vlm_py.Simulation(sc, log=tmp_path / "run.mcap") as sim:
        sim.advance_to(0.5)
    assert not (tmp_path / "run.mcap").exists()
    log = read_log(tmp_path / "run.partial.mcap")
    assert log.topic("/log")[-1].data["message"] == "stopped by its caller at t = 0.5 s, before the end"
    assert log.metadata["vlm.summary"]["status"] == "stopped"
    # The samples up to the last one taken: at 100 Hz, 0.49 s (the one at 0.5 s is taken when
    # the period from 0.5 s starts, as in a run interrupted there).
    assert log.topic("/state")[-1].log_time == 490_000_000
    assert sim.log_note is not None and "run.partial.mcap" in sim.log_note
    assert sim.summary()["simulated_time_s"] == 0.5  # the run can still be read
    sim.close()  # a second close does nothing

    # A run that goes away unclosed keeps its partial log too.
    other = vlm_py.Simulation(sc, log=tmp_path / "dropped.mcap")
    other.step()
    del other
    gc.collect()
    assert read_log(tmp_path / "dropped.partial.mcap").metadata["vlm.summary"]["status"] == "stopped"


def test_a_numerical_failure_ends_the_log_and_the_run(tmp_path: Path) -> None:
    # The absurdly stiff plunger of crates/vlm-core/tests/system.rs: it fails in the first period.
    sc = vlm_py.Scenario.paper().with_overrides({"duration_s": 0.2, "valve.damping_n_s_m": 1e-9})
    sim = vlm_py.Simulation(sc, log=tmp_path / "run.mcap")
    with pytest.raises(vlm_py.SimulationError, match="channel\\[0\\].valve.position_m"):
        sim.advance_to(0.1)
    log = read_log(tmp_path / "run.partial.mcap")
    last = log.topic("/log")[-1].data
    assert last["level"] == EXIT_FAILED * 4 and "channel[0].valve.position_m" in last["message"]
    assert log.metadata["vlm.summary"]["status"] == "failed"
    # Stepping a failed run: an error that says when and why it failed.
    for call in (sim.step, lambda: sim.advance_to(0.1), lambda: sim.command("duty", duty=[0.5] * 4)):
        with pytest.raises(ValueError, match=r"the run failed at t = .* s \(.*channel\[0\]\.valve\.position_m.*\): it cannot go on"):
            call()


def test_a_log_path_that_cannot_be_written_is_refused_before_any_step(tmp_path: Path) -> None:
    with pytest.raises(OSError, match=r"nowhere/run.mcap.*directory .*nowhere does not exist"):
        vlm_py.Simulation(vlm_py.Scenario.paper(), log=tmp_path / "nowhere" / "run.mcap")
    with pytest.raises(OSError, match="is a directory"):
        vlm_py.Simulation(vlm_py.Scenario.paper(), log=tmp_path)


def test_the_encoding_is_chosen_as_vlm_run_chooses_it(tmp_path: Path) -> None:
    sc = vlm_py.Scenario.paper().with_overrides({"duration_s": 0.1})
    for encoding, precision, described in [
        ("protobuf", "auto", "protobuf, vlm.* numbers as float"),
        ("protobuf", "double", "protobuf, vlm.* numbers as double"),
        ("json", "auto", "json, numbers to 12 significant digits"),
    ]:
        path = tmp_path / f"{encoding}-{precision}.mcap"
        sim = vlm_py.Simulation(sc, log=path, log_encoding=encoding, log_precision=precision)  # type: ignore[arg-type]
        sim.advance_to(0.1)
        assert read_log(path).metadata["vlm.run"]["message_encoding"] == described
    with pytest.raises(ValueError, match='log_encoding = "xml": must be "protobuf" or "json"'):
        vlm_py.Simulation(sc, log=tmp_path / "x.mcap", log_encoding="xml")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match='log_precision = "double": must be'):
        vlm_py.Simulation(sc, log=tmp_path / "x.mcap", log_encoding="json", log_precision="double")
