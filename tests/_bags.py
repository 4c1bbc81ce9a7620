"""rosbag2 recordings for the reader tests, written with ``rosbags``' own Writer as a ROS 2
robot's stack records them: ``sensor_msgs/Imu`` on ``/imu/data`` stamped with epoch
times, the drive command on ``/cmd_vel`` (or another topic and type), no paddysim
metadata."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from detector.trace import ImuTrace

TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
#: The first IMU stamp of every test bag, ns (2026-01-01 00:00:00 UTC).
EPOCH_NS = 1_767_225_600_000_000_000
#: Robot speed while driving, m/s (the /cmd_vel value).
DRIVE_SPEED = 0.12
STORAGES = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}

_T = TYPESTORE.types


def _time(ns: int):
    return _T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def _header(ns: int, frame: str):
    return _T["std_msgs/msg/Header"](stamp=_time(ns), frame_id=frame)


def _vec(v) -> object:
    return _T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def imu_message(trace: ImuTrace, k: int, ns: int):
    """The trace's sample ``k`` as a ``sensor_msgs/msg/Imu`` stamped ``ns``."""
    if trace.angles is None:
        q, cov0 = (0.0, 0.0, 0.0, 1.0), -1.0
    else:
        q, cov0 = Rotation.from_euler("ZYX", trace.angles[k, ::-1]).as_quat(), 0.0
    ocov = np.zeros(9)
    ocov[0] = cov0
    return _T["sensor_msgs/msg/Imu"](
        header=_header(ns, "imu_link"),
        orientation=_T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
        orientation_covariance=ocov,
        angular_velocity=_vec(trace.gyro[k]),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=_vec(trace.accel[k]),
        linear_acceleration_covariance=np.zeros(9),
    )


def command_message(kind: str, moving: bool, ns: int):
    """A drive command of ``kind`` (twist, twist_stamped, float64, bool, joint_state)."""
    speed = DRIVE_SPEED if moving else 0.0
    if kind == "twist":
        return _T["geometry_msgs/msg/Twist"](linear=_vec((speed, 0, 0)), angular=_vec((0, 0, 0)))
    if kind == "twist_stamped":
        twist = command_message("twist", moving, ns)
        return _T["geometry_msgs/msg/TwistStamped"](header=_header(ns, "base_link"), twist=twist)
    if kind == "float64":
        return _T["std_msgs/msg/Float64"](data=1.0 if moving else 0.0)
    if kind == "bool":
        return _T["std_msgs/msg/Bool"](data=bool(moving))
    if kind == "joint_state":
        w = speed / 0.06  # rad/s of a 60 mm wheel
        return _T["sensor_msgs/msg/JointState"](
            header=_header(ns, ""),
            name=["wheel_left_joint", "wheel_right_joint"],
            position=np.zeros(2),
            velocity=np.array([w, w]),
            effort=np.zeros(2),
        )
    raise ValueError(kind)


COMMAND_TYPES = {
    "twist": "geometry_msgs/msg/Twist",
    "twist_stamped": "geometry_msgs/msg/TwistStamped",
    "float64": "std_msgs/msg/Float64",
    "bool": "std_msgs/msg/Bool",
    "joint_state": "sensor_msgs/msg/JointState",
}


def write_bag(
    out: Path,
    trace: ImuTrace,
    *,
    storage: str = "sqlite3",
    imu_topic: str = "/imu/data",
    command: str | None = "twist",
    command_topic: str = "/cmd_vel",
    command_period_s: float | None = None,
    command_lead_s: float = 0.0,
    wheels: bool = False,
) -> Path:
    """Write ``trace`` as a rosbag2 directory ``out``; returns ``out``.

    The command is published from ``trace.motor`` (moving while u_m > 0.5): at every IMU
    sample (``command_period_s`` None) or every ``command_period_s`` s, ``command_lead_s``
    s before the IMU sample it belongs to.  ``wheels``: the trace's wheel channels on
    ``/joint_states``.
    """
    with Writer(out, version=9, storage_plugin=STORAGES[storage]) as w:
        imu_conn = w.add_connection(imu_topic, "sensor_msgs/msg/Imu", typestore=TYPESTORE)
        cmd_conn = None
        if command is not None:
            cmd_conn = w.add_connection(command_topic, COMMAND_TYPES[command], typestore=TYPESTORE)
        wheel_conn = None
        if wheels:
            wheel_conn = w.add_connection(
                "/joint_states", "sensor_msgs/msg/JointState", typestore=TYPESTORE
            )
        next_cmd = 0.0
        for k in range(trace.n):
            t = float(trace.t[k])
            ns = EPOCH_NS + round(t * 1e9)
            if cmd_conn is not None and (command_period_s is None or t >= next_cmd - 1e-9):
                cmd_ns = ns - round(command_lead_s * 1e9)
                moving = bool(trace.motor[k] > 0.5)
                msg = command_message(command, moving, cmd_ns)
                w.write(cmd_conn, cmd_ns, TYPESTORE.serialize_cdr(msg, COMMAND_TYPES[command]))
                next_cmd = t + (command_period_s or 0.0)
            imu = imu_message(trace, k, ns)
            w.write(imu_conn, ns, TYPESTORE.serialize_cdr(imu, "sensor_msgs/msg/Imu"))
            if wheel_conn is not None and trace.wheels is not None:
                wh = trace.wheels
                js = _T["sensor_msgs/msg/JointState"](
                    header=_header(ns, ""),
                    name=list(wh.names),
                    position=np.asarray(wh.position[k], dtype=float),
                    velocity=np.asarray(wh.velocity[k], dtype=float),
                    effort=np.asarray(wh.effort[k], dtype=float),
                )
                w.write(wheel_conn, ns, TYPESTORE.serialize_cdr(js, "sensor_msgs/msg/JointState"))
    return out


def write_split_bag(out: Path, trace: ImuTrace, *, storage: str = "sqlite3") -> Path:
    """``trace`` as a rosbag2 directory of two storage files (as ``ros2 bag record
    --max-bag-duration`` splits one): the first half and the second half of the samples,
    one ``metadata.yaml`` listing both."""
    import dataclasses

    import yaml

    half = trace.n // 2
    first = write_bag(out.parent / f"{out.name}_a", trace.head(half), storage=storage)
    rest = dataclasses.replace(
        trace,
        t=trace.t[half:],
        accel=trace.accel[half:],
        gyro=trace.gyro[half:],
        angles=None if trace.angles is None else trace.angles[half:],
        motor=None if trace.motor is None else trace.motor[half:],
        wheels=None,
    )
    second = write_bag(out.parent / f"{out.name}_b", rest, storage=storage)
    out.mkdir()
    meta_a = yaml.safe_load((first / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    meta_b = yaml.safe_load((second / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    suffix = ".db3" if storage == "sqlite3" else ".mcap"
    names = [f"{out.name}_{k}{suffix}" for k in range(2)]
    for src, name in zip((first, second), names, strict=True):
        next(src.glob(f"*{suffix}")).rename(out / name)
    files = []
    for meta, name in zip((meta_a, meta_b), names, strict=True):
        entry = dict(meta["files"][0])
        entry["path"] = name
        files.append(entry)
    merged = dict(meta_a)
    merged["relative_file_paths"] = names
    merged["files"] = files
    merged["message_count"] = meta_a["message_count"] + meta_b["message_count"]
    end = meta_b["starting_time"]["nanoseconds_since_epoch"] + meta_b["duration"]["nanoseconds"]
    merged["duration"] = {"nanoseconds": end - meta_a["starting_time"]["nanoseconds_since_epoch"]}
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in meta_b["topics_with_message_count"]
    }
    merged["topics_with_message_count"] = [
        {**t, "message_count": t["message_count"] + counts.get(t["topic_metadata"]["name"], 0)}
        for t in meta_a["topics_with_message_count"]
    ]
    text = yaml.safe_dump({"rosbag2_bagfile_information": merged}, sort_keys=False)
    (out / "metadata.yaml").write_text(text)
    return out
