"""Plays a ROS 2 node against obqac-ros2 with CycloneDDS (the ROS 2 topic and type names, no ROS
install): reports the odometry, fix, path and diagnostics it reads, then sends a route on
/obqac/route (a circle of radius 1.5 m about (0.5, 0.5); and first one with a NaN) and reports the
route status, then calls /obqac/start as a Fast DDS client does (a plain request; the reply is
matched to it by the server's related sample identity) until it is accepted, and /obqac/stop 2 s
later.

Usage: ros2_peer.py DOMAIN"""

import math
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import dds_harness as h
from ros2_types import (DiagnosticArray_, Header_, NavSatFix_, Odometry_, Path_, Point_, Pose_, PoseStamped_,
                        Quaternion_, String_, Time_, Trigger_Request_, Trigger_Response_)

LATCHED = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.TransientLocal,
              Policy.History.KeepLast(1))
RELIABLE = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile,
               Policy.History.KeepLast(10))


def route(points):
    hd = Header_(Time_(0, 0), "map")
    poses = [PoseStamped_(hd, Pose_(Point_(x, y, 0.0), Quaternion_(0.0, 0.0, 0.0, 1.0))) for x, y in points]
    return Path_(hd, poses)


def circle(cx, cy, r, n):
    return [(cx + r * math.cos(2 * math.pi * i / n), cy + r * math.sin(2 * math.pi * i / n)) for i in range(n + 1)]


def run():
    dp = h.participant(sys.argv[1])
    odom = h.reader(dp, "rt/obqac/odom", Odometry_)
    fix = h.reader(dp, "rt/obqac/fix", NavSatFix_)
    diagnostics = h.reader(dp, "rt/obqac/diagnostics", DiagnosticArray_)
    path = DataReader(dp, Topic(dp, "rt/obqac/path", Path_), qos=LATCHED)
    status = DataReader(dp, Topic(dp, "rt/obqac/route_status", String_), qos=LATCHED)
    routes = DataWriter(dp, Topic(dp, "rt/obqac/route", Path_), qos=RELIABLE)
    start_rq = DataWriter(dp, Topic(dp, "rq/obqac/startRequest", Trigger_Request_), qos=RELIABLE)
    start_rr = DataReader(dp, Topic(dp, "rr/obqac/startReply", Trigger_Response_), qos=RELIABLE)
    stop_rq = DataWriter(dp, Topic(dp, "rq/obqac/stopRequest", Trigger_Request_), qos=RELIABLE)
    stop_rr = DataReader(dp, Topic(dp, "rr/obqac/stopReply", Trigger_Response_), qos=RELIABLE)
    h.emit("ready")
    seen = set()
    phase = "nan"  # then "circle", "start", "stop" (once stop_after seconds of tracking passed), "done"
    stop_at = None
    last_status = None
    next_send = 0.0
    while not h.stopping():
        for m in h.take(odom):
            if "odom" not in seen:
                p = m.pose.pose
                h.emit("odom", frame=m.header.frame_id, child=m.child_frame_id, x=p.position.x, y=p.position.y,
                       qz=p.orientation.z, qw=p.orientation.w)
                seen.add("odom")
        for m in h.take(fix):
            if "fix" not in seen:
                h.emit("fix", frame=m.header.frame_id, status=m.status.status, lat=m.latitude, lon=m.longitude,
                       covariance_type=m.position_covariance_type)
                seen.add("fix")
        for m in h.take(diagnostics):
            if "diagnostics" not in seen:
                values = {kv.key: kv.value for kv in m.status[0].values}
                h.emit("diagnostics", name=m.status[0].name, level=m.status[0].level, state=values.get("state"))
                seen.add("diagnostics")
        for m in h.take(path):
            xs = [q.pose.position.x for q in m.poses]
            ys = [q.pose.position.y for q in m.poses]
            cx, cy = sum(xs) / len(xs), sum(ys) / len(ys)
            h.emit("path", frame=m.header.frame_id, n=len(m.poses), cx=cx, cy=cy,
                   r_min=min(math.hypot(x - cx, y - cy) for x, y in zip(xs, ys)),
                   r_max=max(math.hypot(x - cx, y - cy) for x, y in zip(xs, ys)))
        for m in h.take(status):
            if m.data != last_status:
                last_status = m.data
                h.emit("route_status", text=m.data)
                if phase == "nan" and m.data.startswith("refused"):
                    phase = "circle"
                elif phase == "circle" and m.data.startswith("accepted"):
                    phase = "start"
        now = time.monotonic()
        if {"odom", "fix", "diagnostics"} <= seen and now >= next_send:
            next_send = now + 0.5
            if phase == "nan":
                routes.write(route([(0.0, 0.0), (float("nan"), 1.0), (1.0, 1.0)]))
            elif phase == "circle":
                routes.write(route(circle(0.5, 0.5, 1.5, 36)))
            elif phase == "start":
                start_rq.write(Trigger_Request_(0))
            elif phase == "stop" and now >= stop_at:
                stop_rq.write(Trigger_Request_(0))
        for r in h.take(start_rr):
            h.emit("start", success=r.success, message=r.message)
            if r.success and phase == "start":
                phase, stop_at = "stop", time.monotonic() + 2.0
        for r in h.take(stop_rr):
            h.emit("stop", success=r.success, message=r.message)
            if r.success:
                phase = "done"
        time.sleep(0.005)


if __name__ == "__main__":
    h.main(run)
