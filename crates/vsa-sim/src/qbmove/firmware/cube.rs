//! One emulated cube: its configuration, its state (the firmware's globals), the 1 kHz cycle
//! (encoders, motor control, calibration step, watchdog, `g_meas → g_measOld` copies) and the
//! impacts its plant applied.

#[cfg(doc)]
use super::VirtualBus;
use super::calibration::Calibration;
use super::memory::{INPUT_MODE_ENCODER3, Memory, control_mode};
use super::receiver::{Received, Receiver};
use super::{Emitted, ReplyFormat, asr};
use crate::qbmove::SplitMix64;
use crate::qbmove::chain::ChainPlant;
use crate::qbmove::plant::{CubePlant, CubePlantConfig, RAD_PER_INTERNAL_TICK, encoder_raw};
use vsa_core::ConfigError;
use vsa_core::disturbance::Impact;

/// The firmware's control cycle (ns): 1 kHz.
pub const CYCLE_NS: u64 = 1_000_000;
/// Largest watchdog byte (`MAX_WATCHDOG_TIMER`).
pub const MAX_WATCHDOG_TIMER: u8 = 250;
/// One watchdog unit: 2 cs.
pub const WATCHDOG_UNIT_NS: u64 = 20_000_000;

/// One cube on the bus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CubeConfig {
    /// The cube's ID (1 … 255).
    pub id: u8,
    /// Its plant.
    pub plant: CubePlantConfig,
    /// Seed of its encoder noise.
    pub seed: u64,
    /// The watchdog byte at power-on (ADV: 250 = 5 s; 0 = off).
    pub watchdog_at_power_on: u8,
}

impl CubeConfig {
    /// A cube with ID `id` and the defaults (seed = ID).
    pub fn new(id: u8) -> Self {
        Self {
            id,
            plant: CubePlantConfig::default(),
            seed: u64::from(id),
            watchdog_at_power_on: MAX_WATCHDOG_TIMER,
        }
    }
}

/// The motor references (`g_ref`, `g_refOld`, `g_refNew`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Refs {
    pub(super) pos: [i32; 2],
    pub(super) curr: [i32; 2],
    pub(super) pwm: [i32; 2],
    pub(super) onoff: u8,
}

/// The measurements (`g_meas`, `g_measOld`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Meas {
    pub(super) pos: [i32; 3],
    pub(super) curr: [i32; 2],
    pub(super) vel: [i32; 3],
    pub(super) rot: [i32; 3],
}

/// An impact a cube's plant applied to its link (see [`CubePlantConfig::impact`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AppliedImpact {
    /// The cube's (listening) ID when it was hit.
    pub id: u8,
    /// The activation that armed it (1 for the first time the motors went on).
    pub activation: u32,
    /// When it hit (plant time, s): for a pulse, when the pulse started.
    pub at_secs: f64,
    /// Time from the activation that armed it (s): the configured `impact.at_secs`.
    pub since_activation_secs: f64,
    /// The impact as applied (its `at_secs` on the plant's clock, equal to
    /// [`at_secs`](Self::at_secs)).
    pub impact: Impact,
}

/// One emulated cube: the firmware's state and the plant behind it. See the [module
/// docs](super). Build a bus of them with [`VirtualBus`].
#[derive(Clone, Debug)]
pub struct VirtualCube {
    // memory: the working copy, the active copy, the EEPROM areas (user, default)
    pub(super) g: Memory,
    pub(super) c: Memory,
    pub(super) eeprom: [Memory; 2],
    // interrupt_manager
    pub(super) rx: Receiver,
    // state
    pub(super) meas: Meas,
    pub(super) meas_old: Meas,
    pub(super) reference: Refs,
    pub(super) ref_old: Refs,
    pub(super) ref_new: Refs,
    pub(super) motor_on_off: u8,
    // encoder_reading
    last_value: [i32; 3],
    enc_error: [u8; 3],
    first_reading: bool,
    pub(super) reset_last_value: bool,
    // calibration
    pub(super) calibration: Calibration,
    pub(super) calib_counter: u32,
    pub(super) pause_counter: u8,
    pub(super) bootloader: bool,
    last_rx_ns: u64,
    plant: CubePlant,
    rng: SplitMix64,
    pub(super) counts: [u16; 20],
    cycles: u64,
    watchdog_offs: u64,
    applied: Vec<AppliedImpact>,
    /// Its joint in the bus's chain ([`VirtualBus`] run as one arm); `None`: its own plant.
    pub(super) joint: Option<usize>,
}

impl VirtualCube {
    /// A cube as after power-on: factory memory with `config.id`, motors off, at rest at 0.
    pub fn new(config: &CubeConfig) -> Result<Self, ConfigError> {
        let mut mem = Memory::factory();
        mem.id = config.id;
        mem.watchdog_period = config.watchdog_at_power_on.min(MAX_WATCHDOG_TIMER);
        let plant = CubePlant::new(config.plant, f64::from(mem.current_limit))?;
        let onoff = mem.activ;
        Ok(Self {
            g: mem,
            c: mem,
            eeprom: [mem; 2],
            rx: Receiver::new(),
            meas: Meas::default(),
            meas_old: Meas::default(),
            reference: Refs {
                onoff,
                ..Refs::default()
            },
            ref_old: Refs::default(),
            ref_new: Refs {
                onoff,
                ..Refs::default()
            },
            motor_on_off: onoff,
            last_value: [0; 3],
            enc_error: [0; 3],
            first_reading: true,
            reset_last_value: false,
            calibration: Calibration::Stop,
            calib_counter: 1,
            pause_counter: 0,
            bootloader: false,
            last_rx_ns: 0,
            plant,
            rng: SplitMix64::new(config.seed ^ 0x5153_4D4F_5645_0000),
            counts: [0; 20],
            cycles: 0,
            watchdog_offs: 0,
            applied: Vec::new(),
            joint: None,
        })
    }

    /// The ID the cube listens on (`c_mem.id`).
    pub fn id(&self) -> u8 {
        self.c.id
    }

    /// The ID its replies carry (`g_mem.id`; differs from [`id`](Self::id) after setting
    /// parameter 1 until STORE_PARAMS).
    pub fn reply_id(&self) -> u8 {
        self.g.id
    }

    /// The activation byte GET_ACTIVATE reports.
    pub fn activation(&self) -> u8 {
        self.reference.onoff
    }

    /// Whether the motors are powered.
    pub fn motors_on(&self) -> bool {
        self.motor_on_off != 0
    }

    /// Its own plant (exact physical state). In a chain ([`Self::joint`]) the cube's joint is
    /// the chain's ([`VirtualBus::chain`]) and this plant stands still.
    pub fn plant(&self) -> &CubePlant {
        &self.plant
    }

    /// Its joint in the bus's chain, if the bus runs its cubes as one arm.
    pub fn joint(&self) -> Option<usize> {
        self.joint
    }

    /// Record an impact the bus's chain applied to this cube's joint.
    pub(super) fn record_impact(&mut self, a: AppliedImpact) {
        self.applied.push(a);
    }

    /// The working parameter memory (`g_mem`).
    pub fn memory(&self) -> &Memory {
        &self.g
    }

    /// The active parameter memory (`c_mem`).
    pub fn active_memory(&self) -> &Memory {
        &self.c
    }

    /// max_stiffness in wire ticks (as GET_INFO's "Max stiffness:" line).
    pub fn max_stiffness_ticks(&self) -> i32 {
        asr(self.g.max_stiffness, self.g.res[0])
    }

    /// The measured positions the next GET_MEASUREMENTS reports (internal ticks, firmware sign).
    pub fn measured_internal(&self) -> [i32; 3] {
        self.meas_old.pos
    }

    /// The firmware's command counters (GET_COUNTERS order).
    pub fn counters(&self) -> [u16; 20] {
        self.counts
    }

    /// Firmware cycles run so far.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// Times the watchdog switched powered motors off (not something the real firmware
    /// reports: it tells a test whether a client switched its motors off itself).
    pub fn watchdog_offs(&self) -> u64 {
        self.watchdog_offs
    }

    /// The impacts its plant has applied so far, oldest first (one per activation at most).
    pub fn applied_impacts(&self) -> &[AppliedImpact] {
        &self.applied
    }

    pub(super) fn watchdog_ns(&self) -> Option<u64> {
        (self.g.watchdog_period > 0).then(|| u64::from(self.g.watchdog_period) * WATCHDOG_UNIT_NS)
    }

    // ---------------------------------------------------------------- the 1 kHz cycle

    /// One firmware cycle at `t_ns` (`function_scheduler` plus the main loop's watchdog).
    pub(super) fn cycle(&mut self, t_ns: u64, mut chain: Option<&mut ChainPlant>) {
        let (m, q) = match (self.joint, chain.as_deref_mut()) {
            // In a chain the bus advanced the arm already; this cube reads its joint.
            (Some(j), Some(ch)) => (ch.motors_rad(j), ch.shaft_rad(j)),
            _ => {
                if let Some(hit) = self.plant.advance_to(t_ns as f64 * 1e-9) {
                    self.applied.push(AppliedImpact {
                        id: self.c.id,
                        activation: hit.activation,
                        at_secs: hit.impact.at_secs,
                        since_activation_secs: self.plant.config().impact.at_secs,
                        impact: hit.impact,
                    });
                }
                (self.plant.motors_rad(), self.plant.shaft_rad())
            }
        };
        let angles = [m[0], m[1], q];
        for (i, &angle) in angles.iter().enumerate() {
            let noise = self.plant.noise_counts(&mut self.rng);
            let raw = encoder_raw(angle, if i == 2 { 1 } else { -1 }, noise);
            self.encoder_reading(i, raw);
        }
        self.motor_control(chain.as_deref_mut());
        let limit = f64::from(self.c.current_limit.max(0));
        let cur = match (self.joint, chain) {
            (Some(j), Some(ch)) => ch.currents_ma(j, limit),
            _ => self.plant.currents_ma(limit),
        };
        self.meas.curr = [libm::round(cur[0]) as i32, libm::round(cur[1]) as i32];
        self.calibration_tick();
        if !self.is_deaf()
            && let Some(period) = self.watchdog_ns()
            && t_ns.saturating_sub(self.last_rx_ns) >= period
        {
            // The watchdog ran out: motors off (ADV main.c); it is refreshed when it fires.
            if self.ref_new.onoff != 0 || self.motor_on_off != 0 {
                self.watchdog_offs += 1;
            }
            self.ref_new.onoff = 0;
            self.motor_on_off = 0;
            self.last_rx_ns = t_ns;
        }
        self.meas_old = self.meas;
        self.ref_old = self.reference;
        self.reference = self.ref_new;
        self.cycles += 1;
    }

    /// ADV `encoder_reading`: offset, 16-bit crop, multi-turn, multiplier.
    fn encoder_reading(&mut self, i: usize, raw: i32) {
        if self.reset_last_value {
            self.last_value = [0; 3];
            self.reset_last_value = false;
        }
        let v = raw.wrapping_add(self.g.m_off[i]);
        let value = if i != 2 {
            i32::from(v as i16)
        } else {
            i32::from(v.wrapping_neg() as i16)
        };
        if self.first_reading {
            self.last_value[i] = value;
            if i == 2 {
                self.first_reading = false;
            }
        }
        let aux = value - self.last_value[i];
        if aux > 49152 {
            self.meas.rot[i] -= 1;
        } else if aux < -49152 {
            self.meas.rot[i] += 1;
        } else if aux.abs() > 16384 {
            self.enc_error[i] = self.enc_error[i].wrapping_add(1);
            if self.enc_error[i] < 10 {
                return;
            }
        }
        self.enc_error[i] = 0;
        self.last_value[i] = value;
        let mut v = value.wrapping_add(self.meas.rot[i].wrapping_shl(16));
        if self.c.m_mult[i] != 1.0 {
            v = (v as f32 * self.c.m_mult[i]) as i32;
        }
        self.meas.pos[i] = v;
    }

    /// The motor control: the plant's servos replace the firmware's PID; this turns the
    /// references (firmware sign, with offsets) into host motor angles.
    fn motor_control(&mut self, mut chain: Option<&mut ChainPlant>) {
        let powered = self.motor_on_off != 0;
        match (self.joint, chain.as_deref_mut()) {
            (Some(j), Some(ch)) => ch.set_powered(j, powered),
            _ => self.plant.set_powered(powered),
        }
        if !powered {
            return;
        }
        let mut native = [0i32; 2];
        for (i, n) in native.iter_mut().enumerate() {
            let mut r = self.reference.pos[i];
            if self.c.input_mode == INPUT_MODE_ENCODER3 {
                r = self.meas_old.pos[2];
                if self.c.pos_lim_flag != 0 {
                    r = r.clamp(
                        self.c.pos_lim_inf[i],
                        self.c.pos_lim_sup[i].max(self.c.pos_lim_inf[i]),
                    );
                }
            }
            *n = match self.c.control_mode {
                control_mode::POSITION | control_mode::CURR_AND_POS => r,
                control_mode::DEFLECTION | control_mode::DEFL_CURRENT => {
                    (r.wrapping_sub(self.meas.pos[2])).wrapping_neg()
                }
                // PWM and current control are not emulated: hold.
                _ => return,
            };
        }
        let mut host = [0.0; 2];
        for (i, h) in host.iter_mut().enumerate() {
            let mult = f64::from(self.c.m_mult[i]);
            if mult == 0.0 || !mult.is_finite() {
                return;
            }
            *h = (f64::from(self.g.m_off[i]) - f64::from(native[i]) / mult) * RAD_PER_INTERNAL_TICK;
        }
        match (self.joint, chain) {
            (Some(j), Some(ch)) => ch.set_motor_targets(j, host),
            _ => self.plant.set_motor_targets(host),
        }
    }

    // ---------------------------------------------------------------- the bus side

    /// One byte from the bus (`interrupt_manager`), received at `t_ns`: the receiver takes it
    /// (unless it is off), and a completed frame is processed at once.
    pub(super) fn on_byte(&mut self, b: u8, t_ns: u64, out: &mut Vec<Emitted>) {
        if self.is_deaf() {
            return;
        }
        self.last_rx_ns = t_ns;
        match self.rx.push(b, self.c.id) {
            Received::Nothing => {}
            Received::InfoRequest => out.push((self.info_text().into_bytes(), ReplyFormat::Text)),
            Received::Frame => self.process(out),
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::qbmove::firmware::test_util::*;

    #[test]
    fn references_reach_get_inputs_two_cycles_later() {
        let mut b = quiet_bus(&[1]);
        ask(
            &mut b,
            MS + 300_000,
            &req(Request::SetInputs([1000, -1000]), 1),
        );
        let get = |b: &mut VirtualBus, t| ask(b, t, &req(Request::GetInputs, 1))[5..9].to_vec();
        assert_eq!(get(&mut b, MS + 600_000), [0, 0, 0, 0]);
        assert_eq!(get(&mut b, 2 * MS + 500_000), [0, 0, 0, 0]);
        assert_eq!(get(&mut b, 3 * MS + 500_000), [0xFC, 0x18, 0x03, 0xE8]);
    }

    #[test]
    fn watchdog_switches_the_motors_off_after_the_period_without_rx() {
        let mut b = quiet_bus(&[1, 2]);
        // 10 × 2 cs = 200 ms.
        ask(&mut b, MS, &req(Request::SetWatchdog(10), 1));
        ask(&mut b, 2 * MS, &req(Request::Activate(true), 1));
        ask(&mut b, 3 * MS, &req(Request::Activate(true), 2));
        // Traffic for cube 2 feeds cube 1's watchdog too (any RX activity).
        for k in 1..10 {
            ask(&mut b, k * 50 * MS, &req(Request::Ping, 2));
        }
        assert!(b.cube(1).expect("cube").motors_on());
        b.advance_to(450 * MS + 199 * MS);
        assert!(b.cube(1).expect("cube").motors_on());
        assert_eq!(b.cube(1).expect("cube").watchdog_offs(), 0);
        b.advance_to(450 * MS + 201 * MS);
        let c1 = b.cube(1).expect("cube");
        assert!(!c1.motors_on());
        assert_eq!(c1.activation(), 0);
        assert_eq!(c1.watchdog_offs(), 1);
        // It keeps firing while nothing comes, but counts only the time it switched motors off.
        b.advance_to(450 * MS + 1001 * MS);
        assert_eq!(b.cube(1).expect("cube").watchdog_offs(), 1);
        // Cube 2 still has the power-on watchdog (250 → 5 s).
        assert!(b.cube(2).expect("cube").motors_on());
        b.advance_to(450 * MS + 5001 * MS);
        assert!(!b.cube(2).expect("cube").motors_on());
        // SET_WATCHDOG 0 turns it off.
        ask(&mut b, 6000 * MS, &req(Request::SetWatchdog(0), 1));
        ask(&mut b, 6001 * MS, &req(Request::Activate(true), 1));
        b.advance_to(20_000 * MS);
        assert!(b.cube(1).expect("cube").motors_on());
    }

    #[test]
    fn motors_move_to_the_commanded_preset_within_the_servo_time_and_the_shaft_follows() {
        let mut b = bus(&[1]);
        ask(&mut b, MS, &req(Request::Activate(true), 1));
        // Equilibrium 2000 wire ticks (0.3835 rad), full preset (3000 ticks).
        ask(
            &mut b,
            2 * MS,
            &req(
                Request::SetPosStiff {
                    position: 2000,
                    stiffness: 32767,
                },
                1,
            ),
        );
        // References act from cycle 4; the servo reaches 95 % 100 ms later.
        let m = measurements(&mut b, 4 * MS + 100 * MS, 1);
        let (m1, m2) = (f64::from(m[0]), f64::from(m[1]));
        assert!((m1 - 0.95 * 4999.5).abs() < 40.0, "{m:?}");
        assert!((m2 + 0.95 * 999.5).abs() < 40.0, "{m:?}");
        // The link rings (ζ ≈ 0.03 at full preset) and settles within a few seconds.
        let m = measurements(&mut b, 5000 * MS, 1);
        // Quantized to 4096 counts per turn: 8 wire ticks per count, ±1 count of noise.
        assert!((i32::from(m[0]) - 4999).abs() <= 8 + 4, "{m:?}");
        assert!((i32::from(m[1]) + 999).abs() <= 8 + 4, "{m:?}");
        // The link settles at the equilibrium (stiff spring, damped link).
        assert!((i32::from(m[2]) - 2000).abs() <= 16, "{m:?}");
        let q = b.cube(1).expect("cube").plant().shaft_rad();
        assert!(
            (q - 2000.0 * core::f64::consts::PI / 16384.0).abs() < 2e-3,
            "{q}"
        );
    }

    #[test]
    fn encoder_noise_is_within_one_count_and_seeded() {
        let run = |seed: u64| {
            let mut cfg = VirtualBusConfig::with_ids(&[1]);
            cfg.cubes[0].seed = seed;
            let mut b = VirtualBus::new(&cfg).expect("valid");
            (1..200)
                .map(|k| measurements(&mut b, k * MS + 500_000, 1))
                .collect::<Vec<_>>()
        };
        let a = run(3);
        assert_eq!(a, run(3), "deterministic");
        assert_ne!(a, run(4));
        let values: std::collections::BTreeSet<i16> = a.iter().flat_map(|m| *m).collect();
        assert_eq!(
            values.into_iter().collect::<Vec<_>>(),
            [-8, 0, 8],
            "±1 count = ±8 wire ticks at res 1"
        );
    }

    #[test]
    fn an_impact_on_the_link_shows_in_the_shaft_reading() {
        // Timed from the activation (the 2 ms cycle after ACTIVATE at 1 ms): the hit is at
        // 202 ms, not at 200 ms from the start of the bus.
        let mut cfg = VirtualBusConfig::with_ids(&[1]);
        cfg.cubes[0].plant.impact = Impact::PAPER_IMPULSE;
        let mut b = VirtualBus::new(&cfg).expect("valid");
        ask(&mut b, MS, &req(Request::Activate(true), 1));
        // The reading of the 201 ms cycle: at rest within the noise (the activation took the
        // motors' noisy readings as references: a count or two; the hit gives thousands).
        let before = measurements(&mut b, 202 * MS, 1);
        assert!(before[2].abs() <= 24, "{before:?}");
        let mut peak = 0i16;
        for k in 203..400 {
            peak = peak.max(measurements(&mut b, k * MS + 500_000, 1)[2].abs());
        }
        assert!(peak > 1000, "the impulse moved the link: {peak}");
    }

    /// J / I of the paper's impulse on the default link (rad/s).
    const PAPER_DQD: f64 = 0.0683 / 0.00326;

    fn impact_bus(impact: Impact) -> VirtualBus {
        let mut cfg = VirtualBusConfig::with_ids(&[1, 2]);
        for c in &mut cfg.cubes {
            c.plant.encoder_noise_counts = 0;
        }
        cfg.cubes[0].plant.impact = impact;
        VirtualBus::new(&cfg).expect("valid")
    }

    fn shaft_velocity(b: &VirtualBus, id: u8) -> f64 {
        b.cube(id).expect("cube").plant().joint().qd_rad_per_sec()
    }

    #[test]
    fn no_impact_before_the_activation_even_long_past_its_time() {
        let mut b = impact_bus(Impact::PAPER_IMPULSE);
        b.advance_to(3000 * MS);
        let c = b.cube(1).expect("cube");
        assert_eq!(c.plant().activations(), 0);
        assert_eq!(c.plant().armed_impact(), None);
        assert_eq!(shaft_velocity(&b, 1), 0.0);
        assert_eq!(c.plant().shaft_rad(), 0.0);
        assert!(b.applied_impacts().is_empty());
        // Activating the other cube does not arm cube 1.
        ask(&mut b, 3000 * MS, &req(Request::Activate(true), 2));
        b.advance_to(4000 * MS);
        assert_eq!(b.cube(1).expect("cube").plant().activations(), 0);
        assert_eq!(b.cube(2).expect("cube").plant().activations(), 1);
        assert_eq!(shaft_velocity(&b, 1), 0.0);
        assert!(b.applied_impacts().is_empty());
    }

    #[test]
    fn the_shaft_is_hit_at_the_impacts_time_after_the_activation() {
        let mut b = impact_bus(Impact::PAPER_IMPULSE);
        b.advance_to(2000 * MS);
        // ACTIVATE arrives at 2000.1 ms; the motors go on at the 2001 ms cycle.
        ask(
            &mut b,
            2000 * MS + 100_000,
            &req(Request::Activate(true), 1),
        );
        b.advance_to(2001 * MS);
        let armed = *b
            .cube(1)
            .expect("cube")
            .plant()
            .armed_impact()
            .expect("armed");
        let t0 = armed.activated_at_secs;
        assert!((t0 - 2.001).abs() < 1e-12, "{t0}");
        assert_eq!(armed.activation, 1);
        assert!(
            (armed.impact.at_secs - (t0 + 0.2)).abs() < 1e-12,
            "{armed:?}"
        );
        assert!(!armed.applied);
        // Nothing until t0 + 0.2 s (motors on where they are, at rest: exactly still).
        b.advance_to(2200 * MS);
        assert!(
            shaft_velocity(&b, 1).abs() < 1e-9,
            "{}",
            shaft_velocity(&b, 1)
        );
        assert!(b.applied_impacts().is_empty());
        // By the 2202 ms cycle the plant has integrated past 2.201 s: Δq̇ = J/I ≈ 20.95 rad/s.
        b.advance_to(2202 * MS);
        let qd = shaft_velocity(&b, 1);
        assert!((qd - PAPER_DQD).abs() < 0.3, "{qd} vs {PAPER_DQD}");
        assert!(
            b.cube(1)
                .expect("cube")
                .plant()
                .armed_impact()
                .expect("armed")
                .applied
        );
        let applied = b.applied_impacts();
        assert_eq!(applied.len(), 1, "{applied:?}");
        let hit = applied[0];
        assert_eq!((hit.id, hit.activation), (1, 1));
        assert_eq!(hit.since_activation_secs, 0.2);
        assert!((hit.at_secs - (t0 + 0.2)).abs() < 1e-12, "{hit:?}");
        assert_eq!(hit.impact.at_secs, hit.at_secs);
        assert_eq!(hit.impact.kind, Impact::PAPER_IMPULSE.kind);
        // Seen from the host: 0.2 s after its ACTIVATE, within one firmware cycle.
        let after_request = hit.at_secs - 2.0001;
        assert!(
            (0.2..0.2 + 1e-3).contains(&after_request),
            "{after_request}"
        );
        assert_eq!(b.cube(1).expect("cube").applied_impacts(), &applied[..]);
        // Once per activation.
        b.advance_to(4000 * MS);
        assert_eq!(b.applied_impacts().len(), 1);
    }

    #[test]
    fn a_reactivation_hits_the_link_again() {
        let mut b = impact_bus(Impact::PAPER_IMPULSE);
        ask(&mut b, 100 * MS, &req(Request::Activate(true), 1));
        b.advance_to(400 * MS);
        assert_eq!(b.applied_impacts().len(), 1);
        ask(&mut b, 500 * MS, &req(Request::Activate(false), 1));
        // Off: the motors hold, the link rings down (ζω = b/2I ≈ 1.5/s).
        b.advance_to(8000 * MS);
        assert!(!b.cube(1).expect("cube").motors_on());
        assert!(
            shaft_velocity(&b, 1).abs() < 0.1,
            "{}",
            shaft_velocity(&b, 1)
        );
        assert_eq!(b.applied_impacts().len(), 1, "switching off does not hit");
        ask(
            &mut b,
            8000 * MS + 300_000,
            &req(Request::Activate(true), 1),
        );
        b.advance_to(8001 * MS);
        let t1 = b
            .cube(1)
            .expect("cube")
            .plant()
            .armed_impact()
            .expect("armed")
            .activated_at_secs;
        assert!((t1 - 8.001).abs() < 1e-12, "{t1}");
        b.advance_to(8200 * MS);
        let before = shaft_velocity(&b, 1);
        assert!(before.abs() < 0.1, "{before}");
        assert_eq!(b.applied_impacts().len(), 1);
        b.advance_to(8202 * MS);
        let jump = shaft_velocity(&b, 1) - before;
        assert!((jump - PAPER_DQD).abs() < 0.3, "{jump}");
        let applied = b.applied_impacts();
        assert_eq!(applied.len(), 2, "{applied:?}");
        let first_t0 = 0.101;
        for (hit, (activation, t0)) in applied.iter().zip([(1, first_t0), (2, t1)]) {
            assert_eq!((hit.id, hit.activation), (1, activation));
            assert_eq!(hit.since_activation_secs, 0.2);
            // Within one plant sub-step of `at` after the activation (exact here).
            assert!(
                (hit.at_secs - t0 - 0.2).abs() < CubePlantConfig::default().max_step_secs,
                "{hit:?}"
            );
        }
        assert_eq!(b.cube(1).expect("cube").plant().activations(), 2);
    }
}
