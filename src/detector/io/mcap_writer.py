"""Write a detector run as a ROS 2 MCAP file: the input IMU plus estimates and detections.

Topics (CDR, ``ros2msg`` schemas from :mod:`detector.io.ros2_msgs`, profile ros2):

- ``/imu`` (sensor_msgs/msg/Imu, frame ``imu_link``): the trace the detector saw,
  re-encoded (after mounting and resampling), and ``/motor/command``
  (std_msgs/msg/Float64) from ``trace.motor``;
- ``/detector/<name>`` (std_msgs/msg/Float64): every per-sample series of the result
  (``a_x_hat``, ``beta_hat``, ``accel_band_power``, ``beta_band_power``, ...);
- ``/detector/detections`` (``paddysim_msgs/msg/CollisionDetection``, its definition in
  the file): one message per detection, header stamp = the collision time, fields
  ``t_collision_s``, ``t_decision_s``, ``strength``, ``p_stranded``, ``t_risk_s`` (s from
  the first sample, NaN when undefined), ``method``, ``wavelet``, ``mode``, logged at the
  decision time (offline: the last sample's time);
- ``/detector/collision_time`` (std_msgs/msg/Float64): the same detections' collision
  times, s from the first sample, logged at the decision time (plottable);
- ``/detector/p_stranded`` (std_msgs/msg/Float64): each detection's probability of
  stranding (the profile's risk model), logged when it was estimated;
- ``/detector/stranded_now`` (std_msgs/msg/Float64): 0 / 1 at every sample, 1 from the
  stranded-now time on (only for recordings the stranded-now rule judges);
- ``/detector/push_force`` and ``/detector/push_force_smoothed`` (std_msgs/msg/Float64):
  the force observer's estimate of the ridge's push on the robot at every sample, N,
  positive against the heading, and its trailing 1 s average (only for recordings with
  wheel channels; :mod:`detector.estimation.force_observer`);
- with a ROS input (MCAP, rosbag2): every input topic and metadata record, copied as
  they are, instead of the re-encoded ``/imu`` and ``/motor/command``;
- metadata record ``detector.run``: method, wavelet, mode, source, t0_stamp_s, warnings.

Log time = ``trace.t0_stamp_s`` + t (ns); times inside messages are s from the first
IMU sample, like every time the detector reports.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.writer import _library_identifier
from scipy.spatial.transform import Rotation

from detector.fileio import atomic_path
from detector.io import ros2_msgs
from detector.io.cdr_fixed import ENCODERS
from detector.io.ros2_msgs import FLOAT64
from detector.trace import ImuTrace

#: Name of the metadata record describing the run.
RUN_METADATA = "detector.run"
#: Frame id of the IMU messages (REP-105 style name).
IMU_FRAME = "imu_link"
_NS_PER_S = 1_000_000_000
#: MCAP chunk size, bytes (mcap_ros2's Writer's default).
_CHUNK_SIZE = 1024 * 1024


def stamp_ns(t_s: float) -> int:
    """A time in s as integer ns (MCAP log time), rounded; negative times clamp to 0."""
    return max(0, round(t_s * _NS_PER_S))


def ros_time(t_s: float) -> dict[str, int]:
    """A ``builtin_interfaces/Time`` (sec, nanosec) for a time in s."""
    ns = stamp_ns(t_s)
    return {"sec": ns // _NS_PER_S, "nanosec": ns % _NS_PER_S}


@dataclass(frozen=True)
class Ros2Record:
    """One message to write: log time (ns), topic, full type name, message (a dict), or
    instead of the dict its CDR bytes already encoded (``data``, e.g. by
    :func:`detector.io.cdr_fixed.encode_stamped_rows`)."""

    ns: int
    topic: str
    schema: str
    message: dict[str, Any] | None = None
    data: bytes | None = None


@dataclass(frozen=True, kw_only=True)
class RawRecord:
    """One message copied as it is from an input recording: log and publish time (ns),
    topic, its schema (name, encoding such as ``ros2msg``, text) and the encoded bytes in
    ``message_encoding`` (e.g. ``cdr``)."""

    ns: int
    topic: str
    schema: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str
    data: bytes
    publish_ns: int | None = None


@dataclass(frozen=True, kw_only=True)
class ImuCovariances:
    """Row-major 3x3 covariances of the Imu message (sensor_msgs/Imu conventions:
    all zeros = unknown; orientation[0] = -1 = orientation not produced)."""

    orientation: tuple[float, ...] = (0.0,) * 9  # rad^2
    angular_velocity: tuple[float, ...] = (0.0,) * 9  # (rad/s)^2
    linear_acceleration: tuple[float, ...] = (0.0,) * 9  # (m/s^2)^2


_NOT_PRODUCED = (-1.0,) + (0.0,) * 8


def imu_records(
    trace: ImuTrace, *, covariances: ImuCovariances | None = None, topic: str = "/imu"
) -> list[Ros2Record]:
    """``sensor_msgs/msg/Imu`` messages of ``trace``, stamped ``t0_stamp_s + t``.

    Orientation: the quaternion (x, y, z, w) of the ZYX roll/pitch/yaw angles; without
    angles the identity with ``orientation_covariance[0] = -1`` (not produced).
    """
    cov = covariances or ImuCovariances()
    if trace.angles is None:
        quats = np.tile([0.0, 0.0, 0.0, 1.0], (trace.n, 1))
        orientation_cov = list(_NOT_PRODUCED)
    else:
        quats = Rotation.from_euler("ZYX", trace.angles[:, ::-1]).as_quat()
        orientation_cov = list(cov.orientation)
    out = []
    for k in range(trace.n):
        t = trace.t0_stamp_s + float(trace.t[k])
        a, w, q = trace.accel[k], trace.gyro[k], quats[k]
        msg = {
            "header": {"stamp": ros_time(t), "frame_id": IMU_FRAME},
            "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]},
            "orientation_covariance": orientation_cov,
            "angular_velocity": {"x": w[0], "y": w[1], "z": w[2]},
            "angular_velocity_covariance": list(cov.angular_velocity),
            "linear_acceleration": {"x": a[0], "y": a[1], "z": a[2]},
            "linear_acceleration_covariance": list(cov.linear_acceleration),
        }
        out.append(Ros2Record(ns=stamp_ns(t), topic=topic, schema=ros2_msgs.IMU, message=msg))
    return out


def write_ros2_mcap(
    out_path: str | os.PathLike[str],
    records: list[Ros2Record],
    *,
    metadata: dict[str, dict[str, str]] | None = None,
    raw: list[RawRecord] | None = None,
) -> None:
    """Write ``records`` (and the ``raw`` records copied from an input) as a ROS 2 MCAP
    file (atomically), in log-time order.

    Schemas come from :data:`detector.io.ros2_msgs.DEFINITIONS`; messages are CDR
    (``mcap_ros2`` writer, profile ros2, zstd chunks); sequence numbers count per topic.
    ``metadata`` maps record names to string key/values.  Channels carry no
    ``offered_qos_profiles``: rosbag2's MCAP plugin treats it as optional and plays
    with its default QoS.
    """
    # stable: ties keep their order (the encoded records before the copied ones)
    ordered: list[Ros2Record | RawRecord] = sorted([*records, *(raw or [])], key=lambda r: r.ns)
    with atomic_path(out_path) as tmp, open(tmp, "wb") as f:
        # mcap_ros2's Writer, with the fixed-layout types encoded by detector.io.cdr_fixed
        # (the same bytes, a fraction of the time): same header, schema, channel and
        # message records in the same order.
        # data-section CRC: schema, channel and metadata records lie outside the chunks, so
        # only it lets a reader detect a flipped bit in them (mcap_reader.verify_mcap)
        writer = McapWriter(
            f,
            chunk_size=_CHUNK_SIZE,
            compression=CompressionType.ZSTD,
            enable_crcs=True,
            enable_data_crcs=True,
        )
        writer.start(profile="ros2", library=_library_identifier())
        schemas: dict[str, tuple[int, Any]] = {}
        channels: dict[str, int] = {}
        sequence: dict[str, int] = {}
        raw_schemas: dict[tuple[str, str, bytes], int] = {}
        raw_channels: dict[tuple[str, int, str], int] = {}
        for r in ordered:
            if isinstance(r, RawRecord):
                skey = (r.schema, r.schema_encoding, r.schema_data)
                if skey not in raw_schemas:
                    raw_schemas[skey] = (
                        writer.register_schema(r.schema, r.schema_encoding, r.schema_data)
                        if r.schema
                        else 0  # a schemaless channel
                    )
                ckey = (r.topic, raw_schemas[skey], r.message_encoding)
                if ckey not in raw_channels:
                    raw_channels[ckey] = writer.register_channel(
                        topic=r.topic, message_encoding=r.message_encoding, schema_id=ckey[1]
                    )
                seq = sequence.get(r.topic, 0)
                sequence[r.topic] = seq + 1
                writer.add_message(
                    channel_id=raw_channels[ckey],
                    log_time=r.ns,
                    publish_time=r.ns if r.publish_ns is None else r.publish_ns,
                    sequence=seq,
                    data=bytes(r.data),
                )
                continue
            if r.schema not in schemas:
                text = ros2_msgs.DEFINITIONS[r.schema]
                sid = writer.register_schema(r.schema, SchemaEncoding.ROS2, text.encode())
                encoder = ENCODERS.get(r.schema) or serialize_dynamic(r.schema, text)[r.schema]
                schemas[r.schema] = (sid, encoder)
            sid, encoder = schemas[r.schema]
            if r.topic not in channels:
                channels[r.topic] = writer.register_channel(
                    topic=r.topic, message_encoding=MessageEncoding.CDR, schema_id=sid
                )
            seq = sequence.get(r.topic, 0)
            sequence[r.topic] = seq + 1
            writer.add_message(
                channel_id=channels[r.topic],
                log_time=r.ns,
                publish_time=r.ns,
                sequence=seq,
                data=r.data if r.data is not None else encoder(r.message),
            )
        for name, data in (metadata or {}).items():
            writer.add_metadata(name, data)
        writer.finish()


def _maybe_float(v: Any) -> float | None:
    if v is None:
        return None
    f = float(v)
    return f if np.isfinite(f) else None


def _nan(v: float | None) -> float:
    return float("nan") if v is None else float(v)


#: Topics of the detector's outputs; an input's topics under this prefix are replaced.
DETECTOR_PREFIX = "/detector/"


def write_detection_mcap(
    out_path: str | os.PathLike[str],
    trace: ImuTrace,
    result: Any,
    *,
    source: str | None = None,
    inputs: list[RawRecord] | None = None,
    input_metadata: dict[str, dict[str, str]] | None = None,
    risks: list[Any] | None = None,
    t_stranded_s: float | bool | None = False,
    push_force: dict[str, Any] | None = None,
) -> None:
    """Write ``trace`` and a ``detector.pipeline.DetectionResult`` to ``out_path`` (atomic).

    ``result`` needs ``method``, ``wavelet``, ``mode``, ``detections`` (each with
    ``t_collision_s``, ``t_decision_s``, ``strength``; s from the first sample),
    ``series`` (dict of arrays with a time key ``"t"``, s) and ``warnings``.
    ``inputs``: the input recording's messages (:mod:`detector.io.passthrough`), copied
    as they are (but for topics under ``/detector/``) instead of re-encoding the trace
    on ``/imu`` and ``/motor/command``; ``input_metadata`` its metadata records (kept but
    ``detector.run``).  ``risks``: one risk estimate per detection (``p_stranded``,
    ``t_risk_s``; None entries or list: no risk model).  ``t_stranded_s``: the
    stranded-now time (s; None: never; False: not judged, no topic).  ``push_force``:
    topic suffix -> a push estimate per sample of ``trace`` (N; None: no topics).
    """
    series = dict(getattr(result, "series", {}) or {})
    t_series = np.asarray(series.pop("t", trace.t), dtype=float)
    t_end = float(trace.t[-1]) if trace.n else 0.0
    base = trace.t0_stamp_s
    records: list[Ros2Record] = []
    if inputs is None:
        records += imu_records(trace)
        if trace.motor is not None:
            for k in range(trace.n):
                msg = {"data": float(trace.motor[k])}
                ns = stamp_ns(base + float(trace.t[k]))
                records.append(
                    Ros2Record(ns=ns, topic="/motor/command", schema=FLOAT64, message=msg)
                )
    for name, values in sorted(series.items()):
        arr = np.asarray(values, dtype=float)
        if arr.ndim != 1 or arr.shape != t_series.shape:
            continue  # only per-sample scalar series become topics
        topic = f"{DETECTOR_PREFIX}{name}"
        for t, v in zip(t_series, arr, strict=True):
            ns = stamp_ns(base + float(t))
            records.append(
                Ros2Record(ns=ns, topic=topic, schema=FLOAT64, message={"data": float(v)})
            )
    risk_list = list(risks or [None] * len(result.detections))
    for det, risk in zip(result.detections, risk_list, strict=True):
        records += _detection_records(det, risk, result, base, t_end)
    if t_stranded_s is not False:
        t_now = _maybe_float(t_stranded_s)
        for t in trace.t:
            stuck = t_now is not None and float(t) >= t_now
            records.append(
                Ros2Record(
                    ns=stamp_ns(base + float(t)),
                    topic=f"{DETECTOR_PREFIX}stranded_now",
                    schema=FLOAT64,
                    message={"data": 1.0 if stuck else 0.0},
                )
            )
    for name, values in sorted((push_force or {}).items()):
        for t, v in zip(trace.t, np.asarray(values, dtype=float), strict=True):
            records.append(
                Ros2Record(
                    ns=stamp_ns(base + float(t)),
                    topic=f"{DETECTOR_PREFIX}{name}",
                    schema=FLOAT64,
                    message={"data": float(v)},
                )
            )
    metadata = {
        "method": str(result.method),
        "wavelet": str(result.wavelet),
        "mode": str(result.mode),
        "source": source if source is not None else trace.source,
        "t0_stamp_s": repr(float(trace.t0_stamp_s)),
        "warnings": json.dumps(list(getattr(result, "warnings", ()))),
    }
    kept = [r for r in (inputs or []) if not r.topic.startswith(DETECTOR_PREFIX)]
    all_metadata = {k: v for k, v in (input_metadata or {}).items() if k != RUN_METADATA}
    all_metadata[RUN_METADATA] = metadata
    write_ros2_mcap(out_path, records, metadata=all_metadata, raw=kept)


def _detection_records(
    det: Any, risk: Any, result: Any, base: float, t_end: float
) -> list[Ros2Record]:
    """A detection as a typed message (``/detector/detections``, at its decision time, header
    stamp = the collision time), its collision time and its p_stranded (at ``t_risk_s``)."""
    t_c = _maybe_float(det.t_collision_s)
    t_dec = _maybe_float(getattr(det, "t_decision_s", None))
    p = None if risk is None else _maybe_float(getattr(risk, "p_stranded", None))
    t_risk = None if risk is None else _maybe_float(getattr(risk, "t_risk_s", None))
    ns = stamp_ns(base + (t_dec if t_dec is not None else t_end))
    msg = {
        "header": {"stamp": ros_time(base + (t_c or 0.0)), "frame_id": "base_link"},
        "t_collision_s": _nan(t_c),
        "t_decision_s": _nan(t_dec),
        "strength": _nan(_maybe_float(getattr(det, "strength", None))),
        "p_stranded": _nan(p),
        "t_risk_s": _nan(t_risk),
        "method": str(result.method),
        "wavelet": str(result.wavelet),
        "mode": str(result.mode),
    }
    out = [
        Ros2Record(
            ns=ns,
            topic=f"{DETECTOR_PREFIX}detections",
            schema=ros2_msgs.COLLISION_DETECTION,
            message=msg,
        )
    ]
    if t_c is not None:
        out.append(
            Ros2Record(
                ns=ns,
                topic=f"{DETECTOR_PREFIX}collision_time",
                schema=FLOAT64,
                message={"data": t_c},
            )
        )
    if p is not None:
        at = stamp_ns(base + (t_risk if t_risk is not None else t_end))
        out.append(
            Ros2Record(
                ns=at, topic=f"{DETECTOR_PREFIX}p_stranded", schema=FLOAT64, message={"data": p}
            )
        )
    return out
