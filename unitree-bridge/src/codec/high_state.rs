//! `HighState`: the 1087-byte datagram the robot streams back to the client.

use super::remote::WirelessRemote;
use super::{DecodeError, Decoded, Header, Reader, WireCrc, Writer, check_frame, seal};

/// Size of a HighState datagram (`HIGH_STATE_LENGTH = 0x43f`).
pub const HIGH_STATE_LEN: usize = 1087;

/// Number of `MotorState` entries (12 joints used: FR0-2, FL0-2, RR0-2, RL0-2).
pub const MOTORS: usize = 20;

/// Byte offsets of the fields (notes §4).
pub mod field {
    use core::ops::Range;
    /// `levelFlag` (the common header, [`crate::codec::header`]).
    pub const LEVEL_FLAG: usize = crate::codec::header::field::LEVEL_FLAG;
    /// `SN`, u32[2].
    pub const SN: Range<usize> = crate::codec::header::field::SN;
    /// `imu.quaternion` (w, x, y, z).
    pub const IMU_QUATERNION: Range<usize> = 22..38;
    /// `imu.rpy`.
    pub const IMU_RPY: Range<usize> = 62..74;
    /// `imu.temperature`, i8.
    pub const IMU_TEMPERATURE: usize = 74;
    /// First `MotorState`; each is [`super::MOTOR_STATE_LEN`] bytes.
    pub const MOTOR_STATE: usize = 75;
    /// `bms`.
    pub const BMS: usize = 835;
    /// `bms.SOC`, percent.
    pub const BMS_SOC: usize = 838;
    /// `bms.cell_vol`, u16[10].
    pub const BMS_CELL_VOL: Range<usize> = 849..869;
    /// `footForce`, i16[4].
    pub const FOOT_FORCE: Range<usize> = 869..877;
    /// `mode`.
    pub const MODE: usize = 885;
    /// `gaitType`.
    pub const GAIT_TYPE: usize = 890;
    /// `position`, f32[3].
    pub const POSITION: Range<usize> = 895..907;
    /// `bodyHeight`, f32 (absolute).
    pub const BODY_HEIGHT: Range<usize> = 907..911;
    /// `velocity`, f32[3].
    pub const VELOCITY: Range<usize> = 911..923;
    /// `yawSpeed`, f32.
    pub const YAW_SPEED: Range<usize> = 923..927;
    /// `footPosition2Body`, 4 x f32[3].
    pub const FOOT_POSITION: Range<usize> = 943..991;
    /// `wirelessRemote`, u8[40].
    pub const WIRELESS_REMOTE: Range<usize> = 1039..1079;
    /// `reserve`, u32 (bytes 1080..1082 are not CRC-covered).
    pub const RESERVE: Range<usize> = 1079..1083;
    /// `crc`, u32 LE over bytes 0..1080.
    pub const CRC: Range<usize> = 1083..1087;
}

/// Size of one packed `MotorState`.
pub const MOTOR_STATE_LEN: usize = 38;

/// `IMU` of HighState.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuState {
    /// Normalised quaternion, **w, x, y, z**.
    pub quaternion: [f32; 4],
    /// rad/s, raw.
    pub gyroscope: [f32; 3],
    /// m/s^2, raw.
    pub accelerometer: [f32; 3],
    /// Roll, pitch, yaw, rad.
    pub rpy: [f32; 3],
    /// Degrees C.
    pub temperature: i8,
}

/// One packed `MotorState` (38 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorState {
    /// 0x0A servo, 0x00 damping, 0x08 overheat.
    pub mode: u8,
    /// Joint angle, rad.
    pub q: f32,
    /// Joint velocity, rad/s.
    pub dq: f32,
    /// Joint acceleration, rad/s^2.
    pub ddq: f32,
    /// Estimated torque, N m.
    pub tau_est: f32,
    /// Raw angle.
    pub q_raw: f32,
    /// Raw velocity.
    pub dq_raw: f32,
    /// Raw acceleration.
    pub ddq_raw: f32,
    /// Degrees C.
    pub temperature: i8,
    /// Reserved.
    pub reserve: [u32; 2],
}

/// `BmsState` (34 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BmsState {
    /// Firmware version, high byte.
    pub version_h: u8,
    /// Firmware version, low byte.
    pub version_l: u8,
    /// 0 wakeup, 1 discharge, 2 charge, 3 charger, 4 precharge, 5 charge_err, 6 waterfall_light,
    /// 7 self_discharge, 8 junk.
    pub bms_status: u8,
    /// State of charge, percent.
    pub soc: u8,
    /// mA, negative when discharging.
    pub current: i32,
    /// Charge cycles.
    pub cycle: u16,
    /// Battery NTC temperatures, degrees C.
    pub bq_ntc: [i8; 2],
    /// MCU NTC temperatures, degrees C.
    pub mcu_ntc: [i8; 2],
    /// Cell voltages, mV.
    pub cell_vol: [u16; 10],
}

/// A point or vector `{x, y, z}`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Cartesian {
    /// x.
    pub x: f32,
    /// y.
    pub y: f32,
    /// z.
    pub z: f32,
}

/// Every field of `HighState` except `head` (always `FE EF`) and `crc`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HighState {
    /// The common header: `levelFlag` (0xEE with an encrypted CRC or another flag with a plain one,
    /// notes §2.4), `frameReserve`, `SN` (community reading: byte 4 type, 4 = Go1; byte 5 model,
    /// 1 AIR, 2 PRO, 3 EDU), `version`, `bandWidth`.
    pub header: Header,
    /// IMU.
    pub imu: ImuState,
    /// Motor states; joints 0..11 = FR0-2, FL0-2, RR0-2, RL0-2.
    pub motor_state: [MotorState; MOTORS],
    /// Battery.
    pub bms: BmsState,
    /// Foot contact sensors (FR, FL, RR, RL), raw.
    pub foot_force: [i16; 4],
    /// Reserve, typically 0.
    pub foot_force_est: [i16; 4],
    /// Current mode.
    pub mode: u8,
    /// Reserve.
    pub progress: f32,
    /// Current gait.
    pub gait_type: u8,
    /// Foot raise height, m.
    pub foot_raise_height: f32,
    /// Odometry position in the robot's inertial frame, m (drifts).
    pub position: [f32; 3],
    /// Absolute body height, m.
    pub body_height: f32,
    /// Body-frame velocity, m/s: forward, left, and [2] undocumented (probably vertical).
    pub velocity: [f32; 3],
    /// Yaw rate, rad/s.
    pub yaw_speed: f32,
    /// Distance to the nearest obstacles.
    pub range_obstacle: [f32; 4],
    /// Foot positions relative to the body.
    pub foot_position_2_body: [Cartesian; 4],
    /// Foot velocities relative to the body.
    pub foot_speed_2_body: [Cartesian; 4],
    /// Raw remote block, see [`HighState::remote`].
    pub wireless_remote: [u8; 40],
    /// `reserve`.
    pub reserve: u32,
}

impl Default for HighState {
    fn default() -> Self {
        Self {
            header: Header::default(),
            imu: ImuState::default(),
            motor_state: [MotorState::default(); MOTORS],
            bms: BmsState::default(),
            foot_force: [0; 4],
            foot_force_est: [0; 4],
            mode: 0,
            progress: 0.0,
            gait_type: 0,
            foot_raise_height: 0.0,
            position: [0.0; 3],
            body_height: 0.0,
            velocity: [0.0; 3],
            yaw_speed: 0.0,
            range_obstacle: [0.0; 4],
            foot_position_2_body: [Cartesian::default(); 4],
            foot_speed_2_body: [Cartesian::default(); 4],
            wireless_remote: [0; 40],
            reserve: 0,
        }
    }
}

impl HighState {
    /// The wireless-remote block decoded.
    pub fn remote(&self) -> WirelessRemote {
        WirelessRemote::from_bytes(&self.wireless_remote)
    }

    /// Encodes into a new datagram with the given CRC form.
    pub fn encode(&self, crc: WireCrc) -> [u8; HIGH_STATE_LEN] {
        let mut buf = [0u8; HIGH_STATE_LEN];
        self.encode_into(&mut buf, crc);
        buf
    }

    /// Encodes into `buf`, writing all 1087 bytes.
    pub fn encode_into(&self, buf: &mut [u8; HIGH_STATE_LEN], crc: WireCrc) {
        let mut w = Writer::new(buf);
        self.header.write(&mut w);
        let imu = &self.imu;
        w.f32s(&imu.quaternion);
        w.f32s(&imu.gyroscope);
        w.f32s(&imu.accelerometer);
        w.f32s(&imu.rpy);
        w.i8(imu.temperature);
        for m in &self.motor_state {
            w.u8(m.mode);
            w.f32s(&[m.q, m.dq, m.ddq, m.tau_est, m.q_raw, m.dq_raw, m.ddq_raw]);
            w.i8(m.temperature);
            w.u32(m.reserve[0]);
            w.u32(m.reserve[1]);
        }
        let b = &self.bms;
        w.bytes(&[b.version_h, b.version_l, b.bms_status, b.soc]);
        w.i32(b.current);
        w.u16(b.cycle);
        w.bytes(&[b.bq_ntc[0] as u8, b.bq_ntc[1] as u8, b.mcu_ntc[0] as u8, b.mcu_ntc[1] as u8]);
        for v in b.cell_vol {
            w.u16(v);
        }
        for v in self.foot_force.iter().chain(&self.foot_force_est) {
            w.i16(*v);
        }
        w.u8(self.mode);
        w.f32(self.progress);
        w.u8(self.gait_type);
        w.f32(self.foot_raise_height);
        w.f32s(&self.position);
        w.f32(self.body_height);
        w.f32s(&self.velocity);
        w.f32(self.yaw_speed);
        w.f32s(&self.range_obstacle);
        for c in self.foot_position_2_body.iter().chain(&self.foot_speed_2_body) {
            w.f32s(&[c.x, c.y, c.z]);
        }
        w.bytes(&self.wireless_remote);
        w.u32(self.reserve);
        debug_assert_eq!(w.pos, field::CRC.start);
        seal(buf, crc);
    }

    /// Decodes a datagram: checks length, head and CRC (plain or encrypted, whatever the levelFlag).
    pub fn decode(bytes: &[u8]) -> Result<Decoded<Self>, DecodeError> {
        let crc = check_frame(bytes, HIGH_STATE_LEN)?;
        let mut r = Reader::new(bytes, 0);
        let cart = |r: &mut Reader| Cartesian { x: r.f32(), y: r.f32(), z: r.f32() };
        let packet = Self {
            header: Header::read(&mut r),
            imu: ImuState {
                quaternion: r.array(Reader::f32),
                gyroscope: r.array(Reader::f32),
                accelerometer: r.array(Reader::f32),
                rpy: r.array(Reader::f32),
                temperature: r.i8(),
            },
            motor_state: r.array(|r| MotorState {
                mode: r.u8(),
                q: r.f32(),
                dq: r.f32(),
                ddq: r.f32(),
                tau_est: r.f32(),
                q_raw: r.f32(),
                dq_raw: r.f32(),
                ddq_raw: r.f32(),
                temperature: r.i8(),
                reserve: [r.u32(), r.u32()],
            }),
            bms: BmsState {
                version_h: r.u8(),
                version_l: r.u8(),
                bms_status: r.u8(),
                soc: r.u8(),
                current: r.i32(),
                cycle: r.u16(),
                bq_ntc: [r.i8(), r.i8()],
                mcu_ntc: [r.i8(), r.i8()],
                cell_vol: r.array(Reader::u16),
            },
            foot_force: r.array(Reader::i16),
            foot_force_est: r.array(Reader::i16),
            mode: r.u8(),
            progress: r.f32(),
            gait_type: r.u8(),
            foot_raise_height: r.f32(),
            position: r.array(Reader::f32),
            body_height: r.f32(),
            velocity: r.array(Reader::f32),
            yaw_speed: r.f32(),
            range_obstacle: r.array(Reader::f32),
            foot_position_2_body: r.array(cart),
            foot_speed_2_body: r.array(cart),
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
    use crate::codec::remote::Buttons;
    use crate::codec::{encrypt_crc, packet_crc};
    use proptest::prelude::*;

    /// The fields of the notes' TV5 (its exact bytes are not published, only its CRCs, and the other
    /// fields it used are unknown, so only the round trip is checked here).
    fn tv5() -> HighState {
        let mut s = HighState {
            header: Header::high_level(),
            mode: 2,
            gait_type: 1,
            body_height: 0.28,
            position: [1.0, -0.5, 0.0],
            velocity: [0.2, 0.0, 0.0],
            yaw_speed: 0.1,
            foot_force: [100, 110, 120, 130],
            ..HighState::default()
        };
        s.imu.quaternion = [1.0, 0.0, 0.0, 0.0];
        s.bms.soc = 87;
        for m in &mut s.motor_state[..12] {
            m.mode = 0x0A;
        }
        s
    }

    #[test]
    fn tv5_fields_round_trip_in_both_crc_forms() {
        for form in [WireCrc::Plain, WireCrc::Encrypted] {
            let b = tv5().encode(form);
            let stored = u32::from_le_bytes(b[field::CRC].try_into().unwrap());
            let plain = packet_crc(&b);
            assert_eq!(stored, if form == WireCrc::Plain { plain } else { encrypt_crc(plain) });
            let d = HighState::decode(&b).unwrap();
            assert_eq!((d.packet, d.crc), (tv5(), form));
        }
    }

    #[test]
    fn fields_land_at_the_documented_offsets() {
        let mut s = tv5();
        s.header.sn = [0x0304, 0];
        s.imu.rpy = [0.1, 0.2, 0.3];
        s.imu.temperature = -5;
        s.motor_state[3].q = 1.5;
        s.motor_state[19].temperature = 77;
        s.bms.cell_vol[0] = 4100;
        s.bms.cell_vol[9] = 3999;
        s.bms.current = -2500;
        s.foot_position_2_body[0].x = 0.19;
        s.wireless_remote[2] = 0x01;
        s.reserve = 0xAABB_CCDD;
        let b = s.encode(WireCrc::Plain);
        let f = |o: usize| f32::from_le_bytes(b[o..o + 4].try_into().unwrap());
        assert_eq!(&b[..2], &[0xFE, 0xEF]);
        assert_eq!(&b[..crate::codec::HEADER_LEN], &s.header.emit(), "the shared header codec");
        assert_eq!(b[field::LEVEL_FLAG], 0xEE);
        assert_eq!((b[field::SN.start], b[field::SN.start + 1]), (4, 3));
        assert_eq!(f(field::IMU_QUATERNION.start), 1.0);
        assert_eq!((f(62), f(66), f(70)), (0.1, 0.2, 0.3));
        assert_eq!(b[field::IMU_TEMPERATURE] as i8, -5);
        assert_eq!(b[field::MOTOR_STATE], 0x0A);
        assert_eq!(f(field::MOTOR_STATE + 3 * MOTOR_STATE_LEN + 1), 1.5);
        assert_eq!(b[field::MOTOR_STATE + 19 * MOTOR_STATE_LEN + 29], 77);
        assert_eq!(b[field::MOTOR_STATE + 12 * MOTOR_STATE_LEN], 0x00, "motor 12 is unused");
        assert_eq!(b[field::BMS_SOC], 87);
        assert_eq!(i32::from_le_bytes(b[839..843].try_into().unwrap()), -2500);
        assert_eq!(&b[field::BMS_CELL_VOL.start..field::BMS_CELL_VOL.start + 2], &4100u16.to_le_bytes());
        assert_eq!(&b[867..869], &3999u16.to_le_bytes());
        assert_eq!(&b[field::FOOT_FORCE], &[100, 0, 110, 0, 120, 0, 130, 0]);
        assert_eq!((b[field::MODE], b[field::GAIT_TYPE]), (2, 1));
        assert_eq!((f(895), f(899), f(903)), (1.0, -0.5, 0.0));
        assert_eq!(f(field::BODY_HEIGHT.start), 0.28);
        assert_eq!(f(field::VELOCITY.start), 0.2);
        assert_eq!(f(field::YAW_SPEED.start), 0.1);
        assert_eq!(f(field::FOOT_POSITION.start), 0.19);
        assert_eq!(b[field::WIRELESS_REMOTE.start + 2], 0x01);
        assert_eq!(&b[field::RESERVE], &0xAABB_CCDDu32.to_le_bytes());
        assert!(HighState::decode(&b).unwrap().packet.remote().buttons.pressed(Buttons::R1));
    }

    #[test]
    fn rejects_wrong_length_head_and_crc() {
        let good = tv5().encode(WireCrc::Plain);
        assert_eq!(
            HighState::decode(&good[..1086]),
            Err(DecodeError::WrongLength { got: 1086, expected: HIGH_STATE_LEN })
        );
        let mut long = good.to_vec();
        long.push(0);
        assert!(matches!(HighState::decode(&long), Err(DecodeError::WrongLength { got: 1088, .. })));
        let mut head = good;
        head[0] = 0;
        assert_eq!(HighState::decode(&head), Err(DecodeError::BadHead([0, 0xEF])));
        for i in [2usize, 100, 838, 1079] {
            let mut bad = good;
            bad[i] ^= 0x10;
            assert!(matches!(HighState::decode(&bad), Err(DecodeError::BadCrc { .. })), "byte {i}");
        }
        // bytes 1080..1082 are not covered by the SDK's CRC
        let mut tail = good;
        tail[1081] = 0x55;
        assert!(HighState::decode(&tail).is_ok());
    }

    proptest! {
        #[test]
        fn every_byte_round_trips(mut raw in proptest::collection::vec(any::<u8>(), HIGH_STATE_LEN), enc in any::<bool>()) {
            raw[0] = 0xFE;
            raw[1] = 0xEF;
            let plain = packet_crc(&raw);
            let (crc, form) = if enc { (encrypt_crc(plain), WireCrc::Encrypted) } else { (plain, WireCrc::Plain) };
            raw[1083..].copy_from_slice(&crc.to_le_bytes());
            let d = HighState::decode(&raw).unwrap();
            prop_assert_eq!(d.crc, form);
            prop_assert_eq!(d.packet.encode(form).to_vec(), raw);
        }

        #[test]
        fn every_field_round_trips(
            ints in any::<(u8, u8, [u32; 2], [u32; 2], u16, i8, u8, u8, u32)>(),
            f in proptest::collection::vec(-1e6f32..1e6, 13 + 7 * MOTORS + 38),
            motor_bytes in proptest::collection::vec(any::<(u8, i8, [u32; 2])>(), MOTORS),
            bms in any::<(u8, u8, u8, u8, i32, u16, [i8; 2], [i8; 2], [u16; 10])>(),
            feet in any::<([i16; 4], [i16; 4])>(),
            remote in proptest::collection::vec(any::<u8>(), 40),
        ) {
            let mut it = f.into_iter();
            let mut n = || it.next().unwrap();
            let s = HighState {
                header: Header {
                    level_flag: ints.0, frame_reserve: ints.1, sn: ints.2, version: ints.3, band_width: ints.4,
                },
                imu: ImuState {
                    quaternion: [n(), n(), n(), n()], gyroscope: [n(), n(), n()],
                    accelerometer: [n(), n(), n()], rpy: [n(), n(), n()], temperature: ints.5,
                },
                motor_state: core::array::from_fn(|i| MotorState {
                    mode: motor_bytes[i].0, q: n(), dq: n(), ddq: n(), tau_est: n(), q_raw: n(), dq_raw: n(),
                    ddq_raw: n(), temperature: motor_bytes[i].1, reserve: motor_bytes[i].2,
                }),
                bms: BmsState {
                    version_h: bms.0, version_l: bms.1, bms_status: bms.2, soc: bms.3, current: bms.4,
                    cycle: bms.5, bq_ntc: bms.6, mcu_ntc: bms.7, cell_vol: bms.8,
                },
                foot_force: feet.0, foot_force_est: feet.1,
                mode: ints.6, progress: n(), gait_type: ints.7, foot_raise_height: n(),
                position: [n(), n(), n()], body_height: n(), velocity: [n(), n(), n()], yaw_speed: n(),
                range_obstacle: [n(), n(), n(), n()],
                foot_position_2_body: core::array::from_fn(|_| Cartesian { x: n(), y: n(), z: n() }),
                foot_speed_2_body: core::array::from_fn(|_| Cartesian { x: n(), y: n(), z: n() }),
                wireless_remote: remote.try_into().unwrap(),
                reserve: ints.8,
            };
            let d = HighState::decode(&s.encode(WireCrc::Encrypted)).unwrap();
            prop_assert_eq!(d.packet, s);
            prop_assert_eq!(d.crc, WireCrc::Encrypted);
        }

        #[test]
        fn decoding_arbitrary_bytes_never_panics(raw in proptest::collection::vec(any::<u8>(), 0..2200)) {
            let _ = HighState::decode(&raw);
        }

        #[test]
        fn decoding_sealed_random_bytes_never_panics(raw in proptest::collection::vec(any::<u8>(), HIGH_STATE_LEN)) {
            let mut raw = raw;
            raw[0] = 0xFE;
            raw[1] = 0xEF;
            let crc = packet_crc(&raw);
            raw[1083..].copy_from_slice(&crc.to_le_bytes());
            let s = HighState::decode(&raw).unwrap().packet;
            let _ = s.remote();
        }
    }
}
