"""One definition of a sample (issue 22 item 2): the core's sample parts, the log's `vlm.*`
schemas and `Run.signals` name the same fields, with the same descriptions, so that a field
added to the core (`vlm-core`'s `system::sample`) reaches the log and Python by itself.

Truth: the core's field tables (`vlm._vlm._sample_parts`, from the macro that defines the
structs), compared with what the two adapters actually write: the schemas of a log written
by the installed `vlm` command and the signals of `vlm.simulate`.
"""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import vlm
from vlm import _vlm

mcap_reader: Any = importlib.import_module("mcap.reader")
importlib.import_module("zstandard")

# The log's message of each part, and the layout file with two thrusters (not the paper's
# four), so that the channel count is not built in anywhere.
SCHEMA_OF_PART = {
    "tank": "vlm.Tank",
    "thruster": "vlm.Thruster",
    "valve": "vlm.Valve",
    "attitude": "vlm.Attitude",
    "totals": "vlm.Totals",
}
COMPONENTS = {4: ("w", "x", "y", "z"), 3: ("x", "y", "z")}
EULER = ("roll", "pitch", "yaw")


def core_parts() -> dict[str, list[tuple[str, str]]]:
    """`{part: [(field, description)]}`."""
    return {part: [(name, doc) for name, _, doc in fields] for part, fields in _vlm._sample_parts().items()}


def core_lengths() -> dict[str, int]:
    """How many numbers each field holds."""
    return {name: n for fields in _vlm._sample_parts().values() for name, n, _ in fields}


def log_schemas(tmp_path: Path, thrusters: int, *encoding: str) -> dict[str, Any]:
    """The schemas of a short log with `thrusters` thrusters, in the encoding of `vlm run`'s
    arguments `encoding`: JSON Schemas parsed, protobuf ones as their bytes."""
    sc = vlm.Scenario.paper().with_overrides({"duration_s": 0.05})
    doc = json.loads(sc.to_json())
    doc["thrusters"] = doc["thrusters"][:thrusters]
    doc["commands"] = [{"kind": "duty", "at_s": 0.0, "duty": [0.5] * thrusters}]
    (tmp_path / "s.json").write_text(json.dumps(doc))
    p = subprocess.run(
        [sys.executable, "-m", "vlm", "run", "s.json", "-o", "log.mcap", "--quiet", *encoding],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    with (tmp_path / "log.mcap").open("rb") as f:
        summary = mcap_reader.make_reader(f).get_summary()
        assert summary is not None
        return {s.name: json.loads(s.data) if s.encoding == "jsonschema" else bytes(s.data) for s in summary.schemas.values()}


def test_every_core_field_is_in_its_log_message_with_the_core_description(tmp_path: Path) -> None:
    schemas = log_schemas(tmp_path, 2, "--log-encoding", "json")
    for part, fields in core_parts().items():
        props = schemas[SCHEMA_OF_PART[part]]["properties"]
        # (The schema's properties are in key order; the messages are in the core's.)
        assert set(props) == {"time_s", *(name for name, _ in fields)}, part
        for name, doc in fields:
            assert props[name]["description"] == doc, f"{part}.{name}"
    # The `/control` view gathers fields of the attitude and the thrusters: each is a core
    # field, described as the core describes it.
    core = {name: doc for fields in core_parts().values() for name, doc in fields}
    for name, prop in schemas["vlm.Control"]["properties"].items():
        if name != "time_s":
            assert prop["description"] == core[name], name


def test_every_core_field_is_in_its_protobuf_message_in_order_with_the_core_description(tmp_path: Path) -> None:
    descriptor_pb2: Any = importlib.import_module("google.protobuf.descriptor_pb2")
    (file,) = descriptor_pb2.FileDescriptorSet.FromString(log_schemas(tmp_path, 2)["vlm.State"]).file
    comments = {tuple(loc.path): loc.leading_comments.strip() for loc in file.source_code_info.location}
    index = {m.name: i for i, m in enumerate(file.message_type)}
    for part, fields in core_parts().items():
        name = SCHEMA_OF_PART[part].removeprefix("vlm.")
        message = file.message_type[index[name]]
        # Field k of the core's table is protobuf field k + 1: the core's order is the wire's.
        assert [(f.name, f.number) for f in message.field] == [(n, k + 1) for k, (n, _) in enumerate(fields)], part
        for k, (n, doc) in enumerate(fields):
            assert comments[(4, index[name], 2, k)] == doc, f"{part}.{n}"


def expected_signals(parts: dict[str, list[tuple[str, str]]], thrusters: int) -> list[str]:
    """The signal names the naming scheme of `vlm.simulate` gives the core's fields."""

    def leaves(prefix: str, name: str, shape: int) -> list[str]:
        if shape == 1:
            return [f"{prefix}{name}"]
        comps = EULER if "euler" in name else COMPONENTS[shape]
        return [f"{prefix}{name}.{c}" for c in comps]

    lengths = core_lengths()

    def part(prefix: str, fields: list[tuple[str, str]]) -> list[str]:
        return [leaf for n, _ in fields for leaf in leaves(prefix, n, lengths[n])]

    names = part("tank.", parts["tank"])
    for c in range(thrusters):
        names += part(f"thruster{c}.", parts["thruster"])
        names += part(f"valve{c}.", parts["valve"])
    names += part("attitude.", parts["attitude"])
    names += part("", parts["totals"])
    return names


def test_signals_are_the_core_fields_described_as_the_core_describes_them() -> None:
    parts = core_parts()
    core = {name: doc for fields in parts.values() for name, doc in fields}
    for thrusters in (1, 3):
        sc = vlm.Scenario.paper()
        doc = json.loads(sc.to_json())
        doc["thrusters"] = doc["thrusters"][:thrusters]
        doc["commands"] = []
        doc["duration_s"] = 0.02
        run = vlm.simulate(vlm.Scenario.from_json(json.dumps(doc)))
        assert list(run.signals) == expected_signals(parts, thrusters)
        for name in run.signals:
            top = name.split(".")[0]
            field = name.split(".")[1] if top.startswith(("tank", "thruster", "valve", "attitude")) else top
            assert run.describe(name) == core[field], name


def test_describe_names_what_is_not_a_signal() -> None:
    run = vlm.simulate(vlm.Scenario.paper().with_overrides({"duration_s": 0.01}))
    assert run.describe("thruster0.thrust_n") == "Thrust, eq. (1), N."
    assert "deg" in run.describe("attitude.euler_deg.roll")
    try:
        run.describe("thruster9.thrust_n")
    except KeyError as e:
        assert "thruster9.thrust_n" in str(e)
    else:
        raise AssertionError("no KeyError")
