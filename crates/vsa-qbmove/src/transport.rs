//! Transport and bus (feature `std`): request/response over a serial line, with deadlines,
//! explicit retries and statistics.
//!
//! # Layers
//! - [`Transport`]: the byte pipe (discard stale input, write one frame, read until a
//!   deadline) **and its clock**: each transport says what its time is ([`Transport::Instant`],
//!   [`Transport::now`], [`Transport::make_deadline`], [`Transport::wait_until`]) and what its
//!   errors are ([`Transport::Error`], [`Transport::is_timeout_error`],
//!   [`Transport::error_kind`]); dynamixel2-rs' `SerialPort` is the model.
//!   - [`SerialTransport`] implements it over any `serialport::SerialPort` (a USB-serial
//!     adapter, a pseudo-terminal): wall-clock time ([`std::time::Instant`]), `io::Error`.
//!   - `vsa_sim::qbmove::VirtualTransport` implements it over the sans-io virtual firmware in
//!     the same process: **virtual** time that only moves when the driver waits, so a request,
//!     a timeout or a control loop over it is deterministic and runs faster than real time.
//! - [`Bus`]: one request at a time to one cube on a multi-drop line. For every request it
//!   1. throws away stale input (a late reply to an earlier request must not be taken for this
//!      one; qbAPI does the same),
//!   2. writes the frame in **one** write (a truncated frame swallows the start of the next on
//!      the firmware),
//!   3. reads with the codec's [`Decoder`] until a frame that [`Reply::parse`] accepts or the
//!      deadline: frames from another ID, for another command or of the wrong size are skipped
//!      and counted, frames with a bad checksum or a LEN outside 2..=128 (a "frame longer than
//!      128") are dropped and counted, and the bus keeps reading until the deadline,
//!   4. on failure, retries up to [`BusConfig::max_repeats`] times — only requests without side
//!      effects (getters, ping, GET_INFO, GET_PARAM_LIST); never ACK-type commands (store,
//!      calibrate, set zeros).
//!
//!   Every exchange yields [`RequestStats`] (attempts, retries, skipped frames, bad checksums,
//!   elapsed time); the bus keeps the last one ([`Bus::last_request`]) and running totals
//!   ([`Bus::stats`]). Errors carry the stats of the failed exchange. Retries are never silent.
//!
//! # Time
//! Every deadline, every elapsed time in [`RequestStats`] and every pause of the driver
//! ([`Bus::wait`]: the polls of `Device::wait_activation`, the settling of `Device::set_zeros`)
//! is on the transport's clock, and so is the [`vsa_core::hal::Clock`] of
//! [`QbmoveBus`](crate::actuator::QbmoveBus). Over a [`SerialTransport`] that is the monotonic
//! wall clock and waiting sleeps; over a virtual transport waiting advances the virtual clock
//! (and the simulated cubes with it). A transport's errors reach the driver once, as
//! [`Error::Io`] with the transport's error kept as its source and its
//! [`kind`](vsa_core::hal::ErrorKind) from [`Transport::error_kind`].
//!
//! # Deadlines
//! [`BusConfig::reply_timeout`] (default 4 ms, qbAPI's `READ_TIMEOUT`) is the deadline of each
//! attempt, counted from the end of the write. A fast loop sets it from its period
//! ([`crate::actuator::QbmoveBus::fit_to_period`]). Before giving up, the bus makes one last
//! read that does not wait, so a reply that arrived while the calling thread was descheduled
//! past its deadline is taken, not counted as a timeout. ACK-type commands wait up to
//! [`BusConfig::ack_timeout`] (EEPROM writes take up to a second; qbAPI sleeps 1 s before it
//! reads). Unframed or mis-framed long replies (GET_INFO's ASCII text, GET_PARAM_LIST's 1151-byte
//! body whose LEN byte is wrong) are read until the line goes quiet: the first byte must come
//! within [`BusConfig::long_first_byte_timeout`], then reading stops after
//! [`BusConfig::quiet_gap`] without bytes (qbAPI waits 200 ms, then polls every 50 ms).
//!
//! # USB-serial latency (Linux)
//! A USB-serial adapter holds received bytes until its buffer fills or its *latency timer*
//! expires, so every reply costs at least that long. FTDI chips (the qbmove's) default to
//! **16 ms**, which limits a request/response loop to about 60 requests per second; set it to
//! **1 ms** (the minimum):
//!
//! ```text
//! echo 1 | sudo tee /sys/bus/usb-serial/devices/ttyUSB0/latency_timer
//! # or: sudo setserial /dev/ttyUSB0 low_latency
//! # permanently, a udev rule (/etc/udev/rules.d/99-ftdi-latency.rules):
//! # ACTION=="add", SUBSYSTEM=="usb-serial", DRIVER=="ftdi_sio", ATTR{latency_timer}="1"
//! ```
//!
//! [`Bus::open`] reads the timer from `/sys/class/tty/<tty>/device/latency_timer` when it exists
//! ([`Bus::latency_timer_ms`], also in [`list_ports`]); pseudo-terminals and adapters without
//! one report `None`.

use std::io;
use std::path::Path;
use std::time::{Duration, Instant};

use serialport::SerialPort;
use vsa_core::hal::ErrorKind;

use crate::codec::{
    self, BAUD_DIVIDER_2M, BAUD_DIVIDER_460K8, BROADCAST_ID, DecodeError, Decoder, Firmware,
    MAX_FRAME, Reply, ReplyError, ReplyKind, Request, cmd,
};
use crate::error::{Command, Error, ReplyProblem, io_kind, open_kind};

/// A point in a [`Transport`]'s time: [`std::time::Instant`] for a real port, a virtual
/// instant for a simulated one. Ordered; durations between two of them saturate at zero.
pub trait TransportInstant: Copy + Ord + core::fmt::Debug {
    /// `self + d` (saturating at the latest representable instant).
    fn after(self, d: Duration) -> Self;
    /// `self − earlier`, or zero if `earlier` is later.
    fn saturating_since(self, earlier: Self) -> Duration;
}

impl TransportInstant for Instant {
    fn after(self, d: Duration) -> Self {
        // `Instant + Duration` panics on overflow; a deadline that far out is "never".
        self.checked_add(d)
            .or_else(|| self.checked_add(Duration::from_secs(86_400 * 365)))
            .unwrap_or(self)
    }
    fn saturating_since(self, earlier: Self) -> Duration {
        self.saturating_duration_since(earlier)
    }
}

/// The byte pipe under a [`Bus`], with its own clock and error type (dynamixel2-rs style: the
/// bus makes the deadlines on the transport's clock, the transport only waits for bytes until
/// one). See the [module docs](self#time).
pub trait Transport {
    /// What reading, writing or configuring the port fails with. The bus keeps it as the
    /// source of [`Error::Io`].
    type Error: std::error::Error + Send + Sync + 'static;
    /// A point in this transport's time.
    type Instant: TransportInstant;

    /// Now, on this transport's clock.
    fn now(&self) -> Self::Instant;
    /// The instant `timeout` from now.
    fn make_deadline(&self, timeout: Duration) -> Self::Instant {
        self.now().after(timeout)
    }
    /// Return at `deadline` (or, on a real clock, as soon as possible after it); a deadline in
    /// the past returns at once. A real port sleeps; a virtual one advances its clock.
    fn wait_until(&mut self, deadline: Self::Instant);
    /// Whether `error` only says that a read's deadline passed (the bus then treats it as "no
    /// bytes", like `Ok(0)`).
    fn is_timeout_error(error: &Self::Error) -> bool;
    /// How the driver classifies `error` ([`vsa_core::hal::Error::kind`] of [`Error::Io`]).
    /// Default: [`ErrorKind::Timeout`] for timeout errors, else [`ErrorKind::Other`].
    fn error_kind(error: &Self::Error) -> ErrorKind {
        if Self::is_timeout_error(error) {
            ErrorKind::Timeout
        } else {
            ErrorKind::Other
        }
    }

    /// Throw away whatever is waiting in the input; returns how many bytes were dropped (as far
    /// as the transport can tell).
    fn discard_input(&mut self) -> Result<usize, Self::Error>;
    /// Write one whole frame (one write call where the platform allows).
    fn write_frame(&mut self, frame: &[u8]) -> Result<(), Self::Error>;
    /// Read what is available into `buf`, waiting at most until `deadline`; `Ok(0)` when the
    /// deadline passed with nothing to read. Called past the deadline, it should still return
    /// bytes already received (without waiting): the bus makes one such call before it gives
    /// up, so a reply that arrived while the caller was descheduled is not lost.
    fn read_until(&mut self, buf: &mut [u8], deadline: Self::Instant)
    -> Result<usize, Self::Error>;
    /// Change the host side's baud rate (after the cubes were told with `SET_BAUDRATE`).
    fn set_baud_rate(&mut self, baud: u32) -> Result<(), Self::Error>;
}

macro_rules! forward_transport {
    ($($t:tt)*) => {
        $($t)* {
            type Error = T::Error;
            type Instant = T::Instant;
            fn now(&self) -> Self::Instant {
                (**self).now()
            }
            fn make_deadline(&self, timeout: Duration) -> Self::Instant {
                (**self).make_deadline(timeout)
            }
            fn wait_until(&mut self, deadline: Self::Instant) {
                (**self).wait_until(deadline)
            }
            fn is_timeout_error(error: &Self::Error) -> bool {
                T::is_timeout_error(error)
            }
            fn error_kind(error: &Self::Error) -> ErrorKind {
                T::error_kind(error)
            }
            fn discard_input(&mut self) -> Result<usize, Self::Error> {
                (**self).discard_input()
            }
            fn write_frame(&mut self, frame: &[u8]) -> Result<(), Self::Error> {
                (**self).write_frame(frame)
            }
            fn read_until(
                &mut self,
                buf: &mut [u8],
                deadline: Self::Instant,
            ) -> Result<usize, Self::Error> {
                (**self).read_until(buf, deadline)
            }
            fn set_baud_rate(&mut self, baud: u32) -> Result<(), Self::Error> {
                (**self).set_baud_rate(baud)
            }
        }
    };
}

forward_transport!(impl<T: Transport + ?Sized> Transport for Box<T>);
// A bus over `&mut transport` leaves the transport with the caller (tests inspect a virtual
// transport after the bus that used it is gone).
forward_transport!(impl<T: Transport + ?Sized> Transport for &mut T);

/// The two rates the qbmove firmware supports (fact sheet §1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BaudRate {
    /// 2 000 000 baud, the default.
    #[default]
    B2000000,
    /// 460 800 baud.
    B460800,
}

impl BaudRate {
    /// Bits per second.
    pub const fn bits_per_sec(self) -> u32 {
        match self {
            BaudRate::B2000000 => 2_000_000,
            BaudRate::B460800 => 460_800,
        }
    }
    /// The `CMD_SET_BAUDRATE` divider byte.
    pub const fn divider(self) -> u8 {
        match self {
            BaudRate::B2000000 => BAUD_DIVIDER_2M,
            BaudRate::B460800 => BAUD_DIVIDER_460K8,
        }
    }
}

/// [`Transport`] over a `serialport` port (a USB-serial adapter, a pseudo-terminal, ...).
pub struct SerialTransport {
    port: Box<dyn SerialPort>,
    write_timeout: Duration,
}

impl core::fmt::Debug for SerialTransport {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SerialTransport")
            .field("name", &self.port.name())
            .finish()
    }
}

impl SerialTransport {
    /// Wrap an open port (e.g. `Box::new(tty)` for a `serialport::TTYPort`).
    pub fn new(port: Box<dyn SerialPort>) -> Self {
        Self {
            port,
            write_timeout: Duration::from_millis(100),
        }
    }
    /// The port.
    pub fn port(&self) -> &dyn SerialPort {
        &*self.port
    }
    /// The port's name (its path), if known.
    pub fn name(&self) -> Option<String> {
        self.port.name()
    }
}

impl Transport for SerialTransport {
    type Error = io::Error;
    type Instant = Instant;

    fn now(&self) -> Instant {
        Instant::now()
    }

    /// Sleep until 100 µs before the deadline, then spin (yielding) to it.
    fn wait_until(&mut self, deadline: Instant) {
        loop {
            let now = Instant::now();
            if now >= deadline {
                return;
            }
            let left = deadline - now;
            if left > Duration::from_micros(200) {
                std::thread::sleep(left - Duration::from_micros(100));
            } else {
                std::thread::yield_now();
            }
        }
    }

    /// `TimedOut` (which [`read_until`](Transport::read_until) already turns into `Ok(0)`).
    fn is_timeout_error(error: &io::Error) -> bool {
        error.kind() == io::ErrorKind::TimedOut
    }

    /// Timeouts, hang-ups (the adapter unplugged, the pty closed) and the rest.
    fn error_kind(error: &io::Error) -> ErrorKind {
        io_kind(error)
    }

    fn discard_input(&mut self) -> io::Result<usize> {
        let waiting = self.port.bytes_to_read().map_err(io::Error::from)?;
        if waiting > 0 {
            self.port
                .clear(serialport::ClearBuffer::Input)
                .map_err(io::Error::from)?;
        }
        Ok(waiting as usize)
    }

    fn write_frame(&mut self, frame: &[u8]) -> io::Result<()> {
        self.port
            .set_timeout(self.write_timeout)
            .map_err(io::Error::from)?;
        // A frame is at most 132 bytes: a tty write of that size is not split by the kernel,
        // so `write_all` is one write(2) in practice.
        io::Write::write_all(&mut self.port, frame)
    }

    fn read_until(&mut self, buf: &mut [u8], deadline: Instant) -> io::Result<usize> {
        loop {
            // Past the deadline, one non-blocking read still collects bytes that arrived in
            // time while this thread was not running (a preempted control loop must not turn
            // a reply already in the buffer into a timeout).
            let wait = deadline.saturating_duration_since(Instant::now());
            self.port.set_timeout(wait).map_err(io::Error::from)?;
            match io::Read::read(&mut self.port, buf) {
                Ok(n) => return Ok(n),
                Err(e) if e.kind() == io::ErrorKind::TimedOut => return Ok(0),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            }
        }
    }

    fn set_baud_rate(&mut self, baud: u32) -> io::Result<()> {
        self.port.set_baud_rate(baud).map_err(io::Error::from)
    }
}

/// Timing and retry settings of a [`Bus`]. See the [module docs](self).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BusConfig {
    /// Deadline of each attempt of a framed request, from the end of the write (default 4 ms,
    /// qbAPI's). On a pseudo-terminal under load allow more.
    pub reply_timeout: Duration,
    /// Deadline of ACK-type commands (store, restore, init, set zeros, calibrate): default 2 s.
    pub ack_timeout: Duration,
    /// Extra attempts after a failed one, for requests without side effects (default 0: one
    /// attempt, like qbAPI, so that a loop's timing is predictable; V7 uses 2).
    pub max_repeats: u32,
    /// Long replies (GET_INFO, GET_PARAM_LIST): the first byte must arrive within this
    /// (default 500 ms).
    pub long_first_byte_timeout: Duration,
    /// Long replies end after this long without a byte (default 50 ms, qbAPI's poll period).
    pub quiet_gap: Duration,
    /// Long replies are cut at this many bytes (default 8192; GET_INFO is about 1.1 kB).
    pub long_max_bytes: usize,
    /// Deadline of each ping while scanning (default 5 ms, V7's).
    pub scan_timeout: Duration,
    /// Extra pings per ID while scanning (default 1).
    pub scan_repeats: u32,
}

impl Default for BusConfig {
    fn default() -> Self {
        Self {
            reply_timeout: Duration::from_millis(4),
            ack_timeout: Duration::from_secs(2),
            max_repeats: 0,
            long_first_byte_timeout: Duration::from_millis(500),
            quiet_gap: Duration::from_millis(50),
            long_max_bytes: 8192,
            scan_timeout: Duration::from_millis(5),
            scan_repeats: 1,
        }
    }
}

/// What happened on the wire during one request (all attempts).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RequestStats {
    /// Device ID.
    pub id: u8,
    /// Command byte.
    pub command: u8,
    /// Times the frame was written (1 + retries).
    pub attempts: u32,
    /// Attempts after the first.
    pub retries: u32,
    /// Valid frames that were not the reply (another ID, another command, wrong size).
    pub skipped_frames: u32,
    /// Frames dropped for a bad checksum.
    pub bad_checksums: u32,
    /// Frames dropped for a LEN outside 2..=128.
    pub bad_lengths: u32,
    /// Stale bytes thrown away before writing.
    pub stale_bytes: u32,
    /// Bytes written.
    pub bytes_written: u32,
    /// Bytes read.
    pub bytes_read: u32,
    /// From the first write to the reply (or to giving up).
    pub elapsed: Duration,
}

/// Running totals over every request of a [`Bus`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Requests made (including those without a reply).
    pub requests: u64,
    /// Requests that failed (timeout, bad reply, ACK_ERROR).
    pub failures: u64,
    /// Of which timeouts.
    pub timeouts: u64,
    /// Retries made.
    pub retries: u64,
    /// Frames skipped (another ID, command or size).
    pub skipped_frames: u64,
    /// Frames with a bad checksum.
    pub bad_checksums: u64,
    /// Frames with a LEN outside 2..=128.
    pub bad_lengths: u64,
    /// Stale bytes thrown away.
    pub stale_bytes: u64,
    /// Longest request/reply exchange.
    pub max_elapsed: Duration,
    /// Sum of all exchanges' time (for a mean with `requests`).
    pub total_elapsed: Duration,
}

impl BusStats {
    fn add(&mut self, s: &RequestStats, failed: bool, timeout: bool) {
        self.requests += 1;
        self.failures += u64::from(failed);
        self.timeouts += u64::from(timeout);
        self.retries += u64::from(s.retries);
        self.skipped_frames += u64::from(s.skipped_frames);
        self.bad_checksums += u64::from(s.bad_checksums);
        self.bad_lengths += u64::from(s.bad_lengths);
        self.stale_bytes += u64::from(s.stale_bytes);
        self.max_elapsed = self.max_elapsed.max(s.elapsed);
        self.total_elapsed += s.elapsed;
    }
}

/// Request/response on a qbmove bus. See the [module docs](self).
#[derive(Debug)]
pub struct Bus<T: Transport> {
    transport: T,
    config: BusConfig,
    stats: BusStats,
    last: Option<RequestStats>,
    decoder: Decoder,
    port_name: Option<String>,
    latency_timer_ms: Option<u32>,
}

/// How one attempt ended.
enum Attempt<R> {
    Done(R),
    Failed(Option<ReplyProblem>),
}

impl Bus<SerialTransport> {
    /// Open a serial port at `baud`, 8N1, no flow control, exclusively, and read the
    /// USB-serial latency timer if there is one (see the [module docs](self)).
    pub fn open(path: &str, baud: BaudRate) -> Result<Self, Error> {
        Self::open_with(path, baud, BusConfig::default())
    }

    /// [`open`](Self::open) with a configuration.
    pub fn open_with(path: &str, baud: BaudRate, config: BusConfig) -> Result<Self, Error> {
        let port = serialport::new(path, baud.bits_per_sec())
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .exclusive(true)
            .timeout(config.reply_timeout)
            .open()
            .map_err(|source| Error::Open {
                path: path.to_owned(),
                kind: open_kind(&source),
                source,
            })?;
        let mut bus = Bus::with_config(SerialTransport::new(port), config);
        bus.port_name = Some(path.to_owned());
        bus.latency_timer_ms = latency_timer_ms(path);
        Ok(bus)
    }
}

impl<T: Transport> Bus<T> {
    /// A bus over `transport` with the default [`BusConfig`].
    pub fn new(transport: T) -> Self {
        Self::with_config(transport, BusConfig::default())
    }

    /// A bus over `transport`.
    pub fn with_config(transport: T, config: BusConfig) -> Self {
        Self {
            transport,
            config,
            stats: BusStats::default(),
            last: None,
            decoder: Decoder::new(),
            port_name: None,
            latency_timer_ms: None,
        }
    }

    /// The settings.
    pub fn config(&self) -> &BusConfig {
        &self.config
    }
    /// The settings, to change.
    pub fn config_mut(&mut self) -> &mut BusConfig {
        &mut self.config
    }
    /// Set the per-attempt deadline of framed requests.
    pub fn set_reply_timeout(&mut self, timeout: Duration) {
        self.config.reply_timeout = timeout;
    }
    /// Set the number of extra attempts for requests without side effects.
    pub fn set_max_repeats(&mut self, max_repeats: u32) {
        self.config.max_repeats = max_repeats;
    }
    /// Running totals.
    pub fn stats(&self) -> &BusStats {
        &self.stats
    }
    /// Reset the running totals.
    pub fn reset_stats(&mut self) {
        self.stats = BusStats::default();
    }
    /// The statistics of the last request, failed or not.
    pub fn last_request(&self) -> Option<&RequestStats> {
        self.last.as_ref()
    }
    /// The path the bus was opened with, if opened by path.
    pub fn port_name(&self) -> Option<&str> {
        self.port_name.as_deref()
    }
    /// The USB-serial adapter's latency timer (ms) read when the port was opened, if the
    /// adapter has one (FTDI: 16 by default, 1 at best). See the [module docs](self).
    pub fn latency_timer_ms(&self) -> Option<u32> {
        self.latency_timer_ms
    }
    /// The transport.
    pub fn transport(&self) -> &T {
        &self.transport
    }
    /// The transport, mutably.
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }
    /// Give the transport back.
    pub fn into_transport(self) -> T {
        self.transport
    }

    /// Switch the host side to `baud` (after telling every cube with `SET_BAUDRATE`, e.g. with
    /// [`crate::device::Device::set_baud_rate`] on ID 0).
    pub fn set_host_baud_rate(&mut self, baud: BaudRate) -> Result<(), Error> {
        self.transport
            .set_baud_rate(baud.bits_per_sec())
            .map_err(|e| Error::io::<T>("changing the baud rate", e))
    }

    /// Now, on the transport's clock (see the [module docs](self#time)).
    pub fn now(&self) -> T::Instant {
        self.transport.now()
    }

    /// Pause for `d` on the transport's clock: a real port sleeps, a virtual one advances its
    /// clock (and its simulated cubes). The driver's own pauses (activation polls, zeroing)
    /// go through here.
    pub fn wait(&mut self, d: Duration) {
        let deadline = self.transport.make_deadline(d);
        self.transport.wait_until(deadline);
    }

    /// End an exchange that started at `start`: its time into `stats`, `stats` into the totals
    /// and [`Bus::last_request`].
    fn record(&mut self, stats: &mut RequestStats, start: T::Instant, failed: bool, timeout: bool) {
        stats.elapsed = self.transport.now().saturating_since(start);
        self.stats.add(stats, failed, timeout);
        self.last = Some(*stats);
    }

    /// Start an exchange: the request's frame (and its length), the start time, empty stats.
    fn begin(
        &self,
        id: u8,
        request: &Request<'_>,
    ) -> Result<([u8; MAX_FRAME], usize, T::Instant, RequestStats), Error> {
        let mut frame = [0u8; MAX_FRAME];
        // The only encode failure is a payload over 126 bytes, which no request the driver
        // builds has; report it as a bad ID/command combination rather than panic.
        let n = request.encode(id, &mut frame).map_err(|_| Error::BadId {
            id,
            command: Command(request.command()),
            reason: "the request does not fit one frame",
        })?;
        let stats = RequestStats {
            id,
            command: request.command(),
            ..RequestStats::default()
        };
        Ok((frame, n, self.transport.now(), stats))
    }

    /// A request every cube would answer at once cannot be read back.
    fn refuse_broadcast(id: u8, command: Command) -> Result<(), Error> {
        if id == BROADCAST_ID {
            return Err(Error::BadId {
                id,
                command,
                reason: "every cube would answer a broadcast at once",
            });
        }
        Ok(())
    }

    fn write_attempt(&mut self, frame: &[u8], stats: &mut RequestStats) -> Result<(), Error> {
        let stale = self
            .transport
            .discard_input()
            .map_err(|e| Error::io::<T>("discarding stale input", e))?;
        stats.stale_bytes += stale as u32;
        self.decoder.reset();
        self.transport
            .write_frame(frame)
            .map_err(|e| Error::io::<T>("writing a frame", e))?;
        stats.attempts += 1;
        stats.bytes_written += frame.len() as u32;
        Ok(())
    }

    /// Send a request that has no reply (set inputs, activate, watchdog, ...). Stale input is
    /// flushed first; nothing is read.
    pub fn send(&mut self, id: u8, request: &Request<'_>) -> Result<RequestStats, Error> {
        let (frame, n, start, mut stats) = self.begin(id, request)?;
        let r = self.write_attempt(&frame[..n], &mut stats);
        self.record(&mut stats, start, r.is_err(), false);
        r.map(|()| stats)
    }

    /// Send a request with a framed reply (a getter, ping, or an ACK-type command) and wait for
    /// its reply. `firmware` decides the sign of GET_INPUTS. An ACK_ERROR reply is
    /// [`Error::Nack`]. See the [module docs](self) for deadlines and retries.
    pub fn request(
        &mut self,
        id: u8,
        request: &Request<'_>,
        firmware: Firmware,
    ) -> Result<(Reply, RequestStats), Error> {
        let kind = request.reply_kind();
        let command = Command(request.command());
        match kind {
            ReplyKind::Frame | ReplyKind::Ack => {}
            ReplyKind::None => {
                return Err(Error::BadId {
                    id,
                    command,
                    reason: "the command has no reply; use Bus::send",
                });
            }
            ReplyKind::Text | ReplyKind::LongFrame => {
                return Err(Error::BadId {
                    id,
                    command,
                    reason: "the reply is a long one; use Bus::request_info or request_param_list",
                });
            }
        }
        Self::refuse_broadcast(id, command)?;
        let (timeout, repeats) = match kind {
            ReplyKind::Ack => (self.config.ack_timeout, 0),
            _ => (self.config.reply_timeout, self.config.max_repeats),
        };
        self.framed(id, request, firmware, timeout, repeats)
    }

    fn framed(
        &mut self,
        id: u8,
        request: &Request<'_>,
        firmware: Firmware,
        timeout: Duration,
        repeats: u32,
    ) -> Result<(Reply, RequestStats), Error> {
        let command = Command(request.command());
        let (frame, n, start, mut stats) = self.begin(id, request)?;
        let mut problem = None;
        for attempt in 0..=repeats {
            if attempt > 0 {
                stats.retries += 1;
            }
            if let Err(e) = self.write_attempt(&frame[..n], &mut stats) {
                self.record(&mut stats, start, true, false);
                return Err(e);
            }
            let deadline = self.transport.make_deadline(timeout);
            match self.read_frame(id, request, firmware, deadline, &mut stats) {
                Err(e) => {
                    self.record(&mut stats, start, true, false);
                    return Err(e);
                }
                Ok(Attempt::Done(reply)) => {
                    let nack = reply == Reply::Ack(false);
                    self.record(&mut stats, start, nack, false);
                    if nack {
                        return Err(Error::Nack { id, command });
                    }
                    return Ok((reply, stats));
                }
                Ok(Attempt::Failed(p)) => {
                    if p.is_some() {
                        problem = p;
                    }
                }
            }
        }
        Err(self.give_up(id, command, timeout, problem, stats, start))
    }

    /// Every attempt failed: a timeout if nothing usable arrived, else the last problem seen.
    /// Records the exchange in the bus statistics.
    fn give_up(
        &mut self,
        id: u8,
        command: Command,
        timeout: Duration,
        problem: Option<ReplyProblem>,
        mut stats: RequestStats,
        start: T::Instant,
    ) -> Error {
        self.record(&mut stats, start, true, problem.is_none());
        match problem {
            None => Error::Timeout {
                id,
                command,
                timeout,
                stats,
            },
            Some(problem) => Error::BadReply {
                id,
                command,
                problem,
                stats,
            },
        }
    }

    /// One read until `deadline`; a timeout error of the transport is "no bytes".
    fn read_some(
        &mut self,
        buf: &mut [u8],
        deadline: T::Instant,
        op: &'static str,
    ) -> Result<usize, Error> {
        match self.transport.read_until(buf, deadline) {
            Ok(n) => Ok(n),
            Err(e) if T::is_timeout_error(&e) => Ok(0),
            Err(e) => Err(Error::io::<T>(op, e)),
        }
    }

    fn read_frame(
        &mut self,
        id: u8,
        request: &Request<'_>,
        firmware: Firmware,
        deadline: T::Instant,
        stats: &mut RequestStats,
    ) -> Result<Attempt<Reply>, Error> {
        let mut buf = [0u8; 256];
        let mut problem = None;
        loop {
            // A read that starts past the deadline is the last one (the transport still hands
            // over bytes that arrived in time; a flood of bytes cannot keep us here).
            let last = self.transport.now() >= deadline;
            let n = self.read_some(&mut buf, deadline, "reading a reply")?;
            if n == 0 {
                return Ok(Attempt::Failed(problem));
            }
            stats.bytes_read += n as u32;
            let mut rest = &buf[..n];
            while !rest.is_empty() {
                let (used, event) = self.decoder.push_slice(rest);
                rest = &rest[used..];
                match event {
                    None => {}
                    Some(Err(DecodeError::BadChecksum {
                        received, computed, ..
                    })) => {
                        stats.bad_checksums += 1;
                        problem = Some(ReplyProblem::BadChecksum { received, computed });
                    }
                    Some(Err(DecodeError::BadLength { len })) => {
                        stats.bad_lengths += 1;
                        problem = Some(ReplyProblem::BadLength { len });
                    }
                    Some(Ok(frame)) => match Reply::parse(request, id, &frame, firmware) {
                        Ok(reply) => return Ok(Attempt::Done(reply)),
                        Err(e) => {
                            stats.skipped_frames += 1;
                            problem = Some(match e {
                                ReplyError::WrongId { got, .. } => ReplyProblem::WrongId { got },
                                ReplyError::WrongCommand { got, .. } => {
                                    ReplyProblem::WrongCommand { got }
                                }
                                ReplyError::WrongLength { expected, got, .. } => {
                                    ReplyProblem::WrongLength { expected, got }
                                }
                                ReplyError::NoFramedReply { command } => {
                                    ReplyProblem::WrongCommand { got: command }
                                }
                            });
                        }
                    },
                }
            }
            if last {
                return Ok(Attempt::Failed(problem));
            }
        }
    }

    /// Ping `id`.
    pub fn ping(&mut self, id: u8) -> Result<RequestStats, Error> {
        self.request(id, &Request::Ping, Firmware::default())
            .map(|(_, s)| s)
    }

    /// Ping every ID of `ids` (e.g. `1..=254`) with [`BusConfig::scan_timeout`] and
    /// [`BusConfig::scan_repeats`]; returns the IDs that answered. ID 0 (broadcast) is
    /// skipped. An I/O error (port gone) ends the scan with that error.
    pub fn scan(&mut self, ids: impl IntoIterator<Item = u8>) -> Result<Vec<u8>, Error> {
        let mut found = Vec::new();
        for id in ids {
            if id == BROADCAST_ID {
                continue;
            }
            match self.framed(
                id,
                &Request::Ping,
                Firmware::default(),
                self.config.scan_timeout,
                self.config.scan_repeats,
            ) {
                Ok(_) => found.push(id),
                Err(Error::Timeout { .. } | Error::BadReply { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        Ok(found)
    }

    /// GET_INFO (type `info_type`, 0 = all): the unframed ASCII text, read until the line goes
    /// quiet. Retried like a getter.
    pub fn request_info(
        &mut self,
        id: u8,
        info_type: u16,
    ) -> Result<(String, RequestStats), Error> {
        let request = Request::GetInfo(info_type);
        let (bytes, stats) = self.long(id, &request, |_| None)?;
        Ok((String::from_utf8_lossy(&bytes).into_owned(), stats))
    }

    /// GET_PARAM_LIST (index 0): the reply *body* (from the `0x0C` echo to the checksum),
    /// checked. Its LEN byte is wrong (1151 mod 256), so the reply is read until the body is
    /// complete (`50·n + 501` bytes for `n` slots, checksum valid) or the line goes quiet.
    /// Parse it with [`crate::params::ParamList::parse`].
    pub fn request_param_list(&mut self, id: u8) -> Result<(Vec<u8>, RequestStats), Error> {
        let (bytes, stats) = self.long(id, &Request::GetParamList, |b| {
            param_body(b, id).map(|r| r.map(|_| ()))
        })?;
        match param_body(&bytes, id) {
            Some(Ok(range)) => Ok((bytes[range].to_vec(), stats)),
            // `long` only returns bytes that passed the check.
            _ => Err(Error::BadReply {
                id,
                command: Command(cmd::GET_PARAM_LIST),
                problem: ReplyProblem::NoHeader { bytes: bytes.len() },
                stats,
            }),
        }
    }

    /// Write `request`, then read until quiet (or until `complete` says the bytes are a whole
    /// reply: `Some(Ok)`), with retries. `complete` returning `Some(Err(problem))` at the end
    /// fails the attempt with that problem.
    fn long(
        &mut self,
        id: u8,
        request: &Request<'_>,
        complete: impl Fn(&[u8]) -> Option<Result<(), ReplyProblem>>,
    ) -> Result<(Vec<u8>, RequestStats), Error> {
        let command = Command(request.command());
        Self::refuse_broadcast(id, command)?;
        let (frame, n, start, mut stats) = self.begin(id, request)?;
        let mut problem = None;
        let framed = request.reply_kind() == ReplyKind::LongFrame;
        for attempt in 0..=self.config.max_repeats {
            if attempt > 0 {
                stats.retries += 1;
            }
            let r = self
                .write_attempt(&frame[..n], &mut stats)
                .and_then(|()| self.read_quiet(&complete, &mut stats));
            let bytes = match r {
                Ok(b) => b,
                Err(e) => {
                    self.record(&mut stats, start, true, false);
                    return Err(e);
                }
            };
            if bytes.is_empty() {
                continue;
            }
            match complete(&bytes) {
                Some(Ok(())) => {}
                Some(Err(p)) => {
                    problem = Some(p);
                    continue;
                }
                None if framed => {
                    problem = Some(ReplyProblem::NoHeader { bytes: bytes.len() });
                    continue;
                }
                None => {}
            }
            self.record(&mut stats, start, false, false);
            return Ok((bytes, stats));
        }
        let timeout = self.config.long_first_byte_timeout;
        Err(self.give_up(id, command, timeout, problem, stats, start))
    }

    fn read_quiet(
        &mut self,
        complete: &impl Fn(&[u8]) -> Option<Result<(), ReplyProblem>>,
        stats: &mut RequestStats,
    ) -> Result<Vec<u8>, Error> {
        let mut out = Vec::new();
        let mut buf = [0u8; 1024];
        let mut deadline = self
            .transport
            .make_deadline(self.config.long_first_byte_timeout);
        while out.len() < self.config.long_max_bytes {
            let n = self.read_some(&mut buf, deadline, "reading a long reply")?;
            if n == 0 {
                break;
            }
            stats.bytes_read += n as u32;
            let room = self.config.long_max_bytes - out.len();
            out.extend_from_slice(&buf[..n.min(room)]);
            if matches!(complete(&out), Some(Ok(()))) {
                break;
            }
            deadline = self.transport.make_deadline(self.config.quiet_gap);
        }
        Ok(out)
    }
}

/// Find the GET_PARAM_LIST reply from `id` in `bytes`: `None` while no header is there;
/// `Some(Ok(body range))` when the body is complete and its checksum matches;
/// `Some(Err(..))` otherwise.
fn param_body(bytes: &[u8], id: u8) -> Option<Result<core::ops::Range<usize>, ReplyProblem>> {
    let p = bytes.windows(5).position(|w| {
        w[0] == codec::START[0]
            && w[1] == codec::START[1]
            && w[2] == id
            && w[4] == cmd::GET_PARAM_LIST
    })?;
    let body = &bytes[p + 4..];
    if body.len() < 2 {
        return Some(Err(ReplyProblem::Truncated {
            expected: 2,
            got: body.len(),
        }));
    }
    // 2 header bytes, 50 per slot, three 150-byte menus, padding, checksum (ADV: 13 slots →
    // 1151 bytes; the 14-slot variant → 1201).
    let expected = 50 * usize::from(body[1]) + 501;
    let check = |len: usize| {
        body.len() >= len
            && len >= 2
            && codec::checksum(body[0], &body[1..len - 1]) == body[len - 1]
    };
    if check(expected) {
        return Some(Ok(p + 4..p + 4 + expected));
    }
    // Another layout: accept the whole rest if its checksum holds.
    if body.len() != expected && check(body.len()) && body.len() > 2 + 50 * usize::from(body[1]) {
        return Some(Ok(p + 4..bytes.len()));
    }
    Some(Err(ReplyProblem::Truncated {
        expected,
        got: body.len(),
    }))
}

/// The USB-serial adapter's latency timer (ms) for the port at `path`, if it has one
/// (Linux: `/sys/class/tty/<tty>/device/latency_timer`, FTDI adapters). `None` elsewhere.
pub fn latency_timer_ms(path: &str) -> Option<u32> {
    let real = std::fs::canonicalize(path).ok()?;
    let name = real.file_name()?.to_str()?;
    let sys = Path::new("/sys/class/tty")
        .join(name)
        .join("device")
        .join("latency_timer");
    std::fs::read_to_string(sys).ok()?.trim().parse().ok()
}

/// What kind of port a [`PortInfo`] is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PortKind {
    /// A USB-serial adapter.
    Usb {
        /// USB vendor ID (FTDI: 0x0403).
        vid: u16,
        /// USB product ID.
        pid: u16,
        /// Manufacturer string (qbmoves: "QB Robotics" on some units).
        manufacturer: Option<String>,
        /// Product string.
        product: Option<String>,
        /// Serial number.
        serial_number: Option<String>,
    },
    /// A PCI serial card.
    Pci,
    /// A Bluetooth serial port (rfcomm).
    Bluetooth,
    /// Found by name only.
    Unknown,
}

/// A serial port found by [`list_ports`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PortInfo {
    /// Its path (`/dev/ttyUSB0`, `COM3`).
    pub path: String,
    /// What it is.
    pub kind: PortKind,
    /// Its USB-serial latency timer (ms), where readable (see the [module docs](self)).
    pub latency_timer_ms: Option<u32>,
}

impl PortInfo {
    /// Whether it looks like a qbmove adapter: FTDI vendor 0x0403 or manufacturer
    /// "QB Robotics" (the filter V7 uses).
    pub fn looks_like_qbmove(&self) -> bool {
        match &self.kind {
            PortKind::Usb {
                vid, manufacturer, ..
            } => *vid == 0x0403 || manufacturer.as_deref() == Some("QB Robotics"),
            _ => false,
        }
    }
}

/// The serial ports of this machine.
///
/// With `serialport`'s `libudev` feature off (as here), Linux ports come from a scan of
/// `/sys/class/tty` (USB, PCI and Bluetooth ports; no libudev needed). Where that directory is
/// missing or the scan fails, `/dev` is scanned by name instead, like qbAPI: `ttyUSB*`,
/// `ttyACM*`, `rfcomm*`, `tty.usbserial*`, `cu.usbserial*`. Pseudo-terminals are never listed;
/// open them by path.
pub fn list_ports() -> Vec<PortInfo> {
    let sysfs_ok = !cfg!(target_os = "linux") || Path::new("/sys/class/tty").is_dir();
    let listed = if sysfs_ok {
        serialport::available_ports().ok()
    } else {
        None
    };
    match listed {
        Some(ports) => ports
            .into_iter()
            .map(|p| {
                let kind = match p.port_type {
                    serialport::SerialPortType::UsbPort(u) => PortKind::Usb {
                        vid: u.vid,
                        pid: u.pid,
                        manufacturer: u.manufacturer,
                        product: u.product,
                        serial_number: u.serial_number,
                    },
                    serialport::SerialPortType::PciPort => PortKind::Pci,
                    serialport::SerialPortType::BluetoothPort => PortKind::Bluetooth,
                    serialport::SerialPortType::Unknown => PortKind::Unknown,
                };
                PortInfo {
                    latency_timer_ms: latency_timer_ms(&p.port_name),
                    path: p.port_name,
                    kind,
                }
            })
            .collect(),
        None => scan_dev(),
    }
}

fn scan_dev() -> Vec<PortInfo> {
    const PATTERNS: [&str; 5] = [
        "ttyUSB",
        "ttyACM",
        "rfcomm",
        "tty.usbserial",
        "cu.usbserial",
    ];
    let Ok(dir) = std::fs::read_dir("/dev") else {
        return Vec::new();
    };
    let mut out: Vec<PortInfo> = dir
        .filter_map(|e| e.ok())
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|name| PATTERNS.iter().any(|p| name.starts_with(p)))
        .map(|name| {
            let path = format!("/dev/{name}");
            PortInfo {
                latency_timer_ms: latency_timer_ms(&path),
                kind: if name.starts_with("rfcomm") {
                    PortKind::Bluetooth
                } else {
                    PortKind::Unknown
                },
                path,
            }
        })
        .collect();
    out.sort_by(|a, b| a.path.cmp(&b.path));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn param_reply(id: u8, slots: u8) -> Vec<u8> {
        let len = 50 * usize::from(slots) + 501;
        let mut body = vec![0u8; len];
        body[0] = cmd::GET_PARAM_LIST;
        body[1] = slots;
        body[10] = 0x5A;
        body[len - 1] = codec::checksum(body[0], &body[1..len - 1]);
        let mut out = vec![0x3A, 0x3A, id, (len % 256) as u8];
        out.extend_from_slice(&body);
        out
    }

    #[test]
    fn param_body_is_found_checked_and_cut() {
        let r = param_reply(3, 13);
        assert_eq!(r.len(), 4 + 1151);
        assert_eq!(param_body(&r, 3), Some(Ok(4..4 + 1151)));
        assert_eq!(param_body(&r, 2), None);
        assert!(matches!(
            param_body(&r[..600], 3),
            Some(Err(ReplyProblem::Truncated { expected: 1151, .. }))
        ));
        let mut stale = vec![0x00, 0x3A];
        stale.extend_from_slice(&param_reply(3, 14));
        stale.extend_from_slice(&[0xFF; 3]);
        assert_eq!(param_body(&stale, 3), Some(Ok(6..6 + 1201)));
        let mut bad = r.clone();
        bad[100] ^= 1;
        assert!(matches!(param_body(&bad, 3), Some(Err(_))));
    }

    #[test]
    fn baud_rates_map_to_the_firmware_dividers() {
        assert_eq!(BaudRate::B2000000.divider(), 3);
        assert_eq!(BaudRate::B460800.divider(), 13);
        assert_eq!(BaudRate::default().bits_per_sec(), 2_000_000);
    }

    #[test]
    fn no_latency_timer_for_paths_without_one() {
        assert_eq!(latency_timer_ms("/dev/null"), None);
        assert_eq!(latency_timer_ms("/no/such/port"), None);
        // Never panics, whatever the machine has.
        let _ = list_ports();
    }
}
