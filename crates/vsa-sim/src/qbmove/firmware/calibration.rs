//! CALIBRATE (ADV `calibration`): ACK at once, then the routine at 10 Hz: START (references to
//! 0, motors on, **receiver off**), 1 s pause, both motors step 0.5° apart each 0.1 s until a
//! motor current exceeds 1000 mA, max_stiffness := motor 1's reference, back to 0, 1 s pause,
//! receiver on, parameters stored in both EEPROM areas.

use super::cube::VirtualCube;

/// Cycles between two calibration steps (10 Hz).
pub const CALIBRATION_DIV: u32 = 100;
/// Calibration step: 0.5° in internal ticks.
pub const CALIBRATION_STEP_TICKS: i32 = 65536 / 720;
/// Calibration current threshold (`CALIB_CURRENT`, mA).
pub const CALIBRATION_CURRENT_MA: i32 = 1000;

/// The routine's states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Calibration {
    Stop,
    Start,
    Pause1,
    Continue1,
    Pause2,
    Continue2,
}

impl VirtualCube {
    /// Whether the calibration routine is running.
    pub fn is_calibrating(&self) -> bool {
        self.calibration != Calibration::Stop
    }

    /// Whether the receiver is off (calibrating, or gone to the bootloader).
    pub fn is_deaf(&self) -> bool {
        self.bootloader
            || matches!(
                self.calibration,
                Calibration::Pause1
                    | Calibration::Continue1
                    | Calibration::Pause2
                    | Calibration::Continue2
            )
    }

    /// CALIBRATE received: the routine starts at its next step.
    pub(super) fn start_calibration(&mut self) {
        self.calibration = Calibration::Start;
    }

    /// The cycle's part: a step every [`CALIBRATION_DIV`] cycles while the routine runs.
    pub(super) fn calibration_tick(&mut self) {
        if self.calibration != Calibration::Stop {
            if self.calib_counter == CALIBRATION_DIV {
                self.calibration_step();
                self.calib_counter = 0;
            }
            self.calib_counter += 1;
        }
    }

    /// ADV `calibration`, called at 10 Hz while it runs.
    fn calibration_step(&mut self) {
        match self.calibration {
            Calibration::Start => {
                self.ref_new.pos = [0, 0];
                if self.ref_new.onoff & 0x03 == 0 {
                    self.motor_on_off = 0x03;
                }
                self.calibration = Calibration::Pause1;
            }
            Calibration::Pause1 => {
                self.pause_counter += 1;
                if self.pause_counter == 10 {
                    self.pause_counter = 0;
                    self.calibration = Calibration::Continue1;
                }
            }
            Calibration::Continue1 => {
                self.ref_new.pos[0] += CALIBRATION_STEP_TICKS;
                self.ref_new.pos[1] -= CALIBRATION_STEP_TICKS;
                if self.meas.curr[0] > CALIBRATION_CURRENT_MA
                    || self.meas.curr[1] > CALIBRATION_CURRENT_MA
                {
                    self.g.max_stiffness = self.reference.pos[0];
                    self.ref_new.pos = [0, 0];
                    self.calibration = Calibration::Pause2;
                }
            }
            Calibration::Pause2 => {
                self.pause_counter += 1;
                if self.pause_counter == 10 {
                    self.pause_counter = 0;
                    self.calibration = Calibration::Continue2;
                }
            }
            Calibration::Continue2 => {
                if self.ref_new.onoff & 0x03 == 0 {
                    self.motor_on_off = 0;
                }
                self.mem_store(1);
                self.mem_store(0);
                self.calibration = Calibration::Stop;
            }
            Calibration::Stop => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::qbmove::firmware::test_util::*;

    #[test]
    fn calibration_acks_goes_deaf_and_finds_the_max_stiffness() {
        let mut b = quiet_bus(&[1]);
        assert_eq!(
            ask(&mut b, MS, &req(Request::Calibrate, 1)),
            [0x3A, 0x3A, 0x01, 0x02, 0x01, 0x01]
        );
        b.advance_to(300 * MS);
        assert!(b.cube(1).expect("cube").is_deaf());
        assert!(ask(&mut b, 301 * MS, &req(Request::Ping, 1)).is_empty());
        let mut t = 302 * MS;
        while b.cube(1).expect("cube").is_calibrating() {
            t += 100 * MS;
            b.advance_to(t);
            assert!(t < 20_000 * MS, "calibration never ended");
        }
        let secs = t as f64 * 1e-9;
        assert!((7.0..11.0).contains(&secs), "took {secs} s");
        let ms = b.cube(1).expect("cube").max_stiffness_ticks();
        assert!((3000..=3100).contains(&ms), "max stiffness {ms}");
        let text =
            String::from_utf8(ask(&mut b, t + MS, &req(Request::GetInfo(0), 1))).expect("ascii");
        assert!(text.contains(&format!("Max stiffness: {ms}\r\n")), "{text}");
        assert!(!b.cube(1).expect("cube").motors_on());
    }
}
