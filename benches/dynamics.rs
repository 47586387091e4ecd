//! Per-step cost of the core's dynamics *inside a running simulation*.
//!
//! Every stepping benchmark times `iters` dependent steps (each step starts from the state the
//! previous one produced) with `iter_custom`, so criterion's reported time is the time of one
//! step and its throughput is steps per second (`Throughput::Elements(1)`). The trajectory runs
//! in chunks of [`CHUNK`] steps (2 s of simulated time at 1 kHz), each chunk starting again from
//! the same (`black_box`ed) initial state: the damped motion never decays into subnormal numbers,
//! and every sample measures the same mix of deflections. The parameters and the held input go
//! through `black_box` on every step, so nothing is constant-folded or hoisted out of the loop
//! (in a real run the input changes every period).
//!
//! Targets (release build): `joint_step/linear` ≤ 15 ns, `joint_step/qbmove` ≤ 80 ns,
//! `arm_step/2dof_qbmove` ≤ 200 ns per step. These time the simulation step every simulator and
//! the firmware take (`JointPlant::step`, `ArmPlant::step`: actuators, input clamping, the
//! spring's input-only terms once per step, RK4). The `*_generic` benches time the textbook
//! `rk4_step` on the public `Dynamics` impls, which re-evaluate everything at each stage, for
//! comparison.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vsa::base::closed_loop::damping_reference;
use vsa::base::integrate::{Dynamics, OdeState, rk4_step};
use vsa::base::model::actuation::Actuation;
use vsa::base::model::arm::{ArmPlant, Link, PlanarArm};
use vsa::base::model::joint::{JointParams, JointPlant, JointTarget};
use vsa::base::model::links::{LinkInput, LinkState};
use vsa::base::model::spring::{LinearSpring, QbmoveSpring, Spring};

/// Control period and integration step (s): the 1 kHz of every experiment.
const DT_SECS: f64 = 1e-3;
/// Steps per chunk of trajectory before restarting from the initial state.
const CHUNK: u64 = 2000;

/// Time `iters` dependent steps of `step`, restarting from `x0` every [`CHUNK`] steps.
fn time_chain<X: Copy>(iters: u64, x0: X, mut step: impl FnMut(X) -> X) -> Duration {
    let start = Instant::now();
    let mut left = iters;
    while left > 0 {
        let n = left.min(CHUNK);
        let mut x = black_box(x0);
        for _ in 0..n {
            x = step(x);
        }
        black_box(x);
        left -= n;
    }
    start.elapsed()
}

/// Time `iters` dependent in-place steps of a plant, restarting from a copy of `plant0` every
/// [`CHUNK`] steps (the plant is large: moving it by value each step would time the copy).
fn time_plant<P: Copy>(iters: u64, plant0: &P, mut step: impl FnMut(&mut P)) -> Duration {
    let start = Instant::now();
    let mut left = iters;
    while left > 0 {
        let n = left.min(CHUNK);
        let mut plant = black_box(*plant0);
        for _ in 0..n {
            step(&mut plant);
        }
        black_box(&plant);
        left -= n;
    }
    start.elapsed()
}

/// RK4 steps of `sys` under a held input (the same value at the three RK4 instants).
fn bench_rk4<S: Dynamics>(
    c: &mut Criterion,
    group: &str,
    name: &str,
    sys: S,
    x0: S::State,
    input: S::Input,
) where
    S::Input: Copy,
{
    let u = [input; 3];
    // The chunk's trajectory must stay a valid motion (no blow-up at 1 ms).
    let mut x = x0;
    for _ in 0..CHUNK {
        x = rk4_step(&sys, 0.0, &x, DT_SECS, &u);
    }
    assert!(x.is_finite(), "{group}/{name}: the trajectory diverged");
    let mut g = c.benchmark_group(group);
    g.throughput(Throughput::Elements(1));
    g.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let h = black_box(DT_SECS);
            time_chain(iters, x0, |x| {
                rk4_step(black_box(&sys), 0.0, &x, h, black_box(&u))
            })
        })
    });
    g.finish();
}

/// Dependent `JointPlant::step`s under a held target.
fn bench_plant<S: Spring + Copy>(
    c: &mut Criterion,
    name: &str,
    plant0: JointPlant<S>,
    target: JointTarget,
) {
    let mut g = c.benchmark_group("joint_step");
    g.throughput(Throughput::Elements(1));
    g.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let h = black_box(DT_SECS);
            time_plant(iters, &plant0, |plant| {
                plant.step(h, black_box(&[target]), black_box([0.0]));
            })
        })
    });
    g.finish();
}

/// The §2.4.1 joint with its linear spring at `k = 0.65`, released from 0.5 rad.
fn joint_linear(c: &mut Criterion) {
    let p = JointParams::<LinearSpring>::PAPER_2_4_1;
    p.check_step(DT_SECS, 1.0)
        .expect("1 ms is inside the RK4 bound");
    let input = LinkInput {
        equilibrium_rad: [0.0],
        stiffness_input: [0.65],
        external_torque_nm: [0.0],
    };
    bench_rk4(
        c,
        "joint_step",
        "linear_generic",
        p,
        LinkState::new([0.5], [0.0]),
        input,
    );
    let mut plant0 = JointPlant::at_rest(p, Actuation::INSTANT, Actuation::INSTANT, [0.0], [0.65]);
    plant0.x.q[0] = 0.5;
    let target = JointTarget {
        equilibrium_rad: 0.0,
        stiffness_input: 0.65,
    };
    bench_plant(c, "linear", plant0, target);
}

/// The same joint with the qbmove spring of eq. (87) at preset 0.3 rad, released from 0.3 rad of
/// deflection (σ swings between about 1.6 and 4.9 N m/rad over the oscillation).
fn joint_qbmove(c: &mut Criterion) {
    let base = JointParams::<LinearSpring>::PAPER_2_4_1;
    let p = JointParams::new(
        base.inertia_kg_m2,
        base.damping_nm_s_per_rad,
        QbmoveSpring::PAPER_EQ_87,
    )
    .expect("valid joint");
    p.check_step(DT_SECS, 0.5)
        .expect("1 ms is inside the RK4 bound");
    let input = LinkInput {
        equilibrium_rad: [0.0],
        stiffness_input: [0.3],
        external_torque_nm: [0.0],
    };
    bench_rk4(
        c,
        "joint_step",
        "qbmove_generic",
        p,
        LinkState::new([0.3], [0.0]),
        input,
    );
    let mut plant0 = JointPlant::at_rest(p, Actuation::INSTANT, Actuation::INSTANT, [0.0], [0.3]);
    plant0.x.q[0] = 0.3;
    let target = JointTarget {
        equilibrium_rad: 0.0,
        stiffness_input: 0.3,
    };
    bench_plant(c, "qbmove", plant0, target);
}

/// The §2.4.1 closed loop of the firmware reference: 5000 periods of measure, eq. (23), target
/// conversion, a plant step and the state hash. Time is per run; throughput is per step.
fn damping_run(c: &mut Criterion) {
    let summary = damping_reference(0.0683).expect("the reference run is valid");
    let steps = summary.steps;
    assert_eq!(steps, 5000);
    let mut g = c.benchmark_group("damping_run");
    g.throughput(Throughput::Elements(steps));
    g.bench_function("5s_1khz", |b| {
        b.iter(|| damping_reference(black_box(0.0683)).expect("valid"))
    });
    g.finish();
}

fn arm_state<const N: usize>(q: [f64; N], qd: [f64; N]) -> LinkState<N> {
    LinkState {
        q: q.into(),
        qd: qd.into(),
    }
}

fn held<const N: usize, S: Spring>(
    arm: &PlanarArm<N, S>,
    stiffness_input: [f64; N],
) -> LinkInput<N> {
    let mut u = LinkInput {
        equilibrium_rad: [0.0; N],
        stiffness_input,
        external_torque_nm: [0.0; N],
    };
    for (u, s) in u.stiffness_input.iter_mut().zip(&arm.springs) {
        *u = s.input_range().clamp(*u);
    }
    u
}

/// Planar arms: 2 links with qbmove springs (the target), with linear springs, and 3 links with
/// qbmove springs under gravity.
fn arm_step(c: &mut Criterion) {
    let links2 = [Link::QBMOVE_CUBE, Link::PAPER_2_4_1];
    let x0 = arm_state([0.3, -0.4], [0.0, 1.0]);

    let arm =
        PlanarArm::new(links2, [0.01; 2], [QbmoveSpring::PAPER_EQ_87; 2], 0.0).expect("valid arm");
    let u = held(&arm, [0.3, 0.2]);
    bench_rk4(c, "arm_step", "2dof_qbmove_generic", arm, x0, u);
    bench_arm_plant(c, "2dof_qbmove", arm, x0, [0.3, 0.2]);

    let arm =
        PlanarArm::new(links2, [0.01; 2], [LinearSpring::PAPER_2_4_1; 2], 0.0).expect("valid arm");
    bench_arm_plant(c, "2dof_linear", arm, x0, [1.0, 0.65]);

    let arm = PlanarArm::new(
        [Link::QBMOVE_CUBE, Link::QBMOVE_CUBE, Link::PAPER_2_4_1],
        [0.01; 3],
        [QbmoveSpring::PAPER_EQ_87; 3],
        9.81,
    )
    .expect("valid arm");
    let x0 = arm_state([0.2, -0.3, 0.4], [0.0, 0.5, -0.5]);
    bench_arm_plant(c, "3dof_qbmove_gravity", arm, x0, [0.5, 0.4, 0.3]);
}

/// Dependent `ArmPlant::step`s from `x0` under held stiffness inputs, equilibria at 0.
fn bench_arm_plant<const N: usize, S: Spring + Copy>(
    c: &mut Criterion,
    name: &str,
    arm: PlanarArm<N, S>,
    x0: LinkState<N>,
    stiffness_input: [f64; N],
) {
    let mut plant0 = ArmPlant::at_rest(
        arm,
        Actuation::INSTANT,
        Actuation::INSTANT,
        [0.0; N],
        stiffness_input,
    );
    plant0.x = x0;
    let mut targets = [JointTarget {
        equilibrium_rad: 0.0,
        stiffness_input: 0.0,
    }; N];
    for (t, u) in targets.iter_mut().zip(stiffness_input) {
        t.stiffness_input = u;
    }
    let mut check = plant0;
    for _ in 0..CHUNK {
        check.step(DT_SECS, &targets, [0.0; N]);
    }
    assert!(
        check.x.is_finite(),
        "arm_step/{name}: the trajectory diverged"
    );
    let mut g = c.benchmark_group("arm_step");
    g.throughput(Throughput::Elements(1));
    g.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let h = black_box(DT_SECS);
            time_plant(iters, &plant0, |plant| {
                plant.step(h, black_box(&targets), black_box([0.0; N]));
            })
        })
    });
    g.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .sample_size(40)
}

criterion_group! {
    name = dynamics;
    config = config();
    targets = joint_linear, joint_qbmove, damping_run, arm_step
}
criterion_main!(dynamics);
