//! `Reset` on a bus of cubes (vsa-qbmove's `home`), against the virtual qbmove over a real pty:
//! every cube goes home within its limits at a bounded speed, settles, and is switched off; a
//! home pose outside the limits moves nothing.

use std::time::Duration;

use vsa_core::hal::{Actuator, Clock, JointCommand, JointState, Reset};
use vsa_qbmove::actuator::{QbmoveBus, QbmoveBusConfig};
use vsa_qbmove::error::Error;
use vsa_qbmove::home::{HomeConfig, go_home};
use vsa_qbmove::transport::{BaudRate, Bus, BusConfig, SerialTransport};
use vsa_sim::qbmove::{ServeConfig, VirtualBusServer, serve};

fn connect(server: &VirtualBusServer, ids: &[u8]) -> QbmoveBus<SerialTransport> {
    // A loaded CI machine misses qbAPI's 4 ms now and then over a pty: 20 ms.
    let config = BusConfig {
        reply_timeout: Duration::from_millis(20),
        ..BusConfig::default()
    };
    let bus = Bus::open_with(server.path(), BaudRate::B2000000, config).expect("open");
    QbmoveBus::connect(bus, ids, QbmoveBusConfig::default()).expect("connect")
}

/// Put the cubes somewhere away from home, then switch them off.
fn displace(cubes: &mut QbmoveBus<SerialTransport>, r: f64) {
    cubes.set_enabled(true).expect("on");
    let n = cubes.joints();
    let cmd = vec![
        JointCommand::EquilibriumPreset {
            equilibrium_rad: r,
            preset_rad: 0.2,
        };
        n
    ];
    cubes.command(&cmd).expect("command");
    let t = cubes.now_ns();
    cubes.wait_until_ns(t + 1_500_000_000);
    cubes.set_enabled(false).expect("off");
}

#[test]
fn reset_drives_every_cube_home_and_switches_it_off() {
    let server = serve(ServeConfig::with_ids(&[1, 2])).expect("pty");
    let mut cubes = connect(&server, &[1, 2]);
    displace(&mut cubes, 0.6);
    let before = server.snapshot();
    assert!(
        before.iter().all(|c| (c.shaft_rad - 0.6).abs() < 0.05),
        "{before:?}"
    );
    cubes.reset().expect("home");
    let after = server.snapshot();
    for c in &after {
        assert!(!c.motors_on, "motors off after the reset: {c:?}");
        assert!(c.shaft_rad.abs() < 0.03, "home: {c:?}");
    }
    // The move took at least distance / speed = 0.6 s at the default 1 rad/s.
    assert!(after[0].t_secs - before[0].t_secs > 0.6);
}

#[test]
fn a_home_outside_the_limits_moves_nothing() {
    let server = serve(ServeConfig::with_ids(&[3])).expect("pty");
    let mut cubes = connect(&server, &[3]);
    let before = server.snapshot();
    let home = HomeConfig {
        equilibrium_rad: vec![5.0],
        ..HomeConfig::default()
    };
    let e = go_home(&mut cubes, &[3], &home).expect_err("out of range");
    match &e {
        Error::Limit {
            id, field, value, ..
        } => {
            assert_eq!((*id, *field, *value), (3, "home equilibrium_rad", 5.0));
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("nothing sent"), "{e}");
    std::thread::sleep(Duration::from_millis(50));
    let after = server.snapshot();
    assert_eq!(after[0].activation, before[0].activation, "{after:?}");
    assert!(!after[0].motors_on);
    // A pose the motors cannot reach (r ± d beyond the motor range) is refused the same way.
    let home = HomeConfig {
        equilibrium_rad: vec![2.8],
        preset_rad: vec![0.3],
        ..HomeConfig::default()
    };
    assert!(matches!(
        go_home(&mut cubes, &[3], &home),
        Err(Error::Limit { .. })
    ));
}

#[test]
fn a_cube_that_does_not_settle_in_time_is_a_typed_error_with_the_motors_off() {
    let server = serve(ServeConfig::with_ids(&[1])).expect("pty");
    let mut cubes = connect(&server, &[1]);
    // 0.3 rad is 195.6 encoder counts: a reading is never within 1 µrad of it.
    let home = HomeConfig {
        equilibrium_rad: vec![0.3],
        tolerance_rad: 1e-6,
        timeout_secs: 0.3,
        ..HomeConfig::default()
    };
    let e = go_home(&mut cubes, &[1], &home).expect_err("cannot settle");
    match e {
        Error::NotSettled {
            id, waited_secs, ..
        } => {
            assert_eq!(id, 1);
            assert!(waited_secs >= 0.3, "{waited_secs}");
        }
        other => panic!("{other:?}"),
    }
    std::thread::sleep(Duration::from_millis(50));
    assert!(!server.snapshot()[0].motors_on);
    let mut s = [JointState::default()];
    cubes.read(&mut s).expect("still answers");
}
