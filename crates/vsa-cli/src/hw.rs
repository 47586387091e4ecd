//! Commands for qbmoves on a serial bus (real cubes, or the virtual bus of `vsa serve`):
//! `vsa ports`, `scan`, `ping`, `info`, `read`, `set`, `activate`, `deactivate`.
//!
//! Every function here returns a serializable result; `main.rs` prints it as a table or, with
//! `--json`, as one JSON object. Values are SI, with the wire values alongside where a user may
//! want them (`raw_ticks`, `raw_ma`).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use serde::Serialize;
use serde_json::json;
use vsa_core::hal::{Actuator, JointState};
use vsa_core::run::{FailedRead, Observer, RunError, RunSpec, StopReason, Tick, Tolerate};
use vsa_qbmove::actuator::{QbmoveBus, QbmoveBusConfig};
use vsa_qbmove::device::Device;
use vsa_qbmove::error::Error as QbError;
use vsa_qbmove::transport::{BaudRate, Bus, BusConfig, BusStats, SerialTransport};

use vsa_log::topics::{self, JOINT_STATES};
use vsa_log::{Channel, ConfigRecord, JointStates, Log, LogLevel, Recorder, Timestamp, WriteError};

/// How to reach the bus.
#[derive(Clone, Debug, PartialEq)]
pub struct BusOptions {
    /// Serial port path (`/dev/ttyUSB0`, or the pty `vsa serve` prints).
    pub port: String,
    /// 2 000 000 (default) or 460 800.
    pub baud: BaudRate,
    /// Deadline of each request (default 4 ms, qbAPI's).
    pub timeout: Duration,
    /// Extra attempts of a request without side effects (default 0).
    pub retries: u32,
}

impl BusOptions {
    /// Open the bus.
    pub fn open(&self) -> Result<Bus<SerialTransport>, QbError> {
        let config = BusConfig {
            reply_timeout: self.timeout,
            max_repeats: self.retries,
            ..BusConfig::default()
        };
        Bus::open_with(&self.port, self.baud, config)
    }
}

/// Parse a baud rate flag.
pub fn parse_baud(s: &str) -> Result<BaudRate, String> {
    match s {
        "2000000" | "2M" | "2m" => Ok(BaudRate::B2000000),
        "460800" | "460.8k" | "460k8" => Ok(BaudRate::B460800),
        other => Err(format!(
            "baud = {other} is not supported: use 2000000 or 460800"
        )),
    }
}

/// Parse `1,2,3` or `1-3` into IDs in 1..=254.
pub fn parse_ids(s: &str) -> Result<Vec<u8>, String> {
    let mut ids = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let one = |t: &str| -> Result<u8, String> {
            match t.parse::<u32>() {
                Ok(v) if (1..=254).contains(&v) => Ok(v as u8),
                _ => Err(format!(
                    "id = {t} is out of range: must be an integer in [1, 254]"
                )),
            }
        };
        if let Some((a, b)) = part.split_once('-') {
            let (a, b) = (one(a)?, one(b)?);
            if a > b {
                return Err(format!("ids = {part}: the range must go up ({a} > {b})"));
            }
            ids.extend(a..=b);
        } else {
            ids.push(one(part)?);
        }
    }
    if ids.is_empty() {
        return Err("ids: give at least one ID in [1, 254]".into());
    }
    Ok(ids)
}

/// `vsa ports`.
pub fn ports() -> serde_json::Value {
    let ports: Vec<_> = vsa_qbmove::transport::list_ports()
        .into_iter()
        .map(|p| {
            json!({
                "path": p.path,
                "qbmove_adapter": p.looks_like_qbmove(),
                "kind": format!("{:?}", p.kind),
                "latency_timer_ms": p.latency_timer_ms,
            })
        })
        .collect();
    json!({ "ports": ports })
}

/// `vsa scan`: the IDs that answered a ping.
pub fn scan(bus: &BusOptions, ids: Option<&[u8]>) -> Result<serde_json::Value, QbError> {
    let mut b = bus.open()?;
    let all: Vec<u8> = (1..=254).collect();
    let found = b.scan(ids.unwrap_or(&all).iter().copied())?;
    Ok(json!({
        "port": bus.port,
        "ids": found,
        "latency_timer_ms": b.latency_timer_ms(),
    }))
}

/// `vsa ping`: round-trip time of one ping.
pub fn ping(bus: &BusOptions, id: u8) -> Result<serde_json::Value, QbError> {
    let mut b = bus.open()?;
    let s = Device::new(id).ping(&mut b)?;
    Ok(json!({
        "id": id,
        "round_trip_secs": s.elapsed.as_secs_f64(),
        "attempts": s.attempts,
    }))
}

/// `vsa info`: the GET_INFO text, what was parsed from it, and the parameter list's limits.
pub fn info(bus: &BusOptions, id: u8) -> Result<serde_json::Value, QbError> {
    let mut b = bus.open()?;
    let dev = Device::new(id);
    let info = dev.get_info(&mut b)?;
    let params = dev.get_param_list(&mut b)?;
    let res = params.resolutions().ok();
    let limits = params.position_limits().ok();
    Ok(json!({
        "id": id,
        "firmware_version": info.firmware_version,
        "max_stiffness_ticks": info.max_stiffness_ticks_or_default(),
        "current_limit_ma": params.current_limit_ma().ok(),
        "resolutions": res,
        "position_limits_ticks": limits,
        "text": info.text,
    }))
}

/// One device's reading in `vsa read`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DeviceSample {
    /// Motor 1 (rad).
    pub motor_1_rad: f64,
    /// Motor 2 (rad).
    pub motor_2_rad: f64,
    /// Output shaft (rad).
    pub shaft_rad: f64,
    /// Shaft velocity (rad/s), by backward difference.
    pub shaft_rad_per_sec: f64,
    /// Motor currents (A).
    pub currents_a: [f64; 2],
}

/// One tick of `vsa read`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReadSample {
    /// When (s since the first sample was scheduled).
    pub t_secs: f64,
    /// Per device ID; absent for a failed read.
    pub devices: BTreeMap<String, DeviceSample>,
    /// The error of a failed read.
    pub error: Option<String>,
}

/// What `vsa read` measured about the bus.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReadReport {
    /// The port.
    pub port: String,
    /// Samples attempted.
    pub attempted: u64,
    /// Samples read completely.
    pub ok: u64,
    /// Samples that failed (every device's error is counted once per sample).
    pub errors: u64,
    /// Retries the bus made (never silent).
    pub retries: u64,
    /// Bad checksums seen.
    pub bad_checksums: u64,
    /// Timeouts.
    pub timeouts: u64,
    /// Ticks that finished after the next tick's deadline.
    pub overruns: u64,
    /// Period jitter: p50 and p99 of |actual − scheduled| start of a tick (s).
    pub jitter_p50_secs: f64,
    /// See `jitter_p50_secs`.
    pub jitter_p99_secs: f64,
    /// Achieved sample rate (Hz), over intervals: N − 1 for N samples attempted, divided by the
    /// time from the start of the first sample to the start of the last (0 with fewer than 2
    /// samples). At `--rate 100 --samples 10` it is 100 Hz when the schedule is kept.
    pub achieved_rate_hz: f64,
    /// Whether the run stopped early (too many consecutive errors, disconnect, Ctrl-C).
    pub stopped_early: Option<String>,
    /// Whether it stopped because the stop flag was set (Ctrl-C).
    #[serde(skip)]
    pub interrupted: bool,
    /// The samples (only with `--json`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub samples: Vec<ReadSample>,
}

/// Options of `vsa read`.
#[derive(Clone, Debug)]
pub struct ReadOptions {
    /// Cubes.
    pub ids: Vec<u8>,
    /// Sample rate (Hz).
    pub rate_hz: f64,
    /// Stop after this many samples (`None`: until Ctrl-C).
    pub samples: Option<u64>,
    /// Also read currents.
    pub currents: bool,
    /// Keep every sample in the report (for `--json`).
    pub keep_samples: bool,
    /// End the run after this many failed samples in a row.
    pub max_consecutive_errors: u64,
}

/// Samples per second over intervals: `attempted − 1` intervals in `span_ns` (the time from the
/// first sample's start to the last's); 0 when there is no interval.
fn achieved_rate_hz(attempted: u64, span_ns: Option<u64>) -> f64 {
    match span_ns {
        Some(span) if attempted >= 2 && span > 0 => (attempted - 1) as f64 / (span as f64 * 1e-9),
        _ => 0.0,
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// Why `vsa read` could not start or record.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// A bad option (names the field, value and range).
    #[error(transparent)]
    Config(#[from] vsa_core::ConfigError),
    /// The log could not be written.
    #[error(transparent)]
    Record(#[from] WriteError),
    /// The bus could not be opened or the cubes connected.
    #[error(transparent)]
    Bus(#[from] QbError),
}

/// Topic of `vsa read`'s loop timing (`vsa.LoopTiming`, one per successful sample).
pub const READ_LOOP_TIMING_TOPIC: &str = "/read/loop_timing";

/// `vsa read`'s observer: counts, jitter, the samples and the MCAP messages of every tick.
struct ReadObserver<'a> {
    ids: &'a [u8],
    rec: Option<&'a mut Recorder>,
    channels: &'a [Channel<JointStates>],
    log: Option<Channel<Log>>,
    /// `/read/loop_timing`: every successful sample's loop timing.
    timing: Option<Channel<vsa_log::LoopTiming>>,
    /// Whether the motor currents are read (else they are not recorded as efforts).
    currents: bool,
    keep_samples: bool,
    report: ReadReport,
    jitter: Vec<f64>,
    /// Failed reads in a row.
    consecutive: u64,
    /// When the first and the last attempted sample started (ns since the run's start).
    first_started_ns: Option<u64>,
    last_started_ns: u64,
}

impl ReadObserver<'_> {
    /// The start jitter of a tick, |actual − scheduled| (s); a tick never starts early.
    fn attempt(&mut self, t_ns: u64, started_ns: u64) -> ReadSample {
        self.jitter
            .push(started_ns.saturating_sub(t_ns) as f64 * 1e-9);
        self.report.attempted += 1;
        self.first_started_ns.get_or_insert(started_ns);
        self.last_started_ns = started_ns;
        ReadSample {
            t_secs: t_ns as f64 * 1e-9,
            devices: BTreeMap::new(),
            error: None,
        }
    }
}

impl Observer for ReadObserver<'_> {
    type Error = WriteError;

    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), WriteError> {
        let mut sample = self.attempt(tick.t_ns, tick.started_ns);
        self.consecutive = 0;
        self.report.ok += 1;
        for (i, (id, s)) in self.ids.iter().zip(tick.states).enumerate() {
            sample.devices.insert(
                id.to_string(),
                DeviceSample {
                    motor_1_rad: s.motor_1_rad,
                    motor_2_rad: s.motor_2_rad,
                    shaft_rad: s.shaft_rad,
                    shaft_rad_per_sec: s.shaft_rad_per_sec,
                    currents_a: s.currents_a,
                },
            );
            if let Some(r) = self.rec.as_deref_mut() {
                // What is not measured (the shaft's effort, the motors' velocities, currents
                // that were not read) is left out of the message.
                let mut msg = crate::runner::measured_joint_states(tick.t_ns, s);
                if self.currents {
                    msg.joints[1].effort = Some(s.currents_a[0]);
                    msg.joints[2].effort = Some(s.currents_a[1]);
                }
                r.write(self.channels[i], tick.t_ns, &msg)?;
            }
        }
        if let (Some(r), Some(ch)) = (self.rec.as_deref_mut(), self.timing) {
            r.write(ch, tick.t_ns, &crate::runner::loop_timing(tick))?;
        }
        if self.keep_samples {
            self.report.samples.push(sample);
        }
        Ok(())
    }

    fn on_failed_read(&mut self, read: &FailedRead<'_>) -> Result<(), WriteError> {
        let mut sample = self.attempt(read.t_ns, read.started_ns);
        self.consecutive += 1;
        self.report.errors += 1;
        let text = read.error.to_string();
        if let (Some(r), Some(ch)) = (self.rec.as_deref_mut(), self.log) {
            r.write(
                ch,
                read.t_ns,
                &Log {
                    timestamp: Timestamp::from_ns(read.t_ns),
                    level: LogLevel::Warning,
                    message: format!("read failed: {text}"),
                    name: "vsa read".into(),
                    file: file!().into(),
                    line: line!(),
                },
            )?;
        }
        sample.error = Some(text);
        if self.keep_samples {
            self.report.samples.push(sample);
        }
        Ok(())
    }
}

/// `vsa read`: stream states at a rate, to the report and optionally an MCAP file. Every
/// sample is attempted; a failed read is counted (and logged), never recorded as a value.
///
/// It runs the core's tick loop read-only ([`vsa_core::run::read_only`]: nothing enabled,
/// nothing commanded), tolerating any failed read but a disconnect up to
/// `max_consecutive_errors − 1` in a row.
pub fn read(
    bus: &BusOptions,
    opts: &ReadOptions,
    out: Option<&Path>,
    stop: &AtomicBool,
) -> Result<ReadReport, ReadError> {
    vsa_core::error::positive("rate_hz", opts.rate_hz)?;
    let period = Duration::from_secs_f64(1.0 / opts.rate_hz);
    let period_ns = period.as_nanos() as u64;
    if period_ns == 0 {
        return Err(vsa_core::ConfigError::new(
            "rate_hz",
            opts.rate_hz,
            vsa_core::error::Allowed::AtMost {
                max: 1e9,
                reason: "the sample period must be at least 1 ns",
            },
        )
        .into());
    }
    let mut rec = match out {
        Some(p) => Some(Recorder::create(p)?),
        None => None,
    };
    let b = bus.open()?;
    let config = QbmoveBusConfig {
        read_currents: opts.currents,
        ..QbmoveBusConfig::default()
    };
    let mut cubes = QbmoveBus::connect(b, &opts.ids, config)?;
    let mut channels = Vec::new();
    let mut log = None;
    let mut timing = None;
    if let Some(r) = rec.as_mut() {
        let config = ConfigRecord::new()
            .with("port", bus.port.clone())
            .with("ids", format!("{:?}", opts.ids))
            .with("rate_hz", opts.rate_hz.to_string())
            .with("vsa_version", crate::VERSION);
        r.config(&config)?;
        for &id in &opts.ids {
            let device = topics::Device::Qbmove { id };
            channels.push(r.channel(topics::device_topic(device, JOINT_STATES))?);
        }
        log = Some(r.channel(topics::log())?);
        timing = Some(r.channel::<vsa_log::LoopTiming>(READ_LOOP_TIMING_TOPIC)?);
    }
    let mut states = vec![JointState::default(); cubes.joints()];
    let mut obs = ReadObserver {
        ids: &opts.ids,
        rec: rec.as_mut(),
        channels: &channels,
        log,
        timing,
        currents: opts.currents,
        keep_samples: opts.keep_samples,
        report: ReadReport {
            port: bus.port.clone(),
            attempted: 0,
            ok: 0,
            errors: 0,
            retries: 0,
            bad_checksums: 0,
            timeouts: 0,
            overruns: 0,
            jitter_p50_secs: 0.0,
            jitter_p99_secs: 0.0,
            achieved_rate_hz: 0.0,
            stopped_early: None,
            interrupted: false,
            samples: Vec::new(),
        },
        jitter: Vec::new(),
        consecutive: 0,
        first_started_ns: None,
        last_started_ns: 0,
    };
    // N samples are the ticks k = 0 … N − 1 of N − 1 periods; none: until Ctrl-C.
    let mut spec = match opts.samples {
        Some(n) => RunSpec::new(period_ns, n.saturating_sub(1).saturating_mul(period_ns)),
        None => RunSpec::until_stopped(period_ns),
    };
    spec.tolerate = Tolerate::AllButDisconnected;
    spec.tolerated_read_errors =
        u32::try_from(opts.max_consecutive_errors.saturating_sub(1)).unwrap_or(u32::MAX);
    let outcome = if opts.samples == Some(0) {
        None
    } else {
        Some(vsa_core::run::read_only(
            &mut cubes,
            &spec,
            stop,
            &mut states,
            &mut obs,
        )?)
    };
    let ReadObserver {
        mut report,
        mut jitter,
        consecutive,
        first_started_ns,
        last_started_ns,
        ..
    } = obs;
    if let Some(o) = &outcome {
        report.overruns = o.overruns;
        report.interrupted = matches!(o.stop, StopReason::Interrupted);
        report.stopped_early = match &o.stop {
            StopReason::Completed => None,
            StopReason::Interrupted => Some("interrupted".into()),
            StopReason::Failed(RunError::Device { error, .. }) => {
                let text = error.to_string();
                Some(
                    if vsa_core::hal::Error::kind(error) == vsa_core::hal::ErrorKind::Disconnected {
                        format!("disconnected: {text}")
                    } else {
                        format!("{consecutive} failed reads in a row, the last: {text}")
                    },
                )
            }
            StopReason::Failed(other) => Some(other.to_string()),
        };
    }
    report.achieved_rate_hz = achieved_rate_hz(
        report.attempted,
        first_started_ns.map(|first| last_started_ns.saturating_sub(first)),
    );
    let stats: BusStats = *cubes.bus().stats();
    report.retries = stats.retries;
    report.bad_checksums = stats.bad_checksums;
    report.timeouts = stats.timeouts;
    jitter.sort_by(f64::total_cmp);
    report.jitter_p50_secs = percentile(&jitter, 0.5);
    report.jitter_p99_secs = percentile(&jitter, 0.99);
    drop(cubes);
    if let Some(r) = rec {
        r.finish()?;
    }
    Ok(report)
}

/// What `vsa set` sends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SetTarget {
    /// `SET_POS_STIFF`: shaft equilibrium (rad) and preset fraction in [0, 1].
    PositionStiffness {
        /// Equilibrium (rad).
        position_rad: f64,
        /// Preset fraction.
        stiffness_fraction: f64,
    },
    /// `SET_INPUTS`: motor angles (rad).
    Motors {
        /// Motor 1 (rad).
        motor_1_rad: f64,
        /// Motor 2 (rad).
        motor_2_rad: f64,
    },
}

/// The flag of `vsa set` that gave the driver's field (`equilibrium_rad` is `--position`).
fn set_flag(field: &'static str) -> &'static str {
    match field {
        "equilibrium_rad" => "--position",
        "stiffness_fraction" => "--stiffness",
        "motor_1_rad" => "--motors (motor 1)",
        "motor_2_rad" => "--motors (motor 2)",
        other => other,
    }
}

/// `vsa set`: check the target against the cube's limits (read from it), then send it. A value
/// out of range is named by its flag (`--position = 5 is out of range …`).
pub fn set(bus: &BusOptions, id: u8, target: SetTarget) -> Result<serde_json::Value, QbError> {
    set_on_bus(bus, id, target).map_err(|e| match e {
        QbError::Limit {
            id,
            field,
            value,
            min,
            max,
        } => QbError::Limit {
            id,
            field: set_flag(field),
            value,
            min,
            max,
        },
        other => other,
    })
}

fn set_on_bus(bus: &BusOptions, id: u8, target: SetTarget) -> Result<serde_json::Value, QbError> {
    let mut b = bus.open()?;
    let mut dev = Device::new(id);
    dev.load_limits(&mut b)?;
    let motors_on = dev.get_activation(&mut b)? != 0;
    match target {
        SetTarget::PositionStiffness {
            position_rad,
            stiffness_fraction,
        } => dev.set_position_and_preset(&mut b, position_rad, stiffness_fraction)?,
        SetTarget::Motors {
            motor_1_rad,
            motor_2_rad,
        } => dev.set_motor_positions(&mut b, motor_1_rad, motor_2_rad)?,
    }
    Ok(json!({ "id": id, "sent": true, "motors_on": motors_on }))
}

/// `vsa activate`: references set to the measured positions first (nothing jumps), the
/// watchdog off (the command returns while the motors stay on), motors on, checked.
/// `vsa deactivate`: motors off, checked.
pub fn activate(bus: &BusOptions, id: u8, on: bool) -> Result<serde_json::Value, QbError> {
    let mut b = bus.open()?;
    let mut dev = Device::new(id);
    dev.load_limits(&mut b)?;
    if on {
        let m = dev.get_measurements(&mut b)?;
        dev.set_motor_ticks(&mut b, [m.raw_ticks[0], m.raw_ticks[1]])?;
        dev.set_watchdog(&mut b, None)?;
    }
    dev.activate(&mut b, on)?;
    let state = dev.wait_activation(&mut b, on)?;
    if (state != 0) != on {
        return Err(QbError::Activation {
            id,
            wanted: if on { 0x03 } else { 0x00 },
            state,
        });
    }
    Ok(json!({ "id": id, "motors_on": state != 0, "activation_byte": state }))
}

#[cfg(test)]
mod tests {
    use super::achieved_rate_hz;

    #[test]
    fn the_achieved_rate_counts_intervals_not_samples() {
        // 10 samples 10 ms apart: 9 intervals in 90 ms, 100 Hz (not 10 / 90 ms = 111 Hz).
        assert!((achieved_rate_hz(10, Some(90_000_000)) - 100.0).abs() < 1e-9);
        assert_eq!(achieved_rate_hz(1, Some(0)), 0.0);
        assert_eq!(achieved_rate_hz(0, None), 0.0);
    }
}
