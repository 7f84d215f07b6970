"""The Foxglove layout of `vlm layout`: every topic and message path it names exists in the
paper's log (a second of the paper run) of the encoding it is for, with a number at that
path. The paths are resolved as Foxglove's message paths are: `/topic.field.field[index]...`.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest
from test_cli import Log, read_log, vlm


@pytest.fixture(scope="module", params=["protobuf", "json"])
def paper_log(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Log]:
    encoding = str(request.param)
    d = tmp_path_factory.mktemp("layout")
    (d / "s.json").write_text(json.dumps({"duration_s": 1.0}))
    p = vlm("run", "s.json", "-o", "paper.mcap", "--quiet", "--log-encoding", encoding, cwd=d)
    assert p.returncode == 0, p.stderr
    return encoding, read_log(d / "paper.mcap")


def resolve(path: str, topics: set[str], log: Log) -> Any:
    """The value at a Foxglove message path in the last message of its topic."""
    topic = max((t for t in topics if path.startswith(t + ".")), key=len, default=None)
    assert topic is not None, f"{path}: no such topic"
    value: Any = log.topic(topic)[-1].data
    for name, index in re.findall(r"\.([a-z_0-9]+)(?:\[(\d+)\])?", path[len(topic) :]):
        assert isinstance(value, dict) and name in value, f"{path}: no field {name}"
        value = value[name]
        if index:
            assert isinstance(value, list) and int(index) < len(value), f"{path}: no element {index}"
            value = value[int(index)]
    return value


def layout(tmp_path: Path, *args: str) -> dict[str, Any]:
    p = vlm("layout", *args, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    doc: dict[str, Any] = json.loads(p.stdout)
    return doc


def test_every_path_of_the_layout_is_in_the_paper_log(paper_log: tuple[str, Log], tmp_path: Path) -> None:
    encoding, log = paper_log
    doc = layout(tmp_path, "--log-encoding", encoding)
    topics = {m.topic for m in log.messages}
    seen = 0
    for panel_id, config in doc["configById"].items():
        kind = panel_id.split("!")[0]
        if kind == "Plot":
            for series in config["paths"]:
                value = resolve(series["value"], topics, log)
                assert isinstance(value, (int, float)) and not isinstance(value, bool), series["value"]
                seen += 1
        elif kind == "3D":
            frames = {m.data["child_frame_id"] for m in log.topic("/tf")}
            assert config["followTf"] in frames
            assert {f"thruster_{c}" for c in range(4)} <= frames
            assert set(config["topics"]) <= topics
        elif kind == "RosOut":
            assert config["topicToRender"] in topics
        else:
            pytest.fail(f"a panel of an unexpected type: {panel_id}")
    # Thrust and chamber pressure of the four thrusters, tank pressure and propellant, attitude error.
    assert seen == 2 * 4 + 3


def test_the_layout_follows_the_scenarios_thrusters_and_is_written_to_a_file(tmp_path: Path) -> None:
    p = vlm("layout", "two_thruster_yaw_couple", cwd=tmp_path)
    assert p.returncode == 2 and "two_thruster_yaw_couple" in p.stderr  # a file, not a built-in name
    (tmp_path / "two.json").write_text(vlm("scenario", "two_thruster_yaw_couple", cwd=tmp_path).stdout)
    p = vlm("layout", "two.json", "-o", "two-layout.json", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    doc = json.loads((tmp_path / "two-layout.json").read_text())
    thrust = [s["value"] for s in doc["configById"]["Plot!thrust"]["paths"]]
    assert thrust == ["/state.thrusters[0].thrust_n", "/state.thrusters[1].thrust_n"]
    p = vlm("layout", "two.json", "--log-encoding", "json", cwd=tmp_path)
    thrust = [s["value"] for s in json.loads(p.stdout)["configById"]["Plot!thrust"]["paths"]]
    assert thrust == ["/thruster/0.thrust_n", "/thruster/1.thrust_n"]
