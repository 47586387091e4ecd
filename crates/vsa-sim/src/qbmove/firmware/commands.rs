//! Command processing (ADV `commProcess`): the checksum, the [`Request`] decoded from the receive
//! buffer, one handler per request, the replies and the command counters (`g_count`).
//!
//! A bad checksum is dropped silently, and so is every command [`Request::parse`] refuses (the
//! qbmove firmware's `default: break`). The firmware reads each field at its offset in its
//! receive buffer, which keeps the bytes of earlier frames, so a short frame reads its own
//! checksum and stale bytes where its fields would be: the request is parsed from the whole
//! buffer, not only from the frame.

use super::cube::VirtualCube;
use super::memory::control_mode;
use super::{Emitted, ReplyFormat, asr, lsl};
use vsa_qbmove::codec::{ACK_OK, MAX_FRAME, Request, encode_frame};

/// Activation is refused if an encoder reads beyond this (internal ticks).
pub const ACTIVATION_LIMIT_TICKS: i32 = 26000;

// Indices of g_count, in GET_COUNTERS order.
const CNT_ACTIV: usize = 0;
const CNT_SET_INPUTS: usize = 1;
const CNT_SET_POS_STIFF: usize = 2;
const CNT_GET_MEAS: usize = 3;
const CNT_GET_CURR: usize = 4;
const CNT_GET_CURR_MEAS: usize = 5;
const CNT_GET_VEL: usize = 6;
const CNT_GET_ACTIV: usize = 7;
const CNT_GET_INPUTS: usize = 8;
const CNT_GET_INFO: usize = 9;
const CNT_SET_PARAM: usize = 10;
const CNT_GET_PARAM: usize = 11;
const CNT_PING: usize = 12;
const CNT_STORE_PARAM: usize = 13;
const CNT_GET_COUNTS: usize = 19;

impl VirtualCube {
    fn count(&mut self, i: usize) {
        self.counts[i] = self.counts[i].wrapping_add(1);
    }

    /// A reply frame with the working ID (`commWrite`).
    pub(super) fn frame(&self, command: u8, payload: &[u8]) -> Emitted {
        let mut buf = [0u8; MAX_FRAME];
        // Payloads here are at most 40 bytes: encoding cannot fail.
        let n = encode_frame(self.g.id, command, payload, &mut buf).unwrap_or(0);
        (buf[..n].to_vec(), ReplyFormat::Frame)
    }

    /// An ACK frame `:: id 02 vv vv` (`sendAcknowledgment`).
    fn ack(&self, value: u8) -> Emitted {
        self.frame(value, &[])
    }

    fn wire_position(&self, i: usize) -> i16 {
        asr(self.meas_old.pos[i], self.g.res[i]).wrapping_neg() as i16
    }

    /// `commProcess`: checksum, then the request.
    pub(super) fn process(&mut self, out: &mut Vec<Emitted>) {
        let len = self.rx.length_received;
        let body = &self.rx.buffer[..len];
        let computed = body[..len - 1].iter().fold(0u8, |a, b| a ^ b);
        if computed != body[len - 1] {
            return;
        }
        // The whole buffer, stale bytes included (see the module docs); a copy, so that the
        // handlers may change the cube while the request borrows it.
        let buffer = self.rx.buffer;
        let Ok(request) = Request::parse(&buffer) else {
            // Not a command the qbmove handles: ignored.
            return;
        };
        let command = request.command();
        match request {
            Request::GetMeasurements => {
                let mut p = [0u8; 6];
                for i in 0..3 {
                    p[2 * i..2 * i + 2].copy_from_slice(&self.wire_position(i).to_be_bytes());
                }
                out.push(self.frame(command, &p));
                self.count(CNT_GET_MEAS);
            }
            Request::GetInputs => {
                let mut p = [0u8; 4];
                for i in 0..2 {
                    let v = asr(self.ref_old.pos[i], self.g.res[i]) as i16;
                    p[2 * i..2 * i + 2].copy_from_slice(&v.to_be_bytes());
                }
                out.push(self.frame(command, &p));
                self.count(CNT_GET_INPUTS);
            }
            Request::GetCurrents => {
                let mut p = [0u8; 4];
                for i in 0..2 {
                    p[2 * i..2 * i + 2]
                        .copy_from_slice(&(self.meas_old.curr[i] as i16).to_be_bytes());
                }
                out.push(self.frame(command, &p));
                self.count(CNT_GET_CURR);
            }
            Request::GetCurrAndMeas => {
                // Body [86, c1, c2, m1 @5, ?? @7, m2 @9, xx @11]; the shaft (@13) is cut off.
                let mut p = [0u8; 10];
                for i in 0..2 {
                    p[2 * i..2 * i + 2]
                        .copy_from_slice(&(self.meas_old.curr[i] as i16).to_be_bytes());
                }
                p[4..6].copy_from_slice(&self.wire_position(0).to_be_bytes());
                p[8..10].copy_from_slice(&self.wire_position(1).to_be_bytes());
                out.push(self.frame(command, &p));
                self.count(CNT_GET_CURR_MEAS);
            }
            Request::SetInputs([a, b]) => {
                self.cmd_set_inputs(a, b);
                self.count(CNT_SET_INPUTS);
            }
            Request::SetPosStiff {
                position,
                stiffness,
            } => {
                self.cmd_set_pos_stiff(position, stiffness);
                self.count(CNT_SET_POS_STIFF);
            }
            Request::GetVelocities => {
                // Body [89, v1 @1, ?? @3, v2 @5, xx @7]; v3 (@9) is cut off. All 0 on ADV.
                let mut p = [0u8; 6];
                p[0..2].copy_from_slice(&(self.meas_old.vel[0] as i16).to_be_bytes());
                p[4..6].copy_from_slice(&(self.meas_old.vel[1] as i16).to_be_bytes());
                out.push(self.frame(command, &p));
                self.count(CNT_GET_VEL);
            }
            Request::Activate(on) => {
                self.cmd_activate(if on { 0x03 } else { 0x00 });
                self.count(CNT_ACTIV);
            }
            Request::ActivateRaw(byte) => {
                self.cmd_activate(byte);
                self.count(CNT_ACTIV);
            }
            Request::SetWatchdog(w) => {
                self.g.watchdog_period = w.min(super::MAX_WATCHDOG_TIMER);
            }
            Request::GetActivate => {
                out.push(self.frame(command, &[self.reference.onoff]));
                self.count(CNT_GET_ACTIV);
            }
            Request::SetBaudrate(divider) => {
                self.c.baud_rate = divider;
            }
            Request::GetInfo(info_type) => {
                if info_type == 0 {
                    out.push((self.info_text().into_bytes(), ReplyFormat::Text));
                }
                self.count(CNT_GET_INFO);
            }
            Request::SetZeros(zeros) => {
                for (i, &z) in zeros.iter().enumerate() {
                    let v = i32::from(z);
                    self.g.m_off[i] = if i == 2 {
                        lsl(v, self.g.res[i])
                    } else {
                        lsl(v.wrapping_neg(), self.g.res[i])
                    };
                    self.meas.rot[i] = 0;
                }
                self.reset_last_value = true;
                out.push(self.ack(ACK_OK));
                self.count(CNT_SET_PARAM);
            }
            Request::GetParamList => {
                out.push((self.param_list(), ReplyFormat::LongFrame));
                self.count(CNT_GET_PARAM);
            }
            Request::SetParam { index, value } => {
                self.set_param(index, value);
                self.count(CNT_GET_PARAM);
            }
            Request::Ping => {
                out.push(self.frame(command, &[]));
                self.count(CNT_PING);
            }
            Request::StoreParams => {
                out.push(self.cmd_store_params());
                self.count(CNT_STORE_PARAM);
            }
            Request::StoreDefaultParams => {
                self.mem_store(1);
                out.push(self.ack(ACK_OK));
            }
            Request::RestoreParams => {
                self.mem_restore();
                out.push(self.ack(ACK_OK));
            }
            Request::InitMem => {
                self.mem_init();
                out.push(self.ack(ACK_OK));
            }
            Request::Bootloader => {
                out.push(self.ack(ACK_OK));
                self.bootloader = true;
            }
            Request::Calibrate => {
                self.start_calibration();
                out.push(self.ack(ACK_OK));
            }
            Request::GetCounters => {
                let mut p = [0u8; 40];
                for (i, c) in self.counts.iter().enumerate() {
                    p[2 * i..2 * i + 2].copy_from_slice(&c.to_be_bytes());
                }
                out.push(self.frame(command, &p));
                self.count(CNT_GET_COUNTS);
            }
        }
    }

    /// `cmd_activate` with the byte as sent.
    fn cmd_activate(&mut self, byte: u8) {
        self.ref_new.onoff = byte;
        if matches!(
            self.g.control_mode,
            control_mode::POSITION
                | control_mode::CURR_AND_POS
                | control_mode::DEFLECTION
                | control_mode::DEFL_CURRENT
        ) {
            self.ref_new.pos = [self.meas.pos[0], self.meas.pos[1]];
        }
        if self
            .meas
            .pos
            .iter()
            .any(|p| !(-ACTIVATION_LIMIT_TICKS..=ACTIVATION_LIMIT_TICKS).contains(p))
        {
            self.ref_new.onoff = 0;
        }
        self.motor_on_off = if self.ref_new.onoff == 0 { 0 } else { 0x03 };
    }

    /// Clamp motor references to the active position limits.
    pub(super) fn clamp_to_limits(&self, pos: &mut [i32; 2]) {
        for (i, p) in pos.iter_mut().enumerate() {
            if *p < self.c.pos_lim_inf[i] {
                *p = self.c.pos_lim_inf[i];
            }
            if *p > self.c.pos_lim_sup[i] {
                *p = self.c.pos_lim_sup[i];
            }
        }
    }

    /// `cmd_set_inputs` with the two wire values.
    fn cmd_set_inputs(&mut self, a: i16, b: i16) {
        let a = i32::from(a);
        let b = i32::from(b);
        match self.g.control_mode {
            control_mode::CURRENT => self.ref_new.curr = [a, b],
            control_mode::PWM => self.ref_new.pwm = [a, b],
            _ => {
                self.ref_new.pos = [
                    lsl(a.wrapping_neg(), self.g.res[0]),
                    lsl(b.wrapping_neg(), self.g.res[1]),
                ];
            }
        }
        if self.c.pos_lim_flag != 0
            && matches!(
                self.g.control_mode,
                control_mode::CURR_AND_POS | control_mode::POSITION
            )
        {
            let mut p = self.ref_new.pos;
            self.clamp_to_limits(&mut p);
            self.ref_new.pos = p;
        }
    }

    /// `cmd_set_pos_stiff` with the wire equilibrium and stiffness words.
    fn cmd_set_pos_stiff(&mut self, position: i16, stiffness: i16) {
        let mut pos = lsl(i32::from(position), self.g.res[0]);
        let stiff = i32::from(stiffness);
        let ms = self.c.max_stiffness;
        let sup = self.c.pos_lim_sup[0].wrapping_sub(ms);
        let inf = self.c.pos_lim_inf[0].wrapping_add(ms);
        if pos > sup {
            pos = sup;
        }
        if pos < inf {
            pos = inf;
        }
        // C51 computes `(float) max_stiffness / 32768.0 * stiff` in single precision.
        let s = ((ms as f32 / 32768.0f32) * stiff as f32) as i32;
        self.ref_new.pos = [
            pos.wrapping_add(s).wrapping_neg(),
            pos.wrapping_sub(s).wrapping_neg(),
        ];
    }
}

#[cfg(test)]
mod tests {
    use crate::qbmove::firmware::test_util::*;
    use vsa_qbmove::codec::cmd;

    #[test]
    fn an_activation_byte_is_kept_as_sent_and_a_short_frame_reads_its_checksum() {
        let mut b = quiet_bus(&[1]);
        // ACTIVATE 0x01 (a byte the driver never sends): both motors on, reported as sent.
        assert!(ask(&mut b, MS, &req(Request::ActivateRaw(0x01), 1)).is_empty());
        assert_eq!(ask(&mut b, 3 * MS, &req(Request::GetActivate, 1))[5], 0x01);
        assert!(b.cube(1).expect("cube").motors_on());
        // SET_WATCHDOG without its byte: the firmware reads its own checksum (0x8F) as the byte.
        let mut f = [0u8; 8];
        let n = encode_frame(1, cmd::SET_WATCHDOG, &[], &mut f).expect("fits");
        assert!(ask(&mut b, 4 * MS, &f[..n]).is_empty());
        assert_eq!(b.cube(1).expect("cube").memory().watchdog_period, 0x8F);
    }

    #[test]
    fn get_measurements_reply_is_framed_and_checksummed() {
        let mut b = quiet_bus(&[1]);
        let r = ask(&mut b, MS, &req(Request::GetMeasurements, 1));
        assert_eq!(
            r,
            [0x3A, 0x3A, 0x01, 0x08, 0x84, 0, 0, 0, 0, 0, 0, 0x84],
            "at rest at 0"
        );
        // The §5 example: positions 1000, −1000, 100 give `… 03 E8 FC 18 00 64 EF`.
        let mut cube = VirtualCube::new(&CubeConfig::new(1)).expect("valid");
        cube.meas_old.pos = [-2000, 2000, -200];
        let mut out = Vec::new();
        for &byte in &req(Request::GetMeasurements, 1) {
            cube.on_byte(byte, 0, &mut out);
        }
        assert_eq!(
            out[0].0,
            [
                0x3A, 0x3A, 0x01, 0x08, 0x84, 0x03, 0xE8, 0xFC, 0x18, 0x00, 0x64, 0xEF
            ]
        );
    }

    #[test]
    fn fact_sheet_replies_for_currents_inputs_activation() {
        let mut cube = VirtualCube::new(&CubeConfig::new(1)).expect("valid");
        cube.meas_old.curr = [150, -25];
        cube.meas_old.pos = [-2000, 2000, -200];
        // ADV stores references negated: a host reference of (−500, 500) is stored (1000, −1000)
        // and GET_INPUTS sends it shifted: (500, −500).
        cube.ref_old.pos = [1000, -1000];
        cube.reference.onoff = 3;
        let run = |cube: &mut VirtualCube, r: Request<'_>| {
            let mut out = Vec::new();
            for &byte in &req(r, 1) {
                cube.on_byte(byte, 0, &mut out);
            }
            out.into_iter().flat_map(|e| e.0).collect::<Vec<u8>>()
        };
        assert_eq!(
            run(&mut cube, Request::GetCurrents),
            [0x3A, 0x3A, 0x01, 0x06, 0x85, 0x00, 0x96, 0xFF, 0xE7, 0x0B]
        );
        assert_eq!(
            run(&mut cube, Request::GetInputs),
            [0x3A, 0x3A, 0x01, 0x06, 0x83, 0x01, 0xF4, 0xFE, 0x0C, 0x84]
        );
        assert_eq!(
            run(&mut cube, Request::GetActivate),
            [0x3A, 0x3A, 0x01, 0x03, 0x81, 0x03, 0x82]
        );
        // GET_CURR_AND_MEAS as ADV sends it: m1 at 5, two stale bytes, m2 at 9, no shaft.
        assert_eq!(
            run(&mut cube, Request::GetCurrAndMeas),
            [
                0x3A, 0x3A, 0x01, 0x0C, 0x86, 0x00, 0x96, 0xFF, 0xE7, 0x03, 0xE8, 0x00, 0x00, 0xFC,
                0x18, 0x07
            ]
        );
        // GET_VELOCITIES: all zero, stale bytes zero.
        assert_eq!(
            run(&mut cube, Request::GetVelocities),
            [0x3A, 0x3A, 0x01, 0x08, 0x89, 0, 0, 0, 0, 0, 0, 0x89]
        );
        let counters = run(&mut cube, Request::GetCounters);
        assert_eq!(&counters[..5], &[0x3A, 0x3A, 0x01, 0x2A, 0x8A]);
        // get_curr (index 4) = 1, get_curr_meas (5) = 1, get_vel (6) = 1, get_activ (7) = 1.
        assert_eq!(&counters[5 + 8..5 + 16], &[0, 1, 0, 1, 0, 1, 0, 1]);
    }

    #[test]
    fn set_type_commands_bad_checksums_and_unknown_commands_are_silent() {
        let mut b = bus(&[1]);
        for r in [
            Request::Activate(true),
            Request::SetInputs([1000, -1000]),
            Request::SetPosStiff {
                position: 1000,
                stiffness: 16383,
            },
            Request::SetWatchdog(0xFA),
            Request::SetBaudrate(13),
            Request::SetParam {
                index: 13,
                value: &[0x05, 0xDC],
            },
        ] {
            assert!(ask(&mut b, MS, &req(r, 1)).is_empty(), "{r:?}");
        }
        let mut bad = req(Request::Ping, 1);
        bad[5] ^= 0x01;
        assert!(ask(&mut b, 2 * MS, &bad).is_empty());
        // GET_EMG (136), HAND_CALIBRATE (13), GET_ACCEL (139): ignored.
        for c in [136u8, 13, 139, 2, 7] {
            let mut f = [0u8; 8];
            let n = encode_frame(1, c, &[], &mut f).expect("fits");
            assert!(ask(&mut b, 3 * MS, &f[..n]).is_empty(), "{c}");
        }
        // The cube still answers afterwards.
        assert_eq!(ask(&mut b, 4 * MS, &req(Request::Ping, 1)).len(), 6);
    }

    #[test]
    fn set_zeros_acks_and_offsets_the_readings() {
        let mut b = quiet_bus(&[1]);
        assert_eq!(
            ask(&mut b, MS, &req(Request::SetZeros([10, -20, 30]), 1)),
            [0x3A, 0x3A, 0x01, 0x02, 0x01, 0x01]
        );
        // Offsets apply from the next encoder reading; the readings move by +v.
        let m = measurements(&mut b, 5 * MS, 1);
        assert_eq!(m, [10, -20, 30]);
    }

    #[test]
    fn set_pos_stiff_is_clamped_and_get_inputs_returns_the_references_negated() {
        let mut b = quiet_bus(&[1]);
        let set = |b: &mut VirtualBus, t, position, stiffness| {
            ask(
                b,
                t,
                &req(
                    Request::SetPosStiff {
                        position,
                        stiffness,
                    },
                    1,
                ),
            )
        };
        let inputs = |b: &mut VirtualBus, t| {
            let r = ask(b, t, &req(Request::GetInputs, 1));
            [
                i16::from_be_bytes([r[5], r[6]]),
                i16::from_be_bytes([r[7], r[8]]),
            ]
        };
        set(&mut b, MS, 1000, 16383);
        // pos 2000 internal, s = (i32)(6000/32768 · 16383) = 2999: m1 = 4999, m2 = −999
        // internal, stored negated (−4999, 999); GET_INPUTS sends them >> 1 (arithmetic) without
        // undoing the sign.
        assert_eq!(inputs(&mut b, 4 * MS), [-2500, 499]);
        // Far beyond the limit: pos clamped to 30000 − 6000 whatever the stiffness.
        set(&mut b, 5 * MS, 20000, 0);
        assert_eq!(inputs(&mut b, 8 * MS), [-12000, -12000]);
        set(&mut b, 9 * MS, -20000, 32767);
        // pos −24000, s = 5999: m1 = −18001, m2 = −29999.
        assert_eq!(inputs(&mut b, 12 * MS), [9000, 14999]);
        // SET_INPUTS is clamped to the limits (±30000 internal).
        ask(&mut b, 13 * MS, &req(Request::SetInputs([16000, -100]), 1));
        assert_eq!(inputs(&mut b, 16 * MS), [-15000, 100]);
    }

    #[test]
    fn activation_shows_a_cycle_later_and_is_refused_beyond_the_encoder_range() {
        let mut b = quiet_bus(&[1]);
        let get_act = |b: &mut VirtualBus, t| ask(b, t, &req(Request::GetActivate, 1))[5];
        ask(&mut b, MS + 100_000, &req(Request::Activate(true), 1));
        assert_eq!(
            get_act(&mut b, MS + 500_000),
            0,
            "g_ref updates at the cycle end"
        );
        assert_eq!(get_act(&mut b, 2 * MS + 100_000), 3);
        assert!(b.cube(1).expect("cube").motors_on());
        ask(&mut b, 3 * MS, &req(Request::Activate(false), 1));
        assert_eq!(get_act(&mut b, 4 * MS + 100_000), 0);
        // An offset puts motor 1 beyond 26000 internal ticks: activation is refused.
        ask(&mut b, 5 * MS, &req(Request::SetZeros([-13001, 0, 0]), 1));
        b.advance_to(20 * MS);
        assert_eq!(
            b.cube(1).expect("cube").measured_internal()[0],
            26002,
            "−(−13001) << 1"
        );
        ask(&mut b, 21 * MS, &req(Request::Activate(true), 1));
        assert_eq!(get_act(&mut b, 23 * MS), 0);
        assert!(!b.cube(1).expect("cube").motors_on());
    }

    #[test]
    fn bootloader_acks_then_the_cube_is_gone() {
        let mut b = bus(&[1]);
        assert_eq!(
            ask(&mut b, MS, &req(Request::Bootloader, 1)),
            [0x3A, 0x3A, 0x01, 0x02, 0x01, 0x01]
        );
        assert!(ask(&mut b, 2 * MS, &req(Request::Ping, 1)).is_empty());
    }
}
