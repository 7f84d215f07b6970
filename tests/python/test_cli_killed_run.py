"""A `vlm run` killed outright (SIGKILL: no Ctrl-C handling, no cleanup) leaves its temporary
log, ``.<OUT>.<pid>.tmp`` beside OUT, without a summary section or footer. The log writer
flushes every chunk it completes, so a streaming reader recovers the run up to the last
complete chunk; the chunk being filled is cut off and is where reading stops.

The binary is ``$VLM_BIN`` or ``target/debug/vlm`` (``cargo build -p vlm-cli``); without it,
or without the ``mcap`` and ``zstandard`` packages (the test extra), the test fails: a skip
in CI would hide it.
"""

from __future__ import annotations

import io
import json
import os
import signal
import struct
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mcap.exceptions as mcap_exceptions
import mcap.records as mcap_records
import mcap.stream_reader as mcap_stream
import mcap_messages
import pytest
import zstandard  # noqa: F401  (the reader's zstd chunks need it)

ROOT = Path(__file__).resolve().parents[2]

# Generous: the wait is for the log to grow by a few chunks (each about 2.5 s of simulated
# time, well under a second of the run), polled, so a slow or loaded machine only makes the
# test slower.
TIMEOUT_S = 600.0
CHUNKS = 3
# The paper scenario held for a day: hours of work, so the run cannot end before the kill.
LONG_S = 86400.0


def vlm_bin() -> Path:
    env = os.environ.get("VLM_BIN")
    path = Path(env) if env else ROOT / "target" / "debug" / "vlm"
    if not path.is_file():
        pytest.fail(f"the vlm binary is not built ({path}): cargo build -p vlm-cli", pytrace=False)
    return path


@dataclass
class Recovered:
    """What a streaming reader gets out of a log that was cut off."""

    chunks: int = 0
    topics: dict[int, str] = field(default_factory=dict)
    # (topic, sequence, log_time, decoded message) in file order.
    messages: list[tuple[str, int, int, dict[str, Any]]] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    record_types: set[str] = field(default_factory=set)
    # The exception at the truncated tail (None: the log was complete).
    tail: Exception | None = None


def recover(data: bytes) -> Recovered:
    """Reads a log record by record up to where it is cut off. Each chunk is used only once
    the whole of it has been read, so the messages are those of the complete chunks; at the
    tail the reader raises (the end of the file in the middle of a record, or the chunk being
    filled, whose header still holds the writer's placeholder length), and that ends the
    recovery instead of failing it.

    `data` is the file's content read at once: a reader following the file itself while it
    is being written would keep reading what is appended."""
    out = Recovered()
    schemas: dict[int, Any] = {}
    decoders: dict[int, Any] = {}
    with io.BytesIO(data) as f:
        try:
            for record in mcap_stream.StreamReader(f, emit_chunks=True).records:
                out.record_types.add(type(record).__name__)
                if isinstance(record, mcap_records.Metadata):
                    out.metadata[record.name] = dict(record.metadata)
                if not isinstance(record, mcap_records.Chunk):
                    continue
                inner = mcap_stream.breakup_chunk(record, validate_crc=True)
                for r in inner:
                    if isinstance(r, mcap_records.Schema):
                        schemas[r.id] = r
                    elif isinstance(r, mcap_records.Channel):
                        out.topics[r.id] = r.topic
                        decoders[r.id] = mcap_messages.decoder(r.message_encoding, schemas[r.schema_id])
                    elif isinstance(r, mcap_records.Message):
                        decoded = decoders[r.channel_id](r.data)
                        out.messages.append((out.topics[r.channel_id], r.sequence, r.log_time, decoded))
                out.chunks += 1
        except (mcap_exceptions.RecordLengthLimitExceeded, mcap_exceptions.EndOfFile, struct.error) as e:
            # The tail: RecordLengthLimitExceeded at the chunk being filled (its length is
            # still the placeholder 2^64 - 1), EndOfFile where the file ends at or inside a
            # record, struct.error where it ends inside a record's fixed-size fields. Anything
            # else (a complete chunk whose CRC does not match, say) fails the test.
            out.tail = e
    return out


def test_sigkill_leaves_a_log_readable_to_its_last_complete_chunk(tmp_path: Path) -> None:
    (tmp_path / "long.json").write_text(json.dumps({"name": "long", "duration_s": LONG_S}))
    proc = subprocess.Popen(
        [str(vlm_bin()), "run", "long.json", "-o", "out.mcap", "--quiet"],
        cwd=tmp_path,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    temp = tmp_path / f".out.mcap.{proc.pid}.tmp"
    try:
        deadline = time.monotonic() + TIMEOUT_S
        size = -1
        before = Recovered()
        while before.chunks < CHUNKS:
            assert proc.poll() is None, f"the run ended (exit {proc.returncode}) before {CHUNKS} chunks"
            assert time.monotonic() < deadline, f"the log held {before.chunks} chunks after {TIMEOUT_S} s"
            time.sleep(0.1)
            if temp.is_file() and temp.stat().st_size != size:
                content = temp.read_bytes()
                size = len(content)
                before = recover(content)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL

    # Nothing was renamed or removed: the temporary file is all there is.
    assert temp.is_file()
    assert not (tmp_path / "out.mcap").exists()
    assert not (tmp_path / "out.partial.mcap").exists()

    log = recover(temp.read_bytes())
    # Cut off: no summary section, no footer, and the reader stopped with an exception.
    assert log.tail is not None
    assert not log.record_types & {"DataEnd", "Footer", "Statistics", "ChunkIndex"}, log.record_types
    # At least what had been written when the run was killed.
    assert log.chunks >= before.chunks >= CHUNKS
    assert len(log.messages) >= len(before.messages) > 0
    assert log.messages[: len(before.messages)] == before.messages

    # A time-ordered prefix of the run: every topic from sequence 0 without gaps, the state
    # topics at the state rate from t = 0, the start event first.
    assert "vlm.run" in log.metadata and "vlm.summary" not in log.metadata
    times = [m[2] for m in log.messages]
    assert times == sorted(times)
    by_topic: dict[str, list[tuple[int, int, dict[str, Any]]]] = {}
    for topic, sequence, log_time, data in log.messages:
        by_topic.setdefault(topic, []).append((sequence, log_time, data))
    for topic, msgs in by_topic.items():
        assert [m[0] for m in msgs] == list(range(len(msgs))), topic
    period_ns = round(1e9 / float(log.metadata["vlm.run"]["state_rate_hz"]))
    state = by_topic["/state"]  # the default encoding, protobuf
    assert len(state) > 10
    assert [m[1] for m in state] == [k * period_ns for k in range(len(state))]
    assert state[0][2]["tank"]["pressure_pa"] == pytest.approx(5e5)
    assert "scenario 'long' started" in by_topic["/log"][0][2]["message"]
