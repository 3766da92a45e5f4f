//! `HighCmd`: the 129-byte datagram a client sends to the robot's sport service (port 8082).

use super::{DecodeError, Decoded, Header, Reader, WireCrc, Writer, check_frame, seal};

/// Size of a HighCmd datagram (`HIGH_CMD_LENGTH = 0x81`).
pub const HIGH_CMD_LEN: usize = 129;

/// Byte offsets of the fields (notes §3), for callers and tests that look at raw datagrams.
pub mod field {
    use core::ops::Range;
    /// `head`, `FE EF` (the common header, [`crate::codec::header`]).
    pub const HEAD: Range<usize> = crate::codec::header::field::HEAD;
    /// `levelFlag`.
    pub const LEVEL_FLAG: usize = crate::codec::header::field::LEVEL_FLAG;
    /// `mode`.
    pub const MODE: usize = 22;
    /// `gaitType`.
    pub const GAIT_TYPE: usize = 23;
    /// `footRaiseHeight`, f32.
    pub const FOOT_RAISE_HEIGHT: Range<usize> = 25..29;
    /// `bodyHeight`, f32 (delta from the default height).
    pub const BODY_HEIGHT: Range<usize> = 29..33;
    /// `euler`, f32[3].
    pub const EULER: Range<usize> = 41..53;
    /// `velocity`, f32[2]: forward, left.
    pub const VELOCITY: Range<usize> = 53..61;
    /// `yawSpeed`, f32.
    pub const YAW_SPEED: Range<usize> = 61..65;
    /// `bms.off`: 0xA5 switches the battery off.
    pub const BMS_OFF: usize = 65;
    /// `led`, 4 x rgb.
    pub const LED: Range<usize> = 69..81;
    /// `wirelessRemote`, u8[40].
    pub const WIRELESS_REMOTE: Range<usize> = 81..121;
    /// `reserve`, u32 (its last byte, 124, is not CRC-covered).
    pub const RESERVE: Range<usize> = 121..125;
    /// `crc`, u32 LE over bytes 0..124.
    pub const CRC: Range<usize> = 125..129;
}

/// `BmsCmd`: `off` = 0xA5 powers the battery off, so a client must always send 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BmsCmd {
    /// 0xA5 turns the battery off.
    pub off: u8,
    /// Reserved.
    pub reserve: [u8; 3],
}

/// One LED colour (reserved on the Go1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Led {
    /// Red.
    pub r: u8,
    /// Green.
    pub g: u8,
    /// Blue.
    pub b: u8,
}

/// Every field of `HighCmd` except `head` (always `FE EF`) and `crc` (computed on encode).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HighCmd {
    /// The common header: `levelFlag` 0xEE (SDK default, EDU) or 0x00 (non-EDU community setting),
    /// `frameReserve`, `SN`, `version`, `bandWidth`.
    pub header: Header,
    /// `mode`, see [`super::mode`].
    pub mode: u8,
    /// `gaitType`, see [`super::gait`].
    pub gait_type: u8,
    /// `speedLevel` (reserve in v3.8.6).
    pub speed_level: u8,
    /// m, delta from the default foot raise height (-0.06..0.03).
    pub foot_raise_height: f32,
    /// m, delta from the default body height (-0.13..0.03).
    pub body_height: f32,
    /// Target position (mode 3, reserve).
    pub position: [f32; 2],
    /// Roll, pitch, yaw in mode 1, rad.
    pub euler: [f32; 3],
    /// Forward, left velocity in the body frame, m/s (mode 2).
    pub velocity: [f32; 2],
    /// Yaw rate, rad/s, CCW positive (mode 2).
    pub yaw_speed: f32,
    /// Battery command; `off` must stay 0.
    pub bms: BmsCmd,
    /// LEDs (reserve).
    pub led: [Led; 4],
    /// Wireless remote bytes (reserve).
    pub wireless_remote: [u8; 40],
    /// `reserve`.
    pub reserve: u32,
}

impl Default for HighCmd {
    /// An all-zero struct, as C++ `HighCmd cmd = {0}`.
    fn default() -> Self {
        Self {
            header: Header::default(),
            mode: 0,
            gait_type: 0,
            speed_level: 0,
            foot_raise_height: 0.0,
            body_height: 0.0,
            position: [0.0; 2],
            euler: [0.0; 3],
            velocity: [0.0; 2],
            yaw_speed: 0.0,
            bms: BmsCmd::default(),
            led: [Led::default(); 4],
            wireless_remote: [0; 40],
            reserve: 0,
        }
    }
}

impl HighCmd {
    /// What the SDK's `InitCmdData` produces from a zeroed struct: levelFlag 0xEE, all else zero.
    pub fn sdk_init() -> Self {
        Self { header: Header::high_level(), ..Self::default() }
    }

    /// Encodes into a new datagram with the given CRC form.
    pub fn encode(&self, crc: WireCrc) -> [u8; HIGH_CMD_LEN] {
        let mut buf = [0u8; HIGH_CMD_LEN];
        self.encode_into(&mut buf, crc);
        buf
    }

    /// Encodes into `buf`, writing all 129 bytes.
    pub fn encode_into(&self, buf: &mut [u8; HIGH_CMD_LEN], crc: WireCrc) {
        let mut w = Writer::new(buf);
        self.header.write(&mut w);
        w.u8(self.mode);
        w.u8(self.gait_type);
        w.u8(self.speed_level);
        w.f32(self.foot_raise_height);
        w.f32(self.body_height);
        w.f32s(&self.position);
        w.f32s(&self.euler);
        w.f32s(&self.velocity);
        w.f32(self.yaw_speed);
        w.u8(self.bms.off);
        w.bytes(&self.bms.reserve);
        for led in &self.led {
            w.bytes(&[led.r, led.g, led.b]);
        }
        w.bytes(&self.wireless_remote);
        w.u32(self.reserve);
        debug_assert_eq!(w.pos, field::CRC.start);
        seal(buf, crc);
    }

    /// Decodes a datagram: checks length, head and CRC (plain or encrypted, whatever the levelFlag).
    pub fn decode(bytes: &[u8]) -> Result<Decoded<Self>, DecodeError> {
        let crc = check_frame(bytes, HIGH_CMD_LEN)?;
        let mut r = Reader::new(bytes, 0);
        let packet = Self {
            header: Header::read(&mut r),
            mode: r.u8(),
            gait_type: r.u8(),
            speed_level: r.u8(),
            foot_raise_height: r.f32(),
            body_height: r.f32(),
            position: r.array(Reader::f32),
            euler: r.array(Reader::f32),
            velocity: r.array(Reader::f32),
            yaw_speed: r.f32(),
            bms: BmsCmd { off: r.u8(), reserve: r.bytes() },
            led: r.array(|r| Led { r: r.u8(), g: r.u8(), b: r.u8() }),
            wireless_remote: r.bytes(),
            reserve: r.u32(),
        };
        debug_assert_eq!(r.pos, field::CRC.start);
        Ok(Decoded { packet, crc })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::{DecodeError, encrypt_crc, packet_crc};
    use proptest::prelude::*;

    fn hex(s: &str) -> Vec<u8> {
        (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect()
    }

    const TV2_HEX: &str = "feefee0000000000000000000000000000000000000002010000000000000000000000000000000000000000000000000000000000cdcc4c3e00000000cdcccc3d00000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000074decf62";

    fn tv2() -> HighCmd {
        HighCmd { mode: 2, gait_type: 1, velocity: [0.2, 0.0], yaw_speed: 0.1, ..HighCmd::sdk_init() }
    }

    #[test]
    fn tv1_idle_init_cmd_data() {
        let b = HighCmd::sdk_init().encode(WireCrc::Plain);
        let mut expected = vec![0u8; HIGH_CMD_LEN];
        expected[..3].copy_from_slice(&[0xFE, 0xEF, 0xEE]);
        expected[125..].copy_from_slice(&hex("0b0ffcd8"));
        assert_eq!(b.to_vec(), expected);
        assert_eq!(packet_crc(&b), 0xD8FC_0F0B);
    }

    #[test]
    fn tv2_is_byte_identical_to_the_official_sdk() {
        assert_eq!(hex(TV2_HEX).len(), HIGH_CMD_LEN);
        assert_eq!(tv2().encode(WireCrc::Plain).to_vec(), hex(TV2_HEX));
        assert_eq!(&tv2().encode(WireCrc::Plain)[field::CRC], &[0x74, 0xde, 0xcf, 0x62]);
    }

    #[test]
    fn tv3_non_edu_level_flag_zero() {
        let b = HighCmd { header: Header { level_flag: 0x00, ..Header::high_level() }, ..tv2() }
            .encode(WireCrc::Plain);
        let mut expected = hex(TV2_HEX);
        expected[2] = 0x00;
        expected[125..].copy_from_slice(&hex("ae3c0b4c"));
        assert_eq!(b.to_vec(), expected);
    }

    #[test]
    fn tv4_encrypted_crc() {
        let b = tv2().encode(WireCrc::Encrypted);
        let mut expected = hex(TV2_HEX);
        expected[125..].copy_from_slice(&hex("67058faa"));
        assert_eq!(b.to_vec(), expected);
        assert_eq!(encrypt_crc(0x62CF_DE74), 0xAA8F_0567);
    }

    #[test]
    fn decoding_tv2_gives_its_fields_and_plain_form() {
        let d = HighCmd::decode(&hex(TV2_HEX)).unwrap();
        assert_eq!(d.crc, WireCrc::Plain);
        assert_eq!(d.packet, tv2());
        assert_eq!(d.packet.velocity[0], 0.2f32);
        assert_eq!(d.packet.yaw_speed, 0.1f32);
    }

    #[test]
    fn decoding_tv4_reports_the_encrypted_form() {
        let mut b = hex(TV2_HEX);
        b[125..].copy_from_slice(&hex("67058faa"));
        let d = HighCmd::decode(&b).unwrap();
        assert_eq!(d.crc, WireCrc::Encrypted);
        assert_eq!(d.packet, tv2());
    }

    #[test]
    fn fields_land_at_the_documented_offsets() {
        let mut buf = [0xA5u8; HIGH_CMD_LEN];
        let cmd = HighCmd {
            mode: 7,
            gait_type: 3,
            speed_level: 9,
            foot_raise_height: 1.0,
            body_height: 2.0,
            position: [3.0, 4.0],
            euler: [5.0, 6.0, 7.0],
            velocity: [8.0, 9.0],
            yaw_speed: 10.0,
            led: [Led { r: 1, g: 2, b: 3 }; 4],
            wireless_remote: [0x42; 40],
            reserve: 0x1122_3344,
            header: Header { band_width: 0xBEEF, ..Header::high_level() },
            ..HighCmd::sdk_init()
        };
        cmd.encode_into(&mut buf, WireCrc::Plain);
        let f = |r: core::ops::Range<usize>| f32::from_le_bytes(buf[r].try_into().unwrap());
        assert_eq!(&buf[field::HEAD], &[0xFE, 0xEF]);
        assert_eq!(buf[field::LEVEL_FLAG], 0xEE);
        assert_eq!(&buf[20..22], &0xBEEFu16.to_le_bytes());
        assert_eq!(&buf[..crate::codec::HEADER_LEN], &cmd.header.emit(), "the shared header codec");
        assert_eq!((buf[field::MODE], buf[field::GAIT_TYPE], buf[24]), (7, 3, 9));
        assert_eq!(f(field::FOOT_RAISE_HEIGHT), 1.0);
        assert_eq!(f(field::BODY_HEIGHT), 2.0);
        assert_eq!((f(33..37), f(37..41)), (3.0, 4.0));
        assert_eq!((f(41..45), f(45..49), f(49..53)), (5.0, 6.0, 7.0));
        assert_eq!((f(53..57), f(57..61)), (8.0, 9.0));
        assert_eq!(f(field::YAW_SPEED), 10.0);
        assert_eq!(&buf[field::BMS_OFF..69], &[0, 0, 0, 0]);
        assert_eq!(&buf[field::LED], &[1, 2, 3, 1, 2, 3, 1, 2, 3, 1, 2, 3]);
        assert!(buf[field::WIRELESS_REMOTE].iter().all(|&b| b == 0x42));
        assert_eq!(&buf[field::RESERVE], &0x1122_3344u32.to_le_bytes());
        assert_eq!(&buf[field::CRC], &packet_crc(&buf).to_le_bytes());
    }

    #[test]
    fn rejects_wrong_length_head_and_crc() {
        let good = tv2().encode(WireCrc::Plain);
        assert_eq!(
            HighCmd::decode(&good[..128]),
            Err(DecodeError::WrongLength { got: 128, expected: HIGH_CMD_LEN })
        );
        let mut bad_head = good;
        bad_head[1] = 0xEE;
        assert_eq!(HighCmd::decode(&bad_head), Err(DecodeError::BadHead([0xFE, 0xEE])));
        let mut flipped = good;
        flipped[53] ^= 0x01;
        assert!(matches!(HighCmd::decode(&flipped), Err(DecodeError::BadCrc { .. })));
        // byte 124 is outside the CRC: the SDK accepts a change there, and so do we.
        let mut tail = good;
        tail[124] = 0x99;
        assert_eq!(HighCmd::decode(&tail).unwrap().packet.reserve >> 24, 0x99);
    }

    fn any_f32() -> impl Strategy<Value = f32> {
        any::<u32>().prop_map(f32::from_bits).prop_filter("NaN != NaN", |x| !x.is_nan())
    }

    prop_compose! {
        fn any_high_cmd()(
            head in (any::<u8>(), any::<u8>(), any::<[u32; 2]>(), any::<[u32; 2]>(), any::<u16>()),
            bytes in (any::<u8>(), any::<u8>(), any::<u8>()),
            f in proptest::collection::vec(any_f32(), 11),
            bms in (any::<u8>(), any::<[u8; 3]>()),
            led in any::<[[u8; 3]; 4]>(),
            remote in proptest::collection::vec(any::<u8>(), 40),
            reserve in any::<u32>(),
        ) -> HighCmd {
            HighCmd {
                header: Header {
                    level_flag: head.0, frame_reserve: head.1, sn: head.2, version: head.3, band_width: head.4,
                },
                mode: bytes.0, gait_type: bytes.1, speed_level: bytes.2,
                foot_raise_height: f[0], body_height: f[1], position: [f[2], f[3]],
                euler: [f[4], f[5], f[6]], velocity: [f[7], f[8]], yaw_speed: f[9],
                bms: BmsCmd { off: bms.0, reserve: bms.1 },
                led: led.map(|[r, g, b]| Led { r, g, b }),
                wireless_remote: remote.try_into().unwrap(),
                reserve,
            }
        }
    }

    proptest! {
        #[test]
        fn every_field_round_trips(cmd in any_high_cmd(), enc in any::<bool>()) {
            let form = if enc { WireCrc::Encrypted } else { WireCrc::Plain };
            let d = HighCmd::decode(&cmd.encode(form)).unwrap();
            prop_assert_eq!(d.packet, cmd);
            prop_assert_eq!(d.crc, form);
        }

        #[test]
        fn every_byte_round_trips(mut raw in proptest::collection::vec(any::<u8>(), HIGH_CMD_LEN)) {
            raw[0] = 0xFE;
            raw[1] = 0xEF;
            let crc = packet_crc(&raw);
            raw[125..].copy_from_slice(&crc.to_le_bytes());
            let d = HighCmd::decode(&raw).unwrap();
            prop_assert_eq!(d.packet.encode(WireCrc::Plain).to_vec(), raw);
        }

        #[test]
        fn decoding_arbitrary_bytes_never_panics(raw in proptest::collection::vec(any::<u8>(), 0..300)) {
            let _ = HighCmd::decode(&raw);
        }

        #[test]
        fn decoding_near_valid_bytes_never_panics(raw in proptest::collection::vec(any::<u8>(), HIGH_CMD_LEN), seal_it in any::<bool>()) {
            let mut raw = raw;
            raw[0] = 0xFE;
            raw[1] = 0xEF;
            if seal_it {
                let crc = encrypt_crc(packet_crc(&raw));
                raw[125..].copy_from_slice(&crc.to_le_bytes());
            }
            let _ = HighCmd::decode(&raw);
        }
    }
}
