"""Plays the Go2 against obqac-go2-bridge with CycloneDDS: serves the sport request topic (every
request is reported as an event; requests that want a reply get code 0), and publishes
SportModeState_ and LowState_ at 50 Hz with a known pose and battery.

Usage: robot_peer.py DOMAIN"""

import sys
import time

import dds_harness as h
from unitree_types import Request_, Response_, ResponseHeader_, ResponseStatus_, LowState_, SportModeState_
from unitree_types import low_state, sport_mode_state

POSITION = (12.5, -3.25, 0.0)
YAW = 0.5
SOC = 66


def run():
    dp = h.participant(sys.argv[1])
    requests = h.reader(dp, "rt/api/sport/request", Request_)
    responses = h.writer(dp, "rt/api/sport/response", Response_)
    sport = h.writer(dp, "rt/sportmodestate", SportModeState_)
    low = h.writer(dp, "rt/lowstate", LowState_)
    h.emit("ready")
    was_matched = False
    next_state = time.monotonic()
    while not h.stopping():
        if not was_matched and h.matched(requests) > 0:
            was_matched = True
            h.emit("matched")
        for r in h.take(requests):
            hd = r.header
            h.emit("request", id=hd.identity.id, api_id=hd.identity.api_id, noreply=hd.policy.noreply,
                   parameter=r.parameter, lease=hd.lease.id, priority=hd.policy.priority)
            if not hd.policy.noreply:
                responses.write(Response_(ResponseHeader_(hd.identity, ResponseStatus_(0)), "", []))
        now = time.monotonic()
        if now >= next_state:
            next_state = now + 0.02
            sport.write(sport_mode_state(position=POSITION, yaw=YAW, mode=1, gait_type=0))
            low.write(low_state(soc=SOC, current_ma=-2500))
        time.sleep(0.002)


if __name__ == "__main__":
    h.main(run)
