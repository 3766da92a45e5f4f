//! The 40-byte `wirelessRemote` block of HighState: `xRockerBtnDataStruct` of the SDK's `joystick.h`
//! (`head[2]`, a 16-bit button union, floats `lx, rx, ry, L2, ly`, 16 idle bytes).

/// Button bits of `xKeySwitchUnion`: defined once in `obqac_ipc::remote`, where the controller's
/// `[remote]` combinations read their names.
pub use obqac_ipc::remote::Buttons;

/// The decoded remote block.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WirelessRemote {
    /// Frame head bytes of the remote's radio frame.
    pub head: [u8; 2],
    /// Button bits.
    pub buttons: Buttons,
    /// Left stick x, -1..1 (right positive).
    pub lx: f32,
    /// Right stick x, -1..1.
    pub rx: f32,
    /// Right stick y, -1..1 (forward positive).
    pub ry: f32,
    /// L2 trigger, 0..1.
    pub l2: f32,
    /// Left stick y, -1..1.
    pub ly: f32,
    /// Unused bytes.
    pub idle: [u8; 16],
}

impl WirelessRemote {
    /// Decodes the 40-byte block. Any bytes are valid.
    pub fn from_bytes(b: &[u8; 40]) -> Self {
        let f = |o: usize| f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
        let mut idle = [0u8; 16];
        idle.copy_from_slice(&b[24..40]);
        Self {
            head: [b[0], b[1]],
            buttons: Buttons(u16::from_le_bytes([b[2], b[3]])),
            lx: f(4),
            rx: f(8),
            ry: f(12),
            l2: f(16),
            ly: f(20),
            idle,
        }
    }

    /// Encodes the block.
    pub fn to_bytes(&self) -> [u8; 40] {
        let mut b = [0u8; 40];
        b[..2].copy_from_slice(&self.head);
        b[2..4].copy_from_slice(&self.buttons.0.to_le_bytes());
        for (i, v) in [self.lx, self.rx, self.ry, self.l2, self.ly].iter().enumerate() {
            b[4 + 4 * i..8 + 4 * i].copy_from_slice(&v.to_le_bytes());
        }
        b[24..].copy_from_slice(&self.idle);
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn buttons_and_sticks_sit_where_joystick_h_puts_them() {
        let mut b = [0u8; 40];
        b[2] = 0x01 | 0x20; // R1, L2
        b[3] = 0x01 | 0x80; // A, left
        b[4..8].copy_from_slice(&0.5f32.to_le_bytes());
        b[20..24].copy_from_slice(&(-1.0f32).to_le_bytes());
        let r = WirelessRemote::from_bytes(&b);
        assert!(r.buttons.pressed(Buttons::R1 | Buttons::L2 | Buttons::A | Buttons::LEFT));
        assert!(!r.buttons.pressed(Buttons::B));
        assert_eq!((r.lx, r.ly, r.rx), (0.5, -1.0, 0.0));
    }

    proptest! {
        #[test]
        fn every_byte_round_trips(raw in any::<[u8; 32]>(), tail in any::<[u8; 8]>()) {
            let mut b = [0u8; 40];
            b[..32].copy_from_slice(&raw);
            b[32..].copy_from_slice(&tail);
            prop_assert_eq!(WirelessRemote::from_bytes(&b).to_bytes(), b);
        }
    }
}
