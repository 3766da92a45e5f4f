//! The Go1's own motion limits per gait and the HighCmd height ranges (comm.h v3.8.6): protocol
//! facts, in one place for the bridge (which never commands beyond them) and the fake robot (which
//! clamps to them as the robot does).

#![forbid(unsafe_code)]

/// Go1 trot limits (comm.h v3.8.6): forward, backward, lateral (m/s), yaw rate (rad/s).
pub const TROT_LIMITS: VelocityLimits =
    VelocityLimits { forward: 1.5, backward: 1.1, lateral: 1.0, yaw: 4.0 };
/// Go1 fast-trot (`trot_running`) limits: faster than trot; the bridge still caps at trot.
pub const TROT_RUNNING_LIMITS: VelocityLimits =
    VelocityLimits { forward: 3.5, backward: 2.5, lateral: 1.0, yaw: 4.0 };
/// Go1 stair-climbing limits.
pub const STAIR_LIMITS: VelocityLimits =
    VelocityLimits { forward: 0.25, backward: 0.2, lateral: 0.15, yaw: 0.7 };
/// HighCmd `bodyHeight` range: a delta from the default height, m.
pub const BODY_HEIGHT_DELTA_RANGE: (f64, f64) = (-0.13, 0.03);
/// HighCmd `footRaiseHeight` range: a delta from the default, m.
pub const FOOT_RAISE_DELTA_RANGE: (f64, f64) = (-0.06, 0.03);

/// Symmetric-ish velocity limits (all non-negative magnitudes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityLimits {
    /// Max forward speed, m/s.
    pub forward: f64,
    /// Max backward speed, m/s (magnitude).
    pub backward: f64,
    /// Max lateral speed either way, m/s.
    pub lateral: f64,
    /// Max yaw rate either way, rad/s.
    pub yaw: f64,
}

impl VelocityLimits {
    /// Element-wise minimum.
    pub fn min(self, o: Self) -> Self {
        Self {
            forward: self.forward.min(o.forward),
            backward: self.backward.min(o.backward),
            lateral: self.lateral.min(o.lateral),
            yaw: self.yaw.min(o.yaw),
        }
    }
}
