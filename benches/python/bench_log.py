"""The log's size and cost (issue 25 item 4), printed as Markdown rows.

1. ``size``: the paper run's log (600 s, 100 Hz) in each encoding, `vlm run`'s default
   (protobuf, ``float`` at the paper's tolerance), protobuf with ``double``, and JSON: file
   size against the JSON log, what it is made of (compressed chunks, message index, the
   rest) and, per topic, the messages' bytes before compression and compressed alone (zstd
   level 3, as the log's chunks are). The issue's target is a quarter of the JSON log.
2. ``numbers``: the samples' numbers themselves, every number of every `/state` message as a
   float, compressed by zstd at levels 3 and 19 as one stream row by row and column by column
   (the smaller is shown): what any encoding of the same numbers as floats needs before it
   adds a message structure, an index, time stamps or `/tf`. It decides whether a quarter of
   the JSON log is reachable with the same content.
3. ``cost``: the paper run with its log against the run without, in both stepping modes,
   alternated (``--repeat`` pairs; the machine is shared and noisy, so the minimum and the
   median of each are shown): the issue asks for at most 10 %.

Run: ``.venv/bin/python benches/python/bench_log.py [--vlm target/release/vlm]`` (``make
bench`` builds the release binary first). ``--quick`` (``make test``'s smoke run): 20 s of
the paper scenario, one repetition, so that the bench is known to run, not to measure.
"""

from __future__ import annotations

import argparse
import collections
import importlib
import json
import statistics
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
mcap_stream: Any = importlib.import_module("mcap.stream_reader")
mcap_records: Any = importlib.import_module("mcap.records")
mcap_reader: Any = importlib.import_module("mcap.reader")
zstandard: Any = importlib.import_module("zstandard")
DecoderFactory: Any = importlib.import_module("mcap_protobuf.decoder").DecoderFactory

ENCODINGS = {
    "protobuf, float (default)": (),
    "protobuf, double": ("--log-precision", "double"),
    "json": ("--log-encoding", "json"),
}


def run(vlm: Path, scenario: Path, *args: str) -> float:
    """Wall time of one `vlm run`, s."""
    t0 = time.perf_counter()
    subprocess.run([str(vlm), "run", str(scenario), "-q", *args], check=True, capture_output=True)
    return time.perf_counter() - t0


def anatomy(path: Path) -> dict[str, Any]:
    """What a log is made of: compressed chunk bytes, message index bytes, and per topic
    the message count, the bytes before compression and compressed alone."""
    chunks = index = 0
    topics: dict[int, str] = {}
    data: dict[str, list[bytes]] = collections.defaultdict(list)
    with path.open("rb") as f:
        for r in mcap_stream.StreamReader(f, emit_chunks=True).records:
            if isinstance(r, mcap_records.Chunk):
                chunks += len(r.data)
                for m in mcap_stream.breakup_chunk(r):
                    if isinstance(m, mcap_records.Channel):
                        topics[m.id] = m.topic
                    elif isinstance(m, mcap_records.Message):
                        data[topics[m.channel_id]].append(m.data)
            elif isinstance(r, mcap_records.MessageIndex):
                # Opcode, length, channel id, array length, then 16 bytes a message.
                index += 1 + 8 + 2 + 4 + 16 * len(r.records)
    z = zstandard.ZstdCompressor(level=3)
    per_topic = {
        t: (len(ms), sum(map(len, ms)), len(z.compress(b"".join(ms)))) for t, ms in sorted(data.items())
    }
    return {"size": path.stat().st_size, "chunks": chunks, "index": index, "topics": per_topic}


def columns(path: Path) -> list[np.ndarray]:
    """Every number of `/state` as float32 columns (one per field and thruster)."""
    cols: dict[str, list[list[float]]] = collections.defaultdict(list)
    with path.open("rb") as f:
        reader = mcap_reader.make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, _, m in reader.iter_decoded_messages(topics=["/state"]):
            parts = [("tank", m.tank), ("attitude", m.attitude), ("totals", m.totals)]
            parts += [(f"thruster{c}", t) for c, t in enumerate(m.thrusters)]
            parts += [(f"valve{c}", v) for c, v in enumerate(m.valves)]
            for name, part in parts:
                for fd in part.DESCRIPTOR.fields:
                    v = getattr(part, fd.name)
                    cols[f"{name}.{fd.name}"].append(list(v) if fd.is_repeated else [v])
    return [np.asarray(v, dtype=np.float32) for v in cols.values()]


def size_bench(vlm: Path, scenario: Path, work: Path) -> Path:
    rows = []
    json_size = 0
    default = work / "protobuf.mcap"
    for name, args in reversed(list(ENCODINGS.items())):
        out = default if not args else work / f"{args[-1]}.mcap"
        run(vlm, scenario, "-o", str(out), *args)
        a = anatomy(out)
        json_size = json_size or a["size"]
        rest = a["size"] - a["chunks"] - a["index"]
        rows.append((name, a))
        print(
            f"| size | {name} | {a['size'] / 1e6:.2f} MB | {a['size'] / json_size:.3f} of JSON | "
            f"chunks {a['chunks'] / 1e6:.2f} MB, message index {a['index'] / 1e6:.2f} MB, rest {rest / 1e6:.2f} MB |"
        )
        for topic, (n, raw, alone) in a["topics"].items():
            if raw > 1e5:
                print(f"| size | {name}: {topic} | {n} messages | {raw / n:.0f} B each | {raw / 1e6:.2f} MB raw, {alone / 1e6:.2f} MB zstd alone |")
    print(f"| size | a quarter of the JSON log | {json_size / 4e6:.2f} MB | 0.250 | the issue's target |")
    return default


def bound_bench(default: Path, json_size: int) -> None:
    cols = columns(default)
    rows = np.concatenate(cols, axis=1)
    for level in (3, 19):
        z = zstandard.ZstdCompressor(level=level)
        by_row = len(z.compress(rows.tobytes()))
        by_column = sum(len(z.compress(c.tobytes())) for c in cols)
        best = min(by_row, by_column)
        print(
            f"| numbers | /state's {rows.shape[1]} numbers as floats, zstd {level} | {best / 1e6:.2f} MB | "
            f"{best / json_size:.3f} of JSON | the smaller of row by row ({by_row / 1e6:.2f} MB) and column by "
            f"column ({by_column / 1e6:.2f} MB); no message structure, index, time or /tf |"
        )


def cost_bench(vlm: Path, scenario: Path, work: Path, repeats: int) -> None:
    for mode in ((), ("--fast",)):
        times: dict[str, list[float]] = {"no log": [], "log": []}
        for _ in range(repeats):
            times["no log"].append(run(vlm, scenario, "--no-log", *mode))
            times["log"].append(run(vlm, scenario, "-o", str(work / "cost.mcap"), *mode))
        lo, med = ({k: f(v) for k, v in times.items()} for f in (min, statistics.median))
        label = "fast" if mode else "exact"
        print(
            f"| cost | {label}, no log / log | min {lo['no log']:.2f} / {lo['log']:.2f} s "
            f"({lo['log'] / lo['no log'] - 1:+.1%}) | median {med['no log']:.2f} / {med['log']:.2f} s "
            f"({med['log'] / med['no log'] - 1:+.1%}) | {repeats} alternated pairs |"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vlm", type=Path, default=ROOT / "target" / "release" / "vlm")
    ap.add_argument("--quick", action="store_true", help="20 s of the paper scenario, once: only that it runs")
    ap.add_argument("--repeat", type=int, default=5, help="alternated pairs of the cost bench")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        scenario = work / "paper.json"
        doc = json.loads((ROOT / "scenarios" / "paper.json").read_text())
        if a.quick:
            doc["duration_s"] = 20.0
        scenario.write_text(json.dumps(doc))
        print("| bench | case | value | ratio | notes |")
        print("|---|---|---|---|---|")
        default = size_bench(a.vlm, scenario, work)
        bound_bench(default, (work / "json.mcap").stat().st_size)
        cost_bench(a.vlm, scenario, work, 1 if a.quick else a.repeat)


if __name__ == "__main__":
    main()
