//! A pure, deterministic emulation of the qbmove advanced firmware (`QBADV`) on one bus.
//!
//! No I/O and no wall clock: [`VirtualBus::receive`] takes the host's bytes with the simulated
//! time they arrive at and returns each [`DueReply`] with the simulated time it is due on the wire;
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
//!   qbmove does not handle (every command byte [`Request::parse`] refuses). Set-type commands
//!   (ACTIVATE, SET_INPUTS, SET_POS_STIFF, SET_WATCHDOG, SET_BAUDRATE, GET_PARAM_LIST with an
//!   index > 0) send nothing. ACKs are `:: id 02 vv vv`. Replies carry the *working* ID (`g_mem.id`), so after setting parameter 1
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
//! - **Impact** (not firmware: the test bench): a cube's [`CubePlantConfig::impact`] is armed at
//!   every activation, i.e. every time its motors go from off to on (ACTIVATE with a nonzero
//!   byte, or the calibration routine powering them), `impact.at_secs` after it on the plant's
//!   clock, and hits once per activation (see the [plant docs](super::plant)). Each impact the
//!   plant applied is recorded as an [`AppliedImpact`] ([`VirtualCube::applied_impacts`],
//!   [`VirtualBus::applied_impacts`]).
//! - **SET_BAUDRATE** stores the divider only: the bus keeps pacing at
//!   [`VirtualBusConfig::baud_rate`].
//!
//! Not emulated: PWM and current control modes (the references are stored; the motors hold),
//! the current filter, the RX ring overflow, and collisions: replies of several cubes to one
//! broadcast are queued one after the other on the wire instead of garbling each other, and host
//! bytes sent while a cube transmits are received intact (they are counted:
//! [`VirtualBus::collisions`]).
//!
//! # Layout: one file per job
//! Requests are decoded into vsa-qbmove's [`Request`] (`Request::parse`), the enum the host
//! driver encodes from: host and virtual cube speak one vocabulary.
//! - `receiver`: the byte-level frame receiver (`interrupt_manager`'s state machine), and the
//!   bus's frame counter with the same framing rules.
//! - `commands`: `commProcess`: the checksum, the [`Request`] decoded from the receive buffer,
//!   one handler per request, the replies and the command counters.
//! - `memory`: the parameter copies ([`Memory`]: `g_mem`, `c_mem`, two EEPROM areas) and
//!   `memStore`/`memRestore`/`memInit`, STORE_PARAMS with its re-basing of the references.
//! - `params`: GET_PARAM_LIST: the list body, and setting one slot.
//! - `info`: the GET_INFO text (`infoPrepare`).
//! - `calibration`: the CALIBRATE routine (10 Hz state machine) and the receiver being off.
//! - `cube`: one [`VirtualCube`]: its configuration, its state, the 1 kHz cycle (encoders,
//!   motor control, watchdog) and the impacts its plant applied.
//! - `bus`: the [`VirtualBus`]: several cubes on one wire, with its timing.

#[cfg(doc)]
use super::plant::CubePlantConfig;
#[cfg(doc)]
use vsa_qbmove::codec::Request;

mod bus;
mod calibration;
mod commands;
mod cube;
mod info;
mod memory;
mod params;
mod receiver;
#[cfg(test)]
mod test_util;

pub use bus::{DueReply, VirtualBus, VirtualBusConfig, VirtualBusConfigError};
pub use calibration::{CALIBRATION_CURRENT_MA, CALIBRATION_DIV, CALIBRATION_STEP_TICKS};
pub use commands::ACTIVATION_LIMIT_TICKS;
pub use cube::{
    AppliedImpact, CYCLE_NS, CubeConfig, MAX_WATCHDOG_TIMER, VirtualCube, WATCHDOG_UNIT_NS,
};
pub use info::{FIRMWARE_VERSION, SUPPLY_MV};
pub use memory::{DEFAULT_CURRENT_LIMIT_MA, Memory, control_mode};
pub use params::{NUM_OF_PARAMS, PARAM_LIST_BODY_LEN};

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

/// Bytes a cube puts on the wire, before the bus times them.
type Emitted = (Vec<u8>, ReplyFormat);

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
