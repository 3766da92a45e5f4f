"""The ROS 2 messages of obqac-ros2 as CycloneDDS's Python binding declares them, with the DDS type
names rmw_cyclonedds and rmw_fastrtps give them (`nav_msgs::msg::dds_::Path_`), field for field
from common_interfaces (the same in Humble and Jazzy). Written from the message definitions, not
from our Rust structs: a peer built on them is an independent reader and writer."""

from dataclasses import dataclass

import cyclonedds.idl as idl
import cyclonedds.idl.annotations as annotate
import cyclonedds.idl.types as types


def ros(name):
    """A type of `pkg/Name` as the ROS 2 RMWs name it on DDS."""
    pkg, msg = name.split("/")
    return f"{pkg}.msg.dds_.{msg}_"


@dataclass
@annotate.final
class Time_(idl.IdlStruct, typename=ros("builtin_interfaces/Time")):
    sec: types.int32
    nanosec: types.uint32


@dataclass
@annotate.final
class Header_(idl.IdlStruct, typename=ros("std_msgs/Header")):
    stamp: Time_
    frame_id: str


@dataclass
@annotate.final
class String_(idl.IdlStruct, typename=ros("std_msgs/String")):
    data: str


@dataclass
@annotate.final
class Point_(idl.IdlStruct, typename=ros("geometry_msgs/Point")):
    x: types.float64
    y: types.float64
    z: types.float64


@dataclass
@annotate.final
class Vector3_(idl.IdlStruct, typename=ros("geometry_msgs/Vector3")):
    x: types.float64
    y: types.float64
    z: types.float64


@dataclass
@annotate.final
class Quaternion_(idl.IdlStruct, typename=ros("geometry_msgs/Quaternion")):
    x: types.float64
    y: types.float64
    z: types.float64
    w: types.float64


@dataclass
@annotate.final
class Pose_(idl.IdlStruct, typename=ros("geometry_msgs/Pose")):
    position: Point_
    orientation: Quaternion_


@dataclass
@annotate.final
class PoseStamped_(idl.IdlStruct, typename=ros("geometry_msgs/PoseStamped")):
    header: Header_
    pose: Pose_


@dataclass
@annotate.final
class PoseWithCovariance_(idl.IdlStruct, typename=ros("geometry_msgs/PoseWithCovariance")):
    pose: Pose_
    covariance: types.array[types.float64, 36]


@dataclass
@annotate.final
class Twist_(idl.IdlStruct, typename=ros("geometry_msgs/Twist")):
    linear: Vector3_
    angular: Vector3_


@dataclass
@annotate.final
class TwistWithCovariance_(idl.IdlStruct, typename=ros("geometry_msgs/TwistWithCovariance")):
    twist: Twist_
    covariance: types.array[types.float64, 36]


@dataclass
@annotate.final
class Odometry_(idl.IdlStruct, typename=ros("nav_msgs/Odometry")):
    header: Header_
    child_frame_id: str
    pose: PoseWithCovariance_
    twist: TwistWithCovariance_


@dataclass
@annotate.final
class Path_(idl.IdlStruct, typename=ros("nav_msgs/Path")):
    header: Header_
    poses: types.sequence[PoseStamped_]


@dataclass
@annotate.final
class NavSatStatus_(idl.IdlStruct, typename=ros("sensor_msgs/NavSatStatus")):
    status: types.int8
    service: types.uint16


@dataclass
@annotate.final
class NavSatFix_(idl.IdlStruct, typename=ros("sensor_msgs/NavSatFix")):
    header: Header_
    status: NavSatStatus_
    latitude: types.float64
    longitude: types.float64
    altitude: types.float64
    position_covariance: types.array[types.float64, 9]
    position_covariance_type: types.uint8


@dataclass
@annotate.final
class KeyValue_(idl.IdlStruct, typename=ros("diagnostic_msgs/KeyValue")):
    key: str
    value: str


@dataclass
@annotate.final
class DiagnosticStatus_(idl.IdlStruct, typename=ros("diagnostic_msgs/DiagnosticStatus")):
    level: types.uint8
    name: str
    message: str
    hardware_id: str
    values: types.sequence[KeyValue_]


@dataclass
@annotate.final
class DiagnosticArray_(idl.IdlStruct, typename=ros("diagnostic_msgs/DiagnosticArray")):
    header: Header_
    status: types.sequence[DiagnosticStatus_]


@dataclass
@annotate.final
class Trigger_Request_(idl.IdlStruct, typename="std_srvs.srv.dds_.Trigger_Request_"):
    structure_needs_at_least_one_member: types.uint8


@dataclass
@annotate.final
class Trigger_Response_(idl.IdlStruct, typename="std_srvs.srv.dds_.Trigger_Response_"):
    success: bool
    message: str
