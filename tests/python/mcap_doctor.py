"""The checks of ``mcap doctor``, re-implemented in Python so that tests can assert a log is clean.

Source followed: ``go/cli/mcap/cmd/doctor.go`` and the lexer it drives, ``go/mcap/lexer.go``, of
foxglove/mcap at commit dff2ac4983d4a6936440f7ab59288df8e4e6cb07: doctor.go's last version, as
the Go CLI was removed in the next commit (e5fadd6f) for the Rust one. The texts are doctor.go's
(parse errors aside: "Failed to parse <record>: ..."). Where doctor.go stops at once (exit status
1), ``doctor()`` ends its report with that error. Records are parsed by ``mcap.records``.

Fatal (reading stops): bad magic at the start of the file; a record cut short by the end of the
file or of a chunk's data (so also a bad trailing magic, though a file ending right after its
Footer passes: Go's lexer reads that as the end); a record with opcode 0; an attachment whose
head doesn't parse. Unknown opcodes are skipped.

Errors: no DataEnd record; no Footer record; a record that doesn't parse; invalid UTF-8 in the
header's profile or library, a schema's name or encoding, a channel's topic, message encoding
or metadata, an attachment's or attachment index's name or media type, a metadata record's
name, keys or values, a metadata index's name; a schema with ID 0; a schema with an empty
encoding but data; two schemas with one ID but other names, encodings or data; two channels
with one ID but other schema IDs, topics, message encodings or metadata; a schema or channel
in the summary section not in the data section; a channel whose schema (not 0) is not in the
data section (yet); a message before its channel; a top-level message with a log time less
than the previous top-level message's; a chunk whose compression is not "", "zstd" or "lz4",
that doesn't decompress, whose size is not its uncompressed_size, or whose uncompressed_crc (if
not 0) is wrong; a record other than schema, channel or message in a chunk; a chunk with
messages whose message_start_time / message_end_time is not their least / greatest log time;
two chunk indexes for one offset; for each chunk index: a channel of its chunk's messages, or
that channel's schema (not 0), not repeated in the summary section, no readable Chunk record at
its offset, a chunk_length other than that record's, a message start or end time, compression,
compressed size or uncompressed size other than the chunk's; more than one Statistics record;
Statistics.message_count not the number of messages; Statistics.message_start_time /
message_end_time not the least / greatest log time (when there are messages).

Warnings: an empty Header.library; a Header.profile other than "", "ros1" and "ros2"; a schema
with empty encoding and data; a schema or channel repeated in the data section; a message in a
chunk with a log time less than the greatest one before it (an error with
``strict_message_order``, doctor's ``--strict-message-order``); a message index or chunk index
record in a file with messages outside chunks (at each such record, as doctor.go does).

Not checked by doctor.go, so not here: DataEnd.data_section_crc, the Footer's offsets and
summary_crc, Summary Offset records, Message Index records' contents, chunk indexes' message
index offsets, Statistics' other counts, attachments' CRCs, message encodings.
"""

from __future__ import annotations

import importlib
import io
import json
import sys
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

records: Any = importlib.import_module("mcap.records")

MAGIC = b"\x89MCAP0\r\n"
ATTACHMENT = 0x09
# The opcodes of Go's TokenTypes, in the order of their numbers; a token's mcap.records class is its name in CamelCase.
TOKENS = dict(zip([0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08, 0x0A, 0x0B, 0x0C, 0x0D, 0x0E, 0x0F], [
    "header", "footer", "schema", "channel", "message", "chunk", "message index", "chunk index", "attachment index",
    "statistics", "metadata", "metadata index", "summary offset", "data end"]))


@dataclass
class Report:
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


class Fatal(Exception):
    """Where doctor.go stops."""


class _Reader:
    """The stream that mcap.records' ``read`` methods take, over one record's body. Short data is an
    error, as in Go's parsers; strings keep invalid UTF-8 (surrogateescape) so it can be reported."""

    def __init__(self, data: bytes) -> None:
        self.data, self.count = data, 0

    def read(self, n: int) -> bytes:
        if n < 0 or self.count + n > len(self.data):
            raise ValueError(f"short buffer: {n} bytes wanted at {self.count} of {len(self.data)}")
        self.count += n
        return self.data[self.count - n : self.count]

    def read1(self) -> int:
        return self.read(1)[0]

    def read2(self) -> int:
        return int.from_bytes(self.read(2), "little")

    def read4(self) -> int:
        return int.from_bytes(self.read(4), "little")

    def read8(self) -> int:
        return int.from_bytes(self.read(8), "little")

    def read_prefixed_string(self) -> str:
        return self.read(self.read4()).decode("utf-8", "surrogateescape")


def _utf8(s: str) -> bool:
    try:
        s.encode("utf-8")
        return True
    except UnicodeEncodeError:
        return False


def _q(s: str) -> str:
    """Go's %q, near enough: JSON's quoting, and \\xNN for each byte that is not UTF-8."""
    quoted = json.dumps(s, ensure_ascii=False)
    return "".join(f"\\x{ord(c) - 0xDC00:02x}" if "\udc80" <= c <= "\udcff" else c for c in quoted)


def _next(f: io.BytesIO, on_attachment: Callable[[bytes], None] | None = None) -> tuple[int, bytes] | None:
    """Go's Lexer.Next with EmitChunks: the next record's opcode and body; None at the end."""
    while True:
        head = f.read(9)
        if not head or head == MAGIC:
            return None
        opcode, length = head[0], int.from_bytes(head[1:], "little")
        name = TOKENS.get(opcode, "attachment" if opcode == ATTACHMENT else f"<unrecognized opcode 0x{opcode:02x}>")
        if len(head) < 9:
            raise Fatal(f"MCAP truncated in record length field after {name} opcode ({opcode:x}), "
                        f"received {len(head)} bytes")
        pos = f.tell()
        remaining = f.seek(0, io.SEEK_END) - pos
        f.seek(pos)
        body = f.read(min(length, remaining))
        if len(body) < length:
            raise Fatal(f"MCAP truncated in {name} (0x{opcode:x}) record content with expected length {length}, "
                        f"data ended after {len(body)} bytes")
        if opcode == ATTACHMENT and on_attachment is not None:
            on_attachment(body)
        elif opcode == 0:
            raise Fatal("invalid zero opcode")
        elif opcode in TOKENS:
            return opcode, body


def _decompress(compression: str, data: bytes) -> bytes:
    if compression == "zstd":
        zstd: Any = importlib.import_module("zstandard")
        return bytes(zstd.ZstdDecompressor().stream_reader(data, read_across_frames=True).read())
    if compression == "lz4":
        return bytes(importlib.import_module("lz4.frame").decompress(data))
    return data


class _Doctor:
    def __init__(self, strict_message_order: bool) -> None:
        self.strict = strict_message_order
        self.report = Report()
        self.schemas: dict[int, Any] = {}  # the data section's, by ID
        self.channels: dict[int, Any] = {}
        self.summary_schema_ids: set[int] = set()
        self.summary_channel_ids: set[int] = set()
        self.chunk_channels: dict[int, set[int]] = {}  # chunk offset -> the channel IDs of its messages
        self.chunk_indexes: dict[int, Any] = {}  # chunk offset -> its ChunkIndex
        self.in_summary = False
        self.message_count, self.min_log_time, self.max_log_time = 0, 2**64 - 1, 0
        self.statistics: Any = None

    def error(self, text: str) -> None:
        self.report.errors.append(text)

    def warn(self, text: str) -> None:
        self.report.warnings.append(text)

    def utf8(self, text: str, *values: str) -> None:
        """An error naming each value that is not valid UTF-8: ``text`` with it for its last ``{}``."""
        for v in values:
            if not _utf8(v):
                head, _, tail = text.rpartition("{}")
                self.error(head + _q(v) + tail)

    def parse(self, opcode: int, body: bytes) -> Any:
        """The record as parsed by mcap.records; None after reporting the error (doctor.go's wording varies)."""
        try:
            cls = getattr(records, TOKENS[opcode].title().replace(" ", ""))
            return cls.read(_Reader(body), len(body)) if opcode == 0x05 else cls.read(_Reader(body))
        except Exception as e:  # noqa: BLE001 - any failure to parse is the file's fault
            self.error(f"Failed to parse {TOKENS[opcode]}: {e}")
            return None

    def attachment(self, body: bytes) -> None:
        r = _Reader(body)
        try:  # Go's parseAttachmentReader: times, name, media type, data size
            r.read8(), r.read8()
            name, media_type = r.read_prefixed_string(), r.read_prefixed_string()
            r.read8()
        except ValueError as e:
            raise Fatal(f"failed to parse attachment: {e}") from e
        self.utf8("Attachment name {} is not valid utf-8", name)
        self.utf8("Attachment media type {} is not valid utf-8", media_type)

    def place(self, r: Any, kind: str, data_section: dict[int, Any], summary_ids: set[int]) -> None:
        """A schema's or channel's place: one in the summary section must be in the data section; one
        repeated in the data section is a warning (other content, an error, is checked by the caller)."""
        if self.in_summary:
            if r.id not in data_section:
                self.error(f"{kind} {r.id} in summary section does not exist in data section")
            summary_ids.add(r.id)
        else:
            if r.id in data_section:
                self.warn(f"Duplicate {kind.split()[0].lower()} records in data section with ID {r.id}")
            data_section[r.id] = r

    def schema(self, s: Any) -> None:
        self.utf8(f"schema with ID ({s.id}) encoding is not valid UTF-8: {{}}", s.encoding)
        self.utf8(f"schema with ID ({s.id}) name is not valid UTF-8: {{}}", s.name)
        if s.encoding == "" and len(s.data) == 0:
            self.warn(f"Schema with ID: {s.id}, Name: {_q(s.name)} has empty Encoding and Data fields")
        elif s.encoding == "":
            self.error(f"Schema with ID: {s.id} has empty Encoding but Data contains: {_q(s.data.decode('latin-1'))}")
        if s.id == 0:
            self.error("Schema.ID 0 is reserved. Do not make Schema records with ID 0.")
        prev = self.schemas.get(s.id)
        if prev is not None:
            for what, a, b in (("names", s.name, prev.name), ("encodings", s.encoding, prev.encoding)):
                if a != b:
                    self.error(f"Two schema records with same ID {s.id} but different {what} ({_q(a)} != {_q(b)})")
            if s.data != prev.data:
                self.error(f"Two schema records with different data present with same ID {s.id}")
        self.place(s, "Schema with id", self.schemas, self.summary_schema_ids)

    def channel(self, c: Any) -> None:
        self.utf8(f"channel with ID ({c.id}) topic is not valid UTF-8: {{}}", c.topic)
        self.utf8(f"channel with ID ({c.id}) message encoding is not valid UTF-8: {{}}", c.message_encoding)
        for k, v in c.metadata.items():  # doctor.go says "key" of both
            self.utf8(f"channel with ID ({c.id}) metadata key is not valid UTF-8: {{}}", k, v)
        prev = self.channels.get(c.id)
        if prev is not None:
            if c.schema_id != prev.schema_id:
                self.error(f"Two channel records with same ID {c.id} but different schema IDs "
                           f"({c.schema_id} != {prev.schema_id})")
            for what, a, b in (("topics", c.topic, prev.topic),
                               ("message encodings", c.message_encoding, prev.message_encoding)):
                if a != b:
                    self.error(f"Two channel records with same ID {c.id} but different {what} ({_q(a)} != {_q(b)})")
            if c.metadata != prev.metadata:
                self.error(f"Two channel records with different metadata present with same ID {c.id}")
        self.place(c, "Channel with ID", self.channels, self.summary_channel_ids)
        if c.schema_id != 0 and c.schema_id not in self.schemas:
            self.error(f"Encountered Channel ({c.id}) with unknown Schema ({c.schema_id})")

    def message(self, m: Any, previous: int, where: str, before: str) -> None:
        """A message's channel and order: against ``previous``, the time ``where`` names."""
        c = self.channels.get(m.channel_id)
        if c is None:
            self.error(f"Got a Message record for channel: {m.channel_id} before a channel {before}.")
        if m.log_time < previous:
            topic = c.topic if c else "<unknown>"  # doctor.go dereferences the missing channel here
            text = f"Message.log_time {m.log_time} on {_q(topic)} is less than the {where} {previous}"
            self.warn(text) if where == "latest log time" and not self.strict else self.error(text)
        self.min_log_time, self.max_log_time = min(self.min_log_time, m.log_time), max(self.max_log_time, m.log_time)
        self.message_count += 1

    def chunk(self, chunk: Any, offset: int) -> None:
        if chunk.compression not in ("", "zstd", "lz4"):
            return self.error(f"Unsupported compression format: {_q(chunk.compression)}")
        try:
            data = _decompress(chunk.compression, chunk.data)
        except Exception as e:  # noqa: BLE001
            return self.error(f"Could not decompress: {e}")
        if len(data) != chunk.uncompressed_size:
            return self.error("Uncompressed chunk data size != Chunk.uncompressed_size")
        if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
            return self.error(f"invalid CRC: {zlib.crc32(data):x} != {chunk.uncompressed_crc:x}")
        times: list[int] = []
        self.chunk_channels[offset] = referenced = set()
        inner = io.BytesIO(data)
        while (token := self.next(inner, None)) is not None:
            opcode, body = token
            if opcode not in (0x03, 0x04, 0x05):
                self.error(f"Illegal record in chunk: {list(TOKENS).index(opcode)} ({TOKENS[opcode]})")
            elif (r := self.parse(opcode, body)) is None:
                pass
            elif opcode == 0x03:
                self.schema(r)
            elif opcode == 0x04:
                self.channel(r)
            else:
                referenced.add(r.channel_id)
                self.message(r, self.max_log_time, "latest log time", "record")
                times.append(r.log_time)
        if times and min(times) != chunk.message_start_time:
            self.error(f"Chunk.message_start_time {chunk.message_start_time} does not match the earliest message "
                       f"log time {min(times)}")
        if times and max(times) != chunk.message_end_time:
            self.error(f"Chunk.message_end_time {chunk.message_end_time} does not match the latest message "
                       f"log time {max(times)}")

    def next(self, f: io.BytesIO, on_attachment: Callable[[bytes], None] | None) -> tuple[int, bytes] | None:
        try:
            return _next(f, on_attachment)
        except Fatal as e:
            raise Fatal(f"Failed to read next token: {e}") from e

    def examine(self, f: io.BytesIO) -> None:
        if (magic := f.read(8)) != MAGIC:
            raise Fatal(f"Invalid magic at start of file, found: {list(magic)}")
        last, data_end, footer, outside, last_time = "header", None, None, False, 0
        while (token := self.next(f, self.attachment)) is not None:
            offset = f.tell() - 9 - len(token[1])
            opcode, last = token[0], TOKENS[token[0]]
            if (r := self.parse(*token)) is None:
                continue
            if opcode == 0x01:
                if r.library == "":
                    self.warn("Set the Header.library field to a value that identifies the software that produced "
                              "the file.")
                self.utf8("header library is not valid utf-8: {}", r.library)
                self.utf8("header profile is not valid utf-8: {}", r.profile)
                if r.profile not in ("", "ros1", "ros2"):
                    self.warn(f"Header.profile field {_q(r.profile)} is not a well-known profile.")
            elif opcode == 0x02:
                footer = r
            elif opcode == 0x03:
                self.schema(r)
            elif opcode == 0x04:
                self.channel(r)
            elif opcode == 0x05:
                outside = True
                self.message(r, last_time, "previous message record time", "info")
                last_time = r.log_time
            elif opcode == 0x06:
                self.chunk(r, offset)
            elif opcode in (0x07, 0x08) and outside:
                self.warn("Message index in file has message records outside chunks. Indexed readers will miss "
                          "these messages.")
            if opcode == 0x08:
                if r.chunk_start_offset in self.chunk_indexes:
                    self.error(f"Multiple chunk indexes found for chunk at offset {r.chunk_start_offset}")
                self.chunk_indexes[r.chunk_start_offset] = r
            elif opcode == 0x0A:
                self.utf8("Attachment name {} in index is not valid utf-8", r.name)
                self.utf8("Attachment media type {} in index is not valid utf-8", r.media_type)
            elif opcode == 0x0B:
                if self.statistics is not None:
                    self.error("File contains multiple Statistics records")
                self.statistics = r
            elif opcode == 0x0C:
                self.utf8("metadata record name is not valid utf-8: {}", r.name)
                for k, v in r.metadata.items():
                    self.utf8(f"metadata with name {_q(r.name)} key is not valid utf-8: {{}}", k)
                    self.utf8(f"metadata with name {_q(r.name)} value is not valid utf-8: {{}}", v)
            elif opcode == 0x0D:
                self.utf8("Metadata name {} in index is not valid utf-8", r.name)
            elif opcode == 0x0F:
                data_end, self.in_summary = r, True
        if data_end is None:
            self.error(f"File does not contain a DataEnd record (last record was {last})")
        if footer is None:
            self.error(f"File does not contain a Footer record (last record was {last})")
        for offset, index in sorted(self.chunk_indexes.items()):  # Go: in map order
            self.chunk_index(f, offset, index)
        st = self.statistics
        if st is not None and self.message_count > 0:
            if st.message_start_time != self.min_log_time:
                self.error(f"Statistics has message start time {st.message_start_time}, but the minimum message "
                           f"start time is {self.min_log_time}")
            if st.message_end_time != self.max_log_time:
                self.error(f"Statistics has message end time {st.message_end_time}, but the maximum message "
                           f"end time is {self.max_log_time}")
        if st is not None and st.message_count != self.message_count:
            self.error(f"Statistics has message count {st.message_count}, but actual number of messages is "
                       f"{self.message_count}")

    def chunk_index(self, f: io.BytesIO, offset: int, index: Any) -> None:
        at = f"Chunk index points to offset {offset} but"
        for cid in sorted(self.chunk_channels.get(offset, ())):
            if cid not in self.summary_channel_ids:
                self.error(f"Indexed chunk at offset {offset} contains messages referencing channel ({cid}) not "
                           "duplicated in summary section")
            sid = self.channels[cid].schema_id if cid in self.channels else 0
            if sid != 0 and sid not in self.summary_schema_ids:
                self.error(f"Indexed chunk at offset {offset} contains messages referencing schema ({sid}) not "
                           "duplicated in summary section")
        f.seek(offset)
        try:
            token = _next(f, self.attachment)
        except Fatal as e:
            return self.error(f"{at} encountered error reading at that offset: {e}")
        if token is None:
            return self.error(f"{at} encountered error reading at that offset: EOF")
        if token[0] != 0x06:
            return self.error(f"{at} the record at this offset is a {TOKENS[token[0]]}")
        if index.chunk_length != 9 + len(token[1]):
            return self.error(f"Chunk index {offset} length mismatch: {index.chunk_length} vs {9 + len(token[1])}.")
        try:
            c = records.Chunk.read(_Reader(token[1]))
        except Exception as e:  # noqa: BLE001
            return self.error(f"{at} encountered error parsing the chunk at that offset: {e}")
        for what, a, b in (("message start time", c.message_start_time, index.message_start_time),
                           ("message end time", c.message_end_time, index.message_end_time),
                           ("compression", _q(c.compression), _q(index.compression)),
                           ("uncompressed size", c.uncompressed_size, index.uncompressed_size)):
            if a != b:
                self.error(f"Chunk at offset {offset} has {what} {a}, but its chunk index has {what} {b}")
        if len(c.data) != index.compressed_size:
            self.error(f"Chunk at offset {offset} has data length {len(c.data)}, but its chunk index has "
                       f"compressed size {index.compressed_size}")


def doctor(path: Path, strict_message_order: bool = False) -> Report:
    """The errors and the warnings of ``mcap doctor [--strict-message-order] path``."""
    d = _Doctor(strict_message_order)
    try:
        d.examine(io.BytesIO(Path(path).read_bytes()))
    except Fatal as e:
        d.error(str(e))
    return d.report


if __name__ == "__main__":
    strict = "--strict-message-order" in sys.argv[1:]
    files = [a for a in sys.argv[1:] if a != "--strict-message-order"]
    if len(files) != 1:
        sys.exit("usage: mcap_doctor.py [--strict-message-order] FILE.mcap")
    report = doctor(Path(files[0]), strict)
    for w in report.warnings:
        print(f"warning: {w}")
    for e in report.errors:
        print(f"error: {e}")
    sys.exit(1 if report.errors else 0)
