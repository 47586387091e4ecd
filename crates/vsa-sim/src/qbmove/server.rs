//! The pseudo-terminal server: a [`VirtualBus`] behind a pty, in real time.
//!
//! [`serve`] (or [`VirtualBusServer::start`]) creates a pty pair; a client opens
//! [`VirtualBusServer::path`] (e.g. `/dev/pts/3`) like any serial port. A thread reads the host's
//! bytes from the master, feeds them to the bus at the simulated time they arrived at (simulated
//! time is the monotonic clock since the start), advances the plants (the firmware's 1 ms cycle,
//! RK4 sub-steps ≤ 0.5 ms) at least every [`ServeConfig::idle_tick`], and writes each reply
//! when it is due: [`VirtualBusConfig::latency_ns`] after its request's last byte (default
//! 100 µs), paced at 10 bits per byte at [`VirtualBusConfig::baud_rate`] (2 Mbaud: 5 µs per
//! byte). A reply is written in chunks of at most [`ServeConfig::chunk_bytes`], each when its
//! last byte would have arrived, so a 12-byte reply lands whole 60 µs after it started and a
//! long one streams.
//!
//! Waiting is `ppoll` on the master with a timeout (no busy loop) down to
//! [`ServeConfig::spin_threshold`] before a deadline, then a short spin for precision; bytes that
//! arrive during that spin are read right after it. With [`ServeConfig::busy_poll`] the thread
//! never sleeps: it polls the master without waiting, in a loop, as the firmware polls its UART. The pty's slave is kept open by the server so
//! the master never sees a hang-up while no client is connected; clients may come and go.
//! A client that stops reading fills the pty buffer: bytes that cannot be written within 1 ms are
//! dropped and counted ([`Counters::bytes_lost`]), as a UART overrun would lose them.
//!
//! A pty's exclusive flag (`TIOCEXCL`, which serialport and qbAPI set on open) outlives the
//! client, unlike on a real `ttyUSB`: serialport clears it when it closes the port, qbAPI does
//! not, so a non-root qbAPI client cannot reopen the same server's path (root can).
//!
//! An impact ([`ServeConfig::set_impact`], `vsa serve --impact`) is timed from each activation
//! of the cube's motors, not from the start of the server: a client that starts seconds later
//! and activates the cube sees the hit `at` after its ACTIVATE (within the 1 ms cycle).
//! [`VirtualBusServer::applied_impacts`] lists the impacts that hit so far.
//!
//! Faults ([`FaultConfig`]) apply to each reply; a disconnect closes both ends: the client's
//! next read or poll reports a hang-up (an I/O error), and the server thread ends.

use super::faults::{Fate, FaultConfig, FaultInjector, parse_duration};
use super::firmware::{AppliedImpact, VirtualBus, VirtualBusConfig, VirtualBusConfigError};
#[cfg(doc)]
use super::plant::CubePlantConfig;
use serialport::{SerialPort, TTYPort};
use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use thiserror::Error;
use vsa_core::disturbance::{DisturbanceKind, Impact};

/// Everything `vsa serve` needs.
#[derive(Clone, Debug, PartialEq)]
pub struct ServeConfig {
    /// The cubes, baud rate and latency.
    pub bus: VirtualBusConfig,
    /// Faults to inject.
    pub faults: FaultConfig,
    /// Spin (instead of sleeping) for the last stretch before a write deadline. Default 80 µs,
    /// about the wake-up slack of `ppoll`; `ZERO` never spins (replies then leave up to ~60 µs
    /// late).
    pub spin_threshold: Duration,
    /// Longest sleep without advancing the plants. Default 1 ms (one firmware cycle).
    pub idle_tick: Duration,
    /// Largest write (bytes). Default 32 (160 µs at 2 Mbaud).
    pub chunk_bytes: usize,
    /// Never sleep: poll the pty without waiting, as the firmware polls its UART. Costs one
    /// core for as long as the server runs; keeps its thread (and CPU) awake, so a request is
    /// seen as soon as the kernel delivers it instead of after a wake-up, which on a virtual
    /// machine can take milliseconds. Default off; use it for loop-rate measurements
    /// (`vsa serve --busy-poll`, the `qbmove` benchmark).
    pub busy_poll: bool,
}

impl ServeConfig {
    /// Cubes with these IDs on a 2 Mbaud bus, 100 µs latency, no faults.
    pub fn with_ids(ids: &[u8]) -> Self {
        Self {
            bus: VirtualBusConfig::with_ids(ids),
            faults: FaultConfig::default(),
            spin_threshold: Duration::from_micros(80),
            idle_tick: Duration::from_millis(1),
            chunk_bytes: 32,
            busy_poll: false,
        }
    }

    /// Parse an `--ids` list: `1,2,3`, ranges allowed (`1-3,7`); IDs 1–254 (the IDs qbmove clients scan and ping), each once.
    pub fn parse_ids(s: &str) -> Result<Vec<u8>, ServeError> {
        let bad = |allowed: &'static str| ServeError::Ids {
            value: s.to_owned(),
            allowed,
        };
        let one = |t: &str| -> Result<u8, ServeError> {
            match t.trim().parse::<u8>() {
                Ok(0 | 255) | Err(_) => Err(bad(
                    "IDs are integers 1–254 (0 is the broadcast address; clients scan 1–254), e.g. 1,2,3 or 1-3",
                )),
                Ok(id) => Ok(id),
            }
        };
        let mut ids = Vec::new();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            match part.split_once('-') {
                Some((a, b)) => {
                    let (a, b) = (one(a)?, one(b)?);
                    if a > b {
                        return Err(bad("a range a-b needs a ≤ b"));
                    }
                    ids.extend(a..=b);
                }
                None => ids.push(one(part)?),
            }
        }
        if ids.is_empty() {
            return Err(bad("give at least one ID, e.g. 1,2,3"));
        }
        for (k, id) in ids.iter().enumerate() {
            if ids[..k].contains(id) {
                return Err(bad("each ID may appear once"));
            }
        }
        Ok(ids)
    }

    /// Parse an `--impact` spec: comma-separated `key=value` with `at` (a duration after each
    /// activation of the cube's motors, e.g. `0.2s`; see [`CubePlantConfig::impact`]), exactly one
    /// of `impulse` (N m s), `pulse` (`torque:duration`, N m, e.g. `1.0:68ms`) or `release`
    /// (deflection, rad), and optionally `id` (the cube; default the first). Example:
    /// `id=2,at=0.2s,impulse=0.0683` (the damping experiment's default: hit 0.2 s after the
    /// client's ACTIVATE).
    pub fn parse_impact(s: &str) -> Result<(Option<u8>, Impact), ServeError> {
        let bad = |allowed: &'static str| ServeError::Impact {
            value: s.to_owned(),
            allowed,
        };
        const FORM: &str = "use at=DURATION and one of impulse=N·m·s, pulse=N·m:DURATION or \
            release=RAD, optionally id=ID (e.g. id=1,at=0.2s,impulse=0.0683)";
        let number = |v: &str| v.trim().parse::<f64>().ok().filter(|x| x.is_finite());
        let (mut id, mut at, mut kind) = (None, None, None);
        for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
            let (k, v) = item.split_once('=').ok_or_else(|| bad(FORM))?;
            let v = v.trim();
            match k.trim() {
                "id" => {
                    id = Some(
                        v.parse::<u8>()
                            .ok()
                            .filter(|&i| i != 0 && i != 255)
                            .ok_or_else(|| bad("id must be a cube ID 1–254"))?,
                    )
                }
                "at" => {
                    at = Some(
                        parse_duration(v)
                            .ok_or_else(|| bad("at must be a duration ≥ 0, e.g. 0.2s or 200ms"))?,
                    )
                }
                "impulse" | "pulse" | "release" if kind.is_some() => {
                    return Err(bad("give only one of impulse, pulse, release"));
                }
                "impulse" => {
                    kind = Some(DisturbanceKind::Impulse {
                        impulse_nms: number(v)
                            .ok_or_else(|| bad("impulse must be a finite number (N m s)"))?,
                    })
                }
                "pulse" => {
                    let parsed = v.split_once(':').and_then(|(tau, d)| {
                        Some((number(tau)?, parse_duration(d).filter(|d| !d.is_zero())?))
                    });
                    let (torque_nm, d) = parsed.ok_or_else(|| {
                        bad("pulse must be torque:duration, e.g. 1.0:68ms (N m, duration > 0)")
                    })?;
                    kind = Some(DisturbanceKind::Pulse {
                        torque_nm,
                        duration_secs: d.as_secs_f64(),
                    })
                }
                "release" => {
                    kind = Some(DisturbanceKind::Release {
                        deflection_rad: number(v)
                            .ok_or_else(|| bad("release must be a finite deflection (rad)"))?,
                    })
                }
                _ => return Err(bad(FORM)),
            }
        }
        let (Some(at), Some(kind)) = (at, kind) else {
            return Err(bad(FORM));
        };
        Ok((
            id,
            Impact {
                at_secs: at.as_secs_f64(),
                joint: 0,
                kind,
            },
        ))
    }

    /// Put `impact` on cube `id` (the first cube if `None`); its `at_secs` counts from each
    /// activation of that cube's motors.
    pub fn set_impact(&mut self, id: Option<u8>, impact: Impact) -> Result<(), ServeError> {
        let cube = match id {
            None => self.bus.cubes.first_mut(),
            Some(id) => self.bus.cubes.iter_mut().find(|c| c.id == id),
        }
        .ok_or(ServeError::Impact {
            value: format!("id={}", id.unwrap_or(0)),
            allowed: "the impact's cube must be one of the served IDs",
        })?;
        cube.plant.impact = impact;
        Ok(())
    }
}

impl Default for ServeConfig {
    fn default() -> Self {
        Self::with_ids(&[1])
    }
}

/// Errors of the server.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ServeError {
    /// The pty pair could not be made.
    #[error("could not create the pseudo-terminal: {0}")]
    Pty(#[from] serialport::Error),
    /// The bus configuration is invalid.
    #[error(transparent)]
    Bus(#[from] VirtualBusConfigError),
    /// Reading or writing the pty failed.
    #[error("pseudo-terminal I/O failed: {0}")]
    Io(#[from] std::io::Error),
    /// The server thread could not be started or panicked.
    #[error("the server thread {0}")]
    Thread(&'static str),
    /// An `--ids` list that cannot be used.
    #[error("--ids {value}: {allowed}")]
    Ids {
        /// What was given.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
    /// An `--impact` spec that cannot be used.
    #[error("--impact {value}: {allowed}")]
    Impact {
        /// What was given.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The config has a zero chunk size.
    #[error("chunk_bytes = 0 is out of range: must be ≥ 1")]
    ChunkBytes,
}

/// What the server has done so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Complete frames received (any ID, any checksum).
    pub requests: u64,
    /// Replies written (including corrupted and delayed ones).
    pub replies_sent: u64,
    /// Replies dropped by fault injection.
    pub replies_dropped: u64,
    /// Replies with one byte flipped.
    pub replies_corrupted: u64,
    /// Replies delayed.
    pub replies_delayed: u64,
    /// Bytes read from the host.
    pub bytes_in: u64,
    /// Bytes written to the host.
    pub bytes_out: u64,
    /// Bytes that could not be written (the client did not read).
    pub bytes_lost: u64,
    /// Host bytes that arrived while a cube was transmitting ([`VirtualBus::collisions`]): a
    /// client that does this would garble the real half-duplex bus.
    pub collisions: u64,
    /// Whether the pty has been closed by a disconnect.
    pub disconnected: bool,
    /// Writes made (chunks).
    pub writes: u64,
    /// How late the writes were, summed (ns after each chunk's due time).
    pub write_late_total_ns: u64,
    /// The latest write (ns after its due time).
    pub write_late_max_ns: u64,
}

impl Counters {
    /// Mean lateness of the writes (ns).
    pub fn mean_write_late_ns(&self) -> u64 {
        self.write_late_total_ns
            .checked_div(self.writes)
            .unwrap_or(0)
    }
}

/// One cube's state as the server last saw it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CubeSnapshot {
    /// Listening ID.
    pub id: u8,
    /// Simulated time (s).
    pub t_secs: f64,
    /// Shaft angle (rad).
    pub shaft_rad: f64,
    /// Shaft velocity (rad/s).
    pub shaft_rad_per_sec: f64,
    /// Motor angles (rad).
    pub motors_rad: [f64; 2],
    /// Activation byte.
    pub activation: u8,
    /// Motors powered.
    pub motors_on: bool,
    /// Calibration running.
    pub calibrating: bool,
    /// max_stiffness (wire ticks).
    pub max_stiffness_ticks: i32,
    /// Times the watchdog switched powered motors off.
    pub watchdog_offs: u64,
}

#[derive(Default)]
struct Shared {
    stop: AtomicBool,
    disconnect: AtomicBool,
    counters: Mutex<Counters>,
    snapshot: Mutex<Vec<CubeSnapshot>>,
    applied: Mutex<Vec<AppliedImpact>>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A running virtual bus on a pty. Stop it with [`stop`](Self::stop) (or drop it).
pub struct VirtualBusServer {
    path: String,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<Result<(), ServeError>>>,
}

impl core::fmt::Debug for VirtualBusServer {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("VirtualBusServer")
            .field("path", &self.path)
            .field("running", &self.is_running())
            .finish()
    }
}

/// Start serving `config` (see the [module docs](self)).
pub fn serve(config: ServeConfig) -> Result<VirtualBusServer, ServeError> {
    VirtualBusServer::start(config)
}

impl VirtualBusServer {
    /// Create the pty pair and start the thread; simulated time 0 is now.
    pub fn start(config: ServeConfig) -> Result<Self, ServeError> {
        if config.chunk_bytes == 0 {
            return Err(ServeError::ChunkBytes);
        }
        let bus = VirtualBus::new(&config.bus)?;
        let (master, slave) = TTYPort::pair()?;
        let path = slave
            .name()
            .ok_or(ServeError::Thread("could not name the pty's slave"))?;
        let shared = Arc::new(Shared::default());
        *lock(&shared.snapshot) = snapshot(&bus);
        let worker = Worker {
            master: Some(master),
            slave: Some(slave),
            bus,
            faults: FaultInjector::new(config.faults),
            config,
            shared: Arc::clone(&shared),
            queue: VecDeque::new(),
            wire_free_ns: 0,
        };
        let thread = std::thread::Builder::new()
            .name("vsa-virtual-qbmove".into())
            .spawn(move || worker.run())
            .map_err(ServeError::Io)?;
        Ok(Self {
            path,
            shared,
            thread: Some(thread),
        })
    }

    /// The device path a client opens (the pty's slave, e.g. `/dev/pts/3`).
    pub fn path(&self) -> &str {
        &self.path
    }

    /// The counters so far.
    pub fn counters(&self) -> Counters {
        *lock(&self.shared.counters)
    }

    /// The cubes' states, refreshed every millisecond.
    pub fn snapshot(&self) -> Vec<CubeSnapshot> {
        lock(&self.shared.snapshot).clone()
    }

    /// The impacts that have hit the cubes' links so far, in the order they hit (see
    /// [`VirtualBus::applied_impacts`]), refreshed every millisecond.
    pub fn applied_impacts(&self) -> Vec<AppliedImpact> {
        lock(&self.shared.applied).clone()
    }

    /// Whether the thread still serves (false after a disconnect or an error).
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Close the pty now, as a disconnect fault does.
    pub fn disconnect(&self) {
        self.shared.disconnect.store(true, Ordering::Relaxed);
    }

    /// Stop the thread and return the final counters (or the error that ended it).
    pub fn stop(mut self) -> Result<Counters, ServeError> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> Result<Counters, ServeError> {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.join().map_err(|_| ServeError::Thread("panicked"))??;
        }
        Ok(self.counters())
    }
}

impl Drop for VirtualBusServer {
    fn drop(&mut self) {
        // Errors were the thread's to report; on drop there is no one left to tell.
        let _ = self.shutdown();
    }
}

fn snapshot(bus: &VirtualBus) -> Vec<CubeSnapshot> {
    bus.cubes()
        .iter()
        .map(|c| {
            let p = c.plant();
            CubeSnapshot {
                id: c.id(),
                t_secs: p.t_secs(),
                shaft_rad: p.shaft_rad(),
                shaft_rad_per_sec: p.joint().qd_rad_per_sec(),
                motors_rad: p.motors_rad(),
                activation: c.activation(),
                motors_on: c.motors_on(),
                calibrating: c.is_calibrating(),
                max_stiffness_ticks: c.max_stiffness_ticks(),
                watchdog_offs: c.watchdog_offs(),
            }
        })
        .collect()
}

struct Chunk {
    due_ns: u64,
    bytes: Vec<u8>,
    offset: usize,
}

struct Worker {
    master: Option<TTYPort>,
    slave: Option<TTYPort>,
    bus: VirtualBus,
    faults: FaultInjector,
    config: ServeConfig,
    shared: Arc<Shared>,
    queue: VecDeque<Chunk>,
    wire_free_ns: u64,
}

const WRITE_TIMEOUT: Duration = Duration::from_millis(1);

impl Worker {
    fn run(mut self) -> Result<(), ServeError> {
        let epoch = Instant::now();
        let now_ns = || u64::try_from(epoch.elapsed().as_nanos()).unwrap_or(u64::MAX);
        let spin_ns = u64::try_from(self.config.spin_threshold.as_nanos()).unwrap_or(u64::MAX);
        let tick_ns = u64::try_from(self.config.idle_tick.as_nanos())
            .unwrap_or(u64::MAX)
            .max(1);
        let mut buf = vec![0u8; 4096];
        let mut last_snapshot_ns = 0;
        let mut applied_seen = 0;
        while !self.shared.stop.load(Ordering::Relaxed) {
            let now = now_ns();
            let requests = self.bus.requests_seen();
            if self.master.is_none()
                || self.shared.disconnect.load(Ordering::Relaxed)
                || self
                    .faults
                    .should_disconnect(requests, 0, Duration::from_nanos(now))
            {
                self.disconnect();
                return Ok(());
            }
            self.flush(now, epoch)?;
            self.bus.advance_to(now);
            if now >= last_snapshot_ns + 1_000_000 {
                *lock(&self.shared.snapshot) = snapshot(&self.bus);
                let applied: usize = self
                    .bus
                    .cubes()
                    .iter()
                    .map(|c| c.applied_impacts().len())
                    .sum();
                if applied != applied_seen {
                    *lock(&self.shared.applied) = self.bus.applied_impacts();
                    applied_seen = applied;
                }
                last_snapshot_ns = now;
            }
            let next_due = self.queue.front().map(|c| c.due_ns);
            let deadline = next_due
                .unwrap_or(u64::MAX)
                .min(now.saturating_add(tick_ns));
            let wait = deadline.saturating_sub(now);
            let timeout = if wait > spin_ns && !self.config.busy_poll {
                Duration::from_nanos(wait - spin_ns)
            } else {
                Duration::ZERO
            };
            let Some(master) = self.master.as_mut() else {
                return Ok(());
            };
            master.set_timeout(timeout)?;
            match master.read(&mut buf) {
                Ok(0) => {}
                Ok(n) => {
                    let t = now_ns();
                    self.on_bytes(t, &buf[..n]);
                    continue;
                }
                Err(e) if e.kind() == ErrorKind::TimedOut => {}
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(ServeError::Io(e)),
            }
            if wait <= spin_ns && next_due.is_some() && !self.config.busy_poll {
                while now_ns() < deadline {
                    std::hint::spin_loop();
                }
            }
        }
        Ok(())
    }

    fn counters(&self) -> MutexGuard<'_, Counters> {
        lock(&self.shared.counters)
    }

    fn disconnect(&mut self) {
        // Flag first, so a client that sees the hang-up also sees the flag.
        self.counters().disconnected = true;
        // Closing the master hangs up every open slave descriptor.
        self.master = None;
        self.slave = None;
        self.queue.clear();
    }

    fn on_bytes(&mut self, t_ns: u64, bytes: &[u8]) {
        let before = self.bus.requests_seen();
        let replies = self.bus.receive(t_ns, bytes);
        let requests = self.bus.requests_seen();
        {
            let mut c = self.counters();
            c.bytes_in += bytes.len() as u64;
            c.requests = requests;
            c.collisions = self.bus.collisions();
        }
        // A disconnect due at this request happens before its reply leaves.
        if self
            .faults
            .should_disconnect(requests, requests - before, Duration::from_nanos(t_ns))
        {
            self.disconnect();
            return;
        }
        let byte_ns = self.bus.byte_ns();
        let chunk = self.config.chunk_bytes;
        for mut reply in replies {
            match self.faults.apply(&mut reply.bytes, reply.format) {
                Fate::Dropped => self.counters().replies_dropped += 1,
                Fate::Sent {
                    corrupted_at,
                    extra_delay_ns,
                } => {
                    {
                        let mut c = self.counters();
                        c.replies_sent += 1;
                        c.replies_corrupted += u64::from(corrupted_at.is_some());
                        c.replies_delayed += u64::from(extra_delay_ns > 0);
                    }
                    let start = (reply.due_ns + extra_delay_ns).max(self.wire_free_ns);
                    self.wire_free_ns = start + reply.bytes.len() as u64 * byte_ns;
                    for (k, part) in reply.bytes.chunks(chunk).enumerate() {
                        let last = (k * chunk + part.len()) as u64;
                        self.queue.push_back(Chunk {
                            due_ns: start + last * byte_ns,
                            bytes: part.to_vec(),
                            offset: 0,
                        });
                    }
                }
            }
        }
    }

    /// Write every chunk that is due (`now` is the time the loop woke at).
    fn flush(&mut self, now: u64, epoch: Instant) -> Result<(), ServeError> {
        let Some(master) = self.master.as_mut() else {
            return Ok(());
        };
        while let Some(front) = self.queue.front_mut() {
            if front.due_ns > now {
                break;
            }
            master.set_timeout(WRITE_TIMEOUT)?;
            let late = u64::try_from(epoch.elapsed().as_nanos())
                .unwrap_or(u64::MAX)
                .saturating_sub(front.due_ns);
            match master.write(&front.bytes[front.offset..]) {
                Ok(n) => {
                    let mut c = lock(&self.shared.counters);
                    c.bytes_out += n as u64;
                    if front.offset == 0 {
                        c.writes += 1;
                        c.write_late_total_ns += late;
                        c.write_late_max_ns = c.write_late_max_ns.max(late);
                    }
                    drop(c);
                    front.offset += n;
                    if front.offset < front.bytes.len() {
                        continue;
                    }
                }
                Err(e) if e.kind() == ErrorKind::TimedOut || e.kind() == ErrorKind::WouldBlock => {
                    lock(&self.shared.counters).bytes_lost +=
                        (front.bytes.len() - front.offset) as u64;
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => return Err(ServeError::Io(e)),
            }
            self.queue.pop_front();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_parse_with_ranges_and_errors_say_what_is_allowed() {
        assert_eq!(ServeConfig::parse_ids("1,2,3").expect("ok"), [1, 2, 3]);
        assert_eq!(ServeConfig::parse_ids("1-3, 7").expect("ok"), [1, 2, 3, 7]);
        for bad in ["0", "1,1", "300", "a", "", "3-1"] {
            let e = ServeConfig::parse_ids(bad).expect_err(bad);
            assert!(e.to_string().starts_with(&format!("--ids {bad}: ")), "{e}");
        }
    }

    #[test]
    fn impacts_parse_and_errors_say_what_is_allowed() {
        let (id, i) = ServeConfig::parse_impact("id=2,at=0.2s,impulse=0.0683").expect("ok");
        assert_eq!(id, Some(2));
        assert_eq!(i, Impact::PAPER_IMPULSE);
        let (id, i) = ServeConfig::parse_impact("at=1s, pulse=1.0:68ms").expect("ok");
        assert_eq!(id, None);
        assert_eq!(
            i.kind,
            DisturbanceKind::Pulse {
                torque_nm: 1.0,
                duration_secs: 0.068
            }
        );
        let (_, i) = ServeConfig::parse_impact("release=1.59,at=200ms").expect("ok");
        assert_eq!(i, Impact::PAPER_RELEASE);
        for bad in [
            "at=0.2s",
            "impulse=1",
            "at=0.2,impulse=1",
            "at=1s,impulse=1,release=1",
            "at=1s,pulse=1",
            "id=0,at=1s,impulse=1",
            "at=1s,kick=1",
        ] {
            let e = ServeConfig::parse_impact(bad).expect_err(bad);
            assert!(
                e.to_string().starts_with(&format!("--impact {bad}: ")),
                "{e}"
            );
        }
        let mut cfg = ServeConfig::with_ids(&[1, 2]);
        cfg.set_impact(Some(2), Impact::PAPER_IMPULSE)
            .expect("served");
        assert_eq!(cfg.bus.cubes[1].plant.impact, Impact::PAPER_IMPULSE);
        assert!(cfg.set_impact(Some(3), Impact::PAPER_IMPULSE).is_err());
    }

    #[test]
    fn a_server_starts_names_its_pty_and_stops() {
        let server = serve(ServeConfig::with_ids(&[1, 2])).expect("pty");
        assert!(server.path().starts_with("/dev/"), "{}", server.path());
        assert!(std::path::Path::new(server.path()).exists());
        std::thread::sleep(Duration::from_millis(20));
        let snap = server.snapshot();
        assert_eq!(snap.len(), 2);
        assert!(snap[0].t_secs > 0.005, "{snap:?}");
        assert!(server.is_running());
        let c = server.stop().expect("clean");
        assert_eq!(c, Counters::default());
    }
}
