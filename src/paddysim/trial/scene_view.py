"""The 3-D view of a simulated trial in its MCAP file (Foxglove's 3D panel, RViz):
transforms, the ridge and water as markers, the robot as a marker set.

Topics (written by :func:`paddysim.trial.mcap_file.write_trial_mcap`):

- ``/tf_static`` (tf2_msgs/msg/TFMessage): ``base_link`` -> ``imu_link`` (the IMU site of
  the robot model, axes aligned with base_link), once at the first stamp;
- ``/tf`` (tf2_msgs/msg/TFMessage): ``world`` -> ``base_link`` at every ground-truth
  sample (the pose of ``/ground_truth/odom``);
- ``/scene/markers`` (visualization_msgs/msg/MarkerArray, frame ``world``): the ridge
  (its footprint from the trial's ``ridge_layout``, its height from the summary) and the
  water surface, once;
- ``/robot/markers`` (visualization_msgs/msg/MarkerArray, frame ``base_link``,
  ``frame_locked``): the hull, deck, floats and wheels of ``robot.xml`` as boxes and
  cylinders, once.

Markers have lifetime 0 (forever).  Geometry is read from the robot model's MJCF (the
one source of it) with :mod:`xml.etree`; nothing here touches the simulation.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from typing import Any

import numpy as np

from detector.io import ros2_msgs
from detector.io.mcap_writer import IMU_FRAME, Ros2Record, ros_time, stamp_ns
from paddysim.physics.scene import MODELS_DIR

WORLD_FRAME = "world"
BASE_FRAME = "base_link"
#: Marker types (visualization_msgs/msg/Marker constants).
CUBE, CYLINDER = 1, 3
#: Water depth above the bed, m (scene.xml's water surface at z = 0.05).
_WATER_SURFACE_Z = 0.05
#: Base geoms drawn as boxes (robot.xml names): hull, deck, and the floats' displacement.
_BOX_GEOMS = ("hull", "deck", "buoyancy_front", "buoyancy_rear")


def _floats(text: str | None, n: int) -> list[float]:
    values = [float(v) for v in (text or "").split()]
    return (values + [0.0] * n)[:n]


@functools.lru_cache(maxsize=1)
def robot_geometry() -> dict[str, Any]:
    """The robot model's IMU position and drawable parts, m (base_link frame)."""
    root = ET.parse(MODELS_DIR / "robot.xml").getroot()
    base = next(b for b in root.iter("body") if b.get("name") == BASE_FRAME)
    imu = next(s for s in base.iter("site") if s.get("name") == "imu_site")
    boxes = []
    for g in base.findall("geom"):
        if g.get("name") in _BOX_GEOMS:
            size = _floats(g.get("size"), 3)
            boxes.append((g.get("name"), _floats(g.get("pos"), 3), [2 * v for v in size]))
    wheels = []
    for body in base.findall("body"):
        name = body.get("name", "")
        if not name.startswith("wheel_"):
            continue
        hub = next(g for g in body.findall("geom") if g.get("type") == "cylinder")
        width = 2 * _floats(hub.get("size"), 2)[1]
        radius = max(
            math.hypot(*_floats(g.get("fromto"), 6)[3:6])
            for g in body.findall("geom")
            if g.get("fromto")
        )
        wheels.append((name, _floats(body.get("pos"), 3), radius, width))
    return {"imu_pos": _floats(imu.get("pos"), 3), "boxes": boxes, "wheels": wheels}


def _vec(v: Any) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _quat(x: float = 0.0, y: float = 0.0, z: float = 0.0, w: float = 1.0) -> dict[str, float]:
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def _transform(t: float, parent: str, child: str, pos: Any, quat: dict) -> dict[str, Any]:
    return {
        "header": {"stamp": ros_time(t), "frame_id": parent},
        "child_frame_id": child,
        "transform": {"translation": _vec(pos), "rotation": quat},
    }


def _marker(
    t: float,
    frame: str,
    ns: str,
    k: int,
    kind: int,
    pos: Any,
    scale: Any,
    rgba: tuple[float, float, float, float],
    *,
    quat: dict | None = None,
    locked: bool = False,
) -> dict[str, Any]:
    return {
        "header": {"stamp": ros_time(t), "frame_id": frame},
        "ns": ns,
        "id": k,
        "type": kind,
        "action": 0,
        "pose": {"position": _vec(pos), "orientation": quat or _quat()},
        "scale": _vec(scale),
        "color": dict(zip("rgba", rgba, strict=True)),
        "lifetime": {"sec": 0, "nanosec": 0},
        "frame_locked": locked,
        "points": [],
        "colors": [],
        "texture_resource": "",
        "texture": {"header": {"stamp": ros_time(t), "frame_id": ""}, "format": "", "data": b""},
        "uv_coordinates": [],
        "text": "",
        "mesh_resource": "",
        "mesh_file": {"filename": "", "data": b""},
        "mesh_use_embedded_materials": False,
    }


def robot_markers(t: float) -> dict[str, Any]:
    """The robot as a MarkerArray in ``base_link`` (frame-locked), stamped ``t`` s."""
    geo = robot_geometry()
    markers = []
    for k, (name, pos, size) in enumerate(geo["boxes"]):
        color = (0.2, 0.4, 0.7, 1.0) if name == "hull" else (0.8, 0.8, 0.8, 0.9)
        markers.append(_marker(t, BASE_FRAME, "robot", k, CUBE, pos, size, color, locked=True))
    wheel_axis = _quat(x=math.sin(math.pi / 4), w=math.cos(math.pi / 4))  # cylinder z -> y
    for k, (_name, pos, radius, width) in enumerate(geo["wheels"], start=len(markers)):
        scale = (2 * radius, 2 * radius, width)
        markers.append(
            _marker(
                t,
                BASE_FRAME,
                "robot",
                k,
                CYLINDER,
                pos,
                scale,
                (0.3, 0.3, 0.3, 1.0),
                quat=wheel_axis,
                locked=True,
            )
        )
    return {"markers": markers}


def scene_markers(t: float, parameters: dict[str, Any], height_m: float) -> dict[str, Any]:
    """The ridge (from ``parameters["ridge_layout"]``, ``height_m`` high, on the bed at
    z = 0) and the water surface as a MarkerArray in ``world``, stamped ``t`` s."""
    markers = []
    layout = parameters.get("ridge_layout") if isinstance(parameters, dict) else None
    if isinstance(layout, dict) and height_m > 0.0:
        x0, x1 = float(layout["x_near_m"]), float(layout["x_far_m"])
        y0, y1 = float(layout["y_min_m"]), float(layout["y_max_m"])
        centre = ((x0 + x1) / 2, (y0 + y1) / 2, height_m / 2)
        scale = (x1 - x0, y1 - y0, height_m)
        markers.append(
            _marker(t, WORLD_FRAME, "ridge", 0, CUBE, centre, scale, (0.55, 0.42, 0.25, 1.0))
        )
    water = ((1.0, 0.0, _WATER_SURFACE_Z), (2.0, 0.6, 0.001), (0.3, 0.5, 0.9, 0.25))
    markers.append(_marker(t, WORLD_FRAME, "water", 0, CUBE, *water))
    return {"markers": markers}


def view_records(
    t0: float, gt_t: Any, gt_pos: Any, gt_quat_wxyz: Any, parameters: dict, height_m: float
) -> Iterator[Ros2Record]:
    """Every record of the view (see the module docstring); ``t0`` the first stamp, s;
    the ground truth's times (s from t0), positions (m, world) and orientations
    (w, x, y, z, world <- base_link)."""
    ns0 = stamp_ns(t0)
    static = _transform(t0, BASE_FRAME, IMU_FRAME, robot_geometry()["imu_pos"], _quat())
    yield Ros2Record(
        ns=ns0, topic="/tf_static", schema=ros2_msgs.TF_MESSAGE, message={"transforms": [static]}
    )
    yield Ros2Record(
        ns=ns0,
        topic="/scene/markers",
        schema=ros2_msgs.MARKER_ARRAY,
        message=scene_markers(t0, parameters, height_m),
    )
    yield Ros2Record(
        ns=ns0, topic="/robot/markers", schema=ros2_msgs.MARKER_ARRAY, message=robot_markers(t0)
    )
    q = np.asarray(gt_quat_wxyz, dtype=float)
    for k in range(len(gt_t)):
        t = t0 + float(gt_t[k])
        quat = _quat(q[k, 1], q[k, 2], q[k, 3], q[k, 0])
        tf = _transform(t, WORLD_FRAME, BASE_FRAME, gt_pos[k], quat)
        yield Ros2Record(
            ns=stamp_ns(t), topic="/tf", schema=ros2_msgs.TF_MESSAGE, message={"transforms": [tf]}
        )
