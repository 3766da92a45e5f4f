//! Golden bytes: each Go2 type encoded by us must equal, byte for byte, what CycloneDDS's Python
//! binding (cyclonedds 11.0.1, XCDR1) writes for the same sample, and decode back to it. The hex
//! below is the output of `unitree-bridge/go2/interop/golden.py`, whose types are declared field
//! for field as unitree_sdk2_python declares them; `samples` here builds the same values as that
//! script.

use super::*;

/// The golden samples, the same values as `golden.py`'s.
mod samples {
    use super::*;

    /// `[start, start + 0.25, ...]`, `N` values.
    fn f<const N: usize>(start: f32) -> [f32; N] {
        std::array::from_fn(|i| start + 0.25 * i as f32)
    }

    fn imu(temperature: u8) -> ImuState {
        ImuState { quaternion: f(1.0), gyroscope: f(2.0), accelerometer: f(3.0), rpy: f(4.0), temperature }
    }

    pub fn request_move() -> Request {
        Request {
            header: RequestHeader {
                identity: RequestIdentity { id: 1_234_567_890_123, api_id: 1008 },
                lease: RequestLease { id: 0 },
                policy: RequestPolicy { priority: 0, noreply: true },
            },
            parameter: r#"{"x": 0.5, "y": -0.25, "z": 1.0}"#.into(),
            binary: vec![],
        }
    }

    pub fn request_stand() -> Request {
        Request {
            header: RequestHeader {
                identity: RequestIdentity { id: -7, api_id: 1002 },
                lease: RequestLease { id: 99 },
                policy: RequestPolicy { priority: 3, noreply: false },
            },
            parameter: "{}".into(),
            binary: vec![1, 2, 3],
        }
    }

    pub fn response() -> Response {
        Response {
            header: ResponseHeader {
                identity: RequestIdentity { id: -7, api_id: 1002 },
                status: ResponseStatus { code: 3104 },
            },
            data: "{}".into(),
            binary: vec![9],
        }
    }

    pub fn sport_mode_state() -> SportModeState {
        SportModeState {
            stamp: TimeSpec { sec: -12, nanosec: 345 },
            error_code: 7,
            imu_state: imu(41),
            mode: 1,
            progress: 0.5,
            gait_type: 2,
            foot_raise_height: 0.09375,
            position: [1.5, -2.25, 0.125],
            body_height: 0.3125,
            velocity: [0.5, 0.25, -0.125],
            yaw_speed: 0.75,
            range_obstacle: f(5.0),
            foot_force: [10, -20, 30, -40],
            foot_position_body: f(6.0),
            foot_speed_body: f(7.0),
            path_point: std::array::from_fn(|i| {
                let [t_from_start, x, y, yaw, vx, vy, vyaw] = f::<7>(8.0 + i as f32);
                PathPoint { t_from_start, x, y, yaw, vx, vy, vyaw }
            }),
        }
    }

    pub fn low_state() -> LowState {
        let motor = |i: u8| {
            let [q, dq, ddq, tau_est, q_raw, dq_raw, ddq_raw] = f::<7>(i as f32);
            MotorState {
                mode: i,
                q,
                dq,
                ddq,
                tau_est,
                q_raw,
                dq_raw,
                ddq_raw,
                temperature: 30 + i,
                lost: 1000 + i as u32,
                reserve: [i as u32, 2 * i as u32],
            }
        };
        LowState {
            head: [0xFE, 0xEF],
            level_flag: 0xEE,
            frame_reserve: 1,
            sn: [11, 12],
            version: [13, 14],
            bandwidth: 15,
            imu_state: imu(42),
            motor_state: std::array::from_fn(|i| motor(i as u8)),
            bms_state: BmsState {
                version_high: 1,
                version_low: 2,
                status: 3,
                soc: 77,
                current: -3000,
                cycle: 12,
                bq_ntc: [30, 31],
                mcu_ntc: [32, 33],
                cell_vol: std::array::from_fn(|i| 3900 + i as u16),
            },
            foot_force: [1, 2, 3, 4],
            foot_force_est: [-1, -2, -3, -4],
            tick: 123_456,
            wireless_remote: std::array::from_fn(|i| i as u8),
            bit_flag: 5,
            adc_reel: 1.25,
            temperature_ntc1: 36,
            temperature_ntc2: 37,
            power_v: 28.5,
            power_a: -3.25,
            fan_frequency: [100, 200, 300, 400],
            reserve: 0xABCD,
            crc: 0xDEAD_BEEF,
        }
    }

    pub fn wireless_controller() -> WirelessController {
        WirelessController { lx: 0.25, ly: -0.5, rx: 0.75, ry: -1.0, keys: 0x0102 }
    }
}

/// CycloneDDS's bytes for [`samples::request_move`].
const REQUEST_MOVE: &[&str] = &[
    "00010000cb04fb711f010000f00300000000000000000000000000000000000001000000210000007b2278223a20302e",
    "352c202279223a202d302e32352c20227a223a20312e307d0000000000000000",
];

/// CycloneDDS's bytes for [`samples::request_stand`].
const REQUEST_STAND: &[&str] = &[
    "00010000f9ffffffffffffffea0300000000000063000000000000000300000000000000030000007b7d000003000000",
    "010203",
];

/// CycloneDDS's bytes for [`samples::response`].
const RESPONSE: &[&str] = &["00010000f9ffffffffffffffea03000000000000200c0000030000007b7d00000100000009"];

/// CycloneDDS's bytes for [`samples::sport_mode_state`].
const SPORT_MODE_STATE: &[&str] = &[
    "00010000f4ffffff59010000070000000000803f0000a03f0000c03f0000e03f00000040000010400000204000004040",
    "0000504000006040000080400000884000009040290100000000003f020000000000c03d0000c03f000010c00000003e",
    "0000a03e0000003f0000803e000000be0000403f0000a0400000a8400000b0400000b8400a00ecff1e00d8ff0000c040",
    "0000c8400000d0400000d8400000e0400000e8400000f0400000f84000000041000004410000084100000c410000e040",
    "0000e8400000f0400000f84000000041000004410000084100000c4100001041000014410000184100001c4100000041",
    "000004410000084100000c4100001041000014410000184100001041000014410000184100001c410000204100002441",
    "0000284100002041000024410000284100002c4100003041000034410000384100003041000034410000384100003c41",
    "00004041000044410000484100004041000044410000484100004c410000504100005441000058410000504100005441",
    "0000584100005c4100006041000064410000684100006041000064410000684100006c41000070410000744100007841",
    "00007041000074410000784100007c410000804100008241000084410000804100008241000084410000864100008841",
    "00008a4100008c410000884100008a4100008c4100008e41000090410000924100009441",
];

/// CycloneDDS's bytes for [`samples::low_state`].
const LOW_STATE: &[&str] = &[
    "00010000feefee010b0000000c0000000d0000000e0000000f0000000000803f0000a03f0000c03f0000e03f00000040",
    "00001040000020400000404000005040000060400000804000008840000090402a000000000000000000803e0000003f",
    "0000403f0000803f0000a03f0000c03f1e000000e80300000000000000000000010000000000803f0000a03f0000c03f",
    "0000e03f0000004000001040000020401f000000e9030000010000000200000002000000000000400000104000002040",
    "0000304000004040000050400000604020000000ea030000020000000400000003000000000040400000504000006040",
    "0000704000008040000088400000904021000000eb030000030000000600000004000000000080400000884000009040",
    "000098400000a0400000a8400000b04022000000ec0300000400000008000000050000000000a0400000a8400000b040",
    "0000b8400000c0400000c8400000d04023000000ed030000050000000a000000060000000000c0400000c8400000d040",
    "0000d8400000e0400000e8400000f04024000000ee030000060000000c000000070000000000e0400000e8400000f040",
    "0000f84000000041000004410000084125000000ef030000070000000e00000008000000000000410000044100000841",
    "00000c4100001041000014410000184126000000f0030000080000001000000009000000000010410000144100001841",
    "00001c4100002041000024410000284127000000f103000009000000120000000a000000000020410000244100002841",
    "00002c4100003041000034410000384128000000f20300000a000000140000000b000000000030410000344100003841",
    "00003c4100004041000044410000484129000000f30300000b000000160000000c000000000040410000444100004841",
    "00004c410000504100005441000058412a000000f40300000c000000180000000d000000000050410000544100005841",
    "00005c410000604100006441000068412b000000f50300000d0000001a0000000e000000000060410000644100006841",
    "00006c410000704100007441000078412c000000f60300000e0000001c0000000f000000000070410000744100007841",
    "00007c410000804100008241000084412d000000f70300000f0000001e00000010000000000080410000824100008441",
    "000086410000884100008a4100008c412e000000f80300001000000020000000110000000000884100008a4100008c41",
    "00008e410000904100009241000094412f000000f9030000110000002200000012000000000090410000924100009441",
    "000096410000984100009a4100009c4130000000fa0300001200000024000000130000000000984100009a4100009c41",
    "00009e410000a0410000a2410000a44131000000fb03000013000000260000000102034d48f4ffff0c001e1f20213c0f",
    "3d0f3e0f3f0f400f410f420f430f440f450f460f470f480f490f4a0f0100020003000400fffffefffdfffcff40e20100",
    "000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f2021222324252627050000000000a03f",
    "242500000000e441000050c06400c8002c019001cdab0000efbeadde",
];

/// CycloneDDS's bytes for [`samples::wireless_controller`].
const WIRELESS_CONTROLLER: &[&str] = &["000100000000803e000000bf0000403f000080bf0201"];

fn bytes(hex: &[&str]) -> Vec<u8> {
    let hex: String = hex.concat();
    (0..hex.len()).step_by(2).map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap()).collect()
}

/// Encodes `v`, compares with Cyclone's bytes, and decodes Cyclone's bytes back to `v`.
fn golden<T>(v: T, cyclone: &[&str])
where
    T: Serialize + DeserializeOwned + PartialEq + std::fmt::Debug,
{
    let ours = encode(&v).unwrap();
    let theirs = bytes(cyclone);
    assert_eq!(ours.len(), theirs.len(), "length");
    if let Some(i) = ours.iter().zip(&theirs).position(|(a, b)| a != b) {
        panic!(
            "first difference at byte {i} (body offset {}): ours {:#04x}, Cyclone's {:#04x}",
            i - 4,
            ours[i],
            theirs[i]
        );
    }
    assert_eq!(decode::<T>(&theirs).unwrap(), v);
}

#[test]
fn request_matches_cyclone() {
    golden(samples::request_move(), REQUEST_MOVE);
    golden(samples::request_stand(), REQUEST_STAND);
}

#[test]
fn request_offsets_are_the_documented_ones() {
    // id@0, api_id@8, lease.id@16, priority@24, noreply@28, parameter length@32 (after the header)
    let b = bytes(REQUEST_MOVE);
    let body = &b[4..];
    assert_eq!(i64::from_le_bytes(body[8..16].try_into().unwrap()), 1008);
    assert_eq!(body[28], 1);
    assert_eq!(
        u32::from_le_bytes(body[32..36].try_into().unwrap()) as usize,
        samples::request_move().parameter.len() + 1
    );
}

#[test]
fn response_matches_cyclone() {
    golden(samples::response(), RESPONSE);
}

#[test]
fn sport_mode_state_matches_cyclone_and_is_512_bytes() {
    golden(samples::sport_mode_state(), SPORT_MODE_STATE);
    assert_eq!(bytes(SPORT_MODE_STATE).len(), 4 + 512);
}

#[test]
fn low_state_matches_cyclone() {
    golden(samples::low_state(), LOW_STATE);
}

#[test]
fn wireless_controller_matches_cyclone() {
    golden(samples::wireless_controller(), WIRELESS_CONTROLLER);
}

#[test]
fn big_endian_samples_decode_too() {
    let v = samples::wireless_controller();
    let mut b = CDR_BE.to_vec();
    b.extend(cdr_encoding::to_vec::<_, BigEndian>(&v).unwrap());
    assert_eq!(decode::<WirelessController>(&b).unwrap(), v);
}

#[test]
fn other_representations_and_short_input_are_errors() {
    assert_eq!(decode::<WirelessController>(&[0, 1]), Err(DecodeError::Short { len: 2 }));
    assert_eq!(decode::<WirelessController>(&[0, 7, 0, 0, 1]), Err(DecodeError::Representation(7)));
    assert!(matches!(decode::<SportModeState>(&bytes(WIRELESS_CONTROLLER)), Err(DecodeError::Body(_))));
}

mod never_panics {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn on_any_bytes(b in proptest::collection::vec(any::<u8>(), 0..1400), head in 0u8..2) {
            let mut b = b;
            if b.len() >= 4 {
                b[..4].copy_from_slice(&[0, head, 0, 0]);
            }
            let _ = decode::<Request>(&b);
            let _ = decode::<Response>(&b);
            let _ = decode::<SportModeState>(&b);
            let _ = decode::<LowState>(&b);
            let _ = decode::<WirelessController>(&b);
        }

        #[test]
        fn on_mutated_golden_bytes(i in 0usize..1180, v in any::<u8>(), cut in 0usize..1180) {
            for golden in [REQUEST_MOVE, REQUEST_STAND, RESPONSE, SPORT_MODE_STATE, LOW_STATE] {
                let mut b = bytes(golden);
                let n = b.len();
                b[i % n] = v;
                b.truncate(cut.min(n));
                let _ = decode::<Request>(&b);
                let _ = decode::<Response>(&b);
                let _ = decode::<SportModeState>(&b);
                let _ = decode::<LowState>(&b);
            }
        }
    }
}
