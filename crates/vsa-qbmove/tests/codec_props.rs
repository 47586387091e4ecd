//! Property tests of the frame codec: encode → decode round trips; arbitrary bytes never panic
//! the decoder, and a valid frame after any garbage is still found.

use proptest::prelude::*;
use vsa_qbmove::codec::{Decoder, Frame, MAX_FRAME, MAX_PAYLOAD, encode_frame};

fn decode_stream(bytes: &[u8]) -> (Vec<Frame>, usize) {
    let mut d = Decoder::new();
    let mut frames = Vec::new();
    let mut errors = 0;
    for &b in bytes {
        match d.push(b) {
            Some(Ok(f)) => frames.push(f),
            Some(Err(_)) => errors += 1,
            None => {}
        }
        assert!(d.buffered() <= MAX_FRAME);
    }
    (frames, errors)
}

fn encode(id: u8, command: u8, payload: &[u8]) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME];
    let n = encode_frame(id, command, payload, &mut buf).expect("fits");
    buf[..n].to_vec()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn encode_then_decode_round_trips(
        id in any::<u8>(),
        command in any::<u8>(),
        payload in proptest::collection::vec(any::<u8>(), 0..=MAX_PAYLOAD),
    ) {
        let bytes = encode(id, command, &payload);
        prop_assert_eq!(bytes.len(), payload.len() + 6);
        let (frames, errors) = decode_stream(&bytes);
        prop_assert_eq!(errors, 0);
        prop_assert_eq!(frames.len(), 1);
        prop_assert_eq!(frames[0].id, id);
        prop_assert_eq!(frames[0].command, command);
        prop_assert_eq!(frames[0].payload(), &payload[..]);
        // The whole-slice fast path gives the same frame.
        let (used, f) = Decoder::new().push_slice(&bytes);
        prop_assert_eq!(used, bytes.len());
        prop_assert_eq!(f, Some(Ok(frames[0])));
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
        let _ = decode_stream(&bytes);
    }

    #[test]
    fn a_valid_frame_after_garbage_is_found(
        garbage in proptest::collection::vec(any::<u8>(), 0..300),
        id in any::<u8>(),
        command in any::<u8>(),
        payload in proptest::collection::vec(any::<u8>(), 0..40),
    ) {
        // Garbage may end in a partial frame header whose LEN would swallow the real frame (as
        // on the firmware); the decoder still finds the complete, valid frame after it.
        let frame = encode(id, command, &payload);
        let mut stream = garbage.clone();
        stream.extend_from_slice(&frame);
        let (frames, _) = decode_stream(&stream);
        let found = frames
            .iter()
            .any(|f| f.id == id && f.command == command && f.payload() == &payload[..]);
        prop_assert!(found, "frame not found after {} bytes of garbage", garbage.len());
    }

    #[test]
    fn one_flipped_byte_is_never_accepted_as_the_original(
        id in any::<u8>(),
        command in any::<u8>(),
        payload in proptest::collection::vec(any::<u8>(), 1..40),
        at in any::<prop::sample::Index>(),
        mask in 1u8..=255,
    ) {
        let mut bytes = encode(id, command, &payload);
        let i = at.index(bytes.len());
        bytes[i] ^= mask;
        let (frames, _) = decode_stream(&bytes);
        // A flip in the body or checksum fails the XOR; a flip in the header loses the frame.
        // Either way no frame with the original header and a different body comes out.
        for f in &frames {
            prop_assert!(!(f.id == id && f.command == command && f.payload() != &payload[..]));
        }
    }
}
