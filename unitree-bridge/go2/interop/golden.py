"""Prints, one per line, `NAME HEX`: the XCDR1 bytes (with the 4-byte encapsulation header) that
CycloneDDS's Python binding writes for the golden samples of each Go2 type. The golden-byte tests of
`obqac-go2` (src/wire/golden.rs) hold this output; run `python3 golden.py` to regenerate it."""

from cyclonedds.idl._support import DataRepresentationFlags

from unitree_types import (BmsState_, IMUState_, LowState_, MotorState_, PathPoint_, Request_,
                           RequestHeader_, RequestIdentity_, RequestLease_, RequestPolicy_, Response_,
                           ResponseHeader_, ResponseStatus_, SportModeState_, TimeSpec_,
                           WirelessController_)


def samples():
    move = Request_(RequestHeader_(RequestIdentity_(1234567890123, 1008), RequestLease_(0),
                                   RequestPolicy_(0, True)), '{"x": 0.5, "y": -0.25, "z": 1.0}', [])
    stand = Request_(RequestHeader_(RequestIdentity_(-7, 1002), RequestLease_(99), RequestPolicy_(3, False)),
                     "{}", [1, 2, 3])
    response = Response_(ResponseHeader_(RequestIdentity_(-7, 1002), ResponseStatus_(3104)), "{}", [9])
    f = lambda start, n: [start + 0.25 * i for i in range(n)]
    sport = SportModeState_(
        TimeSpec_(-12, 345), 7, IMUState_(f(1, 4), f(2, 3), f(3, 3), f(4, 3), 41), 1, 0.5, 2, 0.09375,
        [1.5, -2.25, 0.125], 0.3125, [0.5, 0.25, -0.125], 0.75, f(5, 4), [10, -20, 30, -40], f(6, 12),
        f(7, 12), [PathPoint_(*f(8 + i, 7)) for i in range(10)])
    motor = lambda i: MotorState_(i, *f(i, 7), 30 + i, 1000 + i, [i, 2 * i])
    low = LowState_([0xFE, 0xEF], 0xEE, 1, [11, 12], [13, 14], 15, IMUState_(f(1, 4), f(2, 3), f(3, 3), f(4, 3), 42),
                    [motor(i) for i in range(20)],
                    BmsState_(1, 2, 3, 77, -3000, 12, [30, 31], [32, 33], [3900 + i for i in range(15)]),
                    [1, 2, 3, 4], [-1, -2, -3, -4], 123456, list(range(40)), 5, 1.25, 36, 37, 28.5, -3.25,
                    [100, 200, 300, 400], 0xABCD, 0xDEADBEEF)
    remote = WirelessController_(0.25, -0.5, 0.75, -1.0, 0x0102)
    return [("REQUEST_MOVE", move), ("REQUEST_STAND", stand), ("RESPONSE", response),
            ("SPORT_MODE_STATE", sport), ("LOW_STATE", low), ("WIRELESS_CONTROLLER", remote)]


if __name__ == "__main__":
    for name, s in samples():
        print(name, s.serialize(use_version_2=False).hex())
