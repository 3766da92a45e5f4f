//! `$VNWRG` register writes for the optional device configuration: turn the ASCII async output
//! off and set binary output register 75 (port, rate divisor, groups, field masks). The sensor
//! answers a write by echoing the register's new contents, which is what confirms it.

use super::ascii::{RegisterReply, push_with_xor};

/// Register 6: asynchronous ASCII output type (0 = off).
pub const REG_ASYNC_TYPE: u16 = 6;
/// Register 75: binary output 1.
pub const REG_BINARY_OUTPUT_1: u16 = 75;

/// One register write and the reply that confirms it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WriteRegister {
    /// Register number.
    pub register: u16,
    /// Comma-separated values as sent.
    pub values: String,
}

impl WriteRegister {
    /// The checksummed command line, `$VNWRG,<reg>,<values>*hh\r\n`.
    pub fn line(&self) -> Vec<u8> {
        let mut out = Vec::new();
        push_with_xor(&format!("VNWRG,{:02},{}", self.register, self.values), &mut out);
        out
    }

    /// True when `reply` is this write's echo. Values are compared field by field, ignoring
    /// case and leading zeros (the sensor formats numbers its own way).
    pub fn confirmed_by(&self, reply: &RegisterReply) -> bool {
        fn norm(v: &str) -> String {
            let t = v.trim().trim_start_matches('0').to_ascii_uppercase();
            if t.is_empty() { "0".into() } else { t }
        }
        reply.write
            && reply.register == self.register
            && self.values.split(',').map(norm).eq(reply.values().split(',').map(norm))
    }
}

/// The writes that make the sensor send only binary output 1 on `port` (1 or 2) at
/// `800 Hz / rate_divisor`, with the Common-group `fields`.
pub fn binary_output_setup(port: u8, rate_divisor: u16, fields: u16) -> Vec<WriteRegister> {
    vec![
        WriteRegister { register: REG_ASYNC_TYPE, values: "0".into() },
        WriteRegister {
            register: REG_BINARY_OUTPUT_1,
            values: format!("{port},{rate_divisor},01,{fields:04X}"),
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nmea::frame::split_sentence;
    use crate::vectornav::ascii::{AsciiMessage, parse, verify};

    #[test]
    fn commands_are_checksummed_and_echoes_confirm_them() {
        let cmds = binary_output_setup(1, 8, 0x1139);
        let line = cmds[1].line();
        assert_eq!(&line, b"$VNWRG,75,1,8,01,1139*76\r\n");
        assert!(verify(&line[..line.len() - 2]).is_ok());
        // The device's echo, formatted its own way.
        let echo = b"VNWRG,75,1,8,1,1139";
        let AsciiMessage::Register(r) = parse(echo).unwrap() else { panic!() };
        assert!(cmds[1].confirmed_by(&r));
        let AsciiMessage::Register(r) = parse(b"VNWRG,75,1,16,01,1139").unwrap() else { panic!() };
        assert!(!cmds[1].confirmed_by(&r));
        let AsciiMessage::Register(r) = parse(b"VNWRG,06,0").unwrap() else { panic!() };
        assert!(cmds[0].confirmed_by(&r));
        let line0 = cmds[0].line();
        let (b, _) = split_sentence(&line0).unwrap();
        assert_eq!(b, b"VNWRG,06,0");
    }
}
