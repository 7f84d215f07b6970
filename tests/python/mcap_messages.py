"""Decoding a vlm log's messages, in either of its encodings, into plain Python values.

JSON messages are parsed as they are. Protobuf messages are decoded by the ``mcap`` package's
protobuf decoder (``mcap-protobuf-support``, built on Google's ``protobuf``) from the schema
the log carries, a ``FileDescriptorSet``: nothing of vlm's own goes into reading them. Each
decoded message becomes a dict of every field of its descriptor (a proto3 field equal to its
default is not told apart from an absent one, so every field is read, not just the set ones),
repeated fields lists, enums their numbers, ``google.protobuf.Timestamp`` ``{"seconds",
"nanos"}``.
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Callable
from typing import Any

mcap_protobuf_decoder: Any = importlib.import_module("mcap_protobuf.decoder")
FieldDescriptor: Any = importlib.import_module("google.protobuf.descriptor").FieldDescriptor


def to_dict(message: Any) -> dict[str, Any]:
    """Every field of a decoded protobuf message, recursively."""
    out: dict[str, Any] = {}
    for fd in message.DESCRIPTOR.fields:
        value = getattr(message, fd.name)
        repeated = fd.is_repeated if hasattr(fd, "is_repeated") else fd.label == FieldDescriptor.LABEL_REPEATED
        if fd.message_type is not None:
            out[fd.name] = [to_dict(v) for v in value] if repeated else to_dict(value)
        else:
            out[fd.name] = list(value) if repeated else value
    return out


def decoder(message_encoding: str, schema: Any) -> Callable[[bytes], dict[str, Any]]:
    """The decoder of a channel's messages: ``json`` or ``protobuf`` with its schema record."""
    if message_encoding == "json":
        return lambda data: dict(json.loads(data))
    decode = mcap_protobuf_decoder.DecoderFactory().decoder_for(message_encoding, schema)
    if decode is None:
        raise AssertionError(f"no decoder for {message_encoding!r} with schema {getattr(schema, 'name', None)!r}")
    return lambda data: to_dict(decode(data))
