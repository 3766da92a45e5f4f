//! Codec cost per datagram: HighCmd encode + CRC, HighState decode (length, head, CRC, every field),
//! and the bridge's whole per-send work (watchdog decision + encode). Target: median <= 2 us each.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use obqac_ipc::VelocityCommand;
use obqac_unitree::bridge::{BridgeConfig, CmdBuilder, decide};
use obqac_unitree::codec::{HIGH_CMD_LEN, Header, HighCmd, HighState, WireCrc};

fn codec(c: &mut Criterion) {
    let cmd = HighCmd { mode: 2, gait_type: 1, velocity: [0.2, 0.0], yaw_speed: 0.1, ..HighCmd::sdk_init() };
    let mut buf = [0u8; HIGH_CMD_LEN];
    c.bench_function("high_cmd_encode_plain_crc", |b| {
        b.iter(|| black_box(&cmd).encode_into(&mut buf, WireCrc::Plain));
    });
    c.bench_function("high_cmd_encode_encrypted_crc", |b| {
        b.iter(|| black_box(&cmd).encode_into(&mut buf, WireCrc::Encrypted));
    });

    let mut state =
        HighState { header: Header::high_level(), mode: 2, body_height: 0.28, ..HighState::default() };
    state.imu.quaternion = [1.0, 0.0, 0.0, 0.0];
    state.bms.soc = 87;
    let bytes = state.encode(WireCrc::Encrypted);
    c.bench_function("crc_1080_bytes", |b| b.iter(|| obqac_unitree::codec::packet_crc(black_box(&bytes))));
    c.bench_function("high_state_decode", |b| b.iter(|| HighState::decode(black_box(&bytes)).unwrap()));
    c.bench_function("high_state_encode", |b| {
        let mut out = [0u8; obqac_unitree::codec::HIGH_STATE_LEN];
        b.iter(|| black_box(&state).encode_into(&mut out, WireCrc::Encrypted));
    });

    let builder = CmdBuilder::new(&BridgeConfig::default());
    let v = VelocityCommand {
        t_computed_ns: 1_000,
        valid_until_ns: u64::MAX,
        u: [0.1, 0.5, 0.0, 0.0],
        body_height_m: f64::NAN,
        ..VelocityCommand::default()
    };
    c.bench_function("bridge_decide_and_encode", |b| {
        b.iter(|| {
            let d = decide(Some(black_box(&v)), 2_000, 100_000_000);
            builder.encode(&d, &mut buf);
        })
    });
}

criterion_group!(benches, codec);
criterion_main!(benches);
