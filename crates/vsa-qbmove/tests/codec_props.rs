//! Property tests of the frame codec: encode → decode round trips; arbitrary bytes never panic
//! the decoder, and a valid frame after any garbage is still found; requests encode → parse
//! round trips.

use proptest::prelude::*;
use vsa_qbmove::codec::{
    Decoder, Frame, MAX_FRAME, MAX_PAYLOAD, ParseError, Request, cmd, encode_frame,
};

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

/// A request of any variant but `SetParam` (whose value is borrowed: built in the test).
fn fixed_request() -> impl Strategy<Value = Request<'static>> {
    prop_oneof![
        Just(Request::Ping),
        any::<[i16; 3]>().prop_map(Request::SetZeros),
        Just(Request::StoreParams),
        Just(Request::StoreDefaultParams),
        Just(Request::RestoreParams),
        any::<u16>().prop_map(Request::GetInfo),
        Just(Request::Bootloader),
        Just(Request::InitMem),
        Just(Request::Calibrate),
        Just(Request::GetParamList),
        any::<bool>().prop_map(Request::Activate),
        any::<u8>().prop_map(Request::ActivateRaw),
        Just(Request::GetActivate),
        any::<[i16; 2]>().prop_map(Request::SetInputs),
        Just(Request::GetInputs),
        Just(Request::GetMeasurements),
        Just(Request::GetCurrents),
        Just(Request::GetCurrAndMeas),
        any::<(i16, i16)>().prop_map(|(position, stiffness)| Request::SetPosStiff {
            position,
            stiffness
        }),
        Just(Request::GetVelocities),
        Just(Request::GetCounters),
        any::<u8>().prop_map(Request::SetWatchdog),
        any::<u8>().prop_map(Request::SetBaudrate),
    ]
}

/// Whether `r` is the one spelling of its bytes (`ActivateRaw` of 0x03/0x00 and `SetParam`
/// index 0 read back as `Activate` and `GetParamList`).
fn canonical(r: &Request<'_>) -> bool {
    match *r {
        Request::ActivateRaw(b) => b != 0x03 && b != 0x00,
        Request::SetParam { index, .. } => index != 0,
        _ => true,
    }
}

fn encode_request(r: &Request<'_>, id: u8) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME];
    let n = r.encode(id, &mut buf).expect("fits");
    buf[..n].to_vec()
}

/// Encode `r`, decode the frame and parse it back: the request must come out again (when it is
/// canonical), and encoding what came out must give the same bytes (always).
fn check_round_trip(r: &Request<'_>, id: u8) -> Result<(), TestCaseError> {
    let bytes = encode_request(r, id);
    let (frames, errors) = decode_stream(&bytes);
    prop_assert_eq!((frames.len(), errors), (1, 0));
    let f = frames[0];
    prop_assert_eq!(f.id, id);
    let parsed = Request::from_frame(&f).map_err(|e| TestCaseError::fail(e.to_string()))?;
    // The body as the firmware holds it (command, payload, no checksum) reads alike.
    let body = Request::parse(&bytes[4..bytes.len() - 1]);
    prop_assert_eq!(body, Ok(parsed));
    if canonical(r) {
        prop_assert_eq!(&parsed, r);
    }
    prop_assert_eq!(encode_request(&parsed, id), bytes);
    prop_assert_eq!(parsed.command(), r.command());
    prop_assert_eq!(parsed.reply_kind(), r.reply_kind());
    Ok(())
}

/// A stray ':' right before a frame: `"::" ':'` reads as the header of a frame from ID 58 whose
/// LEN is the real frame's ID byte. When that reading completes, its checksum fails and the
/// real frame inside it is returned at once, not reported as an error (proptest found this:
/// the frame waited in the buffer for a byte that never came).
#[test]
fn a_stray_colon_before_the_last_frame_of_a_stream_is_skipped() {
    let frame = encode(30, 0, &[0; 27]);
    let mut stream = vec![b':'];
    stream.extend_from_slice(&frame);
    let (frames, errors) = decode_stream(&stream);
    assert_eq!((frames.len(), errors), (1, 0), "{frames:?}");
    assert_eq!((frames[0].id, frames[0].command), (30, 0));
    assert_eq!(frames[0].payload(), &[0; 27]);
    // When the ID-58 reading is longer than the stream, the frame is found once more bytes
    // come (here: the next frame), and nothing is lost.
    let short = encode(100, 7, &[1, 2]);
    let mut stream = vec![b':'];
    stream.extend_from_slice(&short);
    let (frames, _) = decode_stream(&stream);
    assert!(frames.is_empty(), "an ID-58 frame of LEN 100 is pending");
    stream.extend_from_slice(&encode(5, 1, &[0; 100]));
    let (frames, _) = decode_stream(&stream);
    assert!(
        frames
            .iter()
            .any(|f| f.id == 100 && f.command == 7 && f.payload() == [1, 2]),
        "{frames:?}"
    );
    assert!(frames.iter().any(|f| f.id == 5), "{frames:?}");
}

/// A frame from ID 58 (`':'`) is read whole: no "frame" made of its second ':' and its ID byte
/// as a header is taken from inside it (proptest found one whose bytes held such a frame with a
/// valid checksum, from "ID" 14).
#[test]
fn a_frame_from_id_58_is_never_split_at_its_own_header() {
    let value = [141, 189, 49, 91, 145, 71, 93, 245, 188, 5];
    check_round_trip(
        &Request::SetParam {
            index: 34072,
            value: &value,
        },
        58,
    )
    .expect("the ID-58 frame round-trips");
    for payload_len in 0..40 {
        let payload: Vec<u8> = (0..payload_len).map(|i| (i * 37 + 11) as u8).collect();
        for command in [0u8, 1, 7, 58, 128, 255] {
            let (frames, errors) = decode_stream(&encode(58, command, &payload));
            assert_eq!((frames.len(), errors), (1, 0), "{command} {payload:?}");
            assert_eq!(frames[0].id, 58);
            assert_eq!(frames[0].payload(), &payload[..]);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn requests_encode_then_parse_round_trip(id in any::<u8>(), r in fixed_request()) {
        check_round_trip(&r, id)?;
    }

    #[test]
    fn set_param_encodes_then_parses_round_trip(
        id in any::<u8>(),
        index in any::<u16>(),
        value in proptest::collection::vec(any::<u8>(), 0..=MAX_PAYLOAD - 2),
    ) {
        check_round_trip(&Request::SetParam { index, value: &value }, id)?;
    }

    #[test]
    fn arbitrary_bodies_parse_without_panics_to_what_they_hold_or_a_named_refusal(
        body in proptest::collection::vec(any::<u8>(), 0..40),
    ) {
        match Request::parse(&body) {
            Ok(r) => {
                // What was read re-encodes to the fields it read: a prefix of the payload.
                prop_assert_eq!(r.command(), body[0]);
                let bytes = encode_request(&r, 1);
                let payload = &bytes[5..bytes.len() - 1];
                prop_assert!(body[1..].starts_with(payload), "{:?} from {:02X?}", r, body);
            }
            Err(ParseError::Empty) => prop_assert!(body.is_empty()),
            Err(ParseError::UnknownCommand { command }) => {
                prop_assert_eq!(command, body[0]);
                prop_assert_eq!(cmd::name(command), None);
            }
            Err(ParseError::TooShort { command, needed, got }) => {
                prop_assert_eq!(command, body[0]);
                prop_assert_eq!(got, body.len() - 1);
                prop_assert!(got < needed);
            }
        }
    }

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
        // on the firmware); the decoder still finds the complete, valid frame after it. Not
        // garbage ending in a lone ':': with the frame's "::" that is a frame from ID 58 as the
        // firmware reads it, and the decoder waits for it to complete (the tests below).
        prop_assume!(garbage.last() != Some(&b':'));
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
