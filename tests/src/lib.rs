//! Hardware-in-the-loop tests of the obqac stack live in `tests/`: each spawns the real binaries
//! (fake Go1, simulated sensors on pseudo-terminals, GPS and IMU drivers, bridge, controller) in a
//! private iceoryx2 prefix with its own loopback ports, through `obqac::stack`.
