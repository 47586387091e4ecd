//! A pure, deterministic emulation of the qbmove advanced firmware (`QBADV`) on one bus.
//!
//! No I/O and no wall clock: [`VirtualBus::receive`] takes the host's bytes with the simulated
//! time they arrive at and returns each [`Reply`] with the simulated time it is due on the wire;
//! [`VirtualBus::advance_to`] runs the firmware's 1 kHz cycle and the plants in between. The
//! same inputs give the same bytes, bit for bit (the encoder noise comes from seeded RNGs).
//!
//! # What is emulated (fact sheet `qbmove-protocol.md`; ADV `interruptions.c`,
//! `command_processing.c`, `main.c`)
//! - **Receiver** (`interrupt_manager`): WAIT_START looks for two `':'` in a row and prints the
//!   info text on `'?' CR LF`; WAIT_ID accepts the cube's ID (the *stored* one, `c_mem.id`) or 0
//!   (broadcast); WAIT_LENGTH drops `LEN ≤ 1` and `LEN > 128`; RECEIVE takes LEN bytes, UNLOAD
//!   skips LEN bytes of a frame for another ID. There is no inter-byte timeout: a truncated frame
//!   swallows the start of the next one. Every received byte feeds the watchdog.
//! - **Commands** (`commProcess`): a bad checksum is dropped silently, and so is every command the
//!   qbmove does not handle. Set-type commands (ACTIVATE, SET_INPUTS, SET_POS_STIFF,
//!   SET_WATCHDOG, SET_BAUDRATE, GET_PARAM_LIST with an index > 0) send nothing. ACKs are
//!   `:: id 02 vv vv`. Replies carry the *working* ID (`g_mem.id`), so after setting parameter 1
//!   and before STORE_PARAMS the cube still listens on its old ID but answers with the new one;
//!   STORE_PARAMS answers with the old ID. The received body is kept in a persistent buffer, so a
//!   short frame reads stale bytes where the firmware does (e.g. GET_INFO's type word).
//! - **Positions**: references and measurements are kept as the firmware keeps them (its sign,
//!   65536 internal ticks per turn, offsets, multi-turn tracking of `encoder_reading` including
//!   its discarding of jumps over a quarter turn) and sent as `(i16) −(pos >> res)`.
//!   SET_INPUTS stores `−v << res` clamped to the limits (when limiting is on, in position modes);
//!   SET_POS_STIFF clamps `pos << res` to `[lim_inf + max_stiffness, lim_sup − max_stiffness]`,
//!   scales `s = (i32)(max_stiffness/32768.0f · stiff)` in `f32` and stores `−(pos ± s)`;
//!   GET_INPUTS returns the stored references shifted, i.e. **negated** to the host.
//! - **Buggy replies, as sent**: GET_CURR_AND_MEAS writes positions at body offsets 5, 9 and 13 of
//!   a 12-byte frame: bytes 7–8 are uninitialized on the firmware (sent here as `00 00`), motor 2
//!   lands at 9–10 and the shaft is cut off. GET_VELOCITIES writes at 1, 5, 9 of an 8-byte frame:
//!   bytes 3–4 uninitialized (`00 00` here), and the velocities are all 0 (ADV never computes
//!   them): unusable, as on the real cube.
//! - **Timing of state**: the firmware runs a 1 ms cycle: read the encoders, run the motor
//!   control, read the currents, step the calibration (every 100 cycles), then copy
//!   `g_meas → g_measOld`, `g_ref → g_refOld`, `g_refNew → g_ref`. Replies read the *old* copies,
//!   so a reference set now shows in GET_INPUTS and moves the motors one to two cycles later,
//!   and GET_ACTIVATE reports an activation from the next cycle on (qbAPI's Simulink block
//!   waits 1 ms for this reason).
//! - **Activation** (`cmd_activate`): in position-type modes the references are first set to the
//!   current measurements; if any of the three encoders reads beyond ±26000 internal ticks the
//!   activation is forced to 0. Any nonzero byte powers both motors; GET_ACTIVATE reports the
//!   byte as sent.
//! - **Watchdog**: byte `w` in 2 cs units (`w · 20 ms`; 0 = off; clamped to 250); the ADV's
//!   power-on default is 250 (5 s, [`CubeConfig::watchdog_at_power_on`]). With no received byte
//!   for the period the activation goes to 0 and the motors off. (The firmware programs a
//!   counter with `w·500 >> 10` periods of 40.96 ms; the nominal `w · 20 ms` is used here.)
//! - **Memory**: the working parameters (`g_mem`), the active copy (`c_mem`) and two EEPROM
//!   areas (user, default) behave as in `memStore`/`memRestore`/`memInit`; STORE_PARAMS also
//!   re-bases the references for changed offsets and multipliers and re-clamps them.
//!   INIT_MEM restores the factory values, **including ID 1**.
//! - **GET_INFO and `'?' CR LF`**: raw unframed ASCII as `infoPrepare` writes it (firmware
//!   version, ID, references, sensor values, currents, PID, modes, resolutions, offsets,
//!   multipliers, limits, `"Max stiffness: N"` in wire ticks, current limit).
//! - **GET_PARAM_LIST (index 0)**: the 13 slots of 50 bytes (type, count, big-endian values,
//!   label; flags add their menu index after the label's NUL), the three 150-byte menu texts at
//!   652/802/952 and the checksum: a 1151-byte body whose LEN byte reads `1151 mod 256 = 0x7F`.
//!   The firmware copies 51 bytes of the 42-byte yes/no menu (a `strlen` of the wrong string);
//!   the 9 bytes past its end are sent as 0 here. Setting slot `k` reads the values from body
//!   offset 3 and answers nothing.
//! - **CALIBRATE**: ACK at once, then the firmware's routine at 10 Hz: START (references to 0,
//!   motors on, **receiver off**), 1 s pause, both motors step 0.5° apart (91 internal ticks) each
//!   0.1 s until a motor current exceeds 1000 mA, max_stiffness := motor 1's reference, back to
//!   0, 1 s pause, receiver on, parameters stored. With the plant's current model this takes
//!   about 8.8 s and finds ≈ 3000 wire ticks. Bytes arriving while the receiver is off are lost
//!   (the real UART keeps up to 32 in its ring); the watchdog is not checked meanwhile.
//! - **BOOTLOADER**: ACK, then the cube is deaf for good (the real one jumps to its bootloader).
//! - **Impact** (not firmware: the test bench): a cube's [`PlantConfig::impact`] is armed at
//!   every activation, i.e. every time its motors go from off to on (ACTIVATE with a nonzero
//!   byte, or the calibration routine powering them), `impact.at_secs` after it on the plant's
//!   clock, and hits once per activation (see the [plant docs](super::plant)). Each impact the
//!   plant applied is recorded as an [`AppliedImpact`] ([`VirtualCube::applied_impacts`],
//!   [`VirtualBus::applied_impacts`]).
//! - **SET_BAUDRATE** stores the divider only: the bus keeps pacing at [`BusConfig::baud_rate`].
//!
//! Not emulated: PWM and current control modes (the references are stored; the motors hold),
//! the current filter, the RX ring overflow, and collisions: replies of several cubes to one
//! broadcast are queued one after the other on the wire instead of garbling each other, and host
//! bytes sent while a cube transmits are received intact (they are counted:
//! [`VirtualBus::collisions`]).

use super::SplitMix64;
use super::plant::{CubePlant, PlantConfig, RAD_PER_INTERNAL_TICK, encoder_raw};
use thiserror::Error;
use vsa_core::ConfigError;
use vsa_core::disturbance::Impact;
use vsa_qbmove::codec::{ACK_OK, MAX_FRAME, cmd, encode_frame};

/// The firmware's control cycle (ns): 1 kHz.
pub const CYCLE_NS: u64 = 1_000_000;
/// The emulated firmware's version string.
pub const FIRMWARE_VERSION: &str = "QBADV v6.1.2";
/// Parameter slots of GET_PARAM_LIST (ADV).
pub const NUM_OF_PARAMS: u8 = 13;
/// Body length of the GET_PARAM_LIST reply (its LEN byte is this mod 256).
pub const PARAM_LIST_BODY_LEN: usize = 1151;
/// Largest watchdog byte (`MAX_WATCHDOG_TIMER`).
pub const MAX_WATCHDOG_TIMER: u8 = 250;
/// One watchdog unit: 2 cs.
pub const WATCHDOG_UNIT_NS: u64 = 20_000_000;
/// Activation is refused if an encoder reads beyond this (internal ticks).
pub const ACTIVATION_LIMIT_TICKS: i32 = 26000;
/// `DEFAULT_CURRENT_LIMIT` (mA).
pub const DEFAULT_CURRENT_LIMIT_MA: i16 = 1500;
/// Cycles between two calibration steps (10 Hz).
pub const CALIBRATION_DIV: u32 = 100;
/// Calibration step: 0.5° in internal ticks.
pub const CALIBRATION_STEP_TICKS: i32 = 65536 / 720;
/// Calibration current threshold (`CALIB_CURRENT`, mA).
pub const CALIBRATION_CURRENT_MA: i32 = 1000;
/// Supply voltage the info text reports (mV).
pub const SUPPLY_MV: i32 = 24000;

const PARAM_SLOT: usize = 50;
const MENU_OFFSETS: [usize; 3] = [652, 802, 952];

mod data_type {
    pub const FLAG: u8 = 0;
    pub const UINT8: u8 = 2;
    pub const INT16: u8 = 3;
    pub const INT32: u8 = 5;
    pub const FLOAT: u8 = 7;
}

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

const INPUT_MODE_ENCODER3: u8 = 1;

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

/// `x >> r` as the 8051 does it for `int32` (arithmetic; shifts of 31 or more saturate).
fn asr(x: i32, r: u8) -> i32 {
    if r >= 31 { x >> 31 } else { x >> r }
}

/// `x << r` for `int32` (wrapping; 32 or more gives 0).
fn lsl(x: i32, r: u8) -> i32 {
    if r >= 32 {
        0
    } else {
        x.wrapping_shl(u32::from(r))
    }
}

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

    fn is_double_loop(&self) -> bool {
        self.control_mode == control_mode::CURR_AND_POS
            || self.control_mode == control_mode::DEFL_CURRENT
    }
}

/// One cube on the bus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CubeConfig {
    /// The cube's ID (1 … 255).
    pub id: u8,
    /// Its plant.
    pub plant: PlantConfig,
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
            plant: PlantConfig::default(),
            seed: u64::from(id),
            watchdog_at_power_on: MAX_WATCHDOG_TIMER,
        }
    }
}

/// The bus: its cubes, its speed, the firmware's reply latency.
#[derive(Clone, Debug, PartialEq)]
pub struct BusConfig {
    /// The cubes (distinct IDs, none 0).
    pub cubes: Vec<CubeConfig>,
    /// Baud rate the bytes are paced at (10 bits per byte). Default 2 000 000.
    pub baud_rate: u32,
    /// Time from the last byte of a request to the first byte of its reply (ns). Default
    /// 100 µs.
    pub latency_ns: u64,
}

impl BusConfig {
    /// Cubes with these IDs and the defaults.
    pub fn with_ids(ids: &[u8]) -> Self {
        Self {
            cubes: ids.iter().map(|&id| CubeConfig::new(id)).collect(),
            baud_rate: 2_000_000,
            latency_ns: 100_000,
        }
    }
}

impl Default for BusConfig {
    fn default() -> Self {
        Self::with_ids(&[1])
    }
}

/// Why a bus cannot be built.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum BusConfigError {
    /// No cubes.
    #[error("the bus needs at least one cube")]
    NoCubes,
    /// ID 0 is the broadcast address.
    #[error("cube ID 0 is the broadcast address: use 1 … 255")]
    BroadcastId,
    /// Two cubes with one ID.
    #[error("cube ID {id} is given twice")]
    DuplicateId {
        /// The ID.
        id: u8,
    },
    /// A plant or bus parameter out of range.
    #[error("cube {id}: {source}")]
    Plant {
        /// The cube.
        id: u8,
        /// What is wrong.
        source: ConfigError,
    },
    /// The baud rate is 0.
    #[error("baud_rate = 0 is out of range: must be > 0")]
    BaudRate,
}

/// How a reply is framed (what fault injection may corrupt and how clients read it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReplyFormat {
    /// `:: id LEN body`, checksummed body (also ACKs).
    Frame,
    /// GET_PARAM_LIST's long frame: LEN is the body length mod 256.
    LongFrame,
    /// Raw unframed ASCII (GET_INFO, `'?' CR LF`).
    Text,
}

impl ReplyFormat {
    /// The first byte the checksum covers (`None` for text, which has no checksum).
    pub fn checksummed_from(self) -> Option<usize> {
        match self {
            ReplyFormat::Frame | ReplyFormat::LongFrame => Some(4),
            ReplyFormat::Text => None,
        }
    }
}

/// Bytes a cube puts on the wire.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Reply {
    /// The (listening) ID of the cube that answered.
    pub cube_id: u8,
    /// When the first byte starts on the wire (simulated ns).
    pub due_ns: u64,
    /// The bytes.
    pub bytes: Vec<u8>,
    /// Their framing.
    pub format: ReplyFormat,
}

impl Reply {
    /// When the last byte has left, at `byte_ns` per byte.
    pub fn end_ns(&self, byte_ns: u64) -> u64 {
        self.due_ns + self.bytes.len() as u64 * byte_ns
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RxState {
    WaitStart,
    WaitId,
    WaitLength,
    Receive,
    Unload,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Refs {
    pos: [i32; 2],
    curr: [i32; 2],
    pwm: [i32; 2],
    onoff: u8,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Meas {
    pos: [i32; 3],
    curr: [i32; 2],
    vel: [i32; 3],
    rot: [i32; 3],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Calibration {
    Stop,
    Start,
    Pause1,
    Continue1,
    Pause2,
    Continue2,
}

type Emitted = (Vec<u8>, ReplyFormat);

/// An impact a cube's plant applied to its link (see [`PlantConfig::impact`]).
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
/// docs](self). Build a bus of them with [`VirtualBus`].
#[derive(Clone, Debug)]
pub struct VirtualCube {
    g: Memory,
    c: Memory,
    eeprom: [Memory; 2],
    // interrupt_manager
    state: RxState,
    queue: [u8; 3],
    for_me: bool,
    index: usize,
    length: usize,
    packet: [u8; 128],
    rx_buffer: [u8; 128],
    rx_length: usize,
    // state
    meas: Meas,
    meas_old: Meas,
    reference: Refs,
    ref_old: Refs,
    ref_new: Refs,
    motor_on_off: u8,
    // encoder_reading
    last_value: [i32; 3],
    enc_error: [u8; 3],
    first_reading: bool,
    reset_last_value: bool,
    // calibration
    calibration: Calibration,
    calib_counter: u32,
    pause_counter: u8,
    bootloader: bool,
    last_rx_ns: u64,
    plant: CubePlant,
    rng: SplitMix64,
    counts: [u16; 20],
    cycles: u64,
    watchdog_offs: u64,
    applied: Vec<AppliedImpact>,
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
            state: RxState::WaitStart,
            queue: [0; 3],
            for_me: false,
            index: 0,
            length: 0,
            packet: [0; 128],
            rx_buffer: [0; 128],
            rx_length: 0,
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

    /// The plant (exact physical state).
    pub fn plant(&self) -> &CubePlant {
        &self.plant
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

    fn watchdog_ns(&self) -> Option<u64> {
        (self.g.watchdog_period > 0).then(|| u64::from(self.g.watchdog_period) * WATCHDOG_UNIT_NS)
    }

    // ---------------------------------------------------------------- the 1 kHz cycle

    /// One firmware cycle at `t_ns` (`function_scheduler` plus the main loop's watchdog).
    fn cycle(&mut self, t_ns: u64) {
        if let Some(hit) = self.plant.advance_to(t_ns as f64 * 1e-9) {
            self.applied.push(AppliedImpact {
                id: self.c.id,
                activation: hit.activation,
                at_secs: hit.impact.at_secs,
                since_activation_secs: self.plant.config().impact.at_secs,
                impact: hit.impact,
            });
        }
        let m = self.plant.motors_rad();
        let angles = [m[0], m[1], self.plant.shaft_rad()];
        for (i, &angle) in angles.iter().enumerate() {
            let noise = self.plant.noise_counts(&mut self.rng);
            let raw = encoder_raw(angle, if i == 2 { 1 } else { -1 }, noise);
            self.encoder_reading(i, raw);
        }
        self.motor_control();
        let limit = f64::from(self.c.current_limit.max(0));
        let cur = self.plant.currents_ma(limit);
        self.meas.curr = [libm::round(cur[0]) as i32, libm::round(cur[1]) as i32];
        if self.calibration != Calibration::Stop {
            if self.calib_counter == CALIBRATION_DIV {
                self.calibration_step();
                self.calib_counter = 0;
            }
            self.calib_counter += 1;
        }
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
    fn motor_control(&mut self) {
        let powered = self.motor_on_off != 0;
        self.plant.set_powered(powered);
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
        self.plant.set_motor_targets(host);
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

    // ---------------------------------------------------------------- memory

    fn mem_store(&mut self, area: usize) {
        self.c = self.g;
        self.eeprom[area] = self.g;
    }

    fn mem_init(&mut self) {
        self.g = Memory::factory();
        self.mem_store(0);
        self.mem_store(1);
    }

    // ---------------------------------------------------------------- receiver

    /// One byte from the bus (`interrupt_manager`), received at `t_ns`.
    fn on_byte(&mut self, b: u8, t_ns: u64, out: &mut Vec<Emitted>) {
        if self.is_deaf() {
            return;
        }
        self.last_rx_ns = t_ns;
        match self.state {
            RxState::WaitStart => {
                self.queue = [self.queue[1], self.queue[2], b];
                if self.queue[1] == b':' && self.queue[2] == b':' {
                    self.queue = [0; 3];
                    self.state = RxState::WaitId;
                } else if self.queue == [b'?', b'\r', b'\n'] {
                    out.push((self.info_text().into_bytes(), ReplyFormat::Text));
                }
            }
            RxState::WaitId => {
                self.for_me = b == self.c.id || b == 0;
                self.length = 0;
                self.state = RxState::WaitLength;
            }
            RxState::WaitLength => {
                let len = usize::from(b);
                if len <= 1 || len > 128 {
                    self.length = 0;
                    self.state = RxState::WaitStart;
                } else {
                    self.length = len;
                    self.index = 0;
                    self.state = if self.for_me {
                        RxState::Receive
                    } else {
                        RxState::Unload
                    };
                }
            }
            RxState::Receive => {
                self.packet[self.index] = b;
                self.index += 1;
                if self.index >= self.length {
                    let n = self.length;
                    self.rx_buffer[..n].copy_from_slice(&self.packet[..n]);
                    self.rx_length = n;
                    self.process(out);
                    self.index = 0;
                    self.length = 0;
                    self.state = RxState::WaitStart;
                }
            }
            RxState::Unload => {
                self.length -= 1;
                if self.length == 0 {
                    self.index = 0;
                    self.state = RxState::WaitStart;
                }
            }
        }
    }

    fn be16(&self, at: usize) -> i16 {
        i16::from_be_bytes([self.rx_buffer[at], self.rx_buffer[at + 1]])
    }

    fn be32(&self, at: usize) -> i32 {
        i32::from_be_bytes([
            self.rx_buffer[at],
            self.rx_buffer[at + 1],
            self.rx_buffer[at + 2],
            self.rx_buffer[at + 3],
        ])
    }

    fn count(&mut self, i: usize) {
        self.counts[i] = self.counts[i].wrapping_add(1);
    }

    fn frame(&self, command: u8, payload: &[u8]) -> Emitted {
        let mut buf = [0u8; MAX_FRAME];
        // Payloads here are at most 40 bytes: encoding cannot fail.
        let n = encode_frame(self.g.id, command, payload, &mut buf).unwrap_or(0);
        (buf[..n].to_vec(), ReplyFormat::Frame)
    }

    fn ack(&self, value: u8) -> Emitted {
        self.frame(value, &[])
    }

    fn wire_position(&self, i: usize) -> i16 {
        asr(self.meas_old.pos[i], self.g.res[i]).wrapping_neg() as i16
    }

    /// `commProcess`: checksum, then the command.
    fn process(&mut self, out: &mut Vec<Emitted>) {
        let len = self.rx_length;
        let body = &self.rx_buffer[..len];
        let computed = body[..len - 1].iter().fold(0u8, |a, b| a ^ b);
        if computed != body[len - 1] {
            return;
        }
        let command = body[0];
        match command {
            cmd::GET_MEASUREMENTS => {
                let mut p = [0u8; 6];
                for i in 0..3 {
                    p[2 * i..2 * i + 2].copy_from_slice(&self.wire_position(i).to_be_bytes());
                }
                out.push(self.frame(command, &p));
                self.count(CNT_GET_MEAS);
            }
            cmd::GET_INPUTS => {
                let mut p = [0u8; 4];
                for i in 0..2 {
                    let v = asr(self.ref_old.pos[i], self.g.res[i]) as i16;
                    p[2 * i..2 * i + 2].copy_from_slice(&v.to_be_bytes());
                }
                out.push(self.frame(command, &p));
                self.count(CNT_GET_INPUTS);
            }
            cmd::GET_CURRENTS => {
                let mut p = [0u8; 4];
                for i in 0..2 {
                    p[2 * i..2 * i + 2]
                        .copy_from_slice(&(self.meas_old.curr[i] as i16).to_be_bytes());
                }
                out.push(self.frame(command, &p));
                self.count(CNT_GET_CURR);
            }
            cmd::GET_CURR_AND_MEAS => {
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
            cmd::SET_INPUTS => {
                self.cmd_set_inputs();
                self.count(CNT_SET_INPUTS);
            }
            cmd::SET_POS_STIFF => {
                self.cmd_set_pos_stiff();
                self.count(CNT_SET_POS_STIFF);
            }
            cmd::GET_VELOCITIES => {
                // Body [89, v1 @1, ?? @3, v2 @5, xx @7]; v3 (@9) is cut off. All 0 on ADV.
                let mut p = [0u8; 6];
                p[0..2].copy_from_slice(&(self.meas_old.vel[0] as i16).to_be_bytes());
                p[4..6].copy_from_slice(&(self.meas_old.vel[1] as i16).to_be_bytes());
                out.push(self.frame(command, &p));
                self.count(CNT_GET_VEL);
            }
            cmd::ACTIVATE => {
                self.cmd_activate();
                self.count(CNT_ACTIV);
            }
            cmd::SET_WATCHDOG => {
                let w = self.rx_buffer[1];
                self.g.watchdog_period = w.min(MAX_WATCHDOG_TIMER);
            }
            cmd::GET_ACTIVATE => {
                out.push(self.frame(command, &[self.reference.onoff]));
                self.count(CNT_GET_ACTIV);
            }
            cmd::SET_BAUDRATE => {
                self.c.baud_rate = self.rx_buffer[1];
            }
            cmd::GET_INFO => {
                if self.be16(1) == 0 {
                    out.push((self.info_text().into_bytes(), ReplyFormat::Text));
                }
                self.count(CNT_GET_INFO);
            }
            cmd::SET_ZEROS => {
                for i in 0..3 {
                    let v = i32::from(self.be16(1 + 2 * i));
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
            cmd::GET_PARAM_LIST => {
                let index = self.be16(1) as u16;
                if index == 0 {
                    out.push((self.param_list(), ReplyFormat::LongFrame));
                } else {
                    self.set_param(index);
                }
                self.count(CNT_GET_PARAM);
            }
            cmd::PING => {
                out.push(self.frame(cmd::PING, &[]));
                self.count(CNT_PING);
            }
            cmd::STORE_PARAMS => {
                out.push(self.cmd_store_params());
                self.count(CNT_STORE_PARAM);
            }
            cmd::STORE_DEFAULT_PARAMS => {
                self.mem_store(1);
                out.push(self.ack(ACK_OK));
            }
            cmd::RESTORE_PARAMS => {
                self.g = self.eeprom[1];
                self.mem_store(0);
                out.push(self.ack(ACK_OK));
            }
            cmd::INIT_MEM => {
                self.mem_init();
                out.push(self.ack(ACK_OK));
            }
            cmd::BOOTLOADER => {
                out.push(self.ack(ACK_OK));
                self.bootloader = true;
            }
            cmd::CALIBRATE => {
                self.calibration = Calibration::Start;
                out.push(self.ack(ACK_OK));
            }
            cmd::GET_COUNTERS => {
                let mut p = [0u8; 40];
                for (i, c) in self.counts.iter().enumerate() {
                    p[2 * i..2 * i + 2].copy_from_slice(&c.to_be_bytes());
                }
                out.push(self.frame(command, &p));
                self.count(CNT_GET_COUNTS);
            }
            _ => {}
        }
    }

    fn cmd_activate(&mut self) {
        self.ref_new.onoff = self.rx_buffer[1];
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

    fn clamp_to_limits(&self, pos: &mut [i32; 2]) {
        for (i, p) in pos.iter_mut().enumerate() {
            if *p < self.c.pos_lim_inf[i] {
                *p = self.c.pos_lim_inf[i];
            }
            if *p > self.c.pos_lim_sup[i] {
                *p = self.c.pos_lim_sup[i];
            }
        }
    }

    fn cmd_set_inputs(&mut self) {
        let a = i32::from(self.be16(1));
        let b = i32::from(self.be16(3));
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

    fn cmd_set_pos_stiff(&mut self) {
        let mut pos = lsl(i32::from(self.be16(1)), self.g.res[0]);
        let stiff = i32::from(self.be16(3));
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

    fn cmd_store_params(&mut self) -> Emitted {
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

    /// GET_PARAM_LIST with index `k > 0`: set slot `k` from body offset 3 (no reply).
    fn set_param(&mut self, index: u16) {
        let b = |s: &Self, i: usize| s.rx_buffer[i];
        let f = |s: &Self, at: usize| f32::from_bits(s.be32(at) as u32);
        match index {
            1 => self.g.id = b(self, 3),
            2 | 3 => {
                let v = [
                    (f(self, 3) * 65536.0) as i32,
                    (f(self, 7) * 65536.0) as i32,
                    (f(self, 11) * 65536.0) as i32,
                ];
                let dl = self.c.is_double_loop();
                match (index, dl) {
                    (2, false) => self.g.pos_pid = v,
                    (2, true) => self.g.pos_pid_dl = v,
                    (_, false) => self.g.curr_pid = v,
                    (_, true) => self.g.curr_pid_dl = v,
                }
            }
            4 => self.g.activ = b(self, 3),
            5 => self.g.input_mode = b(self, 3),
            6 => self.g.control_mode = b(self, 3),
            7 => {
                for i in 0..3 {
                    self.g.res[i] = b(self, 3 + i);
                }
            }
            8 => {
                for i in 0..3 {
                    self.g.m_off[i] = lsl(i32::from(self.be16(3 + 2 * i)), self.g.res[i]);
                    self.meas.rot[i] = 0;
                }
                self.reset_last_value = true;
            }
            9 => {
                for i in 0..3 {
                    self.g.m_mult[i] = f(self, 3 + 4 * i);
                }
            }
            10 => self.g.pos_lim_flag = b(self, 3),
            11 => {
                for i in 0..2 {
                    self.g.pos_lim_inf[i] = lsl(self.be32(3 + 8 * i), self.g.res[i]);
                    self.g.pos_lim_sup[i] = lsl(self.be32(3 + 8 * i + 4), self.g.res[i]);
                }
            }
            12 => {
                let neg = self.be32(3);
                if neg <= 0 {
                    self.g.max_step[0] = neg;
                }
                let pos = self.be32(7);
                if pos >= 0 {
                    self.g.max_step[1] = pos;
                }
            }
            13 => self.g.current_limit = self.be16(3),
            _ => {}
        }
    }

    /// The GET_PARAM_LIST (index 0) reply: `:: id 7F` and the 1151-byte body.
    fn param_list(&self) -> Vec<u8> {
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

/// Counts complete frames on the bus (any ID), with the firmware's framing rules.
#[derive(Clone, Copy, Debug)]
struct FrameCounter {
    state: RxState,
    last: u8,
    remaining: usize,
}

impl FrameCounter {
    fn new() -> Self {
        Self {
            state: RxState::WaitStart,
            last: 0,
            remaining: 0,
        }
    }

    /// Whether `b` completes a frame.
    fn push(&mut self, b: u8) -> bool {
        match self.state {
            RxState::WaitStart => {
                if self.last == b':' && b == b':' {
                    self.state = RxState::WaitId;
                    self.last = 0;
                } else {
                    self.last = b;
                }
                false
            }
            RxState::WaitId => {
                self.state = RxState::WaitLength;
                false
            }
            RxState::WaitLength => {
                let len = usize::from(b);
                if len <= 1 || len > 128 {
                    self.state = RxState::WaitStart;
                } else {
                    self.remaining = len;
                    self.state = RxState::Receive;
                }
                false
            }
            RxState::Receive | RxState::Unload => {
                self.remaining -= 1;
                if self.remaining == 0 {
                    self.state = RxState::WaitStart;
                    true
                } else {
                    false
                }
            }
        }
    }
}

/// Several [`VirtualCube`]s on one bus, with the wire's timing. See the [module docs](self).
#[derive(Clone, Debug)]
pub struct VirtualBus {
    cubes: Vec<VirtualCube>,
    now_ns: u64,
    next_cycle_ns: u64,
    byte_ns: u64,
    latency_ns: u64,
    rx_free_ns: u64,
    tx_free_ns: u64,
    frames: FrameCounter,
    requests: u64,
    collisions: u64,
    on_wire: std::collections::VecDeque<(u64, u64)>,
    scratch: Vec<Emitted>,
}

impl VirtualBus {
    /// A bus at time 0 with its cubes powered on.
    pub fn new(config: &BusConfig) -> Result<Self, BusConfigError> {
        if config.cubes.is_empty() {
            return Err(BusConfigError::NoCubes);
        }
        if config.baud_rate == 0 {
            return Err(BusConfigError::BaudRate);
        }
        let mut cubes = Vec::with_capacity(config.cubes.len());
        for (k, c) in config.cubes.iter().enumerate() {
            if c.id == 0 {
                return Err(BusConfigError::BroadcastId);
            }
            if config.cubes[..k].iter().any(|o| o.id == c.id) {
                return Err(BusConfigError::DuplicateId { id: c.id });
            }
            cubes.push(
                VirtualCube::new(c).map_err(|source| BusConfigError::Plant { id: c.id, source })?,
            );
        }
        Ok(Self {
            cubes,
            now_ns: 0,
            next_cycle_ns: 0,
            byte_ns: (10_000_000_000u64).div_ceil(u64::from(config.baud_rate)),
            latency_ns: config.latency_ns,
            rx_free_ns: 0,
            tx_free_ns: 0,
            frames: FrameCounter::new(),
            requests: 0,
            collisions: 0,
            on_wire: std::collections::VecDeque::new(),
            scratch: Vec::new(),
        })
    }

    /// Simulated time (ns).
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// Wire time of one byte (10 bits at the baud rate, ns).
    pub fn byte_ns(&self) -> u64 {
        self.byte_ns
    }

    /// The firmware's reply latency (ns).
    pub fn latency_ns(&self) -> u64 {
        self.latency_ns
    }

    /// The cubes.
    pub fn cubes(&self) -> &[VirtualCube] {
        &self.cubes
    }

    /// The cube listening on `id`.
    pub fn cube(&self, id: u8) -> Option<&VirtualCube> {
        self.cubes.iter().find(|c| c.id() == id)
    }

    /// Complete frames seen on the bus (any ID, any checksum).
    pub fn requests_seen(&self) -> u64 {
        self.requests
    }

    /// Host bytes that arrived while a cube was transmitting. On the real half-duplex RS-485
    /// bus both would be garbled; the virtual bus only counts them (a client that does not wait
    /// for each reply before sending works here and fails on hardware).
    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    /// The impacts the cubes' plants have applied so far, all cubes, in the order they hit
    /// (by [`AppliedImpact::at_secs`]; ties in the order of the cubes).
    pub fn applied_impacts(&self) -> Vec<AppliedImpact> {
        let mut all: Vec<AppliedImpact> = self
            .cubes
            .iter()
            .flat_map(|c| c.applied_impacts().iter().copied())
            .collect();
        all.sort_by(|a, b| a.at_secs.total_cmp(&b.at_secs));
        all
    }

    /// Run the firmware cycles and the plants up to `t_ns` (never backwards).
    pub fn advance_to(&mut self, t_ns: u64) {
        while self.next_cycle_ns <= t_ns {
            let t = self.next_cycle_ns;
            for c in &mut self.cubes {
                c.cycle(t);
            }
            self.next_cycle_ns += CYCLE_NS;
        }
        self.now_ns = self.now_ns.max(t_ns);
    }

    /// Host bytes that have arrived by `t_ns` (a chunk as read from a port). They are taken to
    /// have come back to back, the last one completing at `t_ns`, the one before a byte time
    /// earlier, and so on, but never sooner than a byte time after the previous byte on the
    /// wire, nor before a reply that had ended by `t_ns` (the host may have waited for it), nor
    /// before [`now_ns`](Self::now_ns). Every cube sees every byte; returns the replies, each
    /// due `latency` after the byte that completed its request, queued one after the other on
    /// the (half-duplex) wire. Bytes that arrive while a reply is still on the wire are
    /// [`collisions`](Self::collisions).
    pub fn receive(&mut self, t_ns: u64, bytes: &[u8]) -> Vec<Reply> {
        let mut replies = Vec::new();
        let n = bytes.len() as u64;
        // The end of the last reply that was over when these bytes were read.
        let mut ended = None;
        while let Some(&(_, end)) = self.on_wire.front() {
            if end > t_ns {
                break;
            }
            ended = Some(end);
            self.on_wire.pop_front();
        }
        for (k, &b) in bytes.iter().enumerate() {
            let back_to_back = t_ns.saturating_sub((n - 1 - k as u64) * self.byte_ns);
            let after_reply = ended.map_or(0, |e| e + self.byte_ns * (k as u64 + 1));
            let tk = back_to_back
                .max(self.rx_free_ns + self.byte_ns)
                .max(after_reply)
                .max(self.now_ns);
            self.rx_free_ns = tk;
            self.advance_to(tk);
            // A byte completing while a reply is on the wire collided with it.
            if self.on_wire.iter().any(|&(s, e)| s < tk && tk <= e) {
                self.collisions += 1;
            }
            if self.frames.push(b) {
                self.requests += 1;
            }
            for cube in &mut self.cubes {
                cube.on_byte(b, tk, &mut self.scratch);
                let cube_id = cube.id();
                for (bytes, format) in self.scratch.drain(..) {
                    let due_ns = (tk + self.latency_ns).max(self.tx_free_ns);
                    self.tx_free_ns = due_ns + bytes.len() as u64 * self.byte_ns;
                    self.on_wire.push_back((due_ns, self.tx_free_ns));
                    replies.push(Reply {
                        cube_id,
                        due_ns,
                        bytes,
                        format,
                    });
                }
            }
        }
        replies
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsa_qbmove::codec::{Decoder, Request};

    const MS: u64 = 1_000_000;

    fn bus(ids: &[u8]) -> VirtualBus {
        VirtualBus::new(&BusConfig::with_ids(ids)).expect("valid")
    }

    fn quiet_bus(ids: &[u8]) -> VirtualBus {
        let mut cfg = BusConfig::with_ids(ids);
        for c in &mut cfg.cubes {
            c.plant.encoder_noise_counts = 0;
        }
        VirtualBus::new(&cfg).expect("valid")
    }

    fn req(r: Request<'_>, id: u8) -> Vec<u8> {
        let mut b = [0u8; MAX_FRAME];
        let n = r.encode(id, &mut b).expect("fits");
        b[..n].to_vec()
    }

    /// Send `r` at `t` and return the bytes of all replies.
    fn ask(bus: &mut VirtualBus, t: u64, bytes: &[u8]) -> Vec<u8> {
        bus.receive(t, bytes)
            .into_iter()
            .flat_map(|r| r.bytes)
            .collect()
    }

    fn measurements(bus: &mut VirtualBus, t: u64, id: u8) -> [i16; 3] {
        let r = ask(bus, t, &req(Request::GetMeasurements, id));
        assert_eq!(r.len(), 12, "{r:02X?}");
        let mut d = Decoder::new();
        let (_, f) = d.push_slice(&r);
        let f = f.expect("frame").expect("valid");
        let p = f.payload();
        [
            i16::from_be_bytes([p[0], p[1]]),
            i16::from_be_bytes([p[2], p[3]]),
            i16::from_be_bytes([p[4], p[5]]),
        ]
    }

    #[test]
    fn ping_is_answered_with_the_fact_sheet_bytes_after_the_latency() {
        let mut b = bus(&[1]);
        let replies = b.receive(5 * MS, &req(Request::Ping, 1));
        assert_eq!(replies.len(), 1);
        assert_eq!(replies[0].bytes, [0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00]);
        // The request's last byte arrived at 5 ms; + 100 µs latency.
        assert_eq!(replies[0].due_ns, 5 * MS + 100_000);
        assert_eq!(replies[0].end_ns(b.byte_ns()), replies[0].due_ns + 30_000);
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
    fn broadcast_is_accepted_other_ids_are_skipped_by_len() {
        let mut b = bus(&[1, 2]);
        // Broadcast ping: both answer, one after the other, each with its own ID.
        let r = b.receive(MS, &req(Request::Ping, 0));
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].bytes, [0x3A, 0x3A, 1, 2, 0, 0]);
        assert_eq!(r[1].bytes, [0x3A, 0x3A, 2, 2, 0, 0]);
        assert_eq!(r[1].due_ns, r[0].end_ns(b.byte_ns()));
        // A ping sent while cube 1 still answers collides (counted, not garbled).
        assert_eq!(b.collisions(), 0);
        b.receive(r[0].due_ns + 35_000, &req(Request::Ping, 1));
        assert_eq!(b.collisions(), 6);
        // A frame for ID 7 whose payload contains "::\x01\x02\x00\x00" is skipped whole.
        let hidden = [0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00];
        let mut f = [0u8; 32];
        let n = encode_frame(7, 0x82, &hidden, &mut f).expect("fits");
        assert!(ask(&mut b, 2 * MS, &f[..n]).is_empty());
        // ... but the same bytes after a *truncated* frame for cube 1 are swallowed as its body.
        let mut stream = req(Request::GetMeasurements, 1)[..4].to_vec(); // `:: 01 02`
        stream.extend_from_slice(&req(Request::Ping, 1));
        // LEN 2 takes `3A 3A`: checksum mismatch, dropped; then `01 02 00 00` is garbage.
        assert!(ask(&mut b, 3 * MS, &stream).is_empty());
        assert_eq!(ask(&mut b, 4 * MS, &req(Request::Ping, 1)).len(), 6);
        // LEN ≤ 1 and LEN > 128 are dropped and the receiver restarts at once.
        let mut s = vec![0x3A, 0x3A, 0x01, 0x01];
        s.extend_from_slice(&req(Request::Ping, 1));
        assert_eq!(ask(&mut b, 5 * MS, &s).len(), 6);
        let mut s = vec![0x3A, 0x3A, 0x01, 0x81];
        s.extend_from_slice(&req(Request::Ping, 1));
        assert_eq!(ask(&mut b, 6 * MS, &s).len(), 6);
        // Frames: the broadcast, the colliding ping, the one for ID 7, the truncated one and three
        // pings.
        assert_eq!(b.requests_seen(), 7);
    }

    #[test]
    fn question_mark_cr_lf_prints_the_info_text_on_every_cube() {
        let mut b = bus(&[1, 2]);
        let r = b.receive(MS, b"?\r\n");
        assert_eq!(r.len(), 2);
        assert!(r.iter().all(|r| r.format == ReplyFormat::Text));
        let text = String::from_utf8(r[1].bytes.clone()).expect("ascii");
        assert!(text.contains("ID: 2\r\n"), "{text}");
    }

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
            let mut cfg = BusConfig::with_ids(&[1]);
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

    #[test]
    fn an_impact_on_the_link_shows_in_the_shaft_reading() {
        // Timed from the activation (the 2 ms cycle after ACTIVATE at 1 ms): the hit is at
        // 202 ms, not at 200 ms from the start of the bus.
        let mut cfg = BusConfig::with_ids(&[1]);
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
        let mut cfg = BusConfig::with_ids(&[1, 2]);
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
                (hit.at_secs - t0 - 0.2).abs() < PlantConfig::default().max_step_secs,
                "{hit:?}"
            );
        }
        assert_eq!(b.cube(1).expect("cube").plant().activations(), 2);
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

    #[test]
    fn bad_bus_configs_are_refused() {
        assert_eq!(
            VirtualBus::new(&BusConfig::with_ids(&[])).err(),
            Some(BusConfigError::NoCubes)
        );
        assert_eq!(
            VirtualBus::new(&BusConfig::with_ids(&[0])).err(),
            Some(BusConfigError::BroadcastId)
        );
        assert_eq!(
            VirtualBus::new(&BusConfig::with_ids(&[1, 2, 1])).err(),
            Some(BusConfigError::DuplicateId { id: 1 })
        );
        let mut cfg = BusConfig::with_ids(&[3]);
        cfg.cubes[0].plant.inertia_kg_m2 = -1.0;
        let e = VirtualBus::new(&cfg).expect_err("refused");
        assert!(e.to_string().contains("cube 3: inertia_kg_m2"), "{e}");
    }
}
