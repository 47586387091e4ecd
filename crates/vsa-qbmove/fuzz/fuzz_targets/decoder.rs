//! Fuzz the streaming decoder: arbitrary bytes, fed byte by byte and as slices, never panic,
//! never buffer more than a frame, and every frame it returns re-encodes to bytes that decode
//! to the same frame.
#![no_main]

use libfuzzer_sys::fuzz_target;
use vsa_qbmove::codec::{Decoder, MAX_FRAME};

fuzz_target!(|data: &[u8]| {
    let mut d = Decoder::new();
    for &b in data {
        if let Some(Ok(f)) = d.push(b) {
            let mut buf = [0u8; MAX_FRAME];
            let n = f.encode(&mut buf).expect("a decoded frame re-encodes");
            let (used, again) = Decoder::new().push_slice(&buf[..n]);
            assert_eq!(used, n);
            assert_eq!(again, Some(Ok(f)));
        }
        assert!(d.buffered() <= MAX_FRAME);
    }
    let mut d = Decoder::new();
    let mut rest = data;
    while !rest.is_empty() {
        let (used, _) = d.push_slice(rest);
        assert!(used > 0);
        rest = &rest[used..];
    }
});
