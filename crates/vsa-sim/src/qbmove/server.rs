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
//! never sleeps: it polls the master without waiting, in a loop, as the firmware polls its UART.
//! A client that stops reading fills the pty buffer: bytes that cannot be written within 1 ms are
//! dropped and counted ([`Counters::bytes_lost`]), as a UART overrun would lose them.
//!
//! An impact ([`ServeConfig::set_impact`], `vsa serve --impact`) is timed from each activation
//! of the cube's motors, not from the start of the server: a client that starts seconds later
//! and activates the cube sees the hit `at` after its ACTIVATE (within the 1 ms cycle).
//! [`VirtualBusServer::applied_impacts`] lists the impacts that hit so far.
//!
//! Faults ([`FaultConfig`]) apply to each reply; a disconnect closes both ends: the client's
//! next read or poll reports a hang-up (an I/O error), and the server thread ends.
//!
//! # Clients that come and go
//! The server keeps a descriptor of the pty's slave open, so that its path stays valid and the
//! master never hangs up while no client is connected. A real FTDI port (`ttyUSB`) forgets its
//! client when the client closes it: the kernel frees the tty and with it the exclusive flag
//! (`TIOCEXCL`, which serialport and qbAPI set on open, and which qbAPI never clears), and the
//! driver purges the chip's buffers when the port is next opened. A pty outlives its clients, so
//! on Linux the server does this itself: when the **last** client has closed the slave (or
//! exited; [`Counters::hangups`]) it
//! - drops the replies still queued for that client and reads out (then `tcflush`es) the bytes
//!   written to it that it did not read, from the server's own descriptor;
//! - discards the replies to what the client wrote and the server reads after it went: those
//!   requests still reach the cubes (a closing port drains its output onto the wire, and the
//!   cubes still take the time to answer them). All of it counts in
//!   [`Counters::bytes_discarded`];
//! - clears the exclusive flag (`TIOCNXCL` from the server's descriptor), so the next client opens
//!   the path even without privileges.
//!
//! So the next client finds nothing waiting (a client that flushes stale input into a small
//! buffer before each request does not overflow it) and is not refused with `EBUSY`.
//!
//! **Seeing a client close.** The master sees a hang-up (`POLLHUP`) only when *no* descriptor of
//! the slave is left, and the server holds one. So the server watches the slave's path with
//! inotify (`IN_OPEN`, `IN_CLOSE_WRITE`, `IN_CLOSE_NOWRITE`): the kernel raises one event per
//! open file description (however often it was `dup`ed or inherited), in any process, before
//! `close` or `exit` returns, and none for an open that was refused. The count of open files this
//! gives is a hint only (inotify merges identical events queued unread: two opens in a row may
//! count as one), so after every close the server asks the kernel: it clears the exclusive flag
//! (it could not reopen a locked path without privileges), closes its own descriptor, polls the
//! master for a hang-up and reopens the path, in a few microseconds. A hang-up means the last
//! client has gone; otherwise one is still there. Bytes that arrive while the count says no
//! client is connected trigger the same check, so a client whose open was merged into another
//! event is found at its first request. A close followed by an open in the same batch of events
//! (a client that left, and the next one that already opened) is a hang-up that keeps the flag:
//! the new client may have set it.
//!
//! Limits: what a client wrote just before it went and the server reads only after the next client
//! opened is answered to the next client (the server reads as soon as bytes arrive, so this takes a
//! flood and a quick successor). A check clears the exclusive flag of a client that still holds the
//! port: when another file on the slave closes (root's, or one opened before the flag was set), or
//! at the first request of a client whose open went unseen (one that opened within microseconds of
//! a check). If a client opens and locks the path in the microseconds while the server's descriptor
//! is closed, and the server runs without privileges, the server cannot reopen it: it serves that
//! client and tries again every loop. Without inotify (not Linux, or no inotify instance left:
//! [`VirtualBusServer::tracks_clients`]) clients are not tracked: the flag outlives a client that
//! does not clear it (serialport does, qbAPI does not), and bytes left unread wait for the next
//! client.

use super::faults::{Fate, FaultConfig, FaultInjector, parse_duration};
use super::firmware::{AppliedImpact, VirtualBus, VirtualBusConfig, VirtualBusConfigError};
#[cfg(doc)]
use super::plant::CubePlantConfig;
use rustix::event::{PollFd, PollFlags, Timespec, poll};
use rustix::fd::OwnedFd;
use rustix::fs::{Mode, OFlags};
use rustix::io::Errno;
use rustix::pty::OpenptFlags;
use rustix::termios::{OptionalActions, QueueSelector};
use std::collections::VecDeque;
use std::ffi::{CStr, CString};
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
    Pty(#[source] std::io::Error),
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
    /// Replies queued to be written (including corrupted and delayed ones, and those discarded
    /// later because their client went: [`bytes_discarded`](Self::bytes_discarded)).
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
    /// Opens of the pty's slave by clients (files opened: a `dup` or a `fork` is not an open),
    /// as far as inotify tells (two opens in a row may count as one; see the
    /// [module docs](self#clients-that-come-and-go)). 0 when clients are not tracked.
    pub opens: u64,
    /// Times the last client closed the slave (or exited): each time the server dropped what was
    /// left for it and cleared the exclusive flag.
    pub hangups: u64,
    /// Reply bytes discarded because their client had gone: queued and not yet written, written
    /// and not read (flushed from the slave), or answering requests that arrived after it went.
    pub bytes_discarded: u64,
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
    tracks_clients: bool,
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
        let pty = Pty::open().map_err(ServeError::Pty)?;
        let path = pty
            .path
            .to_str()
            .map_err(|_| ServeError::Thread("could not name the pty's slave"))?
            .to_owned();
        // Watch before the path is known to anyone: every client's open is seen.
        let watch = ClientWatch::new(&pty.path);
        let tracks_clients = watch.is_some();
        let shared = Arc::new(Shared::default());
        *lock(&shared.snapshot) = snapshot(&bus);
        let worker = Worker {
            master: Some(pty.master),
            slave: Some(pty.slave),
            path: pty.path,
            watch,
            clients: 0,
            unmatched_close: false,
            own_opens: 0,
            own_closes: 0,
            seen: Vec::new(),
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
            tracks_clients,
            shared,
            thread: Some(thread),
        })
    }

    /// The device path a client opens (the pty's slave, e.g. `/dev/pts/3`).
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Whether the server sees clients close the path (Linux, with inotify): then it discards
    /// what was left for a client that went and clears its exclusive flag (see the
    /// [module docs](self#clients-that-come-and-go)).
    pub fn tracks_clients(&self) -> bool {
        self.tracks_clients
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
            // In a chain the cube's joint is the chain's (its own plant stands still).
            let (t_secs, shaft_rad, shaft_rad_per_sec, motors_rad) = match (c.joint(), bus.chain())
            {
                (Some(j), Some(ch)) => (
                    ch.t_secs(),
                    ch.shaft_rad(j),
                    ch.shaft_rad_per_sec(j),
                    ch.motors_rad(j),
                ),
                _ => (
                    p.t_secs(),
                    p.shaft_rad(),
                    p.joint().qd_rad_per_sec(),
                    p.motors_rad(),
                ),
            };
            CubeSnapshot {
                id: c.id(),
                t_secs,
                shaft_rad,
                shaft_rad_per_sec,
                motors_rad,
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

/// A pty pair made by the server: the master it reads and writes (non-blocking), and its own
/// descriptor of the slave (raw mode), whose path clients open.
struct Pty {
    master: OwnedFd,
    slave: OwnedFd,
    path: CString,
}

impl Pty {
    fn open() -> std::io::Result<Self> {
        let master =
            rustix::pty::openpt(OpenptFlags::RDWR | OpenptFlags::NOCTTY | OpenptFlags::CLOEXEC)?;
        rustix::pty::grantpt(&master)?;
        rustix::pty::unlockpt(&master)?;
        let path = rustix::pty::ptsname(&master, Vec::new())?;
        let slave = open_slave(&path)?;
        let mut termios = rustix::termios::tcgetattr(&slave)?;
        termios.make_raw();
        rustix::termios::tcsetattr(&slave, OptionalActions::Now, &termios)?;
        rustix::fs::fcntl_setfl(&master, OFlags::NONBLOCK)?;
        Ok(Self {
            master,
            slave,
            path,
        })
    }
}

/// Open the slave as the server's own descriptor (never its controlling terminal).
fn open_slave(path: &CStr) -> rustix::io::Result<OwnedFd> {
    rustix::fs::open(
        path,
        OFlags::RDWR | OFlags::NOCTTY | OFlags::NONBLOCK | OFlags::CLOEXEC,
        Mode::empty(),
    )
}

fn timespec(d: Duration) -> Timespec {
    Timespec {
        tv_sec: i64::try_from(d.as_secs()).unwrap_or(i64::MAX),
        tv_nsec: d.subsec_nanos().into(),
    }
}

/// What inotify saw happen to the slave's path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Seen {
    Opened,
    Closed,
    /// Events were lost (the queue overflowed).
    Lost,
}

/// Opens and closes of the slave's path, from inotify (see the
/// [module docs](self#clients-that-come-and-go)).
struct ClientWatch {
    fd: OwnedFd,
}

impl ClientWatch {
    /// `None` where there is no inotify, or none can be had.
    #[cfg(any(target_os = "linux", target_os = "android"))]
    fn new(path: &CStr) -> Option<Self> {
        use rustix::fs::inotify::{CreateFlags, WatchFlags, add_watch, init};
        let fd = init(CreateFlags::NONBLOCK | CreateFlags::CLOEXEC).ok()?;
        add_watch(
            &fd,
            path,
            WatchFlags::OPEN | WatchFlags::CLOSE_WRITE | WatchFlags::CLOSE_NOWRITE,
        )
        .ok()?;
        Some(Self { fd })
    }

    #[cfg(not(any(target_os = "linux", target_os = "android")))]
    fn new(_path: &CStr) -> Option<Self> {
        None
    }

    /// Append the events queued so far to `out`, in order; never waits.
    #[cfg(any(target_os = "linux", target_os = "android"))]
    fn read(&self, out: &mut Vec<Seen>) -> std::io::Result<()> {
        use rustix::fs::inotify::{ReadFlags, Reader};
        let mut buf = [std::mem::MaybeUninit::<u8>::uninit(); 1024];
        let mut events = Reader::new(&self.fd, &mut buf);
        loop {
            match events.next() {
                Ok(e) => {
                    let flags = e.events();
                    if flags.contains(ReadFlags::QUEUE_OVERFLOW) {
                        out.push(Seen::Lost);
                    } else if flags.contains(ReadFlags::OPEN) {
                        out.push(Seen::Opened);
                    } else if flags.intersects(ReadFlags::CLOSE_WRITE | ReadFlags::CLOSE_NOWRITE) {
                        out.push(Seen::Closed);
                    }
                }
                Err(Errno::AGAIN) => return Ok(()),
                Err(Errno::INTR) => {}
                Err(e) => return Err(e.into()),
            }
        }
    }

    #[cfg(not(any(target_os = "linux", target_os = "android")))]
    fn read(&self, _out: &mut Vec<Seen>) -> std::io::Result<()> {
        Ok(())
    }
}

struct Worker {
    master: Option<OwnedFd>,
    /// The server's own descriptor of the slave; `None` only for a moment during a check, or
    /// after a reopen failed (see [`Worker::check_clients`]).
    slave: Option<OwnedFd>,
    path: CString,
    watch: Option<ClientWatch>,
    /// Files other than the server's open on the slave, as far as the events tell.
    clients: u64,
    /// A client's close came while the count said none was open (its open was merged).
    unmatched_close: bool,
    /// The server's own opens and closes of the slave still to be seen as events.
    own_opens: u64,
    own_closes: u64,
    seen: Vec<Seen>,
    bus: VirtualBus,
    faults: FaultInjector,
    config: ServeConfig,
    shared: Arc<Shared>,
    queue: VecDeque<Chunk>,
    wire_free_ns: u64,
}

const WRITE_TIMEOUT: Duration = Duration::from_millis(1);

/// What one wait on the master (and the watch) found.
struct Ready {
    master: PollFlags,
    watch: bool,
}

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
            if self.slave.is_none() {
                self.reopen_slave();
            }
            // Before any write: a client that has gone gets nothing more.
            self.track_clients()?;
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
            let ready = self.wait(timeout)?;
            if ready.master.contains(PollFlags::IN) {
                let Some(master) = self.master.as_ref() else {
                    return Ok(());
                };
                match rustix::io::read(master, &mut buf[..]) {
                    Ok(0) => {}
                    Ok(n) => {
                        let t = now_ns();
                        // A client's open comes before the bytes it writes: see it first.
                        self.track_clients()?;
                        let orphaned = self.orphaned();
                        self.on_bytes(t, &buf[..n], orphaned);
                        continue;
                    }
                    // EIO: no descriptor of the slave is left (handled below).
                    Err(Errno::AGAIN | Errno::INTR | Errno::IO) => {}
                    Err(e) => return Err(ServeError::Io(e.into())),
                }
            }
            if ready.watch {
                continue;
            }
            if ready.master.intersects(PollFlags::ERR | PollFlags::NVAL) {
                return Err(ServeError::Io(std::io::Error::other(
                    "polling the pty's master reported an error",
                )));
            }
            if ready.master.contains(PollFlags::HUP) {
                // Only while the server holds no slave descriptor and no client is connected:
                // the hang-up lasts, so poll would not wait.
                if !self.config.busy_poll {
                    std::thread::sleep(timeout);
                }
                continue;
            }
            if wait <= spin_ns && next_due.is_some() && !self.config.busy_poll {
                while now_ns() < deadline {
                    std::hint::spin_loop();
                }
            }
        }
        Ok(())
    }

    /// Wait up to `timeout` for bytes from the host (or a hang-up) and for client events.
    fn wait(&self, timeout: Duration) -> Result<Ready, ServeError> {
        let none = Ready {
            master: PollFlags::empty(),
            watch: false,
        };
        let Some(master) = self.master.as_ref() else {
            return Ok(none);
        };
        let ts = timespec(timeout);
        let result = match &self.watch {
            Some(w) => {
                let mut fds = [
                    PollFd::new(master, PollFlags::IN),
                    PollFd::new(&w.fd, PollFlags::IN),
                ];
                poll(&mut fds, Some(&ts)).map(|_| Ready {
                    master: fds[0].revents(),
                    watch: !fds[1].revents().is_empty(),
                })
            }
            None => {
                let mut fds = [PollFd::new(master, PollFlags::IN)];
                poll(&mut fds, Some(&ts)).map(|_| Ready {
                    master: fds[0].revents(),
                    watch: false,
                })
            }
        };
        match result {
            Ok(r) => Ok(r),
            Err(Errno::INTR) => Ok(none),
            Err(e) => Err(ServeError::Io(e.into())),
        }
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

    /// Read the client events queued so far and act on them; ask the kernel after a close.
    fn track_clients(&mut self) -> Result<(), ServeError> {
        // A check closes and reopens the slave: read its own two events at once, before a
        // client's open can be merged with the reopen's (a few rounds; the rest waits a loop).
        for _ in 0..4 {
            let mut events = std::mem::take(&mut self.seen);
            events.clear();
            if let Some(w) = &self.watch {
                w.read(&mut events)?;
            }
            let check = self.apply(&events);
            let none = events.is_empty();
            self.seen = events;
            if none || (!check && self.own_opens + self.own_closes == 0) {
                break;
            }
            if check {
                self.check_clients()?;
            }
        }
        Ok(())
    }

    /// Count `events` (skipping the server's own); returns whether the kernel should be asked
    /// who is left (a close, or lost events, with no client's open after it).
    fn apply(&mut self, events: &[Seen]) -> bool {
        let mut check = false;
        for (k, &event) in events.iter().enumerate() {
            match event {
                Seen::Opened if self.own_opens > 0 => self.own_opens -= 1,
                Seen::Closed if self.own_closes > 0 => self.own_closes -= 1,
                Seen::Opened => {
                    self.clients += 1;
                    self.counters().opens += 1;
                    check = false;
                }
                Seen::Closed => {
                    check = true;
                    if self.clients == 0 {
                        self.unmatched_close = true;
                    } else {
                        self.clients -= 1;
                        if self.clients == 0 {
                            // A client that opened since may have locked the port already.
                            let reopened = events[k + 1..].contains(&Seen::Opened);
                            self.hang_up(reopened);
                        }
                    }
                }
                Seen::Lost => check = true,
            }
        }
        check
    }

    /// Ask the kernel whether a client still holds the slave, and set the count by the answer:
    /// clear the exclusive flag, close the server's own descriptor, poll the master for a
    /// hang-up (there when no descriptor of the slave is left), reopen the path.
    fn check_clients(&mut self) -> Result<(), ServeError> {
        if self.watch.is_none() {
            return Ok(());
        }
        if let Some(slave) = self.slave.take() {
            // Without privileges the server could not reopen a path left locked.
            let _ = rustix::termios::ioctl_tiocnxcl(&slave);
            drop(slave);
            self.own_closes += 1;
        }
        let Some(master) = self.master.as_ref() else {
            return Ok(());
        };
        let mut fds = [PollFd::new(master, PollFlags::IN)];
        let hung_up = match poll(&mut fds, Some(&Timespec::default())) {
            Ok(_) => fds[0].revents().contains(PollFlags::HUP),
            Err(Errno::INTR) => false,
            Err(e) => return Err(ServeError::Io(e.into())),
        };
        self.reopen_slave();
        if hung_up {
            if self.clients > 0 || self.unmatched_close {
                self.clients = 0;
                self.hang_up(false);
            }
        } else if self.clients == 0 {
            // A client whose open was merged into another event.
            self.clients = 1;
            self.counters().opens += 1;
        }
        Ok(())
    }

    /// Get the server's slave descriptor back. This fails only if a client opened the path and
    /// locked it meanwhile and the server has no privileges; it is tried again every loop.
    fn reopen_slave(&mut self) {
        if let Ok(fd) = open_slave(&self.path) {
            self.slave = Some(fd);
            if self.watch.is_some() {
                self.own_opens += 1;
            }
        }
    }

    /// Whether bytes read now were written by no client that is still there: the events say
    /// none is connected and the kernel agrees (a client whose open went unseen is found here).
    fn orphaned(&mut self) -> bool {
        if self.watch.is_none() || self.clients > 0 {
            return false;
        }
        // On an error, serve the bytes (a failing check does not drop a client's replies).
        let orphaned = self.check_clients().is_ok() && self.clients == 0;
        // Its own events, at once (see `track_clients`); bytes read later are decided anew.
        if self.track_clients().is_err() {
            return false;
        }
        orphaned
    }

    /// The last client has gone: drop the replies queued for it and the bytes it did not read,
    /// and clear the exclusive flag, unless a newer client may have opened the port (`reopened`):
    /// then the flag may be the new client's.
    fn hang_up(&mut self, reopened: bool) {
        self.unmatched_close = false;
        let queued: usize = self.queue.iter().map(|c| c.bytes.len() - c.offset).sum();
        self.queue.clear();
        let mut unread = 0;
        if let Some(slave) = &self.slave {
            // Read out what it did not read (a non-blocking read of a tty first waits for the
            // bytes the kernel is still moving to it), then flush whatever is left. These act on
            // the server's own open descriptor of a tty and do not fail.
            unread = read_out(slave);
            let _ = rustix::termios::tcflush(slave, QueueSelector::IFlush);
            if !reopened {
                let _ = rustix::termios::ioctl_tiocnxcl(slave);
            }
        }
        let mut c = self.counters();
        c.hangups += 1;
        c.bytes_discarded += queued as u64 + unread;
    }

    /// Feed `bytes` to the bus; queue the replies, or discard them if no client is there
    /// (`orphaned`).
    fn on_bytes(&mut self, t_ns: u64, bytes: &[u8], orphaned: bool) {
        let before = self.bus.requests_seen();
        let replies = self.bus.receive(t_ns, bytes);
        let requests = self.bus.requests_seen();
        {
            let mut c = self.counters();
            c.bytes_in += bytes.len() as u64;
            c.requests = requests;
            c.collisions = self.bus.collisions();
            if orphaned {
                // In the same update, so that the counters never show the request without it.
                c.bytes_discarded += replies.iter().map(|r| r.bytes.len() as u64).sum::<u64>();
            }
        }
        // A disconnect due at this request happens before its reply leaves.
        if self
            .faults
            .should_disconnect(requests, requests - before, Duration::from_nanos(t_ns))
        {
            self.disconnect();
            return;
        }
        if orphaned {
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
        let Some(master) = self.master.as_ref() else {
            return Ok(());
        };
        while let Some(front) = self.queue.front_mut() {
            if front.due_ns > now {
                break;
            }
            let late = u64::try_from(epoch.elapsed().as_nanos())
                .unwrap_or(u64::MAX)
                .saturating_sub(front.due_ns);
            match write_within(master, &front.bytes[front.offset..], WRITE_TIMEOUT) {
                Ok(Some(n)) => {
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
                Ok(None) => {
                    lock(&self.shared.counters).bytes_lost +=
                        (front.bytes.len() - front.offset) as u64;
                }
                Err(e) => return Err(ServeError::Io(e)),
            }
            self.queue.pop_front();
        }
        Ok(())
    }
}

/// Read a non-blocking descriptor until nothing is left; returns the number of bytes read.
fn read_out(fd: &OwnedFd) -> u64 {
    let mut buf = [0u8; 4096];
    let mut total = 0;
    loop {
        match rustix::io::read(fd, &mut buf[..]) {
            Ok(0) => return total,
            Ok(n) => total += n as u64,
            Err(Errno::INTR) => {}
            // AGAIN: all read; IO: no descriptor of the other side is left.
            Err(_) => return total,
        }
    }
}

/// Write what fits of `bytes` to the (non-blocking) master, waiting up to `timeout` for room;
/// `None` if there was none.
fn write_within(
    master: &OwnedFd,
    bytes: &[u8],
    timeout: Duration,
) -> std::io::Result<Option<usize>> {
    let deadline = Instant::now() + timeout;
    loop {
        match rustix::io::write(master, bytes) {
            Ok(n) => return Ok(Some(n)),
            Err(Errno::INTR) => {}
            Err(Errno::AGAIN) => {
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    return Ok(None);
                }
                let mut fds = [PollFd::new(master, PollFlags::OUT)];
                match poll(&mut fds, Some(&timespec(left))) {
                    Ok(_) | Err(Errno::INTR) => {}
                    Err(e) => return Err(e.into()),
                }
            }
            Err(e) => return Err(e.into()),
        }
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
