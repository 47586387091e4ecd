//! The parameter memory: the working copy (`g_mem`), the active copy (`c_mem`) and two EEPROM
//! areas (user, default), with ADV `memStore`/`memRestore`/`memInit`, and STORE_PARAMS, which
//! also re-bases the references for changed offsets and multipliers and re-clamps them.

use super::cube::{MAX_WATCHDOG_TIMER, VirtualCube};
use super::{Emitted, ReplyFormat};
use vsa_qbmove::codec::{ACK_OK, MAX_FRAME, encode_frame};

/// `DEFAULT_CURRENT_LIMIT` (mA).
pub const DEFAULT_CURRENT_LIMIT_MA: i16 = 1500;

/// Control modes (`c_mem.control_mode`).
pub mod control_mode {
    /// Position control (default).
    pub const POSITION: u8 = 0;
    /// Direct PWM (not emulated: the motors hold).
    pub const PWM: u8 = 1;
    /// Current control (not emulated: the motors hold).
    pub const CURRENT: u8 = 2;
    /// Position and current.
    pub const CURR_AND_POS: u8 = 3;
    /// Deflection.
    pub const DEFLECTION: u8 = 4;
    /// Deflection and current.
    pub const DEFL_CURRENT: u8 = 5;
}

/// Input mode 1: the shaft's encoder drives the motors.
pub(super) const INPUT_MODE_ENCODER3: u8 = 1;

/// One copy of the firmware's parameter memory (`g_mem`, `c_mem`, an EEPROM area). Positions are
/// internal ticks (65536 per turn, the firmware's sign), gains are `×65536` fixed point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Memory {
    /// Device ID.
    pub id: u8,
    /// Position PID `[p, i, d]` (×65536).
    pub pos_pid: [i32; 3],
    /// Current PID `[p, i, d]` (×65536).
    pub curr_pid: [i32; 3],
    /// Position PID of the double-loop modes (×65536).
    pub pos_pid_dl: [i32; 3],
    /// Current PID of the double-loop modes (×65536).
    pub curr_pid_dl: [i32; 3],
    /// Startup activation byte.
    pub activ: u8,
    /// Input mode (0 external, 1 encoder 3).
    pub input_mode: u8,
    /// Control mode ([`control_mode`]).
    pub control_mode: u8,
    /// Watchdog byte (2 cs units; 0 = off).
    pub watchdog_period: u8,
    /// Position limiting on.
    pub pos_lim_flag: u8,
    /// Lower position limits of the motors (internal ticks).
    pub pos_lim_inf: [i32; 2],
    /// Upper position limits of the motors (internal ticks).
    pub pos_lim_sup: [i32; 2],
    /// Measurement multipliers.
    pub m_mult: [f32; 3],
    /// Resolution shifts.
    pub res: [u8; 3],
    /// Measurement offsets (internal ticks).
    pub m_off: [i32; 3],
    /// Largest preset of SET_POS_STIFF (internal ticks).
    pub max_stiffness: i32,
    /// Current limit (mA).
    pub current_limit: i16,
    /// Max steps per cycle `[neg, pos]`.
    pub max_step: [i32; 2],
    /// UART divider byte of SET_BAUDRATE.
    pub baud_rate: u8,
}

impl Memory {
    /// The values of ADV `memInit` (ID 1).
    pub fn factory() -> Self {
        // C: `g_mem.k_p = -0.1 * 65536;` truncates toward zero.
        let fx = |x: f64| (x * 65536.0) as i32;
        Self {
            id: 1,
            pos_pid: [fx(-0.1), 0, fx(-0.8)],
            curr_pid: [fx(3.0), 0, 0],
            pos_pid_dl: [fx(-0.3), 0, fx(-0.02)],
            curr_pid_dl: [fx(0.8), 0, fx(0.05)],
            activ: 0,
            input_mode: 0,
            control_mode: control_mode::POSITION,
            watchdog_period: MAX_WATCHDOG_TIMER,
            pos_lim_flag: 1,
            pos_lim_inf: [-30000; 2],
            pos_lim_sup: [30000; 2],
            m_mult: [1.0; 3],
            res: [1; 3],
            m_off: [0; 3],
            max_stiffness: 3000 << 1,
            current_limit: DEFAULT_CURRENT_LIMIT_MA,
            max_step: [0; 2],
            baud_rate: vsa_qbmove::codec::BAUD_DIVIDER_2M,
        }
    }

    pub(super) fn is_double_loop(&self) -> bool {
        self.control_mode == control_mode::CURR_AND_POS
            || self.control_mode == control_mode::DEFL_CURRENT
    }
}

impl VirtualCube {
    /// `memStore`: the working copy becomes the active one and is written to EEPROM `area`
    /// (0 user, 1 default).
    pub(super) fn mem_store(&mut self, area: usize) {
        self.c = self.g;
        self.eeprom[area] = self.g;
    }

    /// `memRestore`: the default area back into the working copy, stored as the user's.
    pub(super) fn mem_restore(&mut self) {
        self.g = self.eeprom[1];
        self.mem_store(0);
    }

    /// `memInit`: the factory values (ID 1 included), stored in both areas.
    pub(super) fn mem_init(&mut self) {
        self.g = Memory::factory();
        self.mem_store(0);
        self.mem_store(1);
    }

    /// STORE_PARAMS: re-base the references, `memStore`, ACK with the old ID.
    pub(super) fn cmd_store_params(&mut self) -> Emitted {
        if self.c.input_mode == 0 {
            for i in 0..2 {
                if self.c.m_mult[i] != self.g.m_mult[i] {
                    let v = self.ref_new.pos[i] as f32 / self.c.m_mult[i];
                    self.ref_new.pos[i] = v as i32;
                    self.ref_new.pos[i] = (self.ref_new.pos[i] as f32 * self.g.m_mult[i]) as i32;
                }
                if self.c.m_off[i] != self.g.m_off[i] {
                    self.ref_new.pos[i] = self.ref_new.pos[i]
                        .wrapping_add(self.g.m_off[i].wrapping_sub(self.c.m_off[i]));
                }
            }
            if self.c.pos_lim_flag != 0 {
                let mut p = self.ref_new.pos;
                self.clamp_to_limits(&mut p);
                self.ref_new.pos = p;
            }
        }
        let old_id = self.c.id;
        self.mem_store(0);
        // commWrite_old_id: the ACK leaves with the ID the host addressed.
        let mut buf = [0u8; MAX_FRAME];
        let n = encode_frame(old_id, ACK_OK, &[], &mut buf).unwrap_or(0);
        (buf[..n].to_vec(), ReplyFormat::Frame)
    }
}

#[cfg(test)]
mod tests {
    use crate::qbmove::firmware::test_util::*;

    #[test]
    fn setting_a_parameter_is_silent_and_store_params_acks_with_the_old_id() {
        let mut b = bus(&[1]);
        let set_id = req(
            Request::SetParam {
                index: 1,
                value: &[2],
            },
            1,
        );
        assert_eq!(
            set_id,
            [0x3A, 0x3A, 0x01, 0x05, 0x0C, 0x00, 0x01, 0x02, 0x0F]
        );
        assert!(ask(&mut b, MS, &set_id).is_empty());
        // Still listening on 1, but answering as 2 until stored.
        assert_eq!(
            ask(&mut b, 2 * MS, &req(Request::Ping, 1)),
            [0x3A, 0x3A, 0x02, 0x02, 0x00, 0x00]
        );
        assert!(ask(&mut b, 3 * MS, &req(Request::Ping, 2)).is_empty());
        assert_eq!(
            ask(&mut b, 4 * MS, &req(Request::StoreParams, 1)),
            [0x3A, 0x3A, 0x01, 0x02, 0x01, 0x01],
            "ACK_OK with the old ID"
        );
        assert_eq!(
            ask(&mut b, 5 * MS, &req(Request::Ping, 2)),
            [0x3A, 0x3A, 0x02, 0x02, 0x00, 0x00]
        );
        assert!(ask(&mut b, 6 * MS, &req(Request::Ping, 1)).is_empty());
        // INIT_MEM brings back the factory ID 1.
        assert_eq!(
            ask(&mut b, 7 * MS, &req(Request::InitMem, 2)),
            [0x3A, 0x3A, 0x01, 0x02, 0x01, 0x01]
        );
        assert_eq!(ask(&mut b, 8 * MS, &req(Request::Ping, 1)).len(), 6);
    }
}
