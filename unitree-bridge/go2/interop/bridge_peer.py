"""Plays a unitree_sdk2 client against obqac-fake-go2 with CycloneDDS, as Unitree's Python
SportClient calls the sport service: BalanceStand (with a reply), Move at 50 Hz (noreply) while
reporting the SportModeState_ and LowState_ it reads, a posture change (StandDown, which the fake
must refuse), then StopMove. Every response and a state sample every 100 ms are events.

Usage: bridge_peer.py DOMAIN VX MOVE_SECONDS"""

import json
import sys
import time

import dds_harness as h
from unitree_types import (LowState_, Request_, RequestHeader_, RequestIdentity_, RequestLease_,
                           RequestPolicy_, Response_, SportModeState_)

BALANCE_STAND, STOP_MOVE, STAND_DOWN, MOVE = 1002, 1003, 1005, 1008


def request(api_id, parameter, noreply):
    return Request_(RequestHeader_(RequestIdentity_(time.monotonic_ns(), api_id), RequestLease_(0),
                                   RequestPolicy_(0, noreply)), parameter, [])


def run():
    vx, seconds = float(sys.argv[2]), float(sys.argv[3])
    dp = h.participant(sys.argv[1])
    requests = h.writer(dp, "rt/api/sport/request", Request_)
    responses = h.reader(dp, "rt/api/sport/response", Response_)
    sport = h.reader(dp, "rt/sportmodestate", SportModeState_)
    low = h.reader(dp, "rt/lowstate", LowState_)
    h.emit("ready")
    deadline = time.monotonic() + 20
    while h.matched(requests) == 0 or h.matched(responses) == 0 or h.matched(sport) == 0:
        if time.monotonic() > deadline or h.stopping():
            raise TimeoutError("the fake Go2's sport service never matched")
        time.sleep(0.01)
    h.emit("matched")
    # The service's reader may accept our samples a moment after our writer saw it.
    time.sleep(0.3)
    sent = {}

    def call(api_id, parameter="{}", noreply=False):
        r = request(api_id, parameter, noreply)
        if not noreply:
            sent[r.header.identity.id] = api_id
        requests.write(r)

    def pump():
        for r in h.take(responses):
            i = r.header.identity
            if i.id in sent:
                h.emit("response", id=i.id, api_id=sent.pop(i.id), code=r.header.status.code)
        for s in h.take(sport):
            pump.sport = s
        for s in h.take(low):
            pump.soc = s.bms_state.soc
    pump.sport, pump.soc = None, None

    call(BALANCE_STAND)
    end = time.monotonic() + seconds
    next_report = 0.0
    while time.monotonic() < end and not h.stopping():
        call(MOVE, json.dumps({"x": vx, "y": 0.0, "z": 0.0}), noreply=True)
        pump()
        now = time.monotonic()
        if pump.sport is not None and now >= next_report:
            next_report = now + 0.1
            s = pump.sport
            h.emit("state", mode=s.mode, velocity=list(s.velocity), position=list(s.position),
                   body_height=s.body_height, soc=pump.soc)
        time.sleep(0.02)
    call(STAND_DOWN)
    call(STOP_MOVE)
    end = time.monotonic() + 5
    while sent and time.monotonic() < end and not h.stopping():
        pump()
        time.sleep(0.01)
    h.emit("done", unanswered=list(sent.values()))
    while not h.stopping():
        time.sleep(0.05)


if __name__ == "__main__":
    h.main(run)
