//! VectorNav binary output packets: `0xFA`, a groups byte, one little-endian u16 field mask per
//! group, the packed little-endian payload in group and bit order, and a big-endian CRC-16 over
//! everything after the sync byte.
//!
//! Field sizes come from a table (vnproglib's `BinaryGroupLengths`); any bit without a known size
//! makes the packet length unknowable, so such packets are refused with a clear error rather than
//! guessed at.

use super::crc::crc16;

/// The sync byte.
pub const SYNC: u8 = 0xFA;
/// Longest packet accepted (all known fields of all groups is below this).
pub const MAX_PACKET: usize = 600;

/// Field sizes in bytes per group (index = group bit 0..6), per field bit; 0 = unknown bit.
const LENGTHS: [[u16; 16]; 7] = [
    // Common: TimeStartup, TimeGps, TimeSyncIn, YawPitchRoll, Quaternion, AngularRate, Position,
    // Velocity, Accel, Imu, MagPres, DeltaTheta, InsStatus, SyncInCnt, TimeGpsPps.
    [8, 8, 8, 12, 16, 12, 24, 12, 12, 24, 20, 28, 2, 4, 8, 0],
    // Time: TimeStartup, TimeGps, GpsTow, GpsWeek, TimeSyncIn, TimeGpsPps, TimeUTC, SyncInCnt,
    // SyncOutCnt, TimeStatus.
    [8, 8, 8, 2, 8, 8, 8, 4, 4, 1, 0, 0, 0, 0, 0, 0],
    // IMU: ImuStatus, UncompMag, UncompAccel, UncompGyro, Temp, Pres, DeltaTheta, DeltaVel, Mag,
    // Accel, AngularRate, SensSat.
    [2, 12, 12, 12, 4, 4, 16, 12, 12, 12, 12, 2, 0, 0, 0, 0],
    // GNSS1: UTC, Tow, Week, NumSats, Fix, PosLla, PosEcef, VelNed, VelEcef, PosU, VelU, TimeU,
    // TimeInfo, DOP.
    [8, 8, 2, 1, 1, 24, 24, 12, 12, 12, 4, 4, 2, 28, 0, 0],
    // Attitude: VpeStatus, YawPitchRoll, Quaternion, DCM, MagNed, AccelNed, LinearAccelBody,
    // LinearAccelNed, YprU (newer bits 9.. differ between firmware versions: refused).
    [2, 12, 16, 36, 12, 12, 12, 12, 12, 0, 0, 0, 0, 0, 0, 0],
    // INS: InsStatus, PosLla, PosEcef, VelBody, VelNed, VelEcef, MagEcef, AccelEcef,
    // LinearAccelEcef, PosU, VelU.
    [2, 24, 24, 12, 12, 12, 12, 12, 12, 4, 4, 0, 0, 0, 0, 0],
    // GNSS2: as GNSS1.
    [8, 8, 2, 1, 1, 24, 24, 12, 12, 12, 4, 4, 2, 28, 0, 0],
];

/// Group bits of the groups byte.
pub mod group {
    /// Common group.
    pub const COMMON: u8 = 1 << 0;
    /// Time group.
    pub const TIME: u8 = 1 << 1;
    /// IMU group.
    pub const IMU: u8 = 1 << 2;
    /// GNSS1 group.
    pub const GNSS1: u8 = 1 << 3;
    /// Attitude group.
    pub const ATTITUDE: u8 = 1 << 4;
    /// INS group.
    pub const INS: u8 = 1 << 5;
    /// GNSS2 group.
    pub const GNSS2: u8 = 1 << 6;
}

/// Field bits of the Common group.
pub mod common {
    /// Time since start-up, u64 ns.
    pub const TIME_STARTUP: u16 = 1 << 0;
    /// Yaw, pitch, roll, 3 x f32 degrees.
    pub const YPR: u16 = 1 << 3;
    /// Quaternion x, y, z, w (scalar last), 4 x f32.
    pub const QUATERNION: u16 = 1 << 4;
    /// Body angular rate, 3 x f32 rad/s.
    pub const ANGULAR_RATE: u16 = 1 << 5;
    /// Body acceleration, 3 x f32 m/s^2.
    pub const ACCEL: u16 = 1 << 8;
    /// INS status, u16.
    pub const INS_STATUS: u16 = 1 << 12;
}

/// Why a packet could not be decoded. The framer drops only the sync byte and resyncs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum BinaryError {
    /// The groups byte sets bit 7 (extension), which VN-200 classic firmware never does.
    #[error("binary groups byte {0:#04x} sets the extension bit: unsupported layout")]
    ExtensionGroup(u8),
    /// A groups byte of zero describes nothing.
    #[error("binary packet with no groups")]
    NoGroups,
    /// A field bit of unknown size.
    #[error("unsupported layout: group {group} field bit {bit} has no known size")]
    UnknownField {
        /// Group bit (0 Common .. 6 GNSS2).
        group: u8,
        /// Field bit.
        bit: u8,
    },
    /// The computed length exceeds [`MAX_PACKET`].
    #[error("binary packet of {0} bytes exceeds the {MAX_PACKET}-byte limit")]
    TooLong(usize),
    /// CRC mismatch.
    #[error("binary packet CRC mismatch")]
    Crc,
}

/// Length of the header (sync, groups, masks) and of the whole packet from its first bytes;
/// `Ok(None)` when more bytes are needed to know.
pub fn packet_len(buf: &[u8]) -> Result<Option<(usize, usize)>, BinaryError> {
    let Some(&groups) = buf.get(1) else { return Ok(None) };
    if groups & 0x80 != 0 {
        return Err(BinaryError::ExtensionGroup(groups));
    }
    if groups == 0 {
        return Err(BinaryError::NoGroups);
    }
    let header = 2 + 2 * groups.count_ones() as usize;
    if buf.len() < header {
        return Ok(None);
    }
    let mut payload = 0usize;
    let mut mask_at = 2;
    for g in 0..7u8 {
        if groups & (1 << g) == 0 {
            continue;
        }
        let mask = u16::from_le_bytes([buf[mask_at], buf[mask_at + 1]]);
        mask_at += 2;
        let mut m = mask;
        while m != 0 {
            let bit = m.trailing_zeros() as u8;
            let len = LENGTHS[g as usize][bit as usize];
            if len == 0 {
                return Err(BinaryError::UnknownField { group: g, bit });
            }
            payload += len as usize;
            m &= m - 1;
        }
    }
    let total = header + payload + 2;
    if total > MAX_PACKET {
        return Err(BinaryError::TooLong(total));
    }
    Ok(Some((header, total)))
}

/// The decoded values of the fields the driver uses; `None` for fields the packet did not carry.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BinaryPacket {
    /// Groups byte.
    pub groups: u8,
    /// Time since sensor start-up, ns (Common or Time group).
    pub time_startup_ns: Option<u64>,
    /// Yaw, pitch, roll in degrees, NED/FRD (Common or Attitude group).
    pub ypr_deg: Option<[f32; 3]>,
    /// Attitude quaternion x, y, z, w (scalar last), body FRD to NED.
    pub quaternion_xyzw: Option<[f32; 4]>,
    /// Body angular rate, FRD, rad/s (Common or IMU group).
    pub angular_rate: Option<[f32; 3]>,
    /// Body acceleration, FRD, m/s^2 (Common or IMU group).
    pub accel: Option<[f32; 3]>,
    /// INS status word as sent (Common or INS group).
    pub ins_status: Option<u16>,
}

#[inline]
fn f32_at(p: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([p[at], p[at + 1], p[at + 2], p[at + 3]])
}

#[inline]
fn vec3(p: &[u8], at: usize) -> [f32; 3] {
    [f32_at(p, at), f32_at(p, at + 4), f32_at(p, at + 8)]
}

/// Decodes a complete packet (sync byte through CRC, as delimited by [`packet_len`]).
pub fn decode(packet: &[u8]) -> Result<BinaryPacket, BinaryError> {
    let (header, total) = packet_len(packet)?.ok_or(BinaryError::TooLong(packet.len()))?;
    if packet.len() != total {
        return Err(BinaryError::TooLong(packet.len()));
    }
    if crc16(&packet[1..]) != 0 {
        return Err(BinaryError::Crc);
    }
    let groups = packet[1];
    let mut out = BinaryPacket { groups, ..Default::default() };
    let mut at = header;
    let mut mask_at = 2;
    for g in 0..7u8 {
        if groups & (1 << g) == 0 {
            continue;
        }
        let mask = u16::from_le_bytes([packet[mask_at], packet[mask_at + 1]]);
        mask_at += 2;
        for bit in 0..16u8 {
            if mask & (1 << bit) == 0 {
                continue;
            }
            let p = packet;
            match (g, bit) {
                (0, 0) | (1, 0) => {
                    let mut b = [0u8; 8];
                    b.copy_from_slice(&p[at..at + 8]);
                    out.time_startup_ns = Some(u64::from_le_bytes(b));
                }
                (0, 3) | (4, 1) => out.ypr_deg = Some(vec3(p, at)),
                (0, 4) | (4, 2) => {
                    out.quaternion_xyzw =
                        Some([f32_at(p, at), f32_at(p, at + 4), f32_at(p, at + 8), f32_at(p, at + 12)])
                }
                (0, 5) | (2, 10) => out.angular_rate = Some(vec3(p, at)),
                (0, 8) | (2, 9) => out.accel = Some(vec3(p, at)),
                (0, 12) | (5, 0) => out.ins_status = Some(u16::from_le_bytes([p[at], p[at + 1]])),
                _ => {}
            }
            at += LENGTHS[g as usize][bit as usize] as usize;
        }
    }
    Ok(out)
}

/// Builds a packet from raw group masks and payload (the simulator and tests use it).
pub fn encode_raw(groups: u8, masks: &[u16], payload: &[u8], out: &mut Vec<u8>) {
    let start = out.len();
    out.push(SYNC);
    out.push(groups);
    for m in masks {
        out.extend_from_slice(&m.to_le_bytes());
    }
    out.extend_from_slice(payload);
    let crc = crc16(&out[start + 1..]);
    out.extend_from_slice(&crc.to_be_bytes());
}

/// Builds a Common-group packet with the fields in `fields` (bits of [`common`]) from `src`.
/// Only the fields [`decode`] knows can be written.
pub fn encode_common(fields: u16, src: &BinaryPacket, out: &mut Vec<u8>) {
    let mut payload = Vec::with_capacity(64);
    let put3 = |p: &mut Vec<u8>, v: [f32; 3]| v.iter().for_each(|x| p.extend_from_slice(&x.to_le_bytes()));
    for bit in 0..16u8 {
        if fields & (1 << bit) == 0 {
            continue;
        }
        let len = LENGTHS[0][bit as usize] as usize;
        let before = payload.len();
        match bit {
            0 => payload.extend_from_slice(&src.time_startup_ns.unwrap_or(0).to_le_bytes()),
            3 => put3(&mut payload, src.ypr_deg.unwrap_or([0.0; 3])),
            4 => src.quaternion_xyzw.unwrap_or([0.0, 0.0, 0.0, 1.0]).iter().for_each(|x| {
                payload.extend_from_slice(&x.to_le_bytes());
            }),
            5 => put3(&mut payload, src.angular_rate.unwrap_or([0.0; 3])),
            8 => put3(&mut payload, src.accel.unwrap_or([0.0; 3])),
            12 => payload.extend_from_slice(&src.ins_status.unwrap_or(0).to_le_bytes()),
            _ => {}
        }
        payload.resize(before + len, 0);
    }
    encode_raw(group::COMMON, &[fields], &payload, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// VN-100 manual UM001 p. 40, "Example Case 2" (verified in the notes, §3.4).
    const EXAMPLE: [u8; 24] = [
        0xFA, 0x05, 0x08, 0x00, 0x20, 0x00, 0xA4, 0x15, 0x02, 0x42, 0x4D, 0xDF, 0xEB, 0x3F, 0xF6, 0x1A, 0x36,
        0xBE, 0xBF, 0x2D, 0xA4, 0x41, 0xA8, 0x3A,
    ];

    #[test]
    fn manual_example_packet_decodes() {
        assert_eq!(packet_len(&EXAMPLE), Ok(Some((6, 24))));
        assert_eq!(crc16(&EXAMPLE[1..22]), 0xA83A);
        let p = decode(&EXAMPLE).unwrap();
        let [y, pi, r] = p.ypr_deg.unwrap();
        assert!(
            (y - 32.521133).abs() < 1e-5 && (pi - 1.8427521).abs() < 1e-6 && (r + 0.17783722).abs() < 1e-7
        );
        assert_eq!(p.time_startup_ns, None);
    }

    #[test]
    fn corrupted_example_fails_crc() {
        let mut bad = EXAMPLE;
        bad[10] ^= 0x01;
        assert_eq!(decode(&bad), Err(BinaryError::Crc));
    }

    #[test]
    fn lengths_of_known_layouts_from_ardupilot() {
        let mut h = vec![0xFA, 0x34, 0x2E, 0x07, 0x06, 0x01, 0x12, 0x06];
        assert_eq!(packet_len(&h).unwrap().unwrap().1, 170);
        h = vec![0xFA, 0x4E, 0x02, 0x00, 0x10, 0x00, 0xB8, 0x20, 0x18, 0x00];
        assert_eq!(packet_len(&h).unwrap().unwrap().1, 92);
        h = vec![0xFA, 0x14, 0x3E, 0x07, 0x04, 0x00];
        assert_eq!(packet_len(&h).unwrap().unwrap().1, 104);
        // "Legged robot" Common layout from the notes: 92 bytes.
        assert_eq!(packet_len(&[0xFA, 0x01, 0xF9, 0x10]).unwrap().unwrap().1, 92);
    }

    #[test]
    fn unsupported_layouts_are_named() {
        assert_eq!(packet_len(&[0xFA, 0x81]), Err(BinaryError::ExtensionGroup(0x81)));
        assert_eq!(packet_len(&[0xFA, 0x00]), Err(BinaryError::NoGroups));
        assert_eq!(
            packet_len(&[0xFA, 0x10, 0x00, 0x02]),
            Err(BinaryError::UnknownField { group: 4, bit: 9 })
        );
        let e = packet_len(&[0xFA, 0x01, 0x00, 0x80]).unwrap_err();
        assert!(e.to_string().contains("group 0 field bit 15"), "{e}");
        assert_eq!(packet_len(&[0xFA, 0x01, 0x00]), Ok(None));
    }

    #[test]
    fn round_trip_common_fields() {
        let src = BinaryPacket {
            groups: group::COMMON,
            time_startup_ns: Some(123_456_789_012),
            ypr_deg: Some([-120.0, 5.0, -7.0]),
            quaternion_xyzw: Some([0.1, 0.2, 0.3, 0.9]),
            angular_rate: Some([0.01, -0.02, 0.5]),
            accel: Some([0.1, 0.2, -9.8]),
            ins_status: Some(0x0006),
        };
        let fields = common::TIME_STARTUP
            | common::YPR
            | common::QUATERNION
            | common::ANGULAR_RATE
            | common::ACCEL
            | common::INS_STATUS;
        let mut buf = vec![];
        encode_common(fields, &src, &mut buf);
        assert_eq!(buf.len(), 68);
        assert_eq!(decode(&buf).unwrap(), src);
    }

    #[test]
    fn fields_from_other_groups_decode_in_order() {
        // Time group TimeStartup + GpsWeek, IMU group Temp + AngularRate, Attitude YPR + Quaternion, INS status.
        let groups = group::TIME | group::IMU | group::ATTITUDE | group::INS;
        let masks = [0x0009u16, 0x0410, 0x0006, 0x0001];
        let mut payload = vec![];
        payload.extend_from_slice(&42u64.to_le_bytes());
        payload.extend_from_slice(&2300u16.to_le_bytes());
        payload.extend_from_slice(&25.0f32.to_le_bytes());
        for v in [0.1f32, 0.2, 0.3] {
            payload.extend_from_slice(&v.to_le_bytes());
        }
        for v in [10.0f32, 1.0, 2.0, 0.0, 0.0, 0.0, 1.0] {
            payload.extend_from_slice(&v.to_le_bytes());
        }
        payload.extend_from_slice(&0x8085u16.to_le_bytes());
        let mut buf = vec![];
        encode_raw(groups, &masks, &payload, &mut buf);
        let p = decode(&buf).unwrap();
        assert_eq!(p.time_startup_ns, Some(42));
        assert_eq!(p.angular_rate, Some([0.1, 0.2, 0.3]));
        assert_eq!(p.ypr_deg, Some([10.0, 1.0, 2.0]));
        assert_eq!(p.quaternion_xyzw, Some([0.0, 0.0, 0.0, 1.0]));
        assert_eq!(p.ins_status, Some(0x8085));
    }
}
