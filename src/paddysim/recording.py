"""Write a simulated trial as a ROS 2 MCAP file (``ros2 bag play`` and Foxglove open it).

Topics (all CDR, ``ros2msg`` schemas from :mod:`detector.io.ros2_msgs`, profile ros2):

=============================== ============================== ==========================
topic                           type                           content
=============================== ============================== ==========================
``/imu``                        sensor_msgs/msg/Imu            frame ``imu_link``, 20 Hz
``/motor/command``              std_msgs/msg/Float64           u_m at every IMU sample
                                                               and at every change
``/ground_truth/odom``          nav_msgs/msg/Odometry          ``world`` -> ``base_link``
``/ground_truth/ridge_wrench``  geometry_msgs/msg/WrenchStamped ridge force on robot, W
``/ground_truth/buoyancy``      geometry_msgs/msg/WrenchStamped net buoyancy, W
``/ground_truth/drag``          geometry_msgs/msg/WrenchStamped net water drag, W
``/ground_truth/wheel_load/left``  geometry_msgs/msg/WrenchStamped normal load in force.z
``/ground_truth/wheel_load/right`` geometry_msgs/msg/WrenchStamped normal load in force.z
``/ground_truth/ridge_normal``  std_msgs/msg/Float64           sum of normal forces, N
=============================== ============================== ==========================

Time: header stamp = log time = ``imu.t0_stamp_s`` + trial time (simulated trials start
at stamp 0).  Torques in the wrenches are not recorded (zero).  See ``docs/formats.md``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer
from scipy.spatial.transform import Rotation

import paddysim
from detector.fileio import atomic_path
from detector.io import ros2_msgs
from detector.trace import ImuTrace
from paddysim.results import GroundTruthSeries, TrialResult


@dataclass(frozen=True)
class _Record:
    """One message to write: log time (ns), topic, schema name, message dict."""

    ns: int
    topic: str
    schema: str
    message: dict[str, Any]


#: Frame ids (REP-105 names).
IMU_FRAME = "imu_link"
WORLD_FRAME = "world"
BASE_FRAME = "base_link"
#: Name of the trial metadata record.
TRIAL_METADATA = "paddysim.trial"


def stamp(t_s: float) -> dict[str, int]:
    """A ``builtin_interfaces/Time`` for ``t_s`` seconds (>= 0)."""
    ns = _ns(t_s)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _ns(t_s: float) -> int:
    return round(t_s * 1e9)


def quaternion_xyzw(angles: np.ndarray) -> np.ndarray:
    """ROS quaternions (x, y, z, w) from roll, pitch, yaw (ZYX, REP-103), rad, (N, 3)."""
    return Rotation.from_euler("ZYX", angles[:, ::-1]).as_quat()


def _diag3(var: tuple[float, float, float]) -> list[float]:
    return [var[0], 0.0, 0.0, 0.0, var[1], 0.0, 0.0, 0.0, var[2]]


def imu_covariances(parameters: dict[str, Any], rate_hz: float) -> dict[str, list[float]]:
    """Imu covariance fields (row-major 3x3) from ``parameters["imu"]`` (ImuParams names).

    Per axis, the variance of one sample: ``accel_noise_std``/``gyro_noise_std`` squared
    when given, else density^2 x bandwidth (``accel_noise_density``/``gyro_noise_density``
    times ``bandwidth_hz``, or rate/2 without it: white noise band-limited by the sensor's
    filter).  Orientation: ``roll_pitch_noise_std``^2 on roll and pitch and
    ``yaw_offset_std``^2 on yaw.  Anything unknown stays 0, which sensor_msgs/Imu reads
    as "covariance unknown"; the caller sets element 0 of the orientation covariance to -1
    when the trace has no angles ("orientation not produced").
    """
    imu = parameters.get("imu") if isinstance(parameters, dict) else None
    imu = imu if isinstance(imu, dict) else {}
    bandwidth = float(imu.get("bandwidth_hz", 0.5 * rate_hz))

    def variance(kind: str) -> float:
        if imu.get(f"{kind}_noise_std") is not None:
            return float(imu[f"{kind}_noise_std"]) ** 2
        if imu.get(f"{kind}_noise_density") is not None:
            return float(imu[f"{kind}_noise_density"]) ** 2 * bandwidth
        return 0.0

    rp = float(imu.get("roll_pitch_noise_std", 0.0)) ** 2
    yaw = float(imu.get("yaw_offset_std", 0.0)) ** 2
    va, vg = variance("accel"), variance("gyro")
    return {
        "linear_acceleration_covariance": _diag3((va, va, va)),
        "angular_velocity_covariance": _diag3((vg, vg, vg)),
        "orientation_covariance": _diag3((rp, rp, yaw)),
    }


def _imu_messages(imu: ImuTrace, parameters: dict[str, Any]) -> Iterator[_Record]:
    rate = 1.0 / imu.dt if imu.n > 1 else 20.0
    cov = imu_covariances(parameters, rate)
    if imu.angles is None:
        quats = np.tile([0.0, 0.0, 0.0, 1.0], (imu.n, 1))
        cov["orientation_covariance"] = [-1.0] + [0.0] * 8
    else:
        quats = quaternion_xyzw(imu.angles)
    for k in range(imu.n):
        t = imu.t0_stamp_s + float(imu.t[k])
        a, w, q = imu.accel[k], imu.gyro[k], quats[k]
        msg = {
            "header": {"stamp": stamp(t), "frame_id": IMU_FRAME},
            "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]},
            "angular_velocity": {"x": w[0], "y": w[1], "z": w[2]},
            "linear_acceleration": {"x": a[0], "y": a[1], "z": a[2]},
            **cov,
        }
        yield _Record(ns=_ns(t), topic="/imu", schema=ros2_msgs.IMU, message=msg)


def motor_events(imu: ImuTrace, gt: GroundTruthSeries) -> list[tuple[float, float]]:
    """(time s, u_m) pairs for ``/motor/command``: every IMU sample and every change.

    IMU-rate values come from ``imu.motor`` (or, without it, ``gt.motor`` held at the IMU
    times); every change of ``gt.motor`` adds a message at its ground-truth time.  Sorted
    by time; at equal times the IMU-rate value comes last (it wins a zero-order hold).
    """
    gt_t = np.asarray(gt.t, dtype=float)
    gt_m = np.asarray(gt.motor, dtype=float)
    if imu.motor is not None:
        at_imu = np.asarray(imu.motor, dtype=float)
    elif gt_t.size:
        idx = np.clip(np.searchsorted(gt_t, imu.t, side="right") - 1, 0, gt_t.size - 1)
        at_imu = gt_m[idx]
    else:
        at_imu = np.zeros(imu.n)
    events = [(float(t), 0, float(u)) for t, u in zip(gt_t, gt_m, strict=True)]
    events = [e for i, e in enumerate(events) if i > 0 and gt_m[i] != gt_m[i - 1]]
    events += [(float(t), 1, float(u)) for t, u in zip(imu.t, at_imu, strict=True)]
    events.sort(key=lambda e: (e[0], e[1]))
    return [(t, u) for t, _order, u in events]


def _vector(v: np.ndarray) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


_ZERO = {"x": 0.0, "y": 0.0, "z": 0.0}


def _ground_truth_messages(gt: GroundTruthSeries, t0: float) -> Iterator[_Record]:
    quat_wxyz = np.asarray(gt.quat, dtype=float)
    rot = Rotation.from_quat(quat_wxyz[:, [1, 2, 3, 0]]) if len(gt.t) else None
    # Odometry twist is in the child frame (nav_msgs/Odometry): v_body = R^T v_world.
    linvel_body = rot.inv().apply(gt.linvel) if rot is not None else np.zeros((0, 3))
    zero36 = [0.0] * 36
    for k in range(len(gt.t)):
        t = t0 + float(gt.t[k])
        ns = _ns(t)
        header = {"stamp": stamp(t), "frame_id": WORLD_FRAME}
        q = quat_wxyz[k]
        odom = {
            "header": header,
            "child_frame_id": BASE_FRAME,
            "pose": {
                "pose": {
                    "position": _vector(gt.pos[k]),
                    "orientation": {"x": q[1], "y": q[2], "z": q[3], "w": q[0]},
                },
                "covariance": zero36,
            },
            "twist": {
                "twist": {"linear": _vector(linvel_body[k]), "angular": _vector(gt.angvel[k])},
                "covariance": zero36,
            },
        }
        yield _Record(ns=ns, topic="/ground_truth/odom", schema=ros2_msgs.ODOMETRY, message=odom)
        for topic, force in (
            ("/ground_truth/ridge_wrench", gt.ridge_force[k]),
            ("/ground_truth/buoyancy", gt.buoyancy[k]),
            ("/ground_truth/drag", gt.drag[k]),
            ("/ground_truth/wheel_load/left", (0.0, 0.0, gt.wheel_load[k][0])),
            ("/ground_truth/wheel_load/right", (0.0, 0.0, gt.wheel_load[k][1])),
        ):
            msg = {"header": header, "wrench": {"force": _vector(force), "torque": _ZERO}}
            yield _Record(ns=ns, topic=topic, schema=ros2_msgs.WRENCH_STAMPED, message=msg)
        yield _Record(
            ns=ns,
            topic="/ground_truth/ridge_normal",
            schema=ros2_msgs.FLOAT64,
            message={"data": float(gt.ridge_normal[k])},
        )


def trial_metadata(result: TrialResult) -> dict[str, str]:
    """The ``paddysim.trial`` metadata record (string keys and values)."""
    summary = result.summary
    t_c = summary.t_contact_s
    return {
        "parameters": json.dumps(result.parameters, sort_keys=True, default=_json_default),
        "seed": str(summary.seed),
        "version": paddysim.__version__,
        "summary": json.dumps(summary.to_dict(), sort_keys=True),
        "t_contact_s": "none" if t_c is None or not math.isfinite(t_c) else repr(float(t_c)),
        "stranded": "true" if summary.stranded else "false",
        "cleared": "true" if summary.cleared else "false",
    }


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"parameter of type {type(obj).__name__} is not JSON serialisable")


def write_trial_mcap(path: str | os.PathLike[str], result: TrialResult) -> None:
    """Write ``result`` as a ROS 2 MCAP file at ``path`` (atomically: all or nothing).

    Stamps are ``result.imu.t0_stamp_s`` + trial time, s (0-based for simulated trials).
    """
    imu, gt = result.imu, result.ground_truth
    metadata = trial_metadata(result)  # fails early on unserialisable parameters
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        schemas = {
            name: writer.register_msgdef(name, ros2_msgs.DEFINITIONS[name])
            for name in (
                ros2_msgs.IMU,
                ros2_msgs.FLOAT64,
                ros2_msgs.ODOMETRY,
                ros2_msgs.WRENCH_STAMPED,
            )
        }
        motor = (
            _Record(
                ns=_ns(imu.t0_stamp_s + t),
                topic="/motor/command",
                schema=ros2_msgs.FLOAT64,
                message={"data": u},
            )
            for t, u in motor_events(imu, gt)
        )
        records = [
            *_imu_messages(imu, result.parameters),
            *motor,
            *_ground_truth_messages(gt, imu.t0_stamp_s),
        ]
        records.sort(key=lambda r: r.ns)  # stable: log-time order for streaming readers
        sequence: dict[str, int] = {}
        for r in records:
            seq = sequence.get(r.topic, 0)
            sequence[r.topic] = seq + 1
            writer.write_message(r.topic, schemas[r.schema], r.message, log_time=r.ns, sequence=seq)
        writer.add_metadata(TRIAL_METADATA, metadata)
        writer.finish()
