//! The qbmove frame codec: encode a request, decode a reply (targets ≤ 50 ns each).

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vsa::qbmove::codec::{Decoder, Firmware, MAX_FRAME, Reply, Request};

/// The fact sheet's §5 GET_MEASUREMENTS reply: 1000, −1000, 100 ticks.
const MEASUREMENTS_REPLY: [u8; 12] = [
    0x3A, 0x3A, 0x01, 0x08, 0x84, 0x03, 0xE8, 0xFC, 0x18, 0x00, 0x64, 0xEF,
];

fn codec(c: &mut Criterion) {
    let mut g = c.benchmark_group("codec");
    g.throughput(Throughput::Elements(1));
    let mut buf = [0u8; MAX_FRAME];
    g.bench_function("encode/get_measurements", |b| {
        b.iter(|| Request::GetMeasurements.encode(black_box(1), &mut buf))
    });
    g.bench_function("encode/set_pos_stiff", |b| {
        b.iter(|| {
            Request::SetPosStiff {
                position: black_box(1000),
                stiffness: black_box(16383),
            }
            .encode(black_box(1), &mut buf)
        })
    });
    let mut decoder = Decoder::new();
    g.bench_function("decode/frame", |b| {
        b.iter(|| decoder.push_slice(black_box(&MEASUREMENTS_REPLY)))
    });
    g.bench_function("decode/frame_byte_by_byte", |b| {
        b.iter(|| {
            let mut out = None;
            for &byte in black_box(&MEASUREMENTS_REPLY) {
                out = decoder.push(byte);
            }
            out
        })
    });
    g.bench_function("decode/measurements_reply", |b| {
        b.iter(|| {
            let (_, frame) = decoder.push_slice(black_box(&MEASUREMENTS_REPLY));
            match frame {
                Some(Ok(f)) => {
                    Reply::parse(&Request::GetMeasurements, 1, &f, Firmware::Advanced).ok()
                }
                _ => None,
            }
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(2))
        .sample_size(40);
    targets = codec
}
criterion_main!(benches);
