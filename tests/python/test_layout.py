"""The Foxglove layout of `vlm layout`: every topic and message path it names exists in the
paper's log (the short paper run of test_cli.py), with a number at that path."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from test_cli import Log, read_log, vlm


@pytest.fixture(scope="module")
def paper_log(tmp_path_factory: pytest.TempPathFactory) -> Log:
    d = tmp_path_factory.mktemp("layout")
    (d / "s.json").write_text(json.dumps({"duration_s": 1.0}))
    p = vlm("run", "s.json", "-o", "paper.mcap", "--quiet", cwd=d)
    assert p.returncode == 0, p.stderr
    return read_log(d / "paper.mcap")


def layout(tmp_path: Path, *args: str) -> dict[str, Any]:
    p = vlm("layout", *args, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    doc: dict[str, Any] = json.loads(p.stdout)
    return doc


def test_every_path_of_the_layout_is_in_the_paper_log(paper_log: Log, tmp_path: Path) -> None:
    doc = layout(tmp_path)
    topics = {m.topic for m in paper_log.messages}
    seen = 0
    for panel_id, config in doc["configById"].items():
        kind = panel_id.split("!")[0]
        if kind == "Plot":
            for series in config["paths"]:
                topic, field = series["value"].rsplit(".", 1)
                assert topic in topics, series["value"]
                message = paper_log.topic(topic)[-1].data
                assert isinstance(message.get(field), (int, float)), series["value"]
                seen += 1
        elif kind == "3D":
            frames = {m.data["child_frame_id"] for m in paper_log.topic("/tf")}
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
    assert thrust == ["/thruster/0.thrust_n", "/thruster/1.thrust_n"]
