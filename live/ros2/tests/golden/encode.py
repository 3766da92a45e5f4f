"""Golden CDR bytes of the ROS 2 face's messages, from an encoder that is not ours.

rosbags (PyPI) serialises ROS 2 messages from the message definitions of its Humble and Jazzy
type stores; std_srvs/Trigger, which the stores lack, is registered from its definition (an
empty request gets rosidl's placeholder byte). Prints one line per message and distro:
`<distro> <name> <hex of the CDR payload after the 4-byte encapsulation header>`. The values are
the ones of `tests/it/golden.rs`.

    python3 encode.py > messages.txt
"""

from rosbags.typesys import Stores, get_typestore, get_types_from_msg

TRIGGER = {
    **get_types_from_msg("uint8 structure_needs_at_least_one_member", "std_srvs/msg/Trigger_Request"),
    **get_types_from_msg("bool success\nstring message", "std_srvs/msg/Trigger_Response"),
}

Q = (0.0, 0.0, 0.24740395925452294, 0.9689124217106447)


def messages(ts):
    t = ts.types
    time = t["builtin_interfaces/msg/Time"]
    header = lambda frame: t["std_msgs/msg/Header"](stamp=time(sec=1700000000, nanosec=500000000), frame_id=frame)
    point = t["geometry_msgs/msg/Point"]
    vec = t["geometry_msgs/msg/Vector3"]
    quat = lambda q: t["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])
    pose = lambda x, y, z: t["geometry_msgs/msg/Pose"](position=point(x=x, y=y, z=z), orientation=quat(Q))
    pose_stamped = lambda x, y: t["geometry_msgs/msg/PoseStamped"](header=header("map"), pose=pose(x, y, 0.28))
    import numpy as np

    def diag(d):
        c = np.zeros(len(d) * len(d), dtype=np.float64)
        for i, v in enumerate(d):
            c[i * (len(d) + 1)] = v
        return c

    twist = t["geometry_msgs/msg/Twist"](linear=vec(x=0.35, y=-0.05, z=0.0), angular=vec(x=0.0, y=0.0, z=0.175))
    out = [
        ("PoseStamped", "geometry_msgs/msg/PoseStamped", pose_stamped(1.5, -2.25)),
        (
            "Path",
            "nav_msgs/msg/Path",
            t["nav_msgs/msg/Path"](header=header("map"), poses=[pose_stamped(1.5, -2.25), pose_stamped(1.75, -2.0)]),
        ),
        ("EmptyPath", "nav_msgs/msg/Path", t["nav_msgs/msg/Path"](header=header("map"), poses=[])),
        (
            "Odometry",
            "nav_msgs/msg/Odometry",
            t["nav_msgs/msg/Odometry"](
                header=header("map"),
                child_frame_id="base_link",
                pose=t["geometry_msgs/msg/PoseWithCovariance"](
                    pose=pose(1.5, -2.25, 0.28), covariance=diag([4e-4, 4e-4, 9e-4, 1e6, 1e6, 2.5e-5])
                ),
                twist=t["geometry_msgs/msg/TwistWithCovariance"](
                    twist=twist, covariance=diag([0.01, 0.01, 0.01, 1e6, 1e6, 0.01])
                ),
            ),
        ),
        (
            "NavSatFix",
            "sensor_msgs/msg/NavSatFix",
            t["sensor_msgs/msg/NavSatFix"](
                header=header("gps"),
                status=t["sensor_msgs/msg/NavSatStatus"](status=2, service=1),
                latitude=48.1351253,
                longitude=11.5819806,
                altitude=567.25,
                position_covariance=diag([1e-4, 1e-4, 4e-4]),
                position_covariance_type=2,
            ),
        ),
        (
            "TFMessage",
            "tf2_msgs/msg/TFMessage",
            t["tf2_msgs/msg/TFMessage"](
                transforms=[
                    t["geometry_msgs/msg/TransformStamped"](
                        header=header("map"),
                        child_frame_id="base_link",
                        transform=t["geometry_msgs/msg/Transform"](translation=vec(x=1.5, y=-2.25, z=0.28), rotation=quat(Q)),
                    )
                ]
            ),
        ),
        ("TwistStamped", "geometry_msgs/msg/TwistStamped", t["geometry_msgs/msg/TwistStamped"](header=header("base_link"), twist=twist)),
        (
            "DiagnosticArray",
            "diagnostic_msgs/msg/DiagnosticArray",
            t["diagnostic_msgs/msg/DiagnosticArray"](
                header=header(""),
                status=[
                    t["diagnostic_msgs/msg/DiagnosticStatus"](
                        level=1,
                        name="obqac: controller",
                        message="hold: gnss_quality",
                        hardware_id="obqac-controller",
                        values=[
                            t["diagnostic_msgs/msg/KeyValue"](key="state", value="hold"),
                            t["diagnostic_msgs/msg/KeyValue"](key="lateness_ms", value="0.042"),
                        ],
                    ),
                    t["diagnostic_msgs/msg/DiagnosticStatus"](level=0, name="obqac: robot", message="ok", hardware_id="", values=[]),
                ],
            ),
        ),
        ("String", "std_msgs/msg/String", t["std_msgs/msg/String"](data="accepted: 42 points, generation 3")),
        ("TriggerRequest", "std_srvs/msg/Trigger_Request", t["std_srvs/msg/Trigger_Request"](structure_needs_at_least_one_member=0)),
        (
            "TriggerResponse",
            "std_srvs/msg/Trigger_Response",
            t["std_srvs/msg/Trigger_Response"](success=False, message="start: rejected: inputs not healthy"),
        ),
    ]
    return out


for distro, store in [("humble", Stores.ROS2_HUMBLE), ("jazzy", Stores.ROS2_JAZZY)]:
    ts = get_typestore(store)
    ts.register(TRIGGER)
    for name, typename, msg in messages(ts):
        data = bytes(ts.serialize_cdr(msg, typename))
        assert data[:4] == b"\x00\x01\x00\x00", (name, data[:4])
        print(distro, name, data[4:].hex())
