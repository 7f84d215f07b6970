"""Tests of the `vlm` command: its MCAP logs read back with the `mcap` package, and its
answers to bad input (exit codes, messages naming the file and the field).

The binary is ``$VLM_BIN`` or ``target/debug/vlm`` under the repository root (``make
build`` / ``cargo build -p vlm-cli`` builds it). Reading zstd chunks needs the ``mcap`` and
``zstandard`` packages, protobuf messages ``mcap-protobuf-support`` (``make venv`` installs
them). A missing binary or package fails these tests: nothing here is skipped.

The closed-loop run whose every message is checked against its schema (``short_run``) and the
valve detail are logged in JSON (``--log-encoding json``), the other runs in the default
protobuf; ``test_protobuf_log.py`` checks the protobuf log against the JSON one field by field.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import re
import signal
import subprocess
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mcap_messages
import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"

mcap_reader: Any = importlib.import_module("mcap.reader")
mcap_stream: Any = importlib.import_module("mcap.stream_reader")
mcap_records: Any = importlib.import_module("mcap.records")
importlib.import_module("zstandard")  # the mcap package reads zstd chunks through it

# A simulated duration that no run reaches in a test: 1e9 s is 2e11 PWM periods of 5 ms,
# each at least one integrator step, so days of work at the ~80x real time that `vlm run`
# logs at here. The tests whose point is that a run stops early (an unwritable output, a
# SIGINT) use it, so that finishing first is impossible rather than unlikely.
ENDLESS_S = 1e9

STATE_TOPICS = [
    "/tank",
    *(f"/thruster/{c}" for c in range(4)),
    "/attitude",
    "/control",
    "/totals",
]
VALVE_TOPICS = [f"/valve/{c}" for c in range(4)]
EXIT_USAGE = 2
EXIT_FAILED = 1
EXIT_INTERRUPTED = 130


def vlm_bin() -> Path:
    env = os.environ.get("VLM_BIN")
    path = Path(env) if env else ROOT / "target" / "debug" / "vlm"
    if not path.is_file():
        pytest.fail(f"the vlm binary is not built ({path}): cargo build -p vlm-cli", pytrace=False)
    return path


def vlm(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(vlm_bin()), *args],
        cwd=cwd,
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=300,
    )


def short_scenario(duration_s: float, **extra: Any) -> dict[str, Any]:
    """The paper's parameters with a short thrust step and an attitude command."""
    s: dict[str, Any] = {
        "name": "short",
        "duration_s": duration_s,
        "commands": [
            {"kind": "thrust", "at_s": 0.0, "thrust_n": [5e-4, 5e-4, 5e-4, 5e-4]},
            {"kind": "attitude", "at_s": 1.0, "roll_deg": 10.0, "pitch_deg": 0.0, "yaw_deg": 5.0},
        ],
    }
    s.update(extra)
    return s


@dataclass
class Message:
    topic: str
    schema_name: str
    sequence: int
    log_time: int
    publish_time: int
    data: dict[str, Any]


@dataclass
class Log:
    """Everything read back from one MCAP file."""

    statistics: Any
    schemas: dict[str, Any] = field(default_factory=dict)
    channels: dict[int, str] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    record_types: Counter[str] = field(default_factory=Counter)

    def topic(self, name: str) -> list[Message]:
        return [m for m in self.messages if m.topic == name]


def read_log(path: Path) -> Log:
    """Every record of a log, its messages decoded in either encoding (`mcap_messages`): JSON
    schemas parsed, a protobuf schema kept as its `FileDescriptorSet` bytes."""
    with path.open("rb") as f:
        reader = mcap_reader.make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None, "no summary section"
        assert summary.statistics is not None, "no statistics"
        log = Log(statistics=summary.statistics)
        encodings = {channel.message_encoding for channel in summary.channels.values()}
        assert len(encodings) == 1 and encodings <= {"json", "protobuf"}, encodings
        (encoding,) = encodings
        for schema in summary.schemas.values():
            assert schema.encoding == ("jsonschema" if encoding == "json" else "protobuf"), schema.name
            log.schemas[schema.name] = json.loads(schema.data) if encoding == "json" else bytes(schema.data)
        decoders = {}
        for cid, channel in summary.channels.items():
            log.channels[int(cid)] = str(channel.topic)
            decoders[int(cid)] = mcap_messages.decoder(encoding, summary.schemas[channel.schema_id])
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            log.messages.append(
                Message(
                    topic=channel.topic,
                    schema_name=schema.name,
                    sequence=message.sequence,
                    log_time=message.log_time,
                    publish_time=message.publish_time,
                    data=decoders[channel.id](message.data),
                )
            )
        for m in reader.iter_metadata():
            log.metadata[m.name] = dict(m.metadata)
        for a in reader.iter_attachments():
            log.attachments[a.name] = bytes(a.data)
    # The raw record sequence: chunks, message indexes, the summary section.
    with path.open("rb") as f:
        for record in mcap_stream.StreamReader(f, emit_chunks=True).records:
            log.record_types[type(record).__name__] += 1
    return log


def check_value(value: Any, schema: dict[str, Any], where: str) -> None:
    """A small JSON Schema check: the keywords the log's schemas use."""
    if "oneOf" in schema:
        assert any(value == alt.get("const") for alt in schema["oneOf"]), f"{where}: {value!r}"
        return
    kind = schema.get("type")
    if kind == "object":
        assert isinstance(value, dict), where
        props: dict[str, Any] = schema.get("properties", {})
        for key in schema.get("required", []):
            assert key in value, f"{where}: missing {key}"
        if schema.get("additionalProperties") is False:
            extra = set(value) - set(props)
            assert not extra, f"{where}: fields not in the schema: {extra}"
        for key, v in value.items():
            if key in props:
                check_value(v, props[key], f"{where}.{key}")
    elif kind == "array":
        assert isinstance(value, list), where
        assert schema.get("minItems", 0) <= len(value) <= schema.get("maxItems", len(value)), where
        for i, v in enumerate(value):
            check_value(v, schema["items"], f"{where}[{i}]")
    elif kind == "number":
        assert isinstance(value, (int, float)) and not isinstance(value, bool), f"{where}: {value!r}"
        assert math.isfinite(value), where
    elif kind == "integer":
        assert isinstance(value, int) and not isinstance(value, bool), f"{where}: {value!r}"
        assert value >= schema.get("minimum", value), where
        assert value <= schema.get("maximum", value), where
    elif kind == "string":
        assert isinstance(value, str), where
    elif kind == "boolean":
        assert isinstance(value, bool), where


# ---- a short closed-loop run, logged at the default rate -----------------------------


@dataclass
class Run:
    log: Log
    summary: dict[str, Any]
    duration_s: float


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    d = tmp_path_factory.mktemp("short")
    (d / "s.json").write_text(json.dumps(short_scenario(3.0)))
    p = vlm("run", "s.json", "-o", "log.mcap", "--json", "--log-encoding", "json", cwd=d)
    assert p.returncode == 0, p.stderr
    assert not list(d.glob(".*.tmp")), "temporary file left behind"
    return Run(log=read_log(d / "log.mcap"), summary=json.loads(p.stdout), duration_s=3.0)


def test_message_counts_equal_the_summary_statistics(short_run: Run) -> None:
    log = short_run.log
    stats = log.statistics
    assert stats.message_count == len(log.messages)
    counts = Counter(m.topic for m in log.messages)
    by_topic = {log.channels[int(cid)]: n for cid, n in stats.channel_message_counts.items()}
    assert by_topic == dict(counts)
    # 100 Hz over 3 s: t = 0, 0.01, ..., 2.99 s and the final sample at 3 s.
    for topic in STATE_TOPICS + VALVE_TOPICS:
        assert counts[topic] == 301, topic
    # /tf: the attitude with every sample and each of the four thruster frames once at t = 0.
    assert counts["/tf"] == 301 + 4
    assert stats.message_start_time == 0
    assert stats.message_end_time == 3_000_000_000
    assert stats.attachment_count == 1
    assert stats.metadata_count == 2


def test_indexes_and_summary_section_are_written(short_run: Run) -> None:
    types = short_run.log.record_types
    for record in ("Header", "Chunk", "MessageIndex", "ChunkIndex", "Statistics", "SummaryOffset", "Footer"):
        assert types[record] > 0, record
    assert types["AttachmentIndex"] == 1
    assert types["MetadataIndex"] == 2


def test_every_topic_has_a_schema_that_its_messages_follow(short_run: Run) -> None:
    log = short_run.log
    for name, schema in log.schemas.items():
        assert schema["type"] == "object", name
        assert schema["properties"], name
    seen: set[str] = set()
    for m in log.messages:
        if m.topic not in seen:
            seen.add(m.topic)
        check_value(m.data, log.schemas[m.schema_name], m.topic)
    assert seen == set(STATE_TOPICS + VALVE_TOPICS + ["/log", "/tf"])


def test_log_times_are_simulated_ns_non_decreasing_per_channel(short_run: Run) -> None:
    last: dict[str, tuple[int, int]] = {}
    for m in short_run.log.messages:
        assert m.log_time == m.publish_time
        if m.topic in last:
            seq, t = last[m.topic]
            assert m.sequence == seq + 1, m.topic
            assert m.log_time >= t, m.topic
        else:
            assert m.sequence == 0, m.topic
        last[m.topic] = (m.sequence, m.log_time)
    for m in short_run.log.topic("/tank"):
        # Samples every 10 ms, on exact integer nanoseconds; time_s is the same time in
        # seconds (truth; tolerance: the float's rounding at <= 3 s, 1e-12 s).
        assert m.log_time % 10_000_000 == 0
        assert m.data["time_s"] == pytest.approx(m.log_time * 1e-9, abs=1e-12)


def test_tf_is_a_foxglove_frame_transform_of_the_attitude(short_run: Run) -> None:
    log = short_run.log
    schema = log.schemas["foxglove.FrameTransform"]
    assert set(schema["properties"]) == {"timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"}
    everything = log.topic("/tf")
    # The layout: each thruster's frame in the body frame, once at t = 0 (first on /tf).
    frames = [m for m in everything if m.data["parent_frame_id"] == "body"]
    assert [f.data["child_frame_id"] for f in frames] == [f"thruster_{c}" for c in range(4)]
    assert all(f.log_time == 0 for f in frames)
    tfs = [m for m in everything if m.data["parent_frame_id"] != "body"]
    attitudes = {m.log_time: m.data for m in log.topic("/attitude")}
    assert all(m.schema_name == "foxglove.FrameTransform" for m in tfs)
    for m in tfs:
        d = m.data
        assert set(d["timestamp"]) == {"sec", "nsec"}
        assert d["timestamp"]["sec"] * 1_000_000_000 + d["timestamp"]["nsec"] == m.log_time
        assert d["parent_frame_id"] == "inertial"
        assert d["child_frame_id"] == "body"
        assert d["translation"] == {"x": 0.0, "y": 0.0, "z": 0.0}
        r = d["rotation"]
        assert set(r) == {"x", "y", "z", "w"}
        # Truth: a unit quaternion; the /attitude quaternion of the same sample. Tolerance:
        # the log's 12 significant digits (measured 5e-13 on the norm, 0 on the components).
        assert math.sqrt(r["x"] ** 2 + r["y"] ** 2 + r["z"] ** 2 + r["w"] ** 2) == pytest.approx(1.0, abs=1e-9)
        w, x, y, z = attitudes[m.log_time]["quaternion"]
        assert (r["w"], r["x"], r["y"], r["z"]) == pytest.approx((w, x, y, z), abs=1e-11)
    # The attitude command at 1 s turns the spacecraft (w below 1 by more than the log's
    # rounding).
    assert tfs[-1].data["rotation"]["w"] < 1.0 - 1e-9


def test_log_topic_has_foxglove_log_events(short_run: Run) -> None:
    events = short_run.log.topic("/log")
    assert all(m.schema_name == "foxglove.Log" for m in events)
    assert all(1 <= m.data["level"] <= 5 for m in events)
    texts = [m.data["message"] for m in events]
    assert "started" in texts[0]
    assert any("thrust command" in t for t in texts)
    attitude = [m for m in events if "attitude command" in m.data["message"]]
    assert len(attitude) == 1 and attitude[0].log_time == 1_000_000_000
    assert "completed" in texts[-1]
    assert events[-1].data["file"] == "s.json"


def test_metadata_and_scenario_attachment(short_run: Run) -> None:
    log = short_run.log
    start = log.metadata["vlm.run"]
    assert start["software"] == "vlm"
    assert start["version"]
    assert start["start_time_utc"].endswith("Z")
    assert int(start["start_time_unix_ns"]) > 1_600_000_000 * 10**9
    end = log.metadata["vlm.summary"]
    assert end["status"] == "completed"
    s = short_run.summary
    assert float(end["total_impulse_n_s"]) == s["total_impulse_n_s"]
    assert float(end["simulated_time_s"]) == s["simulated_time_s"] == 3.0
    scenario = json.loads(log.attachments["scenario.json"])
    # As run, with every default filled in.
    assert scenario["duration_s"] == 3.0
    assert scenario["tank"]["initial_pressure_pa"] == 500000.0
    assert scenario["recorder"]["rate_hz"] == 100.0
    assert len(scenario["commands"]) == 2


def test_json_summary_has_the_core_fields_and_matches_the_log(short_run: Run) -> None:
    s = short_run.summary
    for key in (
        "name",
        "simulated_time_s",
        "total_impulse_n_s",
        "propellant_expelled_kg",
        "mean_specific_impulse_s",
        "mass_balance_relative_error",
        "valve_steps",
        "attitude_responses",
        "steps",
        "wall_time_s",
        "real_time_factor",
    ):
        assert key in s, key
    last = short_run.log.topic("/totals")[-1].data
    assert last["time_s"] == 3.0
    # Truth: the same totals. Tolerance: the log keeps 12 significant digits (a relative
    # rounding of at most 5e-12; measured 7e-13 and 1.4e-12), limit 1e-11.
    assert last["total_impulse_n_s"] == pytest.approx(s["total_impulse_n_s"], rel=1e-11, abs=0.0)
    assert last["propellant_expelled_kg"] == pytest.approx(s["propellant_expelled_kg"], rel=1e-11, abs=0.0)
    # Truth: impulse is the integral of thrust, here by the trapezoid rule on the 100 Hz
    # thrust samples. Regression limit on that coarse quadrature (the valves switch within
    # each 5 ms period): measured 0.26 %, limit 5 %.
    thrust = [m.data["total_thrust_n"] for m in short_run.log.topic("/totals")]
    trapezoid = sum(0.5 * (a + b) * 0.01 for a, b in zip(thrust, thrust[1:]))
    assert trapezoid == pytest.approx(s["total_impulse_n_s"], rel=0.05, abs=0.0)


def test_summary_table_is_aligned_with_units(tmp_path: Path) -> None:
    (tmp_path / "s.json").write_text(json.dumps(short_scenario(0.5)))
    p = vlm("run", "s.json", "--no-log", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0] == "run summary: short (completed)"
    header = lines[1]
    assert header.split() == ["quantity", "value", "unit"]
    value_end = header.index("value") + len("value")
    rows: dict[str, tuple[str, str]] = {}
    for line in lines[2:]:
        if not line.strip():
            break
        cells = re.split(r"\s{2,}", line.strip())
        label, value, unit = (cells + [""])[:3]
        # Values right-aligned under "value", units left-aligned after them.
        assert line.index(value, len("  " + label)) + len(value) == value_end, line
        rows[label] = (value, unit)
    assert rows["simulated time"] == ("0.500000", "s")
    assert rows["total impulse"][1] == "N s"
    assert rows["final tank pressure"][1] == "Pa"
    assert rows["mass balance error"][1] == "(relative)"


def test_pwm_detail_logs_the_valves_at_every_edge(tmp_path: Path) -> None:
    (tmp_path / "s.json").write_text(json.dumps(short_scenario(0.5)))
    p = vlm("run", "s.json", "-o", "d.mcap", "--pwm-detail", "--log-rate", "50", "-q", "--log-encoding", "json", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    log = read_log(tmp_path / "d.mcap")
    assert len(log.topic("/tank")) == 26  # 50 Hz over 0.5 s, and the end
    valve = log.topic("/valve/0")
    # Every 5 ms period start, every falling edge, the end.
    assert len(valve) > 101 + 50
    volts = {m.data["voltage_v"] for m in valve}
    assert volts == {0.0, 12.0}
    assert json.loads(log.attachments["scenario.json"])["recorder"]["pwm_edges"] is True


@pytest.mark.parametrize("name", ["single_thruster_step", "open_loop_coast"])
def test_shipped_scenarios_run(name: str, tmp_path: Path) -> None:
    p = vlm("run", str(SCENARIOS / f"{name}.json"), "-o", "x.mcap", "--json", "-q", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["name"] == name
    log = read_log(tmp_path / "x.mcap")
    assert log.statistics.message_count == len(log.messages)


def test_shipped_paper_scenario_is_the_built_in_one(tmp_path: Path) -> None:
    p = vlm("scenario", "paper", cwd=tmp_path)
    assert p.returncode == 0
    assert p.stdout == (SCENARIOS / "paper.json").read_text()


def test_paper_scenario_truncated_reads_back(tmp_path: Path) -> None:
    paper = json.loads((SCENARIOS / "paper.json").read_text())
    paper["duration_s"] = 2.0
    (tmp_path / "paper2.json").write_text(json.dumps(paper))
    p = vlm("run", "paper2.json", "-o", "paper.mcap", "-q", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    log = read_log(tmp_path / "paper.mcap")
    assert len(log.topic("/state")) == 201
    # 2 s of the paper log, about 1/300 of the full run's size. Regression limit: measured
    # 111 kB, limit 333 kB (2/300 of 50 MB).
    size = (tmp_path / "paper.mcap").stat().st_size
    assert size < 50e6 / 300 * 2, size


# ---- bad input: exit code 2, one message naming the file and the field ---------------


BAD_INPUTS = {
    "malformed_json": ('{"duration_s": 2.0 "tank": {}}', ["bad.json:1:20", "expected `,` or `}`"]),
    "wrong_type": ('{"tank": {"initial_pressure_pa": "high"}}', ["tank.initial_pressure_pa", '"high"', "f64"]),
    "unknown_field": ('{"thruster": {"throat_area": 1e-9}}', ["thruster.throat_area", "unknown field"]),
    "negative_area": ('{"thruster": {"throat_area_m2": -1e-9}}', ["thruster.throat_area_m2", "-0.000000001", "> 0"]),
    "negative_mass": ('{"spacecraft": {"mass_kg": -2}}', ["spacecraft.mass_kg", "-2"]),
    "zero_duration": ('{"duration_s": 0}', ["duration_s = 0", "must be"]),
    "negative_duration": ('{"duration_s": -1}', ["duration_s = -1", "must be"]),
    "pressure_outside_antoine_range": (
        '{"thruster": {"knee_pressure_pa": 5e7}}',
        ["thruster.knee_pressure_pa", "50000000", "must be in"],
    ),
    "duty_above_one": (
        '{"commands": [{"kind": "duty", "at_s": 0, "duty": [0, 1.01, 0, 0]}]}',
        ["commands[0].duty[1] = 1.01", "[0, 1]"],
    ),
    "nan": ('{"tank": {"volume_m3": NaN}}', ["tank.volume_m3", "NaN", "finite"]),
    "infinite": ('{"tank": {"volume_m3": 1e999}}', ["tank.volume_m3", "out of range", "finite"]),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_scenario_exits_2_naming_file_and_field(case: str, tmp_path: Path) -> None:
    text, needles = BAD_INPUTS[case]
    (tmp_path / "bad.json").write_text(text)
    for args in (["check", "bad.json"], ["run", "bad.json", "-o", "out.mcap", "-q"]):
        p = vlm(*args, cwd=tmp_path)
        assert p.returncode == EXIT_USAGE, (args, p.stderr)
        err = p.stderr.strip()
        assert len(err.splitlines()) == 1, err
        assert "bad.json" in err, err
        for needle in needles:
            assert needle in err, (needle, err)
        assert "panicked" not in err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["bad.json"], "nothing written"


def test_missing_file_exits_2(tmp_path: Path) -> None:
    p = vlm("run", "nope.json", cwd=tmp_path)
    assert p.returncode == EXIT_USAGE
    assert "nope.json: cannot read the scenario file" in p.stderr


def test_directory_exits_2(tmp_path: Path) -> None:
    (tmp_path / "d").mkdir()
    p = vlm("check", "d", cwd=tmp_path)
    assert p.returncode == EXIT_USAGE
    assert "d: is a directory" in p.stderr


@pytest.mark.parametrize(("out", "needle"), [("adir", "is a directory"), ("afile/x.mcap", "not a directory")])
def test_unwritable_output_exits_2_before_running(out: str, needle: str, tmp_path: Path) -> None:
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("x")
    (tmp_path / "s.json").write_text(json.dumps(short_scenario(ENDLESS_S)))
    t0 = time.monotonic()
    p = vlm("run", "s.json", "-o", out, cwd=tmp_path)
    assert p.returncode == EXIT_USAGE, p.stderr
    assert out in p.stderr and needle in p.stderr, p.stderr
    assert p.stdout == "", "no summary: nothing was run"
    # Before running: the check takes milliseconds, the endless run days; 60 s is far from
    # both (a loaded machine's process start-up included).
    assert time.monotonic() - t0 < 60


def test_bad_log_rate_exits_2(tmp_path: Path) -> None:
    for rate in ("0", "-5", "1000", "nan", "inf"):
        p = vlm("run", "--no-log", "--log-rate", rate, cwd=tmp_path)
        assert p.returncode == EXIT_USAGE, rate
        assert "--log-rate" in p.stderr, p.stderr


# ---- faults during a run: the log so far is kept, finished and readable ------------


def test_numerical_failure_exits_1_with_a_finished_log(tmp_path: Path) -> None:
    # A step bound below the integrator's 1e-14 s floor: the first step underflows, after
    # the first sample has been recorded.
    s = short_scenario(2.0, integrator={"max_step_s": 1e-15})
    (tmp_path / "s.json").write_text(json.dumps(s))
    p = vlm("run", "s.json", "-o", "out.mcap", cwd=tmp_path)
    assert p.returncode == EXIT_FAILED, p.stderr
    assert "numerical failure at t = " in p.stderr
    assert "panicked" not in p.stderr
    assert not (tmp_path / "out.mcap").exists()
    log = read_log(tmp_path / "out.partial.mcap")
    last = log.topic("/log")[-1].data
    assert last["level"] == 4
    assert "numerical failure" in last["message"]
    assert log.metadata["vlm.summary"]["status"] == "failed"


def test_sigint_exits_130_and_leaves_a_readable_log(tmp_path: Path) -> None:
    (tmp_path / "s.json").write_text(json.dumps(short_scenario(ENDLESS_S)))
    proc = subprocess.Popen(
        [str(vlm_bin()), "run", "s.json", "-o", "out.mcap"],
        cwd=tmp_path,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # SIGINT only once the run has observably produced samples. The log's preamble
        # (header, metadata, the scenario attachment, the schemas: 4.5 kB here) is written
        # at the start; past 64 KiB the temporary log holds chunks of samples too, and a
        # sample is at most ~4 kB of messages before compression, so at least 15 samples.
        # The deadline bounds only a run that never starts; the endless run cannot finish
        # before the signal.
        deadline = time.monotonic() + 120
        while not any(p.stat().st_size > 64 * 1024 for p in tmp_path.glob(".out.mcap.*.tmp")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the run did not start writing samples"
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        # The run polls the flag once per PWM period (microseconds of work), then finishes
        # the log: milliseconds; 60 s bounds it on a loaded machine, far below the endless run.
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == EXIT_INTERRUPTED, err
    assert "interrupted at t = " in err
    assert not (tmp_path / "out.mcap").exists(), "OUT holds only complete runs"
    assert not list(tmp_path.glob(".*.tmp"))
    log = read_log(tmp_path / "out.partial.mcap")
    assert log.statistics.message_count == len(log.messages)
    assert len(log.topic("/state")) > 10
    last = log.topic("/log")[-1].data
    assert last["level"] == 3
    assert "interrupted" in last["message"]
    end = log.metadata["vlm.summary"]
    assert end["status"] == "interrupted"
    assert 0.0 < float(end["simulated_time_s"]) < ENDLESS_S
    assert "run summary: short (interrupted)" in out
