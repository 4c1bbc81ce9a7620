"""ROS 2 messages of every shape the fixed-layout CDR codecs must handle (the encoders'
and the decoders' tests check them against mcap_ros2)."""

from __future__ import annotations


def joint_state_messages(header: dict, frame: str) -> list[dict]:
    """``sensor_msgs/JointState`` dicts: two joints with all three sequences, one joint,
    none, and names without positions or velocities (``frame`` as a joint name)."""
    out = []
    for names, n in ((["wheel_left", frame], 2), ([frame], 1), ([], 0), ([frame, "ab"], 0)):
        out.append(
            {
                "header": header,
                "name": names,
                "position": [0.5 * k for k in range(n)],
                "velocity": [-1.5] * n,
                "effort": [2.0 + k for k in range(len(names))],
            }
        )
    return out
