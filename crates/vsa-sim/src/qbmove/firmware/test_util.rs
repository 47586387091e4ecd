//! What the firmware's unit tests share: buses, request bytes, a request and its replies.

pub(super) use super::{
    CubeConfig, ReplyFormat, VirtualBus, VirtualBusConfig, VirtualBusConfigError, VirtualCube,
};
pub(super) use crate::qbmove::plant::CubePlantConfig;
pub(super) use vsa_core::disturbance::Impact;
pub(super) use vsa_qbmove::codec::{Decoder, MAX_FRAME, Request, encode_frame};

pub(super) const MS: u64 = 1_000_000;

pub(super) fn bus(ids: &[u8]) -> VirtualBus {
    VirtualBus::new(&VirtualBusConfig::with_ids(ids)).expect("valid")
}

pub(super) fn quiet_bus(ids: &[u8]) -> VirtualBus {
    let mut cfg = VirtualBusConfig::with_ids(ids);
    for c in &mut cfg.cubes {
        c.plant.encoder_noise_counts = 0;
    }
    VirtualBus::new(&cfg).expect("valid")
}

pub(super) fn req(r: Request<'_>, id: u8) -> Vec<u8> {
    let mut b = [0u8; MAX_FRAME];
    let n = r.encode(id, &mut b).expect("fits");
    b[..n].to_vec()
}

/// Send `r` at `t` and return the bytes of all replies.
pub(super) fn ask(bus: &mut VirtualBus, t: u64, bytes: &[u8]) -> Vec<u8> {
    bus.receive(t, bytes)
        .into_iter()
        .flat_map(|r| r.bytes)
        .collect()
}

pub(super) fn measurements(bus: &mut VirtualBus, t: u64, id: u8) -> [i16; 3] {
    let r = ask(bus, t, &req(Request::GetMeasurements, id));
    assert_eq!(r.len(), 12, "{r:02X?}");
    let mut d = Decoder::new();
    let (_, f) = d.push_slice(&r);
    let f = f.expect("frame").expect("valid");
    let p = f.payload();
    [
        i16::from_be_bytes([p[0], p[1]]),
        i16::from_be_bytes([p[2], p[3]]),
        i16::from_be_bytes([p[4], p[5]]),
    ]
}
