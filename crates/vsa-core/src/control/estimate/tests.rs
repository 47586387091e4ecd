extern crate std;

use std::vec;

use super::*;
use crate::device::{DeviceConfig, PlantDevice, SimError};
use crate::disturbance::Impact;
use crate::model::actuation::Actuation;
use crate::model::joint::{JointParams, JointPlant};
use crate::model::spring::QbmoveSpring;
use crate::model::torque::CoulombFriction;

const SPRING: QbmoveSpring = QbmoveSpring::PAPER_EQ_87;

fn device(inertia: f64, damping: f64, preset: f64) -> PlantDevice<JointPlant<QbmoveSpring>, 1> {
    let params = JointParams::new(inertia, damping, SPRING).expect("valid");
    let servo = Actuation::new(Some(40.0), None).expect("valid");
    let plant = JointPlant::at_rest(params, servo, Actuation::INSTANT, [0.1], [preset]);
    PlantDevice::new(plant, DeviceConfig::default(), Impact::NONE).expect("device")
}

fn test(preset: f64, step: f64) -> StepTest {
    StepTest {
        joint: 0,
        preset_rad: preset,
        step_rad: step,
        period_ns: 2_000_000,
        settle_ns: 200_000_000,
    }
}

fn estimate(
    dev: &mut PlantDevice<JointPlant<QbmoveSpring>, 1>,
    t: &StepTest,
    samples: usize,
) -> Result<StepEstimate, EstimateError<SimError>> {
    let mut states = [JointState::default()];
    let mut record = vec![JointState::default(); samples];
    estimate_step_response(dev, &SPRING, t, &mut states, &mut record)
}

#[test]
fn recovers_inertia_and_damping_of_a_qbmove_joint_behind_a_servo() {
    for &(inertia, damping, preset, step) in &[
        (0.005, 0.02, 0.2, 0.2),
        (0.02, 0.05, 0.0, -0.3),
        (0.002, 0.004, 0.45, 0.1),
    ] {
        let mut dev = device(inertia, damping, preset);
        let e = estimate(&mut dev, &test(preset, step), 2000).expect("fits");
        let rel_i = (e.inertia_kg_m2 - inertia).abs() / inertia;
        let rel_b = (e.damping_nm_s_per_rad - damping).abs() / damping;
        assert!(rel_i < 0.005, "I: {e:?}");
        assert!(rel_b < 0.01, "β: {e:?}");
        let sigma = SPRING.stiffness(0.0, preset);
        let zeta = damping / (2.0 * libm::sqrt(sigma * inertia));
        assert!(
            (e.damping_ratio - zeta).abs() < 0.03 * zeta,
            "{e:?} ζ = {zeta}"
        );
        assert!(
            (e.natural_frequency_rad_per_sec - libm::sqrt(sigma / inertia)).abs()
                < 0.01 * libm::sqrt(sigma / inertia)
        );
        assert!(e.relative_residual < 0.01, "{e:?}");
        assert!(e.constant_torque_nm.abs() < 1e-3, "{e:?}");
        // The motors are off again.
        assert!(!dev.is_enabled());
    }
}

#[test]
fn coulomb_friction_shows_up_as_extra_damping_and_residual() {
    let (inertia, damping, preset) = (0.005, 0.02, 0.2);
    let clean = estimate(
        &mut device(inertia, damping, preset),
        &test(preset, 0.2),
        2000,
    )
    .expect("fits");
    let params = JointParams::new(inertia, damping, SPRING).expect("valid");
    let servo = Actuation::new(Some(40.0), None).expect("valid");
    let plant = JointPlant::at_rest(params, servo, Actuation::INSTANT, [0.1], [preset])
        .with_torques(CoulombFriction::new([0.003], 0.01).expect("valid"));
    let mut dev = PlantDevice::new(plant, DeviceConfig::default(), Impact::NONE).expect("dev");
    let mut states = [JointState::default()];
    let mut record = vec![JointState::default(); 2000];
    let rough = estimate_step_response(
        &mut dev,
        &SPRING,
        &test(preset, 0.2),
        &mut states,
        &mut record,
    )
    .expect("fits");
    // F = 0.003 N m: β comes out ~13 % high, I stays within 1 %, the residual grows ~300-fold.
    assert!(
        rough.damping_nm_s_per_rad > 1.1 * clean.damping_nm_s_per_rad,
        "{rough:?} vs {clean:?}"
    );
    assert!(
        (rough.inertia_kg_m2 - inertia).abs() < 0.01 * inertia,
        "{rough:?}"
    );
    assert!(
        rough.relative_residual > 50.0 * clean.relative_residual,
        "{rough:?}"
    );
}

#[test]
fn bad_responses_and_buffers_are_refused() {
    // Over-damped: ζ ≈ 2.
    let mut dev = device(0.005, 0.3, 0.2);
    let e = estimate(&mut dev, &test(0.2, 0.2), 2000).expect_err("no overshoot");
    assert!(matches!(e, EstimateError::NoOscillation { .. }), "{e:?}");
    // Too short a record for ζ = 0.13 (settles in ~2 s): 0.2 s.
    let mut dev = device(0.005, 0.02, 0.2);
    let e = estimate(&mut dev, &test(0.2, 0.2), 100).expect_err("not settled");
    assert!(matches!(e, EstimateError::NotSettled { .. }), "{e:?}");
    let e = estimate(&mut dev, &test(0.2, 0.2), 10).expect_err("short buffer");
    assert_eq!(
        e,
        EstimateError::BufferTooShort {
            buffer: "record",
            len: 10,
            required: MIN_SAMPLES
        }
    );
    let mut two = [JointState::default(); 2];
    let mut record = vec![JointState::default(); 100];
    let e = record_step(&mut dev, &test(0.2, 0.2), &mut two, &mut record).expect_err("states");
    assert!(
        matches!(
            e,
            EstimateError::BufferTooShort {
                buffer: "states",
                ..
            }
        ),
        "{e:?}"
    );
    let t = StepTest {
        joint: 1,
        ..test(0.2, 0.2)
    };
    let e = estimate(&mut dev, &t, 100).expect_err("no joint 1");
    assert!(
        matches!(e, EstimateError::Config(ConfigError { field: "joint", .. })),
        "{e:?}"
    );
}

#[test]
fn limits_are_checked_before_anything_moves() {
    let mut dev = device(0.005, 0.02, 0.2);
    let before = *dev.plant();
    let range = dev.limits(0).equilibrium_rad;
    let e = estimate(&mut dev, &test(0.2, range.max), 100).expect_err("beyond the range");
    match e {
        EstimateError::Limit {
            field: "equilibrium_rad",
            value,
            min,
            max,
        } => {
            assert!((value - (0.1 + range.max)).abs() < 1e-12);
            assert_eq!((min, max), (range.min, range.max));
        }
        other => panic!("{other:?}"),
    }
    let e = estimate(&mut dev, &test(0.9, 0.1), 100).expect_err("preset beyond");
    assert!(
        matches!(
            e,
            EstimateError::Limit {
                field: "preset_rad",
                ..
            }
        ),
        "{e:?}"
    );
    assert!(!dev.is_enabled());
    assert_eq!(dev.plant(), &before);
    assert_eq!(dev.now_ns(), 0);
}
