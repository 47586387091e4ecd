//! The byte-level frame receiver (ADV `interrupt_manager`), and the bus's frame counter with the
//! same framing rules.
//!
//! WAIT_START looks for two `':'` in a row and asks for the info text on `'?' CR LF`; WAIT_ID
//! accepts the cube's listening ID or 0 (broadcast); WAIT_LENGTH drops `LEN ≤ 1` and
//! `LEN > 128`; RECEIVE takes LEN bytes into the packet and copies them to the receive buffer,
//! UNLOAD skips LEN bytes of a frame for another ID. No inter-byte timeout: a truncated frame
//! swallows the start of the next one.

/// The receiver's states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RxState {
    WaitStart,
    WaitId,
    WaitLength,
    Receive,
    Unload,
}

/// What a byte completed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Received {
    /// Nothing yet.
    Nothing,
    /// `'?' CR LF` outside a frame: print the info text.
    InfoRequest,
    /// A frame for this cube: its body is at the front of [`Receiver::buffer`].
    Frame,
}

/// The receiver's state (`interrupt_manager`'s statics and `g_rx`).
#[derive(Clone, Debug)]
pub(super) struct Receiver {
    state: RxState,
    queue: [u8; 3],
    for_me: bool,
    index: usize,
    length: usize,
    packet: [u8; 128],
    /// The receive buffer (`g_rx.buffer`): the body of the last frame (command, payload,
    /// checksum) at its front, and whatever longer frames left behind it: it is never cleared.
    pub(super) buffer: [u8; 128],
    /// The body length of the last frame (`g_rx.length`).
    pub(super) length_received: usize,
}

impl Receiver {
    /// Waiting for a frame start, nothing received.
    pub(super) fn new() -> Self {
        Self {
            state: RxState::WaitStart,
            queue: [0; 3],
            for_me: false,
            index: 0,
            length: 0,
            packet: [0; 128],
            buffer: [0; 128],
            length_received: 0,
        }
    }

    /// One byte from the bus, for a cube listening on `id`.
    pub(super) fn push(&mut self, b: u8, id: u8) -> Received {
        match self.state {
            RxState::WaitStart => {
                self.queue = [self.queue[1], self.queue[2], b];
                if self.queue[1] == b':' && self.queue[2] == b':' {
                    self.queue = [0; 3];
                    self.state = RxState::WaitId;
                } else if self.queue == [b'?', b'\r', b'\n'] {
                    return Received::InfoRequest;
                }
            }
            RxState::WaitId => {
                self.for_me = b == id || b == 0;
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
                    self.buffer[..n].copy_from_slice(&self.packet[..n]);
                    self.length_received = n;
                    self.index = 0;
                    self.length = 0;
                    self.state = RxState::WaitStart;
                    return Received::Frame;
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
        Received::Nothing
    }
}

/// Counts complete frames on the bus (any ID), with the firmware's framing rules.
#[derive(Clone, Copy, Debug)]
pub(super) struct FrameCounter {
    state: RxState,
    last: u8,
    remaining: usize,
}

impl FrameCounter {
    pub(super) fn new() -> Self {
        Self {
            state: RxState::WaitStart,
            last: 0,
            remaining: 0,
        }
    }

    /// Whether `b` completes a frame.
    pub(super) fn push(&mut self, b: u8) -> bool {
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

#[cfg(test)]
mod tests {
    use crate::qbmove::firmware::test_util::*;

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
}
