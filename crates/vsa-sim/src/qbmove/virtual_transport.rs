//! The virtual-time transport: vsa-qbmove's driver ([`Bus`], `QbmoveBus`) connected to the
//! sans-io virtual firmware ([`VirtualBus`]) in the same process.
//!
//! [`VirtualTransport`] implements [`Transport`] with a **virtual clock** (ns since it was made,
//! [`VirtualInstant`]): no pseudo-terminal, no thread, no wall clock. Time moves only when the
//! driver waits — a read that waits for a reply jumps to the reply's arrival, a read that times
//! out jumps to its deadline, [`Transport::wait_until`] (a `QbmoveBus`'s
//! `Clock::wait_until_ns`, the driver's activation polls) jumps to its deadline — and the
//! cubes' firmware cycles and plants run up to each new time. The same requests therefore give
//! the same bytes at the same virtual times, every run, and a tick loop over it runs as fast as
//! the simulation computes.
//!
//! # Wire model (as the pty server's, [`super::server`])
//! - [`write_frame`](Transport::write_frame) returns at once (the bytes are queued, as in a
//!   port's output buffer) and puts the bytes on the host → cube wire back to back, 10 bits per
//!   byte at [`VirtualBusConfig::baud_rate`], after any earlier write; the firmware receives them when
//!   their last byte has arrived ([`VirtualBus::receive`]).
//! - Each reply leaves [`VirtualBusConfig::latency_ns`] after the request's last byte (the firmware's
//!   timing), replies one after the other on the half-duplex wire, and reaches the host in
//!   chunks of at most [`chunk_bytes`](VirtualTransport::with_chunk_bytes) (default 32), each
//!   when its last byte has arrived, so a long reply streams and a 12-byte one lands whole.
//! - [`read_until`](Transport::read_until) returns the bytes that have arrived; if none have, it
//!   advances the clock to the next chunk's arrival, never past the deadline. Called past its
//!   deadline it returns what has arrived without waiting.
//! - [`discard_input`](Transport::discard_input) drops what has *arrived* and not been read; a
//!   reply still on the wire arrives later, stale, as on a real line.
//! - [`set_baud_rate`](Transport::set_baud_rate) accepts only the bus's rate: the virtual cubes
//!   store `SET_BAUDRATE`'s divider but keep pacing at the bus rate.
//!
//! # Faults and hooks
//! [`with_faults`](VirtualTransport::with_faults) applies a [`FaultConfig`] to each reply as the
//! pty server does (drop, corrupt, delay; a disconnect makes every later call fail with
//! [`VirtualTransportError::Disconnected`], as a hang-up does on a port). For what the firmware
//! never does — a reply from a foreign device, an ACK_ERROR, a frame longer than 128, a pause in
//! the middle of a reply — a test installs a [`ReplyHook`]
//! ([`set_reply_hook`](VirtualTransport::set_reply_hook)): it sees each write's request frame
//! and the firmware's replies to it (before faults) and may change, drop, delay or add replies.
//! The firmware itself stays the one emulation.
//!
//! # Observation
//! [`bus`](VirtualTransport::bus) gives the cubes' state; with
//! [`with_log`](VirtualTransport::with_log) every write is kept ([`HostWrite`], the exact bytes
//! and their wire times; [`frames`](VirtualTransport::frames) decodes them);
//! [`counters`](VirtualTransport::counters) counts bytes and replies.
//!
//! # Example
//! ```
//! use vsa_core::hal::{Actuator, Clock, JointState};
//! use vsa_qbmove::actuator::{QbmoveBus, QbmoveBusConfig};
//! use vsa_qbmove::transport::Bus;
//! use vsa_sim::qbmove::{VirtualBusConfig, VirtualTransport};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let transport = VirtualTransport::new(&VirtualBusConfig::with_ids(&[1, 2]))?;
//! let mut cubes = QbmoveBus::connect(Bus::new(transport), &[1, 2], QbmoveBusConfig::default())?;
//! cubes.set_enabled(true)?;
//! let mut states = [JointState::default(); 2];
//! // A 1 kHz loop for 100 ms of virtual time.
//! let start = cubes.now_ns();
//! for k in 1..=100 {
//!     cubes.read(&mut states)?;
//!     cubes.wait_until_ns(start + k * 1_000_000);
//! }
//! assert_eq!(cubes.now_ns(), start + 100_000_000);
//! cubes.shutdown()?;
//! # Ok(()) }
//! ```

use core::fmt;
use core::time::Duration;
use std::collections::VecDeque;

use thiserror::Error;
use vsa_core::hal::ErrorKind;
use vsa_qbmove::codec::{Decoder, Frame};
#[cfg(doc)]
use vsa_qbmove::transport::Bus;
use vsa_qbmove::transport::{Transport, TransportInstant};

use super::faults::{Fate, FaultConfig, FaultInjector};
use super::firmware::{DueReply, VirtualBus, VirtualBusConfig, VirtualBusConfigError};

/// A point in a [`VirtualTransport`]'s time: ns since the transport was made (virtual time 0,
/// when its cubes were powered on).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct VirtualInstant(u64);

impl VirtualInstant {
    /// The instant `ns` after the transport's start.
    pub const fn from_nanos(ns: u64) -> Self {
        Self(ns)
    }
    /// Nanoseconds since the transport's start.
    pub const fn as_nanos(self) -> u64 {
        self.0
    }
}

impl TransportInstant for VirtualInstant {
    fn after(self, d: Duration) -> Self {
        Self(
            self.0
                .saturating_add(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)),
        )
    }
    fn saturating_since(self, earlier: Self) -> Duration {
        Duration::from_nanos(self.0.saturating_sub(earlier.0))
    }
}

/// Why a [`VirtualTransport`] is disconnected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DisconnectCause {
    /// A [`FaultConfig::disconnect`] fault.
    Fault,
    /// [`VirtualTransport::disconnect`] was called.
    Requested,
}

impl fmt::Display for DisconnectCause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DisconnectCause::Fault => "by a disconnect fault",
            DisconnectCause::Requested => "by VirtualTransport::disconnect",
        })
    }
}

/// What a [`VirtualTransport`] fails with.
#[derive(Clone, Copy, Debug, Error, PartialEq, Eq)]
#[non_exhaustive]
pub enum VirtualTransportError {
    /// The line was closed; every later call fails (as a hang-up does on a port).
    #[error("the virtual qbmove bus was disconnected {cause}")]
    Disconnected {
        /// Why.
        cause: DisconnectCause,
    },
    /// A host baud rate other than the bus's.
    #[error(
        "host baud rate {requested} refused: the virtual bus runs at {bus} baud (its cubes store SET_BAUDRATE's divider but keep pacing at the bus rate)"
    )]
    BaudRate {
        /// The rate asked.
        requested: u32,
        /// The bus's rate ([`VirtualBusConfig::baud_rate`]).
        bus: u32,
    },
}

/// A test's hand on the wire: called once per write with the host frame the write completed
/// (`None` if it completed none) and the replies the firmware sent for it, before fault
/// injection. What it leaves in the vector goes on the wire, in order, each at its
/// [`DueReply::due_ns`] or when the wire is free: it may change bytes, drop replies, delay them or
/// add its own. See the [module docs](self#faults-and-hooks).
pub type ReplyHook = Box<dyn FnMut(Option<&Frame>, &mut Vec<DueReply>) + Send>;

/// One write of the host, as logged ([`VirtualTransport::with_log`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HostWrite {
    /// When its first byte went on the wire (virtual ns).
    pub start_ns: u64,
    /// When its last byte reached the cubes (virtual ns).
    pub end_ns: u64,
    /// The bytes, exactly as written.
    pub bytes: Vec<u8>,
}

/// What a [`VirtualTransport`] has done so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TransportCounters {
    /// Writes (frames) of the host.
    pub writes: u64,
    /// Bytes the host wrote.
    pub bytes_written: u64,
    /// Replies put on the wire (including corrupted and delayed ones, and a hook's).
    pub replies_sent: u64,
    /// Replies dropped by fault injection.
    pub replies_dropped: u64,
    /// Replies with one byte flipped by fault injection.
    pub replies_corrupted: u64,
    /// Replies delayed by fault injection.
    pub replies_delayed: u64,
    /// Bytes handed to the host's reads.
    pub bytes_read: u64,
    /// Arrived bytes the host discarded unread.
    pub bytes_discarded: u64,
}

struct Chunk {
    /// When its last byte has arrived at the host.
    due_ns: u64,
    bytes: Vec<u8>,
    offset: usize,
}

/// The driver's transport over a [`VirtualBus`] in virtual time. See the [module docs](self).
pub struct VirtualTransport {
    bus: VirtualBus,
    baud_rate: u32,
    now_ns: u64,
    /// When the host → cube wire is free.
    tx_free_ns: u64,
    /// When the cube → host wire is free.
    wire_free_ns: u64,
    chunk_bytes: usize,
    rx: VecDeque<Chunk>,
    faults: FaultInjector,
    hook: Option<ReplyHook>,
    host_decoder: Decoder,
    log: Option<Vec<HostWrite>>,
    reply_log: Vec<DueReply>,
    counters: TransportCounters,
    disconnected: Option<DisconnectCause>,
}

impl fmt::Debug for VirtualTransport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("VirtualTransport")
            .field("now_ns", &self.now_ns)
            .field("baud_rate", &self.baud_rate)
            .field("pending_chunks", &self.rx.len())
            .field("hook", &self.hook.is_some())
            .field("counters", &self.counters)
            .field("disconnected", &self.disconnected)
            .finish()
    }
}

impl VirtualTransport {
    /// The cubes of `config` at virtual time 0 (just powered on), no faults, no hook, no log.
    pub fn new(config: &VirtualBusConfig) -> Result<Self, VirtualBusConfigError> {
        Ok(Self {
            bus: VirtualBus::new(config)?,
            baud_rate: config.baud_rate,
            now_ns: 0,
            tx_free_ns: 0,
            wire_free_ns: 0,
            chunk_bytes: 32,
            rx: VecDeque::new(),
            faults: FaultInjector::new(FaultConfig::default()),
            hook: None,
            host_decoder: Decoder::new(),
            log: None,
            reply_log: Vec::new(),
            counters: TransportCounters::default(),
            disconnected: None,
        })
    }

    /// Inject `faults` into the replies (as the pty server does; seeded, deterministic).
    pub fn with_faults(mut self, faults: FaultConfig) -> Self {
        self.faults = FaultInjector::new(faults);
        self
    }

    /// Deliver replies in chunks of at most `n` bytes (at least 1; default 32).
    pub fn with_chunk_bytes(mut self, n: usize) -> Self {
        self.chunk_bytes = n.max(1);
        self
    }

    /// Keep every write ([`writes`](Self::writes), [`frames`](Self::frames)) and every reply
    /// put on the wire ([`replies`](Self::replies)).
    pub fn with_log(mut self) -> Self {
        self.log = Some(Vec::new());
        self
    }

    /// Install `hook` on the replies (see [`ReplyHook`]); replaces any earlier one.
    pub fn set_reply_hook(
        &mut self,
        hook: impl FnMut(Option<&Frame>, &mut Vec<DueReply>) + Send + 'static,
    ) {
        self.hook = Some(Box::new(hook));
    }

    /// Remove the reply hook.
    pub fn clear_reply_hook(&mut self) {
        self.hook = None;
    }

    /// The virtual bus: its cubes' firmware and plant state.
    pub fn bus(&self) -> &VirtualBus {
        &self.bus
    }

    /// Give the virtual bus back.
    pub fn into_bus(self) -> VirtualBus {
        self.bus
    }

    /// Virtual time (ns since the transport was made).
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// Let `d` of virtual time pass (the cubes run; replies due meanwhile arrive).
    pub fn advance(&mut self, d: Duration) {
        let t = VirtualInstant(self.now_ns).after(d);
        self.advance_to_ns(t.0);
    }

    /// Let virtual time run to `t_ns` (never backwards).
    pub fn advance_to_ns(&mut self, t_ns: u64) {
        if t_ns > self.now_ns {
            self.now_ns = t_ns;
        }
        self.bus.advance_to(self.now_ns);
        if self.disconnected.is_none()
            && self.faults.should_disconnect(
                self.bus.requests_seen(),
                0,
                Duration::from_nanos(self.now_ns),
            )
        {
            self.close(DisconnectCause::Fault);
        }
    }

    /// The writes logged so far (empty unless made [`with_log`](Self::with_log)).
    pub fn writes(&self) -> &[HostWrite] {
        self.log.as_deref().unwrap_or(&[])
    }

    /// The complete frames of the logged writes, decoded with the codec.
    pub fn frames(&self) -> Vec<Frame> {
        let mut decoder = Decoder::new();
        let mut out = Vec::new();
        for w in self.writes() {
            for &b in &w.bytes {
                if let Some(Ok(f)) = decoder.push(b) {
                    out.push(f);
                }
            }
        }
        out
    }

    /// The replies put on the wire so far, as sent (after the hook and the faults), each with
    /// [`DueReply::due_ns`] the time its first byte went on the wire (empty unless made
    /// [`with_log`](Self::with_log)).
    pub fn replies(&self) -> &[DueReply] {
        &self.reply_log
    }

    /// Forget the logged writes and replies (logging stays on if it was).
    pub fn clear_log(&mut self) {
        if let Some(log) = self.log.as_mut() {
            log.clear();
        }
        self.reply_log.clear();
    }

    /// The counters so far.
    pub fn counters(&self) -> TransportCounters {
        self.counters
    }

    /// Bytes that have arrived and not been read.
    pub fn available(&self) -> usize {
        self.rx
            .iter()
            .take_while(|c| c.due_ns <= self.now_ns)
            .map(|c| c.bytes.len() - c.offset)
            .sum()
    }

    /// Close the line now: every later call fails with [`VirtualTransportError::Disconnected`].
    pub fn disconnect(&mut self) {
        self.close(DisconnectCause::Requested);
    }

    /// Whether the line is still open.
    pub fn is_connected(&self) -> bool {
        self.disconnected.is_none()
    }

    fn close(&mut self, cause: DisconnectCause) {
        self.disconnected = Some(cause);
        self.rx.clear();
    }

    fn connected(&self) -> Result<(), VirtualTransportError> {
        match self.disconnected {
            None => Ok(()),
            Some(cause) => Err(VirtualTransportError::Disconnected { cause }),
        }
    }

    fn arrived(&self) -> bool {
        self.rx.front().is_some_and(|c| c.due_ns <= self.now_ns)
    }

    /// Put the replies on the cube → host wire (after the faults).
    fn schedule(&mut self, replies: Vec<DueReply>) {
        let byte_ns = self.bus.byte_ns();
        let chunk = self.chunk_bytes;
        for mut reply in replies {
            if reply.bytes.is_empty() {
                continue;
            }
            match self.faults.apply(&mut reply.bytes, reply.format) {
                Fate::Dropped => self.counters.replies_dropped += 1,
                Fate::Sent {
                    corrupted_at,
                    extra_delay_ns,
                } => {
                    let c = &mut self.counters;
                    c.replies_sent += 1;
                    c.replies_corrupted += u64::from(corrupted_at.is_some());
                    c.replies_delayed += u64::from(extra_delay_ns > 0);
                    let start = reply
                        .due_ns
                        .saturating_add(extra_delay_ns)
                        .max(self.wire_free_ns);
                    self.wire_free_ns = start + reply.bytes.len() as u64 * byte_ns;
                    for (k, part) in reply.bytes.chunks(chunk).enumerate() {
                        let last = (k * chunk + part.len()) as u64;
                        self.rx.push_back(Chunk {
                            due_ns: start + last * byte_ns,
                            bytes: part.to_vec(),
                            offset: 0,
                        });
                    }
                    if self.log.is_some() {
                        reply.due_ns = start;
                        self.reply_log.push(reply);
                    }
                }
            }
        }
    }
}

impl Transport for VirtualTransport {
    type Error = VirtualTransportError;
    type Instant = VirtualInstant;

    fn now(&self) -> VirtualInstant {
        VirtualInstant(self.now_ns)
    }

    /// Advance the virtual clock (and the cubes) to `deadline`.
    fn wait_until(&mut self, deadline: VirtualInstant) {
        self.advance_to_ns(deadline.0);
    }

    /// Never: a read that finds nothing by its deadline returns `Ok(0)`.
    fn is_timeout_error(_: &VirtualTransportError) -> bool {
        false
    }

    fn error_kind(error: &VirtualTransportError) -> ErrorKind {
        match error {
            VirtualTransportError::Disconnected { .. } => ErrorKind::Disconnected,
            VirtualTransportError::BaudRate { .. } => ErrorKind::Unsupported,
        }
    }

    fn discard_input(&mut self) -> Result<usize, VirtualTransportError> {
        self.connected()?;
        let mut dropped = 0;
        while self.arrived() {
            if let Some(c) = self.rx.pop_front() {
                dropped += c.bytes.len() - c.offset;
            }
        }
        self.counters.bytes_discarded += dropped as u64;
        Ok(dropped)
    }

    fn write_frame(&mut self, frame: &[u8]) -> Result<(), VirtualTransportError> {
        self.connected()?;
        let byte_ns = self.bus.byte_ns();
        let start_ns = self.now_ns.max(self.tx_free_ns);
        let end_ns = start_ns + frame.len() as u64 * byte_ns;
        self.tx_free_ns = end_ns;
        self.counters.writes += 1;
        self.counters.bytes_written += frame.len() as u64;
        if let Some(log) = self.log.as_mut() {
            log.push(HostWrite {
                start_ns,
                end_ns,
                bytes: frame.to_vec(),
            });
        }
        let mut request = None;
        for &b in frame {
            if let Some(Ok(f)) = self.host_decoder.push(b) {
                request = Some(f);
            }
        }
        let before = self.bus.requests_seen();
        let mut replies = self.bus.receive(end_ns, frame);
        let requests = self.bus.requests_seen();
        if let Some(hook) = self.hook.as_mut() {
            hook(request.as_ref(), &mut replies);
        }
        // A disconnect due at this request happens before its reply leaves (as on the server).
        if self
            .faults
            .should_disconnect(requests, requests - before, Duration::from_nanos(end_ns))
        {
            self.close(DisconnectCause::Fault);
            return Ok(());
        }
        self.schedule(replies);
        Ok(())
    }

    fn read_until(
        &mut self,
        buf: &mut [u8],
        deadline: VirtualInstant,
    ) -> Result<usize, VirtualTransportError> {
        self.connected()?;
        if buf.is_empty() {
            return Ok(0);
        }
        if !self.arrived() {
            let next = self.rx.front().map(|c| c.due_ns);
            match next {
                Some(due) if due <= deadline.0 => self.advance_to_ns(due),
                _ => self.advance_to_ns(deadline.0),
            }
            self.connected()?;
        }
        let mut n = 0;
        while n < buf.len() && self.arrived() {
            let Some(c) = self.rx.front_mut() else { break };
            let k = (c.bytes.len() - c.offset).min(buf.len() - n);
            buf[n..n + k].copy_from_slice(&c.bytes[c.offset..c.offset + k]);
            c.offset += k;
            n += k;
            if c.offset == c.bytes.len() {
                self.rx.pop_front();
            }
        }
        self.counters.bytes_read += n as u64;
        Ok(n)
    }

    fn set_baud_rate(&mut self, baud: u32) -> Result<(), VirtualTransportError> {
        self.connected()?;
        if baud == self.baud_rate {
            Ok(())
        } else {
            Err(VirtualTransportError::BaudRate {
                requested: baud,
                bus: self.baud_rate,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qbmove::faults::Disconnect;
    use vsa_qbmove::codec::{MAX_FRAME, Request, cmd};

    const BYTE_NS: u64 = 5_000;
    const LATENCY_NS: u64 = 100_000;

    fn transport(ids: &[u8]) -> VirtualTransport {
        let mut cfg = VirtualBusConfig::with_ids(ids);
        for c in &mut cfg.cubes {
            c.plant.encoder_noise_counts = 0;
        }
        VirtualTransport::new(&cfg).expect("valid").with_log()
    }

    fn req(r: Request<'_>, id: u8) -> Vec<u8> {
        let mut b = [0u8; MAX_FRAME];
        let n = r.encode(id, &mut b).expect("fits");
        b[..n].to_vec()
    }

    fn at(ns: u64) -> VirtualInstant {
        VirtualInstant::from_nanos(ns)
    }

    #[test]
    fn a_reply_arrives_after_the_request_the_latency_and_its_own_bytes() {
        let mut t = transport(&[1]);
        t.write_frame(&req(Request::GetMeasurements, 1))
            .expect("open");
        // The write returns at once; the request is on the wire for 6 byte times.
        assert_eq!(t.now_ns(), 0);
        assert_eq!(t.writes()[0].end_ns, 6 * BYTE_NS);
        let mut buf = [0u8; 64];
        // A read with a deadline before the reply: nothing, and the clock is at the deadline.
        assert_eq!(t.read_until(&mut buf, at(100_000)), Ok(0));
        assert_eq!(t.now_ns(), 100_000);
        // Past its deadline a read does not wait.
        assert_eq!(t.read_until(&mut buf, at(50_000)), Ok(0));
        assert_eq!(t.now_ns(), 100_000);
        // The 12-byte reply lands whole when its last byte has arrived.
        let due = 6 * BYTE_NS + LATENCY_NS + 12 * BYTE_NS;
        assert_eq!(t.read_until(&mut buf, at(10_000_000)), Ok(12));
        assert_eq!(t.now_ns(), due);
        assert_eq!(buf[..5], [0x3A, 0x3A, 0x01, 0x08, cmd::GET_MEASUREMENTS]);
        assert_eq!(t.replies()[0].due_ns, 6 * BYTE_NS + LATENCY_NS);
        let c = t.counters();
        assert_eq!((c.writes, c.bytes_written, c.bytes_read), (1, 6, 12));
    }

    #[test]
    fn a_long_reply_streams_in_chunks_and_writes_queue_on_the_wire() {
        let mut t = transport(&[1]);
        t.write_frame(&req(Request::Ping, 1)).expect("open");
        t.write_frame(&req(Request::GetInfo(0), 1)).expect("open");
        // The second write waits for the first on the host → cube wire.
        assert_eq!(t.writes()[1].start_ns, 6 * BYTE_NS);
        let mut buf = [0u8; 4096];
        assert_eq!(t.read_until(&mut buf, at(u64::MAX)), Ok(6));
        let text = t.bus().cube(1).expect("cube").info_text();
        let mut got = Vec::new();
        let mut last_ns = 0;
        while got.len() < text.len() {
            let n = t.read_until(&mut buf, at(u64::MAX)).expect("open");
            assert!(n > 0 && n <= 32, "{n}");
            assert!(t.now_ns() > last_ns);
            last_ns = t.now_ns();
            got.extend_from_slice(&buf[..n]);
        }
        assert_eq!(got, text.as_bytes());
        // The text left the latency after its request, at 2 Mbaud.
        let start = t.replies()[1].due_ns;
        assert_eq!(start, t.writes()[1].end_ns + LATENCY_NS);
        assert_eq!(last_ns, start + text.len() as u64 * BYTE_NS);
        // Then the line is quiet until the deadline.
        assert_eq!(t.read_until(&mut buf, at(last_ns + 1_000)), Ok(0));
        assert_eq!(t.now_ns(), last_ns + 1_000);
    }

    #[test]
    fn discarding_drops_what_has_arrived_not_what_is_on_the_wire() {
        let mut t = transport(&[1]);
        t.write_frame(&req(Request::GetInfo(0), 1)).expect("open");
        let text = t.bus().cube(1).expect("cube").info_text().len();
        // 100 bytes of the text have arrived (three 32-byte chunks).
        t.advance_to_ns(8 * BYTE_NS + LATENCY_NS + 100 * BYTE_NS);
        assert_eq!(t.available(), 96);
        assert_eq!(t.discard_input(), Ok(96));
        assert_eq!(t.available(), 0);
        let mut buf = [0u8; 4096];
        let mut rest = 0;
        loop {
            match t.read_until(&mut buf, at(t.now_ns() + 1_000_000)) {
                Ok(0) => break,
                Ok(n) => rest += n,
                Err(e) => panic!("{e}"),
            }
        }
        assert_eq!(rest, text - 96);
        assert_eq!(t.counters().bytes_discarded, 96);
    }

    #[test]
    fn waiting_runs_the_cubes_and_the_watchdog() {
        let mut t = transport(&[1]);
        t.write_frame(&req(Request::Activate(true), 1))
            .expect("open");
        t.wait_until(at(2_000_000));
        assert!(t.bus().cube(1).expect("cube").motors_on());
        // The power-on watchdog (5 s) switches the motors off without traffic.
        t.advance(Duration::from_secs(6));
        let cube = t.bus().cube(1).expect("cube");
        assert!(!cube.motors_on());
        assert_eq!(cube.watchdog_offs(), 1);
        assert!(cube.cycles() >= 6000);
        assert_eq!(t.now(), at(6_002_000_000));
    }

    #[test]
    fn the_hook_sees_the_request_and_edits_the_replies() {
        let mut t = transport(&[1]);
        t.set_reply_hook(|request, replies| {
            if request.is_some_and(|f| f.command == cmd::PING) {
                replies.clear();
            }
        });
        t.write_frame(&req(Request::Ping, 1)).expect("open");
        let mut buf = [0u8; 64];
        assert_eq!(t.read_until(&mut buf, at(1_000_000)), Ok(0));
        t.clear_reply_hook();
        t.write_frame(&req(Request::Ping, 1)).expect("open");
        assert_eq!(t.read_until(&mut buf, at(10_000_000)), Ok(6));
        assert_eq!(t.counters().replies_sent, 1);
        assert_eq!(t.frames().len(), 2);
    }

    #[test]
    fn a_disconnect_fails_every_later_call_and_the_baud_rate_is_the_buses() {
        let mut t = transport(&[1]);
        assert_eq!(t.set_baud_rate(2_000_000), Ok(()));
        assert_eq!(
            t.set_baud_rate(460_800),
            Err(VirtualTransportError::BaudRate {
                requested: 460_800,
                bus: 2_000_000
            })
        );
        assert_eq!(
            VirtualTransport::error_kind(&VirtualTransportError::BaudRate {
                requested: 1,
                bus: 2
            }),
            ErrorKind::Unsupported
        );
        t.disconnect();
        let gone = Err(VirtualTransportError::Disconnected {
            cause: DisconnectCause::Requested,
        });
        assert_eq!(t.write_frame(&req(Request::Ping, 1)), gone);
        assert_eq!(t.discard_input(), gone.map(|()| 0));
        assert!(!t.is_connected());
        // A disconnect fault after a time: the read that waits past it sees the hang-up.
        let mut t = transport(&[1]).with_faults(FaultConfig {
            disconnect: Some(Disconnect::AfterTime(Duration::from_millis(3))),
            ..FaultConfig::default()
        });
        let mut buf = [0u8; 8];
        assert_eq!(t.read_until(&mut buf, at(1_000_000)), Ok(0));
        let e = t.read_until(&mut buf, at(5_000_000)).expect_err("gone");
        assert_eq!(VirtualTransport::error_kind(&e), ErrorKind::Disconnected);
        assert_eq!(
            e.to_string(),
            "the virtual qbmove bus was disconnected by a disconnect fault"
        );
    }

    #[test]
    fn nothing_is_logged_unless_asked() {
        let mut t = VirtualTransport::new(&VirtualBusConfig::with_ids(&[1])).expect("valid");
        t.write_frame(&req(Request::Ping, 1)).expect("open");
        assert!(t.writes().is_empty() && t.replies().is_empty() && t.frames().is_empty());
        assert_eq!(t.counters().writes, 1);
    }
}
