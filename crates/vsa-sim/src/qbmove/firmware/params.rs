//! GET_PARAM_LIST (ADV `get_param_list`): index 0 gets the whole list, index `k > 0` sets slot
//! `k` and answers nothing.
//!
//! The list: 13 slots of 50 bytes (type, count, big-endian values, label; flags add their menu
//! index after the label's NUL), the three 150-byte menu texts at 652/802/952 and the checksum:
//! a 1151-byte body whose LEN byte reads `1151 mod 256 = 0x7F`.

use super::cube::VirtualCube;
use super::memory::{INPUT_MODE_ENCODER3, control_mode};
use super::{asr, lsl};
use vsa_qbmove::codec::cmd;

/// Parameter slots of GET_PARAM_LIST (ADV).
pub const NUM_OF_PARAMS: u8 = 13;
/// Body length of the GET_PARAM_LIST reply (its LEN byte is this mod 256).
pub const PARAM_LIST_BODY_LEN: usize = 1151;

const PARAM_SLOT: usize = 50;
const MENU_OFFSETS: [usize; 3] = [652, 802, 952];

mod data_type {
    pub const FLAG: u8 = 0;
    pub const UINT8: u8 = 2;
    pub const INT16: u8 = 3;
    pub const INT32: u8 = 5;
    pub const FLOAT: u8 = 7;
}

impl VirtualCube {
    /// GET_PARAM_LIST with index `k > 0`: set slot `k` from `value`, the bytes from body offset 3
    /// on (no reply). Bytes `value` does not have read as 0 (the firmware's buffer always has
    /// them: it hands over the whole buffer).
    pub(super) fn set_param(&mut self, index: u16, value: &[u8]) {
        let b = |i: usize| value.get(i).copied().unwrap_or(0);
        let be16 = |at: usize| i16::from_be_bytes([b(at), b(at + 1)]);
        let be32 = |at: usize| i32::from_be_bytes([b(at), b(at + 1), b(at + 2), b(at + 3)]);
        let f = |at: usize| f32::from_bits(be32(at) as u32);
        match index {
            1 => self.g.id = b(0),
            2 | 3 => {
                let v = [
                    (f(0) * 65536.0) as i32,
                    (f(4) * 65536.0) as i32,
                    (f(8) * 65536.0) as i32,
                ];
                let dl = self.c.is_double_loop();
                match (index, dl) {
                    (2, false) => self.g.pos_pid = v,
                    (2, true) => self.g.pos_pid_dl = v,
                    (_, false) => self.g.curr_pid = v,
                    (_, true) => self.g.curr_pid_dl = v,
                }
            }
            4 => self.g.activ = b(0),
            5 => self.g.input_mode = b(0),
            6 => self.g.control_mode = b(0),
            7 => {
                for i in 0..3 {
                    self.g.res[i] = b(i);
                }
            }
            8 => {
                for i in 0..3 {
                    self.g.m_off[i] = lsl(i32::from(be16(2 * i)), self.g.res[i]);
                    self.meas.rot[i] = 0;
                }
                self.reset_last_value = true;
            }
            9 => {
                for i in 0..3 {
                    self.g.m_mult[i] = f(4 * i);
                }
            }
            10 => self.g.pos_lim_flag = b(0),
            11 => {
                for i in 0..2 {
                    self.g.pos_lim_inf[i] = lsl(be32(8 * i), self.g.res[i]);
                    self.g.pos_lim_sup[i] = lsl(be32(8 * i + 4), self.g.res[i]);
                }
            }
            12 => {
                let neg = be32(0);
                if neg <= 0 {
                    self.g.max_step[0] = neg;
                }
                let pos = be32(4);
                if pos >= 0 {
                    self.g.max_step[1] = pos;
                }
            }
            13 => self.g.current_limit = be16(0),
            _ => {}
        }
    }

    /// The GET_PARAM_LIST (index 0) reply: `:: id 7F` and the 1151-byte body.
    pub(super) fn param_list(&self) -> Vec<u8> {
        let c = &self.c;
        let mut p = vec![0u8; PARAM_LIST_BODY_LEN];
        let put = |p: &mut Vec<u8>, at: usize, bytes: &[u8]| {
            p[at..at + bytes.len()].copy_from_slice(bytes);
        };
        p[0] = cmd::GET_PARAM_LIST;
        p[1] = NUM_OF_PARAMS;
        let slot = |k: usize| 2 + PARAM_SLOT * (k - 1);
        // A flag: type, count 1, value, label (with its NUL), then the menu index.
        let flag = |p: &mut Vec<u8>, k: usize, value: u8, label: &str, menu: u8| {
            let at = slot(k);
            p[at] = data_type::FLAG;
            p[at + 1] = 1;
            p[at + 2] = value;
            put(p, at + 3, label.as_bytes());
            p[at + 3 + label.len()] = 0;
            p[at + 4 + label.len()] = menu;
        };
        let header = |p: &mut Vec<u8>, k: usize, ty: u8, count: u8| {
            let at = slot(k);
            p[at] = ty;
            p[at + 1] = count;
            at + 2
        };
        // 1: ID.
        let at = header(&mut p, 1, data_type::UINT8, 1);
        p[at] = c.id;
        put(&mut p, at + 1, b"1 - Device ID:");
        // 2, 3: PIDs as floats (gain / 65536).
        let (pos_pid, curr_pid) = if c.is_double_loop() {
            (c.pos_pid_dl, c.curr_pid_dl)
        } else {
            (c.pos_pid, c.curr_pid)
        };
        for (k, pid, label) in [
            (2, pos_pid, "2 - Position PID [P, I, D]:"),
            (3, curr_pid, "3 - Current PID [P, I, D]:"),
        ] {
            let at = header(&mut p, k, data_type::FLOAT, 3);
            for (j, g) in pid.iter().enumerate() {
                put(&mut p, at + 4 * j, &(*g as f32 / 65536.0).to_be_bytes());
            }
            put(&mut p, at + 12, label.as_bytes());
        }
        // 4, 5, 6: flags.
        let yes_no = |v: u8| if v != 0 { " YES" } else { " NO" };
        flag(
            &mut p,
            4,
            c.activ,
            &format!("4 - Startup Activation:{}", yes_no(c.activ)),
            3,
        );
        let input = match c.input_mode {
            0 => " Usb",
            INPUT_MODE_ENCODER3 => " Encoder 3",
            _ => "",
        };
        flag(
            &mut p,
            5,
            c.input_mode,
            &format!("5 - Input mode:{input}"),
            1,
        );
        let control = match c.control_mode {
            control_mode::POSITION => " Position",
            control_mode::PWM => " PWM",
            control_mode::CURRENT => " Current",
            control_mode::CURR_AND_POS => " Position and current",
            control_mode::DEFLECTION => " Deflection",
            control_mode::DEFL_CURRENT => " Deflection and current",
            _ => "",
        };
        flag(
            &mut p,
            6,
            c.control_mode,
            &format!("6 - Control mode:{control}"),
            2,
        );
        // 7: resolutions.
        let at = header(&mut p, 7, data_type::UINT8, 3);
        put(&mut p, at, &c.res);
        put(&mut p, at + 3, b"7 - Resolutions:");
        // 8: offsets in wire ticks (motors negated).
        let at = header(&mut p, 8, data_type::INT16, 3);
        for i in 0..3 {
            let v = asr(c.m_off[i], c.res[i]);
            let v = if i != 2 { v.wrapping_neg() } else { v } as i16;
            put(&mut p, at + 2 * i, &v.to_be_bytes());
        }
        put(&mut p, at + 6, b"8 - Measurement Offsets:");
        // 9: multipliers.
        let at = header(&mut p, 9, data_type::FLOAT, 3);
        for i in 0..3 {
            put(&mut p, at + 4 * i, &c.m_mult[i].to_be_bytes());
        }
        put(&mut p, at + 12, b"9 - Multipliers:");
        // 10: position limit flag.
        flag(
            &mut p,
            10,
            c.pos_lim_flag,
            &format!("10 - Pos. limit active:{}", yes_no(c.pos_lim_flag)),
            3,
        );
        // 11: limits [inf1, sup1, inf2, sup2] in wire ticks.
        let at = header(&mut p, 11, data_type::INT32, 4);
        for i in 0..2 {
            put(
                &mut p,
                at + 8 * i,
                &asr(c.pos_lim_inf[i], c.res[i]).to_be_bytes(),
            );
            put(
                &mut p,
                at + 8 * i + 4,
                &asr(c.pos_lim_sup[i], c.res[i]).to_be_bytes(),
            );
        }
        put(&mut p, at + 16, b"11 - Pos. limits [inf, sup]:");
        // 12: max steps.
        let at = header(&mut p, 12, data_type::INT32, 2);
        put(&mut p, at, &c.max_step[0].to_be_bytes());
        put(&mut p, at + 4, &c.max_step[1].to_be_bytes());
        put(&mut p, at + 8, b"12 - Max steps [neg, pos]:");
        // 13: current limit.
        let at = header(&mut p, 13, data_type::INT16, 1);
        put(&mut p, at, &c.current_limit.to_be_bytes());
        put(&mut p, at + 2, b"13 - Current limit:");
        // Menus (the third copies 51 bytes of a 41-character string: the rest stays 0).
        put(
            &mut p,
            MENU_OFFSETS[0],
            b"0 -> Usb\n1 -> Shaft's position controls the motors\n",
        );
        put(
            &mut p,
            MENU_OFFSETS[1],
            b"0 -> Position\n1 -> PWM\n2 -> Current\n3 -> Position-Current\n4 -> Deflection\n5 -> Deflection-Current\n",
        );
        put(
            &mut p,
            MENU_OFFSETS[2],
            b"0 -> Deactivate [NO]\n1 -> Activate [YES]\n",
        );
        let n = PARAM_LIST_BODY_LEN;
        p[n - 1] = p[..n - 1].iter().fold(0, |a, b| a ^ b);
        let mut out = Vec::with_capacity(4 + n);
        out.extend_from_slice(&[b':', b':', self.g.id, n as u8]);
        out.extend_from_slice(&p);
        out
    }
}

#[cfg(test)]
mod tests {
    use crate::qbmove::firmware::test_util::*;

    #[test]
    fn param_list_is_1151_bytes_with_len_0x7f_and_parsable_slots() {
        let mut b = bus(&[1]);
        let r = ask(&mut b, MS, &req(Request::GetParamList, 1));
        assert_eq!(r.len(), 4 + 1151);
        assert_eq!(&r[..4], &[0x3A, 0x3A, 0x01, 0x7F]);
        let body = &r[4..];
        assert_eq!(body[0], 0x0C);
        assert_eq!(body[1], 13);
        let xor = body[..1150].iter().fold(0u8, |a, b| a ^ b);
        assert_eq!(body[1150], xor);
        let slot = |k: usize| &body[2 + 50 * (k - 1)..2 + 50 * k];
        assert_eq!(&slot(1)[..3], &[2, 1, 1], "uint8 ×1, ID 1");
        assert!(slot(1)[3..].starts_with(b"1 - Device ID:"));
        // PID floats, big-endian.
        let s2 = slot(2);
        assert_eq!(&s2[..2], &[7, 3]);
        let kp = f32::from_be_bytes([s2[2], s2[3], s2[4], s2[5]]);
        assert!((kp + 0.1).abs() < 1e-4, "{kp}");
        // Flags: label with NUL, then the menu index.
        let s4 = slot(4);
        assert_eq!(&s4[..3], &[0, 1, 0]);
        let label = b"4 - Startup Activation: NO";
        assert_eq!(&s4[3..3 + label.len()], label);
        assert_eq!(s4[3 + label.len()], 0);
        assert_eq!(s4[4 + label.len()], 3);
        assert_eq!(&slot(7)[..5], &[2, 3, 1, 1, 1]);
        let s11 = slot(11);
        assert_eq!(&s11[..2], &[5, 4]);
        let lim: Vec<i32> = (0..4)
            .map(|i| i32::from_be_bytes(s11[2 + 4 * i..6 + 4 * i].try_into().expect("4")))
            .collect();
        assert_eq!(lim, [-15000, 15000, -15000, 15000]);
        let s13 = slot(13);
        assert_eq!(&s13[..4], &[3, 1, 0x05, 0xDC], "1500 mA");
        assert!(body[652..].starts_with(b"0 -> Usb\n"));
        assert!(body[802..].starts_with(b"0 -> Position\n"));
        assert!(body[952..].starts_with(b"0 -> Deactivate [NO]\n"));
    }
}
