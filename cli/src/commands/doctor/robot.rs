//! The robot link, checked with doctor's own socket on `bridge.bind_addr` (the robot answers the
//! sender of HighCmds): zero-velocity SDK-initial HighCmds to `bridge.robot_addr` until a
//! HighState comes back, then its `levelFlag` against `bridge.level_flag`, its CRC form, SN and
//! version fields, mode and battery.

use std::io::ErrorKind;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

use obqac_ipc::ConfigFile;
use obqac_unitree::bridge::BridgeConfig;
use obqac_unitree::codec::{DecodeError, HighCmd, HighState, WireCrc, sdk_accepts};

use super::Check;

/// HighCmds are sent this often while waiting (the SDK's loops run at 500 Hz; 50 Hz is plenty to
/// be answered and light on the robot).
const SEND_EVERY: Duration = Duration::from_millis(20);

/// The state of charge below which doctor warns, percent.
const LOW_SOC_PCT: u8 = 20;

/// What came back from the robot.
struct Heard {
    first: Option<(HighState, WireCrc, Duration)>,
    valid: u64,
    bad_crc: u64,
    other: u64,
    wrong_source: u64,
}

fn listen(socket: &UdpSocket, robot: SocketAddr, cmd: &[u8], timeout: Duration) -> Heard {
    let mut heard = Heard { first: None, valid: 0, bad_crc: 0, other: 0, wrong_source: 0 };
    let t0 = Instant::now();
    let mut next_send = t0;
    let mut buf = [0u8; 2048];
    // after the first valid state, a short while more to count what else arrives
    let mut until = t0 + timeout;
    while Instant::now() < until {
        if Instant::now() >= next_send {
            let _ = socket.send_to(cmd, robot);
            next_send += SEND_EVERY;
        }
        let (n, from) = match socket.recv_from(&mut buf) {
            Ok(x) => x,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => continue,
            Err(_) => continue,
        };
        if from != robot {
            heard.wrong_source += 1;
            continue;
        }
        match HighState::decode(&buf[..n]) {
            Ok(d) => {
                heard.valid += 1;
                if heard.first.is_none() {
                    heard.first = Some((d.packet, d.crc, t0.elapsed()));
                    until = until.min(Instant::now() + Duration::from_millis(200));
                }
            }
            Err(DecodeError::BadCrc { .. }) => heard.bad_crc += 1,
            Err(_) => heard.other += 1,
        }
    }
    heard
}

fn crc_name(c: WireCrc) -> &'static str {
    match c {
        WireCrc::Plain => "plain",
        WireCrc::Encrypted => "encrypted",
    }
}

/// The robot checks (one line when the robot cannot be reached).
pub fn checks(file: &ConfigFile, timeout: Duration) -> Vec<Check> {
    const NAME: &str = "robot link";
    let cfg: BridgeConfig = match file.section("bridge") {
        Ok(c) => c,
        Err(e) => return vec![Check::fail(NAME, e.to_string(), "fix [bridge]")],
    };
    let Some(robot) = cfg.robot_addr.to_socket_addrs().ok().and_then(|mut a| a.next()) else {
        return vec![Check::fail(
            NAME,
            format!("cannot resolve {}", cfg.robot_addr),
            "set bridge.robot_addr",
        )];
    };
    let socket = match UdpSocket::bind(&cfg.bind_addr) {
        Ok(s) => s,
        Err(e) if e.kind() == ErrorKind::AddrInUse => {
            return vec![Check::fail(
                NAME,
                format!(
                    "bridge.bind_addr {} is in use (obqac-bridge runs, or another program holds it)",
                    cfg.bind_addr
                ),
                "stop the bridge first (systemctl stop obqac-bridge), then run doctor again",
            )];
        }
        Err(e) => {
            return vec![Check::fail(
                NAME,
                format!("cannot bind {}: {e}", cfg.bind_addr),
                "check bridge.bind_addr",
            )];
        }
    };
    let _ = socket.set_read_timeout(Some(Duration::from_millis(5)));
    let level_flag = cfg.level_flag.clamp(0, 255) as u8;
    let our_crc = if cfg.encrypt_crc { WireCrc::Encrypted } else { WireCrc::Plain };
    let mut cmd = HighCmd::sdk_init();
    cmd.header.level_flag = level_flag;
    let heard = listen(&socket, robot, &cmd.encode(our_crc), timeout);
    let Some((state, crc, after)) = heard.first else {
        let what = match (heard.bad_crc, heard.other, heard.wrong_source) {
            (0, 0, 0) => "nothing came back".to_string(),
            (c, o, w) => format!(
                "{c} datagrams with a bad CRC, {o} of another length or head, {w} from other addresses"
            ),
        };
        return vec![Check::fail(
            NAME,
            format!("no valid HighState from {robot} within {:.1} s: {what}", timeout.as_secs_f64()),
            "is the robot on and in sport mode, this computer on its network (ping the robot), \
             bridge.robot_addr right? A bad CRC means another SDK version",
        )];
    };
    let mut out = vec![Check::ok(
        NAME,
        format!("HighState from {robot} after {} ms ({} valid)", after.as_millis(), heard.valid),
    )];
    out.push(if state.header.level_flag == level_flag {
        Check::ok("level flag", format!("robot and bridge.level_flag agree: {level_flag:#04x}"))
    } else {
        Check::fail(
            "level flag",
            format!("the robot sends levelFlag {:#04x}, bridge.level_flag = {level_flag:#04x}", state.header.level_flag),
            format!(
                "set bridge.level_flag = {:#04x} (0xEE high level; 0x00 on a non-EDU Go1, see the reference notes)",
                state.header.level_flag
            ),
        )
    });
    let crc_text =
        format!("the robot sends the {} CRC, the bridge the {} CRC", crc_name(crc), crc_name(our_crc));
    out.push(if sdk_accepts(state.header.level_flag, our_crc, false) || crc == our_crc {
        Check::ok("crc form", crc_text)
    } else {
        Check::warn(
            "crc form",
            crc_text,
            "a robot without the SDK developer switch drops these HighCmds: set bridge.encrypt_crc to match the robot",
        )
    });
    out.push(Check::ok(
        "robot identity",
        format!(
            "SN {:08x} {:08x}, version {:08x} {:08x}, BMS version {}.{}",
            state.header.sn[0],
            state.header.sn[1],
            state.header.version[0],
            state.header.version[1],
            state.bms.version_h,
            state.bms.version_l
        ),
    ));
    out.push(Check::ok("robot mode", format!("mode {}, gait {}", state.mode, state.gait_type)));
    let volts: f64 = state.bms.cell_vol.iter().map(|v| f64::from(*v)).sum::<f64>() * 1e-3;
    let battery = format!("state of charge {} %, {volts:.1} V, {} mA", state.bms.soc, state.bms.current);
    out.push(if state.bms.soc >= LOW_SOC_PCT {
        Check::ok("battery", battery)
    } else {
        Check::warn("battery", battery, "charge or swap the battery before a run")
    });
    out
}
