//! Integration tests of obqac-ros2 (one test binary).

mod golden;
