"""MCAP inputs read for sense (issue 28): a JSON-encoded ``sensor_msgs/Imu`` is read (the
same trace as its CDR twin), another encoding is refused as unsupported (not as
corrupt), and one topic with several publishers is refused unless one is chosen."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.writer import Writer

from detector.io import ReadError, ReadOptions, read_trace
from paddysim.cli import main
from test_readers import synthetic_trace, write_mcap


def _imu_json(t: float, accel, gyro, frame: str) -> bytes:
    sec = int(np.floor(t))
    return json.dumps(
        {
            "header": {"stamp": {"sec": sec, "nanosec": round((t - sec) * 1e9)}, "frame_id": frame},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            "orientation_covariance": [-1.0] + [0.0] * 8,
            "angular_velocity": dict(zip("xyz", map(float, gyro), strict=True)),
            "linear_acceleration": dict(zip("xyz", map(float, accel), strict=True)),
        }
    ).encode()


def write_json_mcap(path, traces, *, frames=("imu",), channels: int = 1, encoding="json"):
    """``traces`` (one per publisher) as JSON Imu messages on ``/imu`` (one channel, or
    one channel per publisher) with the motor command of the first."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="paddysim-tests")
        imu_schema = w.register_schema(
            name="sensor_msgs/msg/Imu", encoding="jsonschema", data=b"{}"
        )
        motor_schema = w.register_schema(
            name="std_msgs/msg/Float64", encoding="jsonschema", data=b"{}"
        )
        ids = [
            w.register_channel(topic="/imu", message_encoding=encoding, schema_id=imu_schema)
            for _ in range(channels)
        ]
        motor = w.register_channel(
            topic="/motor/command", message_encoding="json", schema_id=motor_schema
        )
        first = traces[0]
        for k in range(first.n):
            ns = round(float(first.t[k]) * 1e9)
            w.add_message(
                channel_id=motor,
                log_time=ns,
                publish_time=ns,
                data=json.dumps({"data": float(first.motor[k])}).encode(),
            )
            for p, (trace, frame) in enumerate(zip(traces, frames, strict=True)):
                at = ns + p * 10_000_000  # the second publisher 10 ms later
                data = _imu_json(at * 1e-9, trace.accel[k], trace.gyro[k], frame)
                cid = ids[p % channels]
                w.add_message(channel_id=cid, log_time=at, publish_time=at, data=data)
        w.finish()


@pytest.fixture
def trace(rng):
    return synthetic_trace(rng)


def test_a_json_imu_mcap_reads_as_its_cdr_twin(trace, tmp_path) -> None:
    write_json_mcap(tmp_path / "j.mcap", [trace])
    write_mcap(tmp_path / "c.mcap", trace)
    a, b = read_trace(tmp_path / "j.mcap"), read_trace(tmp_path / "c.mcap")
    assert np.allclose(a.t, b.t, atol=1e-9) and a.n == b.n
    assert np.array_equal(a.accel, b.accel) and np.array_equal(a.gyro, b.gyro)
    assert np.array_equal(a.motor, b.motor)


def test_the_cli_detects_on_a_json_mcap(trace, tmp_path, capsys) -> None:
    write_json_mcap(tmp_path / "j.mcap", [trace])
    write_mcap(tmp_path / "c.mcap", trace)
    assert main(["detect", str(tmp_path / "j.mcap"), "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert main(["detect", str(tmp_path / "c.mcap"), "--json"]) == 0
    c = json.loads(capsys.readouterr().out)
    assert j["detections"] == c["detections"]


def test_another_encoding_is_unsupported_not_corrupt(trace, tmp_path, capsys) -> None:
    path = tmp_path / "p.mcap"
    write_json_mcap(path, [trace], encoding="protobuf")
    before = path.read_bytes()
    assert main(["detect", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unsupported message encoding 'protobuf'" in err[0], err
    assert "corrupt" not in err[0] and path.read_bytes() == before


@pytest.mark.parametrize("channels", [1, 2])
def test_two_publishers_on_one_topic_are_refused_unless_one_is_chosen(
    trace, rng, tmp_path, capsys, channels
) -> None:
    other = synthetic_trace(rng)
    path = tmp_path / "two.mcap"
    write_json_mcap(path, [trace, other], frames=("imu_a", "imu_b"), channels=channels)
    assert main(["detect", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "topic /imu has 2 publishers" in err[0], err
    assert "choose one with --frame-id" in err[0]
    chosen = read_trace(path, options=ReadOptions(frame_id="imu_b"))
    assert chosen.n == other.n and np.array_equal(chosen.accel, other.accel)
    assert main(["detect", str(path), "--frame-id", "imu_a", "--json"]) == 0
    with pytest.raises(ReadError, match="no publisher chosen"):
        read_trace(path, options=ReadOptions(frame_id="imu_c"))


def test_two_channels_with_one_frame_id_are_chosen_by_channel(trace, rng, tmp_path) -> None:
    other = synthetic_trace(rng)
    path = tmp_path / "same.mcap"
    write_json_mcap(path, [trace, other], frames=("imu", "imu"), channels=2)
    with pytest.raises(ReadError, match="choose one with --channel"):
        read_trace(path)
    second = read_trace(path, options=ReadOptions(channel=2))
    assert np.array_equal(second.accel, other.accel)
