"""The fixed-layout CDR decoders give mcap_ros2's messages, bit for bit, and hand every
other message to it."""

from __future__ import annotations

import struct
from types import SimpleNamespace

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory

from _ros_cases import joint_state_messages
from _wheel_traces import pushed_trace
from detector.io import ros2_msgs
from detector.io.cdr_fixed_decode import DECODERS, FixedCdrDecoderFactory
from detector.io.mcap_writer import Ros2Record, imu_records, stamp_ns, write_ros2_mcap
from detector.io.wheel_io import joint_state_records


def tree(obj):
    """A message as nested dicts and lists, each float as its hex (bit-exact, NaN-safe)."""
    if isinstance(obj, SimpleNamespace):  # mcap_ros2's keep their fields in slots
        fields = getattr(type(obj), "__slots__", None) or list(vars(obj))
        return {k: tree(getattr(obj, k)) for k in fields}
    if isinstance(obj, (list, tuple)):
        return [tree(v) for v in obj]
    if isinstance(obj, float):
        return obj.hex()
    return obj


def _schema(name: str) -> Schema:
    return Schema(id=1, name=name, encoding="ros2msg", data=ros2_msgs.DEFINITIONS[name].encode())


def _decoders(name: str):
    schema = _schema(name)
    fixed = FixedCdrDecoderFactory().decoder_for("cdr", schema)
    dynamic = DecoderFactory().decoder_for("cdr", schema)
    assert fixed is not None and dynamic is not None
    return fixed, dynamic


def _encode(name: str, msg: dict) -> bytes:
    return serialize_dynamic(name, ros2_msgs.DEFINITIONS[name])[name](msg)


VEC = {"x": 1.0, "y": -2.0, "z": 3.5}


def _messages(frame: str) -> dict[str, dict]:
    header = {"stamp": {"sec": 3, "nanosec": 7}, "frame_id": frame}
    return {
        ros2_msgs.IMU: {
            "header": header,
            "orientation": {"x": 0.1, "y": -0.2, "z": 0.3, "w": 0.9},
            "orientation_covariance": [-1.0] + [0.0] * 8,
            "angular_velocity": VEC,
            "angular_velocity_covariance": [0.01 * k for k in range(9)],
            "linear_acceleration": {"x": -0.0, "y": float("nan"), "z": 9.81},
            "linear_acceleration_covariance": [1e-300] * 9,
        },
        ros2_msgs.FLOAT64: {"data": -1.25},
        ros2_msgs.WRENCH_STAMPED: {"header": header, "wrench": {"force": VEC, "torque": VEC}},
        ros2_msgs.ODOMETRY: {
            "header": header,
            "child_frame_id": frame + "x",
            "pose": {
                "pose": {"position": VEC, "orientation": {**VEC, "w": 0.5}},
                "covariance": [0.1 * k for k in range(36)],
            },
            "twist": {
                "twist": {"linear": VEC, "angular": {"x": 4.0, "y": 5.0, "z": 6.0}},
                "covariance": [0.2] * 36,
            },
        },
    }


def test_the_fixed_decoders_are_the_four_fixed_layouts() -> None:
    assert set(DECODERS) == {
        ros2_msgs.IMU,
        ros2_msgs.FLOAT64,
        ros2_msgs.WRENCH_STAMPED,
        ros2_msgs.ODOMETRY,
        ros2_msgs.JOINT_STATE,
    }


@pytest.mark.parametrize("frame", ["", "a", "ab", "abc", "imu_link", "wörld"])
def test_each_layout_decodes_as_the_dynamic_decoder(frame: str) -> None:
    """Every string length (each alignment case) and special floats (-0, NaN, tiny)."""
    for name, msg in _messages(frame).items():
        data = _encode(name, msg)
        fixed, dynamic = _decoders(name)
        assert tree(fixed(data)) == tree(dynamic(data)), name
        assert tree(DECODERS[name](data)) == tree(dynamic(data)), name  # no fallback


@pytest.mark.parametrize("frame", ["", "a", "ab", "abc", "imu_link"])
def test_joint_states_of_every_shape_decode_as_the_dynamic_decoder(frame: str) -> None:
    header = {"stamp": {"sec": 3, "nanosec": 7}, "frame_id": frame}
    fixed, dynamic = _decoders(ros2_msgs.JOINT_STATE)
    for msg in joint_state_messages(header, frame):
        data = _encode(ros2_msgs.JOINT_STATE, msg)
        want = tree(dynamic(data))
        assert tree(fixed(data)) == want == tree(DECODERS[ros2_msgs.JOINT_STATE](data)), msg


def test_end_padding_is_accepted_and_other_sizes_go_to_the_dynamic_decoder() -> None:
    name = ros2_msgs.WRENCH_STAMPED
    data = _encode(name, _messages("imu_link")[name])
    fixed, dynamic = _decoders(name)
    assert tree(fixed(data + b"\0" * 4)) == tree(dynamic(data))
    # 8 extra bytes are no padding: the dynamic decoder reads the message (and ignores
    # the rest, as it always did); the fixed one must not read them as part of it
    assert tree(fixed(data + b"\0" * 8)) == tree(dynamic(data + b"\0" * 8))


def test_a_truncated_message_fails_as_with_the_dynamic_decoder() -> None:
    name = ros2_msgs.IMU
    data = _encode(name, _messages("imu_link")[name])[:-5]
    fixed, dynamic = _decoders(name)
    with pytest.raises(Exception) as want:
        dynamic(data)
    with pytest.raises(type(want.value)):
        fixed(data)


def test_big_endian_cdr_goes_to_the_dynamic_decoder() -> None:
    """Encapsulation kind 0x0000 (CDR big endian): the fixed little-endian layout would
    misread it, so the dynamic decoder decodes it."""
    name = ros2_msgs.FLOAT64
    data = b"\x00\x00\x00\x00" + struct.pack(">d", 2.5)
    fixed, dynamic = _decoders(name)
    assert tree(fixed(data)) == tree(dynamic(data))
    assert fixed(data).data == 2.5


def test_other_channels_are_left_to_the_next_factory() -> None:
    factory = FixedCdrDecoderFactory()
    assert factory.decoder_for("json", _schema(ros2_msgs.IMU)) is None
    assert factory.decoder_for("cdr", None) is None
    assert factory.decoder_for("cdr", _schema(ros2_msgs.STRING)) is None
    other = Schema(id=1, name=ros2_msgs.IMU, encoding="ros1msg", data=b"")
    assert factory.decoder_for("cdr", other) is None


def test_every_message_of_a_written_file_decodes_as_the_dynamic_decoder(rng, tmp_path) -> None:
    trace = pushed_trace(rng, push_n=5.0)  # with wheel channels
    t0 = float(trace.t0_stamp_s)
    records = [
        *imu_records(trace),
        *joint_state_records(trace),
        *[
            Ros2Record(stamp_ns(t0 + t), "/motor/command", ros2_msgs.FLOAT64, {"data": float(u)})
            for t, u in zip(trace.t.tolist(), trace.motor.tolist(), strict=True)
        ],
    ]
    path = tmp_path / "t.mcap"
    write_ros2_mcap(path, records)

    def decoded(factory):
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[factory])
            return [(c.topic, tree(m)) for _s, c, _r, m in reader.iter_decoded_messages()]

    fixed, dynamic = decoded(FixedCdrDecoderFactory()), decoded(DecoderFactory())
    assert len(fixed) == 3 * trace.n > 0
    assert fixed == dynamic
    assert np.isfinite(trace.accel).all()
