"""A simulated trial as a ROS 2 MCAP file (``ros2 bag play`` and Foxglove open it): the
writer, and the reader of what only a simulated trial holds (its metadata record and its
ground truth; the IMU trace is read like any recording's, :func:`detector.io.read_trace`).

Topics (all CDR, ``ros2msg`` schemas from :mod:`detector.io.ros2_msgs`, profile ros2):

=============================== ============================== ==========================
topic                           type                           content
=============================== ============================== ==========================
``/imu``                        sensor_msgs/msg/Imu            frame ``imu_link``, 20 Hz
``/motor/command``              std_msgs/msg/Float64           u_m at every IMU sample
                                                               and at every change
``/joint_states``               sensor_msgs/msg/JointState     wheel encoders and current
                                                               at every IMU sample
``/ground_truth/odom``          nav_msgs/msg/Odometry          ``world`` -> ``base_link``
``/ground_truth/ridge_wrench``  geometry_msgs/msg/WrenchStamped ridge force on robot, W
``/ground_truth/buoyancy``      geometry_msgs/msg/WrenchStamped net buoyancy, W
``/ground_truth/drag``          geometry_msgs/msg/WrenchStamped net water drag, W
``/ground_truth/wheel_load/left``  geometry_msgs/msg/WrenchStamped normal load in force.z
``/ground_truth/wheel_load/right`` geometry_msgs/msg/WrenchStamped normal load in force.z
``/ground_truth/ridge_normal``  std_msgs/msg/Float64           sum of normal forces, N
``/tf_static``                  tf2_msgs/msg/TFMessage         ``base_link`` -> ``imu_link``
``/tf``                         tf2_msgs/msg/TFMessage         ``world`` -> ``base_link``
``/scene/markers``              visualization_msgs/MarkerArray ridge and water, ``world``
``/robot/markers``              visualization_msgs/MarkerArray the robot, ``base_link``
=============================== ============================== ==========================

The last four are the 3-D view (:mod:`paddysim.trial.scene_view`; Foxglove's layout in
``docs/foxglove/``); they add topics and change none of the others.

Time: header stamp = log time = ``imu.t0_stamp_s`` + trial time (simulated trials start
at stamp 0).  Torques in the wrenches are not recorded (zero).  See ``docs/formats.md``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

import paddysim
from detector.io import ros2_msgs
from detector.io.cdr_fixed import encode_float64_rows, encode_stamped_rows
from detector.io.checks import ReadError
from detector.io.mcap_reader import MOTOR_TOPIC, header_stamp_ns, open_mcap
from detector.io.mcap_writer import (
    ImuCovariances,
    Ros2Record,
    imu_records,
    stamp_ns,
    write_ros2_mcap,
)
from detector.io.wheel_io import joint_state_records
from detector.sensor import IMU_RATE_HZ
from detector.trace import FloatArray, ImuTrace
from paddysim.physics.ground_truth import GroundTruthSeries
from paddysim.trial.results import TrialResult
from paddysim.trial.stamp import output_provenance

#: Frame ids (REP-105 names).
WORLD_FRAME = "world"
BASE_FRAME = "base_link"
#: Name of the metadata record saying which code and engine simulated the trial
#: (:func:`paddysim.trial.stamp.output_provenance`, one JSON string under ``json``).
PROVENANCE_METADATA = "paddysim.provenance"
#: Name of the trial metadata record.
TRIAL_METADATA = "paddysim.trial"
_NS = 1e-9  # s per ns


def _diag3(var: float) -> tuple[float, ...]:
    return (var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, var)


def imu_covariances(parameters: dict[str, Any], rate_hz: float) -> ImuCovariances:
    """Imu covariances (row-major 3x3) from ``parameters["imu"]`` (ImuParams names).

    Per axis, the variance of one sample: ``accel_noise_std``/``gyro_noise_std`` squared
    when given, else density^2 x bandwidth (``accel_noise_density``/``gyro_noise_density``
    times ``bandwidth_hz``, or rate/2 without it: white noise band-limited by the sensor's
    filter).  Orientation: ``roll_pitch_noise_std``^2 on roll and pitch and
    ``yaw_offset_std``^2 on yaw.  Anything unknown stays 0, which sensor_msgs/Imu reads
    as "covariance unknown".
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
    return ImuCovariances(
        orientation=(rp, 0.0, 0.0, 0.0, rp, 0.0, 0.0, 0.0, yaw),
        angular_velocity=_diag3(variance("gyro")),
        linear_acceleration=_diag3(variance("accel")),
    )


def _motor_records(imu: ImuTrace, gt: GroundTruthSeries) -> list[Ros2Record]:
    """``/motor/command`` messages: u_m at every IMU sample and at every change.

    IMU-rate values come from ``imu.motor`` (or, without it, ``gt.motor`` held at the IMU
    times); every change of ``gt.motor`` adds a message at its ground-truth time.  At
    equal times the IMU-rate value comes last (it wins a zero-order hold).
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
    changes = [k for k in range(1, gt_t.size) if gt_m[k] != gt_m[k - 1]]
    events = [(float(gt_t[k]), 0, float(gt_m[k])) for k in changes]
    events += [(float(t), 1, float(u)) for t, u in zip(imu.t, at_imu, strict=True)]
    events.sort(key=lambda e: (e[0], e[1]))
    return [
        Ros2Record(
            ns=stamp_ns(imu.t0_stamp_s + t),
            topic=MOTOR_TOPIC,
            schema=ros2_msgs.FLOAT64,
            message={"data": u},
        )
        for t, _order, u in events
    ]


#: The ground-truth topics, in the order their messages of one instant are written.
GT_ODOM_TOPIC = "/ground_truth/odom"
GT_WRENCH_TOPICS = (
    "/ground_truth/ridge_wrench",
    "/ground_truth/buoyancy",
    "/ground_truth/drag",
    "/ground_truth/wheel_load/left",
    "/ground_truth/wheel_load/right",
)
GT_RIDGE_NORMAL_TOPIC = "/ground_truth/ridge_normal"


def _ground_truth_records(gt: GroundTruthSeries, t0: float) -> list[Ros2Record]:
    """The ground-truth messages of every row: ``nav_msgs/Odometry`` (the twist in the
    child frame, v_body = R^T v_world; ROS quaternion order x, y, z, w), the wrenches
    (force; torque 0) and the ridge normal force, in that order per row.  Encoded per
    topic from the arrays at once (:func:`detector.io.cdr_fixed.encode_stamped_rows`)."""
    quat_wxyz = np.asarray(gt.quat, dtype=float)
    m = len(gt.t)
    if m == 0:
        return []
    rot = Rotation.from_quat(quat_wxyz[:, [1, 2, 3, 0]])
    linvel_body = rot.inv().apply(gt.linvel)
    ns = [stamp_ns(t0 + float(t)) for t in gt.t]
    zeros3, zeros36 = np.zeros((m, 3)), np.zeros((m, 36))
    odom = np.concatenate(
        [gt.pos, quat_wxyz[:, [1, 2, 3, 0]], zeros36, linvel_body, gt.angvel, zeros36], axis=1
    )
    load = np.asarray(gt.wheel_load, dtype=float)
    forces = (
        gt.ridge_force,
        gt.buoyancy,
        gt.drag,
        np.column_stack([np.zeros(m), np.zeros(m), load[:, 0]]),
        np.column_stack([np.zeros(m), np.zeros(m), load[:, 1]]),
    )
    topics: list[tuple[str, str, list[bytes]]] = [
        (
            GT_ODOM_TOPIC,
            ros2_msgs.ODOMETRY,
            encode_stamped_rows(ns, (WORLD_FRAME, BASE_FRAME), odom),
        )
    ]
    for topic, force in zip(GT_WRENCH_TOPICS, forces, strict=True):
        rows = encode_stamped_rows(ns, (WORLD_FRAME,), np.concatenate([force, zeros3], axis=1))
        topics.append((topic, ros2_msgs.WRENCH_STAMPED, rows))
    topics.append((GT_RIDGE_NORMAL_TOPIC, ros2_msgs.FLOAT64, encode_float64_rows(gt.ridge_normal)))
    return [
        Ros2Record(ns=ns[k], topic=topic, schema=schema, data=rows[k])
        for k in range(m)
        for topic, schema, rows in topics
    ]


def _view_records(result: TrialResult) -> list[Ros2Record]:
    """The 3-D view's transforms and markers (:mod:`paddysim.trial.scene_view`)."""
    from paddysim.trial.scene_view import view_records

    gt = result.ground_truth
    height_mm = result.summary.height_mm
    height_m = float(height_mm) * 1e-3 if math.isfinite(float(height_mm)) else 0.0
    params = result.parameters if isinstance(result.parameters, dict) else {}
    return list(view_records(result.imu.t0_stamp_s, gt.t, gt.pos, gt.quat, params, height_m))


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
    rate = 1.0 / imu.dt if imu.n > 1 else IMU_RATE_HZ  # one sample: the paper's rate
    records = [
        *imu_records(imu, covariances=imu_covariances(result.parameters, rate)),
        *_motor_records(imu, gt),
        *joint_state_records(imu),
        *_ground_truth_records(gt, imu.t0_stamp_s),
        *_view_records(result),
    ]
    provenance = {"json": json.dumps(output_provenance(), sort_keys=True)}
    write_ros2_mcap(
        path, records, metadata={TRIAL_METADATA: metadata, PROVENANCE_METADATA: provenance}
    )


# -- reading a trial file back ----------------------------------------------------------


def read_trial_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Return the ``paddysim.trial`` metadata record, parsed, or {} when absent.

    Keys: ``parameters`` (dict), ``summary`` (dict), ``seed`` (int), ``version`` (str),
    ``t_contact_s`` (float or None), ``stranded`` and ``cleared`` (bool); any other key
    is returned as its string.
    """
    p = Path(path)
    with open_mcap(p) as f:
        records = f.metadata(TRIAL_METADATA)
    if not records:
        return {}
    raw = records[0]
    out: dict[str, Any] = dict(raw)
    try:
        for key in ("parameters", "summary"):
            if key in raw:
                out[key] = json.loads(raw[key])
        if "seed" in raw:
            out["seed"] = int(raw["seed"])
        if "t_contact_s" in raw:
            out["t_contact_s"] = (
                None if raw["t_contact_s"] in ("", "none") else float(raw["t_contact_s"])
            )
        for key in ("stranded", "cleared"):
            if key in raw:
                out[key] = raw[key] == "true"
    except ValueError as exc:
        raise ReadError(f"{p.name}: bad {TRIAL_METADATA} metadata: {exc}") from exc
    return out


#: Ground-truth topics and how each decodes: key -> (topic, kind).
GROUND_TRUTH_TOPICS: dict[str, tuple[str, str]] = {
    "odom": ("/ground_truth/odom", "odom"),
    "ridge_force": ("/ground_truth/ridge_wrench", "force"),
    "buoyancy": ("/ground_truth/buoyancy", "force"),
    "drag": ("/ground_truth/drag", "force"),
    "wheel_load_left": ("/ground_truth/wheel_load/left", "force_z"),
    "wheel_load_right": ("/ground_truth/wheel_load/right", "force_z"),
    "ridge_normal": ("/ground_truth/ridge_normal", "float"),
    "motor": (MOTOR_TOPIC, "float"),
}


def read_provenance(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The ``paddysim.provenance`` record of a simulated trial file (which code, engine
    and physics made it), parsed; None for files written before it existed."""
    p = Path(path)
    with open_mcap(p) as f:
        records = f.metadata(PROVENANCE_METADATA)
    if not records:
        return None
    try:
        value = json.loads(records[-1]["json"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ReadError(f"{p.name}: bad {PROVENANCE_METADATA} metadata: {exc}") from exc
    if not isinstance(value, dict):
        raise ReadError(f"{p.name}: bad {PROVENANCE_METADATA} metadata: not an object")
    return value


def read_ground_truth(path: str | os.PathLike[str]) -> dict[str, FloatArray]:
    """Read the ground-truth topics of a paddysim trial file for scoring.

    Returns numpy arrays (SI, world frame W unless stated), each series with its own
    time key, s on the IMU time base (stamp - first IMU stamp; log time for Float64):
    ``t`` (odometry times), ``pos`` (M, 3), ``quat`` (w, x, y, z, W <- body, (M, 4)),
    ``linvel`` (W, (M, 3); converted back from the body-frame twist), ``angvel`` (body,
    (M, 3)); ``ridge_force``, ``buoyancy``, ``drag`` (M, 3) with ``<key>_t``;
    ``wheel_load`` (M, 2, left/right, N) with ``wheel_load_t``; ``ridge_normal`` (M,)
    with ``ridge_normal_t``; ``motor`` (u_m as written, every change included) with
    ``motor_t``.  Topics absent from the file are absent from the dict.
    """
    p = Path(path)
    with open_mcap(p) as f:
        present = {c.topic for c in f.channels()}
        try:
            imu_topic: str | None = f.imu_topic()
        except ReadError:
            imu_topic = None
        wanted = {topic: key for key, (topic, _kind) in GROUND_TRUTH_TOPICS.items()}
        topics = [t for t in wanted if t in present]
        t_first: int | None = None
        if imu_topic is not None:
            for _topic, _log_ns, msg in f.messages([imu_topic]):
                t_first = header_stamp_ns(msg.header)
                break
        series = _collect_ground_truth(f.messages(topics), wanted)
    return _ground_truth_arrays(series, wanted, t_first if t_first is not None else 0)


def _ground_truth_row(kind: str, msg: Any) -> list[float]:
    """The values of one ground-truth message of ``kind`` (see GROUND_TRUTH_TOPICS)."""
    if kind == "float":
        return [float(msg.data)]
    if kind == "odom":
        pos, q = msg.pose.pose.position, msg.pose.pose.orientation
        lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
        return [pos.x, pos.y, pos.z, q.w, q.x, q.y, q.z, lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]
    if kind == "force":
        return [msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z]
    return [msg.wrench.force.z]


def _collect_ground_truth(
    decoded: Iterable[tuple[str, int, Any]], wanted: dict[str, str]
) -> dict[str, tuple[list[int], list[list[float]]]]:
    """topic -> (times in ns: log time for Float64, else header stamp; value rows)."""
    series: dict[str, tuple[list[int], list[list[float]]]] = {t: ([], []) for t in wanted}
    for topic, log_ns, msg in decoded:
        kind = GROUND_TRUTH_TOPICS[wanted[topic]][1]
        times, values = series[topic]
        times.append(log_ns if kind == "float" else header_stamp_ns(msg.header))
        values.append(_ground_truth_row(kind, msg))
    return series


def _ground_truth_arrays(
    series: dict[str, tuple[list[int], list[list[float]]]], wanted: dict[str, str], base: int
) -> dict[str, FloatArray]:
    """The dict of :func:`read_ground_truth` from the collected series (base: first IMU ns)."""
    out: dict[str, FloatArray] = {}
    for topic, (times, values) in series.items():
        if not times:
            continue
        key = wanted[topic]
        t = (np.asarray(times, dtype=np.int64) - base) * _NS
        v = np.asarray(values, dtype=float)
        if key == "odom":
            out["t"] = t
            out["pos"] = v[:, 0:3]
            out["quat"] = v[:, 3:7]
            rot = Rotation.from_quat(v[:, [4, 5, 6, 3]])
            out["linvel"] = rot.apply(v[:, 7:10])
            out["angvel"] = v[:, 10:13]
        else:
            out[key] = v[:, 0] if v.shape[1] == 1 else v
            out[f"{key}_t"] = t
    if "wheel_load_left" in out and "wheel_load_right" in out:
        left, right = out.pop("wheel_load_left"), out.pop("wheel_load_right")
        out["wheel_load_t"] = out.pop("wheel_load_left_t")
        out.pop("wheel_load_right_t")
        out["wheel_load"] = np.column_stack([left, right])
    return out
