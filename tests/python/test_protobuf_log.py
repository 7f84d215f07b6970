"""The default log, protobuf, read back by the ``mcap`` package with its protobuf decoder
(``mcap-protobuf-support``) from the schemas the log carries, against the JSON log of the
same run (``--log-encoding json``, checked against its JSON Schemas in test_cli.py).

Same content: every field of every JSON message is a field of the protobuf log at the same
log time, and the other way round, with the values equal to what each encoding keeps of the
simulator's double: the JSON log rounds to 12 significant digits (relative error at most
5e-12), the protobuf log's ``double`` is the value itself and its ``float`` the nearest single
(relative error at most 2^-24), so the two agree to the sum of the two roundings, the bound
each comparison states. The runs are deterministic, so the two logs hold the same samples.
"""

from __future__ import annotations

import importlib
import json
import math
from pathlib import Path
from typing import Any

import mcap_doctor
import pytest
from test_cli import Log, read_log, short_scenario, vlm

mcap_reader: Any = importlib.import_module("mcap.reader")
mcap_protobuf_decoder: Any = importlib.import_module("mcap_protobuf.decoder")

#: Relative rounding of the JSON log (12 significant digits: half a unit of the 12th).
JSON_ROUNDING = 5e-12
#: Relative rounding of a float (IEEE single, round to nearest).
FLOAT_ROUNDING = 2.0**-24
#: The smallest normal float: below it a float keeps fewer significant bits; a value this
#: small is compared absolutely.
FLOAT_TINY = 2.0**-126

#: The JSON topics of one sample and where their fields are in `vlm.State`.
PARTS = {"/tank": "tank", "/attitude": "attitude", "/totals": "totals"}


def run(tmp_path: Path, name: str, *args: str, duration_s: float = 3.0) -> Log:
    (tmp_path / "s.json").write_text(json.dumps(short_scenario(duration_s)))
    p = vlm("run", "s.json", "-o", name, "-q", *args, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    return read_log(tmp_path / name)


#: The 3 s run in each encoding: the arguments of `vlm run`.
ENCODINGS = {"json": ("--log-encoding", "json"), "single": (), "double": ("--log-precision", "double")}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Log, Path]]:
    """Each encoding's log of the 3 s run, read back, and its file."""
    d = tmp_path_factory.mktemp("encodings")
    return {name: (run(d, f"{name}.mcap", *args), d / f"{name}.mcap") for name, args in ENCODINGS.items()}


@pytest.fixture(scope="module")
def logs(runs: dict[str, tuple[Log, Path]]) -> dict[str, Log]:
    return {name: log for name, (log, _) in runs.items()}


def close(got: Any, want: Any, rounding: float, where: str) -> None:
    """`got` equals `want` but for `rounding` (relative) plus the JSON log's rounding."""
    if isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), f"{where}: {got!r} vs {want!r}"
        for i, (g, w) in enumerate(zip(got, want)):
            close(g, w, rounding, f"{where}[{i}]")
        return
    assert isinstance(got, (int, float)) and math.isfinite(got), f"{where}: {got!r}"
    bound = (rounding + JSON_ROUNDING) * abs(want) + (FLOAT_TINY if rounding == FLOAT_ROUNDING else 0.0)
    assert abs(got - want) <= bound, f"{where}: {got!r} vs {want!r} (bound {bound:.3g})"


def same_fields(pb: dict[str, Any], js: dict[str, Any], rounding: float, where: str) -> None:
    """Every field of the JSON message (but its `time_s`) is the protobuf one's, and no other."""
    js = {k: v for k, v in js.items() if k != "time_s"}
    assert set(pb) == set(js), f"{where}: only protobuf {set(pb) - set(js)}, only JSON {set(js) - set(pb)}"
    for k, v in js.items():
        close(pb[k], v, rounding, f"{where}.{k}")


@pytest.mark.parametrize(("precision", "rounding"), [("single", FLOAT_ROUNDING), ("double", 0.0)])
def test_the_protobuf_log_holds_what_the_json_log_holds(
    logs: dict[str, Log], precision: str, rounding: float
) -> None:
    js, pb = logs["json"], logs[precision]
    n_thrusters = 4
    states = pb.topic("/state")
    assert len(states) == 301  # 100 Hz over 3 s and the final sample
    assert [m.sequence for m in states] == list(range(301))
    assert {m.topic for m in pb.messages} == {"/state", "/tf", "/log"}  # no /valves without --pwm-detail
    by_time = {m.log_time: m.data for m in states}
    assert len(by_time) == len(states)
    compared = 0
    for m in js.messages:
        if m.topic in ("/tf", "/log"):
            continue
        state = by_time[m.log_time]
        where = f"{m.topic} at {m.log_time} ns"
        # time_s is a double in both encodings, so the JSON log's is the rounded protobuf one.
        close(state["time_s"], m.data["time_s"], 0.0, f"{where}.time_s")
        if m.topic in PARTS:
            same_fields(state[PARTS[m.topic]], m.data, rounding, where)
        elif m.topic.startswith("/thruster/"):
            same_fields(state["thrusters"][int(m.topic.rsplit("/", 1)[1])], m.data, rounding, where)
        elif m.topic.startswith("/valve/"):
            same_fields(state["valves"][int(m.topic.rsplit("/", 1)[1])], m.data, rounding, where)
        elif m.topic == "/control":
            # Not repeated: the commands are attitude's and the thrusters' fields of the same name.
            close(state["attitude"]["torque_command_n_m"], m.data["torque_command_n_m"], rounding, where)
            close(state["attitude"]["unmet_torque_n_m"], m.data["unmet_torque_n_m"], rounding, where)
            close([t["thrust_command_n"] for t in state["thrusters"]], m.data["thrust_command_n"], rounding, where)
        else:
            pytest.fail(f"a JSON topic the protobuf log does not hold: {m.topic}")
        compared += 1
    assert compared == 301 * (3 + 2 * n_thrusters + 1)
    for state in by_time.values():
        assert len(state["thrusters"]) == len(state["valves"]) == n_thrusters

    # /tf and /log: Foxglove's messages, the same in both encodings.
    for topic in ("/tf", "/log"):
        a, b = js.topic(topic), pb.topic(topic)
        assert [(m.log_time, m.sequence) for m in a] == [(m.log_time, m.sequence) for m in b], topic
        for ma, mb in zip(a, b):
            stamp = mb.data["timestamp"]
            assert {"sec": stamp["seconds"], "nsec": stamp["nanos"]} == ma.data["timestamp"]
            rest = {k: v for k, v in mb.data.items() if k != "timestamp"}
            if topic == "/tf":
                for k in ("translation", "rotation"):
                    close([rest[k][c] for c in ma.data[k]], list(ma.data[k].values()), 0.0, f"/tf.{k}")
                    rest[k] = ma.data[k]
            assert rest == {k: v for k, v in ma.data.items() if k != "timestamp"}, topic
    wall = {"wall_time_s", "real_time_factor", "end_time_utc"}
    summaries = [{k: v for k, v in log.metadata["vlm.summary"].items() if k not in wall} for log in (js, pb)]
    assert summaries[0] == summaries[1]


def test_the_schemas_are_file_descriptor_sets_with_every_field_described(logs: dict[str, Log]) -> None:
    descriptor_pb2: Any = importlib.import_module("google.protobuf.descriptor_pb2")
    pb = logs["single"]
    assert set(pb.schemas) == {"vlm.State", "foxglove.FrameTransform", "foxglove.Log"}
    files = descriptor_pb2.FileDescriptorSet.FromString(pb.schemas["vlm.State"]).file
    (vlm_file,) = files
    assert vlm_file.package == "vlm"
    messages = {m.name: m for m in vlm_file.message_type}
    assert set(messages) == {"Tank", "Thruster", "Valve", "Attitude", "Totals", "State", "Valves"}
    # Each part's numbers are floats here (the paper's rtol), and each field has its doc.
    documented = {tuple(loc.path): loc.leading_comments for loc in vlm_file.source_code_info.location}
    for index, m in enumerate(vlm_file.message_type):
        for k, f in enumerate(m.field):
            if m.name not in ("State", "Valves"):
                assert f.type == f.TYPE_FLOAT, f"{m.name}.{f.name}"
            assert documented.get((4, index, 2, k), "").strip(), f"{m.name}.{f.name} has no description"
    assert "Pa" in documented[(4, 0, 2, [f.name for f in messages["Tank"].field].index("pressure_pa"))]
    # Foxglove's own: the field numbers of its published foxglove/FrameTransform.proto.
    tf_files = descriptor_pb2.FileDescriptorSet.FromString(pb.schemas["foxglove.FrameTransform"]).file
    tf = {f.name: f.number for f in tf_files[-1].message_type[0].field}
    assert tf == {"timestamp": 1, "parent_frame_id": 2, "child_frame_id": 3, "translation": 4, "rotation": 5}


def test_the_valve_detail_is_its_own_topic(tmp_path: Path) -> None:
    js = run(tmp_path, "json.mcap", "--pwm-detail", "--log-rate", "50", "--log-encoding", "json", duration_s=0.5)
    pb = run(tmp_path, "pb.mcap", "--pwm-detail", "--log-rate", "50", "--log-precision", "double", duration_s=0.5)
    assert len(pb.topic("/state")) == 26  # 50 Hz over 0.5 s, and the end
    valves = pb.topic("/valves")
    for c in range(4):
        detail = js.topic(f"/valve/{c}")
        assert [m.log_time for m in detail] == [m.log_time for m in valves]
        for mj, mp in zip(detail, valves):
            same_fields(mp.data["valves"][c], mj.data, 0.0, f"/valves[{c}] at {mj.log_time}")
    assert len(valves) > 101 + 50  # every period start, every falling edge, the end


#: The 3 s run's protobuf log against its JSON log, measured (2026-12-22): 138 097 and
#: 208 678 bytes against 306 926. (The paper run's 600 s: 0.38 and 0.64, docs/performance.md;
#: a short run's fixed part, the schemas and the scenario, weighs more.)
SINGLE_MEASURED = 0.450
DOUBLE_MEASURED = 0.680


def test_the_protobuf_logs_are_smaller_than_the_json_one(runs: dict[str, tuple[Log, Path]]) -> None:
    """Regression limits on the size of the 3 s run's log against the JSON one: the measured
    ratios with 10 % slack."""
    size = {name: path.stat().st_size for name, (_, path) in runs.items()}
    assert size["single"] < SINGLE_MEASURED * 1.1 * size["json"], size
    assert size["double"] < DOUBLE_MEASURED * 1.1 * size["json"], size


def test_every_log_is_doctor_clean(runs: dict[str, tuple[Log, Path]], tmp_path: Path) -> None:
    """`mcap doctor`'s checks (`mcap_doctor`, its Go source re-implemented; the command itself
    cannot be installed here) find nothing, not even a warning, in strict message order: each
    encoding's log, the valve detail's, and the partial log of a numerical failure."""
    paths = [path for _, path in runs.values()]
    run(tmp_path, "detail.mcap", "--pwm-detail", duration_s=0.5)
    paths.append(tmp_path / "detail.mcap")
    (tmp_path / "f.json").write_text(json.dumps(short_scenario(1.0, integrator={"max_step_s": 1e-15})))
    p = vlm("run", "f.json", "-o", "failed.mcap", "-q", cwd=tmp_path)
    assert p.returncode == 1, p.stderr
    paths.append(tmp_path / "failed.partial.mcap")
    for path in paths:
        report = mcap_doctor.doctor(path, strict_message_order=True)
        assert (report.errors, report.warnings) == ([], []), path.name


def test_the_doctor_finds_a_damaged_log(runs: dict[str, tuple[Log, Path]], tmp_path: Path) -> None:
    """The check above can fail: a byte flipped inside the chunks and a cut-off file are
    errors (more of `mcap doctor`'s faults were injected when the module was written)."""
    data = runs["single"][1].read_bytes()
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0xFF  # the chunks are nearly all of the file
    (tmp_path / "flipped.mcap").write_bytes(bytes(flipped))
    (tmp_path / "cut.mcap").write_bytes(data[: 2 * len(data) // 3])
    for name in ("flipped.mcap", "cut.mcap"):
        assert mcap_doctor.doctor(tmp_path / name).errors, name
