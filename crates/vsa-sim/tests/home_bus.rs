//! `Reset` on a bus of cubes (vsa-qbmove's `home`), against the virtual qbmove over a real pty:
//! every cube goes home within its limits at a bounded speed, settles, and is switched off; a
//! home pose outside the limits moves nothing.

use std::time::Duration;

use vsa_core::hal::{Actuator, Clock, JointCommand, JointState, Reset};
use vsa_qbmove::actuator::{QbmoveBus, QbmoveBusConfig};
use vsa_qbmove::error::Error;
use vsa_qbmove::home::{HomeConfig, go_home};
use vsa_qbmove::transport::{BaudRate, Bus, BusConfig, SerialTransport};
use vsa_sim::qbmove::chain::{ChainConfig, Orientation};
use vsa_sim::qbmove::{ServeConfig, VirtualBusConfig, VirtualBusServer, VirtualTransport, serve};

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
fn displace<T: vsa_qbmove::transport::Transport>(cubes: &mut QbmoveBus<T>, r: f64) {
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
    // The server's snapshot follows the firmware's cycles: give it a few.
    std::thread::sleep(Duration::from_millis(50));
    let after = server.snapshot();
    for c in &after {
        assert!(!c.motors_on, "motors off after the reset: {c:?}");
        assert!(c.shaft_rad.abs() < 0.05, "home: {c:?}");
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

/// The ILC issue's trials: a vertical chain of three cubes, in virtual time (deterministic, no
/// pty), displaced, then sent home stiff. Every joint comes to rest with its motors at home
/// (the shafts sag under gravity, as the springs leave them), then the motors are off.
#[test]
fn a_vertical_chain_goes_home_in_virtual_time() {
    let mut cfg = VirtualBusConfig::with_ids(&[1, 2, 3]);
    let mut chain = ChainConfig::qbmove_chain(3, Orientation::Vertical);
    // With the single cube's 0.01 N m s/rad alone the chain rings for tens of seconds (a decay
    // time 2I/b of about 6 s); a chain of real cubes has more friction than that.
    chain.damping_nm_s_per_rad = 0.1;
    chain.coulomb_nm = 0.005;
    cfg.chain = Some(chain);
    let transport = VirtualTransport::new(&cfg).expect("virtual bus");
    let mut cubes = QbmoveBus::connect(Bus::new(transport), &[1, 2, 3], QbmoveBusConfig::default())
        .expect("connect");
    displace(&mut cubes, 0.4);
    let home = HomeConfig {
        preset_rad: vec![0.5],
        timeout_secs: 10.0,
        ..HomeConfig::default()
    };
    let t0 = cubes.now_ns();
    let report = go_home(&mut cubes, &[1, 2, 3], &home).expect("settles");
    // 0.4 rad at 1 rad/s.
    assert!((report.move_secs - 0.4).abs() < 0.02, "{report:?}");
    let vbus = cubes.bus().transport().bus();
    let chain = vbus.chain().expect("a chain");
    for (j, cube) in vbus.cubes().iter().enumerate() {
        assert!(!cube.motors_on(), "cube {} off", cube.id());
        let m = chain.motors_rad(j);
        assert!(
            (0.5 * (m[0] + m[1])).abs() < 0.03,
            "joint {j} equilibrium home: {m:?}"
        );
        assert!(chain.shaft_rad_per_sec(j).abs() < 0.5, "joint {j} at rest");
    }
    assert!(
        chain.shaft_rad(0) < -0.01,
        "the base sags under the arm's weight"
    );
    // Deterministic: the same run again takes the same virtual time.
    let again = {
        let transport = VirtualTransport::new(&cfg).expect("virtual bus");
        let mut c = QbmoveBus::connect(Bus::new(transport), &[1, 2, 3], QbmoveBusConfig::default())
            .expect("connect");
        displace(&mut c, 0.4);
        let t = c.now_ns();
        go_home(&mut c, &[1, 2, 3], &home).expect("settles");
        c.now_ns() - t
    };
    assert_eq!(again, cubes.now_ns() - t0);
}

/// The pty server's snapshot of a chain is the chain's joints (the cubes' own plants stand
/// still in a chain).
#[test]
fn the_server_snapshot_of_a_chain_shows_its_joints() {
    let mut config = ServeConfig::with_ids(&[1, 2]);
    config.bus.chain = Some(ChainConfig::qbmove_chain(2, Orientation::Vertical));
    let server = serve(config).expect("pty");
    std::thread::sleep(Duration::from_millis(500));
    let s = server.snapshot();
    assert!(s[0].t_secs > 0.3, "{s:?}");
    assert!(
        s[0].shaft_rad < -0.05,
        "the base sags with the motors off: {s:?}"
    );
}
