"""ROS 2 messages recorded in JSON (MCAP ``message_encoding = "json"``, as Foxglove and
``ros2 bag`` converters write them) decoded to objects shaped like the CDR decoder's.

Fields follow the ROS 2 message layout (``header.stamp.sec``/``nanosec`` or the older
``nsec``, ``linear_acceleration.x``...); a missing field reads as its ROS default (zero,
an empty string or list; an Imu without ``orientation_covariance`` has no valid
orientation: ``-1`` first, as ROS marks it).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

#: The message encodings the MCAP reader decodes.
JSON_ENCODING = "json"


class _Message(SimpleNamespace):
    """A decoded JSON message: attributes of the JSON object; a missing one reads as
    an empty message (whose own missing fields read as 0)."""

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        if name == "frame_id":
            return ""
        if name in ("name", "position", "velocity", "effort"):
            return []
        if name.endswith("_covariance"):
            return [-1.0] + [0.0] * 8  # ROS: -1 first marks the quantity as not given
        if name in ("sec", "nanosec", "x", "y", "z", "data"):
            return 0
        if name == "w":
            return 1.0  # the identity quaternion
        return _Message()


def _wrap(value: Any) -> Any:
    if isinstance(value, dict):
        fields = {k: _wrap(v) for k, v in value.items() if isinstance(k, str)}
        if "nsec" in fields and "nanosec" not in fields:
            fields["nanosec"] = fields["nsec"]
        return _Message(**fields)
    if isinstance(value, list):
        return [_wrap(v) for v in value]
    return value


def decode_json(data: bytes) -> Any:
    """A JSON message's bytes as an object with the message's fields as attributes;
    ValueError for bytes that are not a JSON object."""
    value = json.loads(data)
    if not isinstance(value, dict):
        raise ValueError(f"a JSON message must be an object, got {type(value).__name__}")
    return _wrap(value)


class JsonDecoderFactory:
    """An ``mcap`` decoder factory for JSON-encoded messages (any schema)."""

    def decoder_for(self, message_encoding: str, schema: Any) -> Callable[[bytes], Any] | None:
        """:func:`decode_json` for the ``json`` encoding, else None."""
        return decode_json if message_encoding == JSON_ENCODING else None
