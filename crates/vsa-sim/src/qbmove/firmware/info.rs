//! The GET_INFO text (ADV `infoPrepare`), also printed on `'?' CR LF`: raw unframed ASCII with
//! the firmware version, ID, references, sensor values, currents, PID, modes, resolutions,
//! offsets, multipliers, limits, `"Max stiffness: N"` in wire ticks and the current limit.

use super::asr;
use super::cube::VirtualCube;
use super::memory::{INPUT_MODE_ENCODER3, control_mode};

/// The emulated firmware's version string.
pub const FIRMWARE_VERSION: &str = "QBADV v6.1.2";
/// Supply voltage the info text reports (mV).
pub const SUPPLY_MV: i32 = 24000;

impl VirtualCube {
    /// `infoPrepare`: the GET_INFO text.
    pub fn info_text(&self) -> String {
        use core::fmt::Write as _;
        let (c, g) = (&self.c, &self.g);
        let mut s = String::with_capacity(1100);
        let _ = write!(s, "\r\nFirmware version: {FIRMWARE_VERSION}.\r\n\r\n");
        let _ = write!(s, "DEVICE INFO\r\nID: {}\r\n", c.id);
        let _ = write!(s, "Number of sensors: 3\r\nPWM Limit: 100\r\n\r\n");
        s.push_str("MOTOR INFO\r\nMotor references");
        match g.control_mode {
            control_mode::POSITION | control_mode::CURR_AND_POS => s.push_str(" - Position: "),
            control_mode::CURRENT => s.push_str(" - Currents: "),
            control_mode::PWM => s.push_str(" - Pwm: "),
            _ => s.push_str(" - Deflection "),
        }
        for i in 0..2 {
            let v = match g.control_mode {
                control_mode::CURRENT => self.ref_old.curr[i],
                control_mode::PWM => self.ref_old.pwm[i],
                control_mode::DEFLECTION | control_mode::DEFL_CURRENT => {
                    asr(self.ref_old.pos[i].wrapping_add(self.meas.pos[2]), c.res[i])
                }
                _ => asr(self.ref_old.pos[i], c.res[i]).wrapping_neg(),
            };
            let _ = write!(s, "{v} ");
        }
        s.push_str("\r\n");
        let on = if self.reference.onoff & 0x03 != 0 {
            "YES"
        } else {
            "NO"
        };
        let _ = write!(s, "Motor enabled: {on}\r\n");
        s.push_str("\r\nMEASUREMENTS INFO\r\nSensor value:\r\n");
        for i in 0..3 {
            let _ = write!(
                s,
                "{} -> {}\r\n",
                i + 1,
                asr(self.meas.pos[i], c.res[i]).wrapping_neg()
            );
        }
        let _ = write!(s, "Voltage (mV): {SUPPLY_MV}\r\n");
        let _ = write!(s, "Current 1 (mA): {}\r\n", self.meas.curr[0]);
        let _ = write!(s, "Current 2 (mA): {}\r\n", self.meas.curr[1]);
        s.push_str("\r\nDEVICE PARAMETERS\r\n");
        let (pos_pid, curr_pid) = if c.is_double_loop() {
            (c.pos_pid_dl, c.curr_pid_dl)
        } else {
            (c.pos_pid, c.curr_pid)
        };
        for (title, pid) in [
            ("PID Controller:", pos_pid),
            ("Current PID Controller:", curr_pid),
        ] {
            let _ = write!(s, "{title}\r\n");
            for (name, v) in ["P", "I", "D"].iter().zip(pid) {
                let _ = write!(s, "{name} -> {:.6}\r\n", f64::from(v) / 65536.0);
            }
        }
        s.push_str("\r\n");
        s.push_str(if c.activ == 0x03 {
            "Startup activation: YES\r\n"
        } else {
            "Startup activation: NO\r\n"
        });
        match c.input_mode {
            0 => s.push_str("Input mode: USB\r\n"),
            INPUT_MODE_ENCODER3 => s.push_str("Input mode: Sensor 3\r\n"),
            _ => {}
        }
        s.push_str("Control Mode: ");
        s.push_str(match c.control_mode {
            control_mode::POSITION => "Position\r\n",
            control_mode::PWM => "PWM\r\n",
            control_mode::CURRENT => "Current\r\n",
            control_mode::CURR_AND_POS => "Position and current\r\n",
            control_mode::DEFLECTION => "Deflection\r\n",
            control_mode::DEFL_CURRENT => "Deflection and current\r\n",
            _ => "\r\n",
        });
        s.push_str("Sensor resolution:\r\n");
        for i in 0..3 {
            let _ = write!(s, "{} -> {}\r\n", i + 1, c.res[i]);
        }
        s.push_str("Measurement Offset:\r\n");
        for i in 0..3 {
            let v = if i == 2 {
                asr(c.m_off[i].wrapping_neg(), c.res[i])
            } else {
                asr(c.m_off[i], c.res[i])
            };
            let _ = write!(s, "{} -> {v}\r\n", i + 1);
        }
        s.push_str("Measurement Multiplier:\r\n");
        for i in 0..3 {
            let _ = write!(s, "{} -> {:.6}\r\n", i + 1, f64::from(c.m_mult[i]));
        }
        let _ = write!(s, "Position limit active: {}\r\n", g.pos_lim_flag);
        for i in 0..2 {
            let _ = write!(
                s,
                "Position limit motor {}: inf -> {}  sup -> {}\r\n",
                i + 1,
                asr(g.pos_lim_inf[i], g.res[i]),
                asr(g.pos_lim_sup[i], g.res[i])
            );
        }
        let _ = write!(s, "Max stiffness: {}\r\n", asr(g.max_stiffness, g.res[0]));
        let _ = write!(s, "Current limit: {}\r\n", g.current_limit);
        s
    }
}

#[cfg(test)]
mod tests {
    use crate::qbmove::firmware::test_util::*;

    #[test]
    fn get_info_text_has_max_stiffness_and_limits() {
        let mut b = bus(&[1]);
        let r = b.receive(MS, &req(Request::GetInfo(0), 1));
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].format, ReplyFormat::Text);
        let text = String::from_utf8(r[0].bytes.clone()).expect("ascii");
        for line in [
            "Firmware version: QBADV v6.1.2.",
            "Max stiffness: 3000\r\n",
            "Position limit motor 1: inf -> -15000  sup -> 15000\r\n",
            "Current limit: 1500\r\n",
            "P -> -0.099991\r\n",
            "Motor enabled: NO\r\n",
        ] {
            assert!(text.contains(line), "{line:?} missing in {text}");
        }
        // Info types other than 0: nothing.
        assert!(ask(&mut b, 2 * MS, &req(Request::GetInfo(1), 1)).is_empty());
    }
}
