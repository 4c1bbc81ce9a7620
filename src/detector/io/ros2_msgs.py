"""ROS 2 message definitions (``ros2msg`` schema text) for the MCAP files we write.

Each complete definition is the top-level ``.msg`` text followed by every dependent
definition, each preceded by a line of 80 ``=`` and a ``MSG: pkg/msg/Type`` line: the
form rosbag2 stores (ros2/rosbag2 ``docs/message_definition_encoding.md``).  Field
layouts follow the ROS 2 Humble interface packages; comments are left out (they do not
change the CDR layout).  Both writers (:mod:`paddysim.trial.mcap_file` and
:mod:`detector.io.mcap_writer`) register their schemas from :data:`DEFINITIONS`.
"""

from __future__ import annotations

_SEPARATOR = "=" * 80

#: Bare ``.msg`` texts, keyed by full type name.  Same-package field types are written
#: without their package prefix, as in the ROS 2 sources.
_MSG: dict[str, str] = {
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "std_msgs/msg/Float64": "float64 data\n",
    "std_msgs/msg/String": "string data\n",
    "std_msgs/msg/MultiArrayDimension": "string label\nuint32 size\nuint32 stride\n",
    "std_msgs/msg/MultiArrayLayout": "MultiArrayDimension[] dim\nuint32 data_offset\n",
    "std_msgs/msg/Float64MultiArray": "MultiArrayLayout layout\nfloat64[] data\n",
    "geometry_msgs/msg/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/msg/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/msg/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/msg/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/msg/PoseWithCovariance": "Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/msg/Twist": "Vector3 linear\nVector3 angular\n",
    "geometry_msgs/msg/TwistWithCovariance": "Twist twist\nfloat64[36] covariance\n",
    "geometry_msgs/msg/Wrench": "Vector3 force\nVector3 torque\n",
    "geometry_msgs/msg/WrenchStamped": "std_msgs/Header header\nWrench wrench\n",
    "sensor_msgs/msg/Imu": (
        "std_msgs/Header header\n"
        "geometry_msgs/Quaternion orientation\n"
        "float64[9] orientation_covariance\n"
        "geometry_msgs/Vector3 angular_velocity\n"
        "float64[9] angular_velocity_covariance\n"
        "geometry_msgs/Vector3 linear_acceleration\n"
        "float64[9] linear_acceleration_covariance\n"
    ),
    "nav_msgs/msg/Odometry": (
        "std_msgs/Header header\n"
        "string child_frame_id\n"
        "geometry_msgs/PoseWithCovariance pose\n"
        "geometry_msgs/TwistWithCovariance twist\n"
    ),
    "sensor_msgs/msg/JointState": (
        "std_msgs/Header header\n"
        "string[] name\n"
        "float64[] position\n"
        "float64[] velocity\n"
        "float64[] effort\n"
    ),
    "builtin_interfaces/msg/Duration": "int32 sec\nuint32 nanosec\n",
    "std_msgs/msg/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    "geometry_msgs/msg/Transform": "Vector3 translation\nQuaternion rotation\n",
    "geometry_msgs/msg/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"
    ),
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
    "sensor_msgs/msg/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n",
    "visualization_msgs/msg/UVCoordinate": "float32 u\nfloat32 v\n",
    "visualization_msgs/msg/MeshFile": "string filename\nuint8[] data\n",
    # the Humble layout (ros2/common_interfaces visualization_msgs/msg/Marker.msg)
    "visualization_msgs/msg/Marker": (
        "std_msgs/Header header\n"
        "string ns\n"
        "int32 id\n"
        "int32 type\n"
        "int32 action\n"
        "geometry_msgs/Pose pose\n"
        "geometry_msgs/Vector3 scale\n"
        "std_msgs/ColorRGBA color\n"
        "builtin_interfaces/Duration lifetime\n"
        "bool frame_locked\n"
        "geometry_msgs/Point[] points\n"
        "std_msgs/ColorRGBA[] colors\n"
        "string texture_resource\n"
        "sensor_msgs/CompressedImage texture\n"
        "UVCoordinate[] uv_coordinates\n"
        "string text\n"
        "string mesh_resource\n"
        "MeshFile mesh_file\n"
        "bool mesh_use_embedded_materials\n"
    ),
    "visualization_msgs/msg/MarkerArray": "Marker[] markers\n",
    # paddysim's own: one collision detection (detector.io.mcap_writer, --write-mcap)
    "paddysim_msgs/msg/CollisionDetection": (
        "std_msgs/Header header\n"
        "float64 t_collision_s\n"
        "float64 t_decision_s\n"
        "float64 strength\n"
        "float64 p_stranded\n"
        "float64 t_risk_s\n"
        "string method\n"
        "string wavelet\n"
        "string mode\n"
    ),
}

#: Dependencies of each type, in the order they are appended (depth-first).
_DEPS: dict[str, tuple[str, ...]] = {
    "std_msgs/msg/Header": ("builtin_interfaces/msg/Time",),
    "std_msgs/msg/MultiArrayLayout": ("std_msgs/msg/MultiArrayDimension",),
    "std_msgs/msg/Float64MultiArray": ("std_msgs/msg/MultiArrayLayout",),
    "geometry_msgs/msg/Pose": ("geometry_msgs/msg/Point", "geometry_msgs/msg/Quaternion"),
    "geometry_msgs/msg/PoseWithCovariance": ("geometry_msgs/msg/Pose",),
    "geometry_msgs/msg/Twist": ("geometry_msgs/msg/Vector3",),
    "geometry_msgs/msg/TwistWithCovariance": ("geometry_msgs/msg/Twist",),
    "geometry_msgs/msg/Wrench": ("geometry_msgs/msg/Vector3",),
    "geometry_msgs/msg/WrenchStamped": ("std_msgs/msg/Header", "geometry_msgs/msg/Wrench"),
    "sensor_msgs/msg/Imu": (
        "std_msgs/msg/Header",
        "geometry_msgs/msg/Quaternion",
        "geometry_msgs/msg/Vector3",
    ),
    "nav_msgs/msg/Odometry": (
        "std_msgs/msg/Header",
        "geometry_msgs/msg/PoseWithCovariance",
        "geometry_msgs/msg/TwistWithCovariance",
    ),
    "sensor_msgs/msg/JointState": ("std_msgs/msg/Header",),
    "geometry_msgs/msg/Transform": ("geometry_msgs/msg/Vector3", "geometry_msgs/msg/Quaternion"),
    "geometry_msgs/msg/TransformStamped": ("std_msgs/msg/Header", "geometry_msgs/msg/Transform"),
    "tf2_msgs/msg/TFMessage": ("geometry_msgs/msg/TransformStamped",),
    "sensor_msgs/msg/CompressedImage": ("std_msgs/msg/Header",),
    "visualization_msgs/msg/Marker": (
        "std_msgs/msg/Header",
        "geometry_msgs/msg/Pose",
        "geometry_msgs/msg/Vector3",
        "std_msgs/msg/ColorRGBA",
        "builtin_interfaces/msg/Duration",
        "sensor_msgs/msg/CompressedImage",
        "visualization_msgs/msg/UVCoordinate",
        "visualization_msgs/msg/MeshFile",
    ),
    "visualization_msgs/msg/MarkerArray": ("visualization_msgs/msg/Marker",),
    "paddysim_msgs/msg/CollisionDetection": ("std_msgs/msg/Header",),
}


def _dependencies(name: str) -> list[str]:
    """All types ``name`` depends on, each once, depth-first in first-use order."""
    out: list[str] = []

    def visit(type_name: str) -> None:
        for dep in _DEPS.get(type_name, ()):
            if dep not in out:
                out.append(dep)
                visit(dep)

    visit(name)
    return out


def complete_definition(name: str) -> str:
    """Return the complete ``ros2msg`` definition of ``name`` (e.g. ``sensor_msgs/msg/Imu``).

    Raises ``KeyError`` for a type not defined here.
    """
    parts = [_MSG[name].rstrip("\n")]
    for dep in _dependencies(name):
        parts.append(f"{_SEPARATOR}\nMSG: {dep}\n{_MSG[dep].rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


#: Complete definitions of every type a writer may register, keyed by full type name.
DEFINITIONS: dict[str, str] = {name: complete_definition(name) for name in _MSG}

IMU = "sensor_msgs/msg/Imu"
FLOAT64 = "std_msgs/msg/Float64"
STRING = "std_msgs/msg/String"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"
ODOMETRY = "nav_msgs/msg/Odometry"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
JOINT_STATE = "sensor_msgs/msg/JointState"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
MARKER = "visualization_msgs/msg/Marker"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
COLLISION_DETECTION = "paddysim_msgs/msg/CollisionDetection"

#: Schema names under which other tools store an IMU message (rosbag2 uses the first).
IMU_SCHEMA_NAMES = ("sensor_msgs/msg/Imu", "sensor_msgs/Imu")
#: Schema names of a joint-state message (the wheel channels).
JOINT_STATE_SCHEMA_NAMES = ("sensor_msgs/msg/JointState", "sensor_msgs/JointState")
