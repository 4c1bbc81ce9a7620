"""Write a detector run as a ROS 2 MCAP file: the input IMU plus estimates and detections.

Topics (CDR, ``ros2msg`` schemas from :mod:`detector.io.ros2_msgs`, profile ros2):

- ``/imu`` (sensor_msgs/msg/Imu, frame ``imu_link``): the trace the detector saw,
  re-encoded (after mounting and resampling), and ``/motor/command``
  (std_msgs/msg/Float64) from ``trace.motor``;
- ``/detector/<name>`` (std_msgs/msg/Float64): every per-sample series of the result
  (``a_x_hat``, ``beta_hat``, ``accel_band_power``, ``beta_band_power``, ...);
- ``/detector/detections`` (std_msgs/msg/String): one JSON object per detection,
  ``{"t_collision_s", "t_decision_s", "strength", "method", "wavelet", "mode"}``,
  logged at the decision time (offline: the last sample's time);
- ``/detector/collision_time`` (std_msgs/msg/Float64): the same detections' collision
  times, s from the first sample, logged at the decision time (plottable);
- metadata record ``detector.run``: method, wavelet, mode, source, t0_stamp_s, warnings.

Log time = ``trace.t0_stamp_s`` + t (ns); times inside messages are s from the first
IMU sample, like every time the detector reports.
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer
from scipy.spatial.transform import Rotation

from detector.fileio import atomic_path
from detector.io import ros2_msgs
from detector.trace import ImuTrace

#: Name of the metadata record describing the run.
RUN_METADATA = "detector.run"
IMU_FRAME = "imu_link"


def _ns(t_s: float) -> int:
    return max(0, round(t_s * 1e9))


def _stamp(t_s: float) -> dict[str, int]:
    ns = _ns(t_s)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _imu_message(trace: ImuTrace, k: int, quats: np.ndarray | None) -> dict[str, Any]:
    a, w = trace.accel[k], trace.gyro[k]
    if quats is None:
        orientation = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
        cov0 = -1.0  # sensor_msgs/Imu: orientation not produced
    else:
        q = quats[k]
        orientation = {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}
        cov0 = 0.0
    return {
        "header": {"stamp": _stamp(trace.t0_stamp_s + float(trace.t[k])), "frame_id": IMU_FRAME},
        "orientation": orientation,
        "orientation_covariance": [cov0] + [0.0] * 8,
        "angular_velocity": {"x": w[0], "y": w[1], "z": w[2]},
        "angular_velocity_covariance": [0.0] * 9,
        "linear_acceleration": {"x": a[0], "y": a[1], "z": a[2]},
        "linear_acceleration_covariance": [0.0] * 9,
    }


def _detection_dict(det: Any, result: Any) -> dict[str, Any]:
    return {
        "t_collision_s": _maybe_float(det.t_collision_s),
        "t_decision_s": _maybe_float(det.t_decision_s),
        "strength": _maybe_float(det.strength),
        "method": str(result.method),
        "wavelet": str(result.wavelet),
        "mode": str(result.mode),
    }


def _maybe_float(v: Any) -> float | None:
    if v is None:
        return None
    f = float(v)
    return f if np.isfinite(f) else None


def write_detection_mcap(
    out_path: str | os.PathLike[str],
    trace: ImuTrace,
    result: Any,
    *,
    source: str | None = None,
) -> None:
    """Write ``trace`` and a ``detector.pipeline.DetectionResult`` to ``out_path`` (atomic).

    ``result`` needs ``method``, ``wavelet``, ``mode``, ``detections`` (each with
    ``t_collision_s``, ``t_decision_s``, ``strength``; s from the first sample),
    ``series`` (dict of arrays with a time key ``"t"``, s) and ``warnings``.
    """
    quats = None
    if trace.angles is not None:
        quats = Rotation.from_euler("ZYX", trace.angles[:, ::-1]).as_quat()
    series = dict(getattr(result, "series", {}) or {})
    t_series = np.asarray(series.pop("t", trace.t), dtype=float)
    t_end = float(trace.t[-1]) if trace.n else 0.0
    base = trace.t0_stamp_s
    records: list[tuple[int, str, str, dict[str, Any]]] = []
    for k in range(trace.n):
        ns = _ns(base + float(trace.t[k]))
        records.append((ns, "/imu", ros2_msgs.IMU, _imu_message(trace, k, quats)))
        if trace.motor is not None:
            records.append(
                (ns, "/motor/command", ros2_msgs.FLOAT64, {"data": float(trace.motor[k])})
            )
    for name, values in sorted(series.items()):
        arr = np.asarray(values, dtype=float)
        if arr.ndim != 1 or arr.shape != t_series.shape:
            continue  # only per-sample scalar series become topics
        topic = f"/detector/{name}"
        for t, v in zip(t_series, arr, strict=True):
            records.append((_ns(base + float(t)), topic, ros2_msgs.FLOAT64, {"data": float(v)}))
    for det in result.detections:
        d = _detection_dict(det, result)
        t_dec = d["t_decision_s"] if d["t_decision_s"] is not None else t_end
        ns = _ns(base + t_dec)
        records.append((ns, "/detector/detections", ros2_msgs.STRING, {"data": json.dumps(d)}))
        if d["t_collision_s"] is not None:
            msg = {"data": d["t_collision_s"]}
            records.append((ns, "/detector/collision_time", ros2_msgs.FLOAT64, msg))
    records.sort(key=lambda r: r[0])
    metadata = {
        "method": str(result.method),
        "wavelet": str(result.wavelet),
        "mode": str(result.mode),
        "source": source if source is not None else trace.source,
        "t0_stamp_s": repr(float(trace.t0_stamp_s)),
        "warnings": json.dumps(list(getattr(result, "warnings", ()))),
    }
    with atomic_path(out_path) as tmp, open(tmp, "wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        schemas = {
            name: writer.register_msgdef(name, ros2_msgs.DEFINITIONS[name])
            for name in (ros2_msgs.IMU, ros2_msgs.FLOAT64, ros2_msgs.STRING)
        }
        sequence: dict[str, int] = {}
        for ns, topic, schema, msg in records:
            seq = sequence.get(topic, 0)
            sequence[topic] = seq + 1
            writer.write_message(topic, schemas[schema], msg, log_time=ns, sequence=seq)
        writer.add_metadata(RUN_METADATA, metadata)
        writer.finish()
