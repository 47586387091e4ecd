//! The discrete model against independent computations: its Jacobians against central finite
//! differences of its own step (every model size, both springs, both actuations, gravity on and
//! off, a torque hook), its continuous linearization against finite differences of the
//! textbook vector field ([`link_derivative`] plus the servo ODE of Braun et al. eq. (25)), its
//! step against the plant's, and its typed errors.
//!
//! A model size outside the aliases (`NU ≠ 2N`, `NX ∉ {2N, 6N}`) is a compile error (the
//! `const { assert!(…) }` in [`DiscreteModel::with_torques`]); it cannot be tested at run time.

// Index loops mirror the matrices' subscripts.
#![allow(clippy::needless_range_loop)]

extern crate std;

use std::println;
use std::string::ToString;

use nalgebra::{SMatrix, SVector};

use super::*;
use crate::error::{Allowed, ConfigError};
use crate::model::actuation::Actuation;
use crate::model::arm::{ArmPlant, Link, PlanarArm};
use crate::model::joint::{JointParams, JointPlant, JointTarget};
use crate::model::links::{LinkDynamics, LinkInput, LinkState, link_derivative};
use crate::model::spring::{LinearSpring, QbmoveSpring, Spring};
use crate::model::torque::{CoulombFriction, JointLimitContact, ParallelSpring, StateTorque};

// ---------------------------------------------------------------------------------------------
// Finite differences

/// Relative finite-difference step: component `j` is perturbed by `FD_STEP·max(1, |z_j|)`.
const FD_STEP: f64 = 1e-4;

/// Entrywise tolerance: `|fd − J| ≤ TOL·max(|J|, floor)`, see [`compare`].
const TOL: f64 = 1e-6;

/// The absolute floor of the comparison, relative to the row's magnitude: differences below
/// `FLOOR·row/col` are the differences' own rounding (`ε·|f|/step` is ~1e-11 here).
const FLOOR: f64 = 1e-4;

/// `∂f/∂z` at `z` by central differences with one Richardson extrapolation
/// (`(4 D(e/2) − D(e))/3`, error `O(e⁴)`), and the perturbation scale of each column.
fn fd<const R: usize, const C: usize>(
    f: impl Fn(&SVector<f64, C>) -> SVector<f64, R>,
    z: &SVector<f64, C>,
) -> (SMatrix<f64, R, C>, SVector<f64, C>) {
    let mut j = SMatrix::<f64, R, C>::zeros();
    let mut scale = SVector::<f64, C>::zeros();
    for c in 0..C {
        scale[c] = z[c].abs().max(1.0);
        let central = |e: f64| {
            let (mut p, mut m) = (*z, *z);
            p[c] += e;
            m[c] -= e;
            // The perturbation actually applied (z ± e rounds).
            (f(&p) - f(&m)) / (p[c] - m[c])
        };
        let e = FD_STEP * scale[c];
        let d = (central(0.5 * e) * 4.0 - central(e)) / 3.0;
        j.set_column(c, &d);
    }
    (j, scale)
}

/// The worst entrywise error of `exact` against the differences `diff`, relative to
/// `max(|J_ij|, FLOOR·row_i/scale_j)` with `row_i = max(1, |f_i|, max_k |J_ik|·scale_k)`;
/// panics above [`TOL`], naming the entry.
fn compare<const R: usize, const C: usize>(
    what: &str,
    exact: &SMatrix<f64, R, C>,
    diff: &SMatrix<f64, R, C>,
    value: &SVector<f64, R>,
    scale: &SVector<f64, C>,
) -> f64 {
    let mut worst = 0.0_f64;
    for i in 0..R {
        let mut row = value[i].abs().max(1.0);
        for k in 0..C {
            row = row.max(exact[(i, k)].abs() * scale[k]);
        }
        for c in 0..C {
            let floor = FLOOR * row / scale[c];
            let err = (diff[(i, c)] - exact[(i, c)]).abs() / exact[(i, c)].abs().max(floor);
            assert!(
                err <= TOL,
                "{what}: entry ({i}, {c}) is {:e}, differences give {:e} (relative error {err:e})",
                exact[(i, c)],
                diff[(i, c)]
            );
            worst = worst.max(err);
        }
    }
    worst
}

// ---------------------------------------------------------------------------------------------
// The continuous-time vector field, written independently of the model

/// `ẋ` of the model's ODE: the link by [`link_derivative`] (the hook's torque passed as the
/// external torque), seeing the commands (instant) or the actuators' positions (servo); each
/// servo coordinate by `ÿ = κ²(y* − y) − 2κẏ`.
fn vector_field<L, H, const N: usize, const NX: usize, const NU: usize>(
    model: &DiscreteModel<L, N, NX, NU, H>,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
) -> SVector<f64, NX>
where
    L: LinkDynamics<N>,
    H: StateTorque<N>,
{
    let servo = NX == 6 * N;
    let links = LinkState {
        q: SVector::<f64, N>::from_fn(|i, _| x[i]),
        qd: SVector::<f64, N>::from_fn(|i, _| x[N + i]),
    };
    let mut hook = [0.0; N];
    model
        .torques
        .add_torque(0.0, &links.q, &links.qd, &mut hook);
    let mut input = LinkInput {
        equilibrium_rad: [0.0; N],
        stiffness_input: [0.0; N],
        external_torque_nm: hook,
    };
    for i in 0..N {
        let o = 2 * N + 4 * i;
        (input.equilibrium_rad[i], input.stiffness_input[i]) = if servo {
            (x[o], x[o + 2])
        } else {
            (u[2 * i], u[2 * i + 1])
        };
    }
    let d = link_derivative(&model.links, &links, &input);
    let mut out = SVector::<f64, NX>::zeros();
    for i in 0..N {
        out[i] = d.q[i];
        out[N + i] = d.qd[i];
        if servo {
            let o = 2 * N + 4 * i;
            for (row, act, cmd) in [
                (o, &model.equilibrium_actuation, u[2 * i]),
                (o + 2, &model.stiffness_actuation, u[2 * i + 1]),
            ] {
                let kappa = act.kappa_per_sec.expect("a servo");
                out[row] = x[row + 1];
                out[row + 1] = kappa * kappa * (cmd - x[row]) - 2.0 * kappa * x[row + 1];
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// One case: every check

/// The worst relative errors of one case: the step's `(A, B)` at dt = 1e-3 and 1e-2, and
/// `(A_c, B_c)`.
struct Worst {
    step_1ms: f64,
    step_10ms: f64,
    continuous: f64,
}

fn check_model<L, H, const N: usize, const NX: usize, const NU: usize>(
    name: &str,
    model: &DiscreteModel<L, N, NX, NU, H>,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
) -> Worst
where
    L: LinkDynamics<N>,
    H: StateTorque<N>,
{
    let mut step_worst = [0.0; 2];
    for (k, h) in [1e-3, 1e-2].into_iter().enumerate() {
        let (a, b) = model.jacobians(x, u, h).expect("valid state and input");
        let next = model.step(x, u, h).expect("valid state and input");
        // The step really moves the servo (a servo case that sat at its command would leave the
        // actuator columns untested).
        if NX == 6 * N {
            for i in 0..N {
                let o = 2 * N + 4 * i;
                assert!((next[o] - x[o]).abs() > 1e-6 && (next[o + 2] - x[o + 2]).abs() > 1e-6);
            }
        }
        let (fa, sx) = fd(|z| model.step(z, u, h).expect("valid"), x);
        let (fb, su) = fd(|v| model.step(x, v, h).expect("valid"), u);
        step_worst[k] = compare(&std::format!("{name} A (dt {h})"), &a, &fa, &next, &sx).max(
            compare(&std::format!("{name} B (dt {h})"), &b, &fb, &next, &su),
        );
    }
    let (ac, bc) = model.continuous(x, u).expect("valid state and input");
    let f = vector_field(model, x, u);
    let (fa, sx) = fd(|z| vector_field(model, z, u), x);
    let (fb, su) = fd(|v| vector_field(model, x, v), u);
    let cont = compare(&std::format!("{name} A_c"), &ac, &fa, &f, &sx).max(compare(
        &std::format!("{name} B_c"),
        &bc,
        &fb,
        &f,
        &su,
    ));
    // The step's Jacobians tend to the continuous ones: (A − I)/h − A_c and B/h − B_c are O(h)
    // (leading term ½(A_c² + Ȧ_c) h), so halving h halves them.
    let gap = |h: f64| {
        let (a, b) = model.jacobians(x, u, h).expect("valid");
        let da = (a - SMatrix::<f64, NX, NX>::identity()) / h - ac;
        let db = b / h - bc;
        da.amax().max(db.amax())
    };
    let (g1, g2) = (gap(2e-7), gap(1e-7));
    let ratio = g2 / g1;
    assert!(
        g1 > 0.0 && (0.45..=0.55).contains(&ratio),
        "{name}: (A − I)/h − A_c is {g1:e} at h = 2e-7 and {g2:e} at 1e-7 (ratio {ratio})"
    );
    let w = Worst {
        step_1ms: step_worst[0],
        step_10ms: step_worst[1],
        continuous: cont,
    };
    println!(
        "{name}: worst relative error of (A, B): {:.1e} at dt 1e-3, {:.1e} at dt 1e-2; \
         of (A_c, B_c): {:.1e}; (A − I)/h → A_c at rate {ratio:.3}",
        w.step_1ms, w.step_10ms, w.continuous
    );
    w
}

// ---------------------------------------------------------------------------------------------
// Cases

/// The stiffness servo: the qbmove's 0.1 s from minimum to maximum (κ = 47.4/s).
fn servo() -> Actuation {
    Actuation::servo_from_transition(0.1).expect("valid")
}

/// The equilibrium servo, faster (κ = 94.9/s), so that a model mixing up the two coordinates'
/// servos fails.
fn servo_eq() -> Actuation {
    Actuation::servo_from_transition(0.05).expect("valid")
}

/// Per-joint data, joints 0..3 (a model of `N` joints takes the first `N`).
const Q: [f64; 3] = [0.7, -0.4, 1.1];
const QD: [f64; 3] = [-1.5, 2.0, 0.8];
const R_CMD: [f64; 3] = [0.5, -0.2, 0.9];
/// The equilibrium servos away from their commands and moving the other way.
const R_SERVO: [f64; 3] = [0.45, -0.3, 1.0];
const RD_SERVO: [f64; 3] = [-1.5, 1.0, 0.5];

/// Stiffness inputs strictly inside each spring's range, with the servo's state and rate.
trait Inputs: Spring + Copy {
    const SPRING: Self;
    /// Commands.
    const CMD: [f64; 3];
    /// The servo's position, away from the command.
    const SERVO: [f64; 3];
    /// The servo's rate, pointing away from the command.
    const RATE: [f64; 3];
}

impl Inputs for LinearSpring {
    const SPRING: Self = LinearSpring::PAPER_2_4_1;
    const CMD: [f64; 3] = [0.6, 0.45, 0.8];
    const SERVO: [f64; 3] = [0.5, 0.7, 0.65];
    const RATE: [f64; 3] = [-2.0, 1.0, -0.5];
}

impl Inputs for QbmoveSpring {
    const SPRING: Self = QbmoveSpring::PAPER_EQ_87;
    const CMD: [f64; 3] = [0.3, 0.2, 0.4];
    const SERVO: [f64; 3] = [0.2, 0.3, 0.35];
    const RATE: [f64; 3] = [-1.0, 0.5, -1.0];
}

fn state<S: Inputs, const N: usize, const NX: usize>() -> SVector<f64, NX> {
    let mut x = SVector::<f64, NX>::zeros();
    for i in 0..N {
        x[i] = Q[i];
        x[N + i] = QD[i];
        if NX == 6 * N {
            let o = 2 * N + 4 * i;
            x[o] = R_SERVO[i];
            x[o + 1] = RD_SERVO[i];
            x[o + 2] = S::SERVO[i];
            x[o + 3] = S::RATE[i];
        }
    }
    x
}

fn input<S: Inputs, const N: usize, const NU: usize>() -> SVector<f64, NU> {
    let mut u = SVector::<f64, NU>::zeros();
    for i in 0..N {
        u[2 * i] = R_CMD[i];
        u[2 * i + 1] = S::CMD[i];
    }
    u
}

fn joint<S: Inputs>() -> JointParams<S> {
    JointParams::new(0.00326, 0.01, S::SPRING).expect("valid")
}

fn arm<S: Inputs, const N: usize>(gravity: f64) -> PlanarArm<N, S> {
    let links = [
        Link::QBMOVE_CUBE,
        Link::rod(0.3, 0.2),
        Link::point_mass(0.1, 0.15),
    ];
    let damping = [0.01, 0.02, 0.005];
    PlanarArm::new(
        core::array::from_fn(|i| {
            if N == 2 && i == 1 {
                Link::PAPER_2_4_1
            } else {
                links[i]
            }
        }),
        core::array::from_fn(|i| damping[i]),
        [S::SPRING; N],
        gravity,
    )
    .expect("valid")
}

/// Both actuations of one body: `NX = 2N` instant, `NX = 6N` servo.
fn check_body<L, S: Inputs, const N: usize, const NI: usize, const NS: usize, const NU: usize>(
    name: &str,
    links: L,
) where
    L: LinkDynamics<N> + Copy,
{
    let instant = DiscreteModel::<L, N, NI, NU>::new(links, Actuation::INSTANT, Actuation::INSTANT)
        .expect("instant actuation fits NX = 2N");
    check_model(
        &std::format!("{name}, instant"),
        &instant,
        &state::<S, N, NI>(),
        &input::<S, N, NU>(),
    );
    let servo = DiscreteModel::<L, N, NS, NU>::new(links, servo_eq(), servo())
        .expect("servo actuation fits NX = 6N");
    check_model(
        &std::format!("{name}, servo"),
        &servo,
        &state::<S, N, NS>(),
        &input::<S, N, NU>(),
    );
}

#[test]
fn joint_jacobians_match_finite_differences() {
    check_body::<_, LinearSpring, 1, 2, 6, 2>("joint, linear spring", joint::<LinearSpring>());
    check_body::<_, QbmoveSpring, 1, 2, 6, 2>("joint, qbmove spring", joint::<QbmoveSpring>());
    // The aliases are these types.
    let _: JointModel<LinearSpring> =
        DiscreteModel::new(joint(), Actuation::INSTANT, Actuation::INSTANT).expect("valid");
    let _: JointServoModel<QbmoveSpring> =
        DiscreteModel::new(joint(), servo_eq(), servo()).expect("valid");
}

#[test]
fn one_link_arm_jacobians_match_finite_differences() {
    for g in [0.0, 9.81] {
        check_body::<_, LinearSpring, 1, 2, 6, 2>(
            &std::format!("1-link arm, linear spring, g = {g}"),
            arm::<LinearSpring, 1>(g),
        );
        check_body::<_, QbmoveSpring, 1, 2, 6, 2>(
            &std::format!("1-link arm, qbmove spring, g = {g}"),
            arm::<QbmoveSpring, 1>(g),
        );
    }
    let _: Arm1Model<LinearSpring> =
        DiscreteModel::new(arm(0.0), Actuation::INSTANT, Actuation::INSTANT).expect("valid");
    let _: Arm1ServoModel<QbmoveSpring> =
        DiscreteModel::new(arm(9.81), servo_eq(), servo()).expect("valid");
}

#[test]
fn two_link_arm_jacobians_match_finite_differences() {
    for g in [0.0, 9.81] {
        check_body::<_, LinearSpring, 2, 4, 12, 4>(
            &std::format!("2-link arm, linear springs, g = {g}"),
            arm::<LinearSpring, 2>(g),
        );
        check_body::<_, QbmoveSpring, 2, 4, 12, 4>(
            &std::format!("2-link arm, qbmove springs, g = {g}"),
            arm::<QbmoveSpring, 2>(g),
        );
    }
    let _: Arm2Model<LinearSpring> =
        DiscreteModel::new(arm(0.0), Actuation::INSTANT, Actuation::INSTANT).expect("valid");
    let _: Arm2ServoModel<QbmoveSpring> =
        DiscreteModel::new(arm(9.81), servo_eq(), servo()).expect("valid");
}

#[test]
fn three_link_arm_jacobians_match_finite_differences() {
    for g in [0.0, 9.81] {
        check_body::<_, LinearSpring, 3, 6, 18, 6>(
            &std::format!("3-link arm, linear springs, g = {g}"),
            arm::<LinearSpring, 3>(g),
        );
        check_body::<_, QbmoveSpring, 3, 6, 18, 6>(
            &std::format!("3-link arm, qbmove springs, g = {g}"),
            arm::<QbmoveSpring, 3>(g),
        );
    }
    let _: Arm3Model<LinearSpring> =
        DiscreteModel::new(arm(0.0), Actuation::INSTANT, Actuation::INSTANT).expect("valid");
    let _: Arm3ServoModel<QbmoveSpring> =
        DiscreteModel::new(arm(9.81), servo_eq(), servo()).expect("valid");
}

/// Friction and a parallel spring on the 2-link arm, at speeds of one to two smoothing speeds
/// (where the tanh bends, so its slope is in the Jacobian).
fn hook() -> (CoulombFriction<2>, ParallelSpring<2>) {
    (
        CoulombFriction::new([0.02, 0.01], 0.01).expect("valid"),
        ParallelSpring::new([0.5, 0.2], [0.1, -0.3]).expect("valid"),
    )
}

fn slow_state<const NX: usize>(x: SVector<f64, NX>) -> SVector<f64, NX> {
    let mut x = x;
    x[2] = 0.012;
    x[3] = -0.02;
    x
}

#[test]
fn jacobians_with_torque_hooks_match_finite_differences() {
    for g in [0.0, 9.81] {
        let m: DiscreteModel<_, 2, 4, 4, _> = DiscreteModel::with_torques(
            arm::<QbmoveSpring, 2>(g),
            hook(),
            Actuation::INSTANT,
            Actuation::INSTANT,
        )
        .expect("valid");
        check_model(
            &std::format!("2-link arm, qbmove, friction + parallel spring, g = {g}, instant"),
            &m,
            &slow_state(state::<QbmoveSpring, 2, 4>()),
            &input::<QbmoveSpring, 2, 4>(),
        );
        let m: DiscreteModel<_, 2, 12, 4, _> =
            DiscreteModel::with_torques(arm::<LinearSpring, 2>(g), hook(), servo_eq(), servo())
                .expect("valid");
        check_model(
            &std::format!("2-link arm, linear, friction + parallel spring, g = {g}, servo"),
            &m,
            &slow_state(state::<LinearSpring, 2, 12>()),
            &input::<LinearSpring, 2, 4>(),
        );
    }
    // A joint-limit contact deep in its pushing branch (so no difference crosses its onset),
    // with friction, on the joint.
    let contact = JointLimitContact::new([-1.0], [0.5], 20.0, 0.05).expect("valid");
    let friction = CoulombFriction::new([0.01], 0.01).expect("valid");
    let m: DiscreteModel<_, 1, 6, 2, _> = DiscreteModel::with_torques(
        joint::<QbmoveSpring>(),
        (contact, friction),
        servo_eq(),
        servo(),
    )
    .expect("valid");
    let mut x = state::<QbmoveSpring, 1, 6>();
    x[1] = 0.015;
    let u = input::<QbmoveSpring, 1, 2>();
    check_model("joint, qbmove, contact + friction, servo", &m, &x, &u);
}

// ---------------------------------------------------------------------------------------------
// The step is the plant's step

fn targets<const N: usize, const NU: usize>(u: &SVector<f64, NU>) -> [JointTarget; N] {
    core::array::from_fn(|i| JointTarget {
        equilibrium_rad: u[2 * i],
        stiffness_input: u[2 * i + 1],
    })
}

/// Step the plant and the model from the plant's state for `steps` steps of `h` under
/// changing commands; compare after each within `tol` (0: bit for bit).
fn step_like_the_plant<L, H, const N: usize, const NX: usize, const NU: usize>(
    name: &str,
    plant: &mut VsaPlant<L, N, H>,
    model: &DiscreteModel<L, N, NX, NU, H>,
    commands: &[SVector<f64, NU>],
    h: f64,
    tol: f64,
) where
    L: LinkDynamics<N> + Clone,
    H: StateTorque<N> + Clone,
{
    let mut x = model.state_of(plant);
    let mut worst = 0.0_f64;
    for (k, u) in commands.iter().enumerate() {
        // The plant clamps, the model rejects: the commands are inside the ranges.
        plant.step(h, &targets(u), [0.0; N]);
        x = model.step(&x, u, h).expect("valid");
        let y = model.state_of(plant);
        let err = (y - x).amax();
        worst = worst.max(err);
        if tol == 0.0 {
            assert_eq!(y, x, "{name}, step {k}: plant {y} vs model {x}");
        } else {
            assert!(err <= tol, "{name}, step {k}: plant {y} vs model {x}");
        }
    }
    println!("{name}: worst difference plant vs model {worst:e}");
}

/// Commands switching every `every` steps between two stiffness inputs and two equilibria.
fn switching<const N: usize, const NU: usize>(
    stiffness: [f64; 2],
    every: usize,
    steps: usize,
) -> std::vec::Vec<SVector<f64, NU>> {
    (0..steps)
        .map(|k| {
            let s = (k / every) % 2;
            let mut u = SVector::<f64, NU>::zeros();
            for i in 0..N {
                u[2 * i] = [0.2, -0.1][s] * (i + 1) as f64;
                u[2 * i + 1] = stiffness[(s + i) % 2];
            }
            u
        })
        .collect()
}

#[test]
fn step_is_the_plants_step_bit_for_bit_off_the_affine_path() {
    let h = 1e-3;
    // qbmove joint, instant actuation: the plant's plain RK4.
    let mut plant = JointPlant::at_rest(
        joint::<QbmoveSpring>(),
        Actuation::INSTANT,
        Actuation::INSTANT,
        [0.1],
        [0.2],
    );
    plant.x.qd[0] = 3.0;
    let model = JointModel::of_plant(&plant).expect("instant");
    step_like_the_plant(
        "qbmove joint, instant",
        &mut plant,
        &model,
        &switching::<1, 2>([0.05, 0.5], 40, 300),
        h,
        0.0,
    );
    // qbmove joint, servo actuation.
    let mut plant = JointPlant::at_rest(joint::<QbmoveSpring>(), servo_eq(), servo(), [0.1], [0.2]);
    plant.x.qd[0] = 3.0;
    let model = JointServoModel::of_plant(&plant).expect("servo");
    step_like_the_plant(
        "qbmove joint, servo",
        &mut plant,
        &model,
        &switching::<1, 2>([0.05, 0.5], 40, 300),
        h,
        0.0,
    );
    // Servo arms, both springs, with gravity; and with a hook (the plant's time is not 0 but
    // the hooks do not depend on time).
    let mut plant = ArmPlant::at_rest(
        arm::<LinearSpring, 2>(9.81),
        servo_eq(),
        servo(),
        [0.3, -0.2],
        [0.5; 2],
    );
    let model = Arm2ServoModel::of_plant(&plant).expect("servo");
    step_like_the_plant(
        "2-link servo arm, linear",
        &mut plant,
        &model,
        &switching::<2, 4>([0.35, 0.95], 40, 300),
        h,
        0.0,
    );
    let mut plant = ArmPlant::at_rest(
        arm::<QbmoveSpring, 3>(9.81),
        servo_eq(),
        servo(),
        [0.3, -0.2, 0.5],
        [0.2; 3],
    );
    let model = Arm3ServoModel::of_plant(&plant).expect("servo");
    step_like_the_plant(
        "3-link servo arm, qbmove",
        &mut plant,
        &model,
        &switching::<3, 6>([0.05, 0.5], 40, 300),
        h,
        0.0,
    );
    let mut plant = ArmPlant::at_rest(
        arm::<QbmoveSpring, 2>(9.81),
        servo_eq(),
        servo(),
        [0.3, -0.2],
        [0.2; 2],
    )
    .with_torques(hook());
    let model = DiscreteModel::<_, 2, 12, 4, _>::of_plant(&plant).expect("servo");
    step_like_the_plant(
        "2-link servo arm, qbmove, friction + parallel spring",
        &mut plant,
        &model,
        &switching::<2, 4>([0.05, 0.5], 40, 300),
        h,
        0.0,
    );
    let mut plant = ArmPlant::at_rest(
        arm::<LinearSpring, 3>(0.0),
        Actuation::INSTANT,
        Actuation::INSTANT,
        [0.3, -0.2, 0.5],
        [0.5; 3],
    );
    let model = Arm3Model::of_plant(&plant).expect("instant");
    step_like_the_plant(
        "3-link instant arm, linear",
        &mut plant,
        &model,
        &switching::<3, 6>([0.35, 0.95], 40, 300),
        h,
        0.0,
    );
}

#[test]
fn step_agrees_with_the_plants_affine_path_to_rounding() {
    let mut plant = JointPlant::paper_2_4_1();
    plant.x.q[0] = 0.4;
    plant.x.qd[0] = -2.0;
    let model = JointModel::of_plant(&plant).expect("instant");
    step_like_the_plant(
        "linear joint, instant (affine path)",
        &mut plant,
        &model,
        &switching::<1, 2>([0.3, 1.0], 40, 1000),
        1e-3,
        1e-12,
    );
}

#[test]
fn state_round_trips_through_the_plant() {
    let mut plant = ArmPlant::at_rest(
        arm::<QbmoveSpring, 2>(9.81),
        servo_eq(),
        servo(),
        [0.0; 2],
        [0.0; 2],
    );
    let model = Arm2ServoModel::of_plant(&plant).expect("servo");
    let x = state::<QbmoveSpring, 2, 12>();
    model.set_state(&mut plant, &x);
    assert_eq!(model.state_of(&plant), x);
    assert_eq!(plant.x.q[1], Q[1]);
    assert_eq!(plant.x.qd[0], QD[0]);
    assert_eq!(plant.equilibrium[1].value, R_SERVO[1]);
    assert_eq!(plant.equilibrium[1].rate, RD_SERVO[1]);
    assert_eq!(plant.stiffness[0].value, QbmoveSpring::SERVO[0]);
    assert_eq!(plant.stiffness[0].rate, QbmoveSpring::RATE[0]);
    let u = input::<QbmoveSpring, 2, 4>();
    let t = Arm2ServoModel::<QbmoveSpring>::targets(&u);
    assert_eq!(t[1].equilibrium_rad, R_CMD[1]);
    assert_eq!(t[1].stiffness_input, QbmoveSpring::CMD[1]);
    // An instant model's state is the link's only.
    let mut plant = ArmPlant::at_rest(
        arm::<LinearSpring, 2>(0.0),
        Actuation::INSTANT,
        Actuation::INSTANT,
        [0.3, -0.1],
        [0.5; 2],
    );
    let model = Arm2Model::of_plant(&plant).expect("instant");
    let x = state::<LinearSpring, 2, 4>();
    model.set_state(&mut plant, &x);
    assert_eq!(model.state_of(&plant), x);
    assert_eq!(plant.equilibrium[0].value, 0.3);
}

// ---------------------------------------------------------------------------------------------
// Errors

#[test]
fn an_input_outside_its_range_is_an_error_naming_joint_field_value_and_range() {
    let x = state::<LinearSpring, 1, 2>();
    let m = JointModel::new(
        JointParams::PAPER_2_4_1,
        Actuation::INSTANT,
        Actuation::INSTANT,
    )
    .expect("valid");
    let u = SVector::<f64, 2>::new(0.1, 1.5);
    let expected = ModelError::Input {
        joint: 0,
        source: ConfigError::new(
            "stiffness_input",
            1.5,
            Allowed::Range { min: 0.3, max: 1.0 },
        ),
    };
    assert_eq!(m.step(&x, &u, 1e-3), Err(expected));
    assert_eq!(m.jacobians(&x, &u, 1e-3), Err(expected));
    assert_eq!(m.continuous(&x, &u), Err(expected));
    let msg = expected.to_string();
    assert!(
        msg.contains("joint 0")
            && msg.contains("stiffness_input = 1.5")
            && msg.contains("[0.3, 1]"),
        "{msg}"
    );
    // The range's ends are inside.
    for k in [0.3, 1.0] {
        assert!(m.step(&x, &SVector::<f64, 2>::new(0.1, k), 1e-3).is_ok());
        assert!(
            m.jacobians(&x, &SVector::<f64, 2>::new(0.1, k), 1e-3)
                .is_ok()
        );
    }
    // A qbmove preset below 0 on the second joint of a servo arm.
    let m = Arm2ServoModel::new(arm::<QbmoveSpring, 2>(9.81), servo_eq(), servo()).expect("valid");
    let x = state::<QbmoveSpring, 2, 12>();
    let mut u = input::<QbmoveSpring, 2, 4>();
    u[3] = -0.1;
    let expected = ModelError::Input {
        joint: 1,
        source: ConfigError::new(
            "stiffness_input",
            -0.1,
            Allowed::Range {
                min: 0.0,
                max: QbmoveSpring::DEFAULT_PRESET_MAX_RAD,
            },
        ),
    };
    assert_eq!(m.step(&x, &u, 1e-3), Err(expected));
    assert_eq!(m.jacobians(&x, &u, 1e-3), Err(expected));
    assert_eq!(m.continuous(&x, &u), Err(expected));
    assert!(
        expected
            .to_string()
            .starts_with("joint 1: stiffness_input = -0.1")
    );
    // Above the preset maximum on the first joint.
    u[3] = 0.2;
    u[1] = 0.6;
    assert!(matches!(
        m.step(&x, &u, 1e-3),
        Err(ModelError::Input { joint: 0, source }) if source.value == 0.6
    ));
}

#[test]
fn a_non_finite_state_or_input_is_an_error_never_a_panic() {
    let m = Arm2Model::new(
        arm::<QbmoveSpring, 2>(9.81),
        Actuation::INSTANT,
        Actuation::INSTANT,
    )
    .expect("valid");
    let u = input::<QbmoveSpring, 2, 4>();
    for (index, bad) in [(0, f64::NAN), (3, f64::INFINITY), (2, f64::NEG_INFINITY)] {
        let mut x = state::<QbmoveSpring, 2, 4>();
        x[index] = bad;
        let check = |r: Result<(), ModelError>| match r {
            Err(ModelError::NonFinite {
                field: "state",
                index: i,
                value,
            }) => {
                assert_eq!(i, index);
                assert!(value.is_nan() == bad.is_nan() && (bad.is_nan() || value == bad));
            }
            other => panic!("state[{index}] = {bad}: {other:?}"),
        };
        check(m.step(&x, &u, 1e-3).map(|_| ()));
        check(m.jacobians(&x, &u, 1e-3).map(|_| ()));
        check(m.continuous(&x, &u).map(|_| ()));
    }
    let x = state::<QbmoveSpring, 2, 4>();
    let mut u = input::<QbmoveSpring, 2, 4>();
    u[2] = f64::NAN;
    assert!(matches!(
        m.step(&x, &u, 1e-3),
        Err(ModelError::NonFinite { field: "input", index: 2, value }) if value.is_nan()
    ));
    // A NaN stiffness input is not finite (not "outside the range").
    u[2] = 0.0;
    u[1] = f64::NAN;
    assert!(matches!(
        m.jacobians(&x, &u, 1e-3),
        Err(ModelError::NonFinite {
            field: "input",
            index: 1,
            ..
        })
    ));
    // A servo state's NaN (the actuator's rate).
    let m = Arm2ServoModel::new(arm::<QbmoveSpring, 2>(9.81), servo_eq(), servo()).expect("valid");
    let mut x = state::<QbmoveSpring, 2, 12>();
    x[11] = f64::NAN;
    let u = input::<QbmoveSpring, 2, 4>();
    assert!(matches!(
        m.jacobians(&x, &u, 1e-3),
        Err(ModelError::NonFinite {
            field: "state",
            index: 11,
            ..
        })
    ));
    // Huge but finite states do not panic (the values may overflow; that is the caller's).
    let mut x = state::<QbmoveSpring, 2, 12>();
    x[0] = 1e200;
    x[3] = -1e200;
    let _ = m.step(&x, &u, 1e-3);
    let _ = m.jacobians(&x, &u, 1e-3);
    let _ = m.continuous(&x, &u);
}

#[test]
fn actuation_that_does_not_fit_the_model_is_refused() {
    let rate = Actuation::rate_from_transition(0.1, 0.575).expect("valid");
    let servo_rate = Actuation::new(Some(47.4), Some(5.0)).expect("valid");
    let instant_fields = "instant actuation (use NX = 6N for a servo)";
    let servo_fields = "a servo without rate limit (rate-limited actuation has no Jacobian)";
    let act = |field, expected| Some(ModelError::Actuation { field, expected });
    // Instant models: any lag is refused, naming the coordinate.
    assert_eq!(
        JointModel::new(joint::<QbmoveSpring>(), servo(), Actuation::INSTANT).err(),
        act("equilibrium_actuation", instant_fields)
    );
    assert_eq!(
        Arm2Model::new(arm::<LinearSpring, 2>(0.0), Actuation::INSTANT, rate).err(),
        act("stiffness_actuation", instant_fields)
    );
    assert_eq!(
        Arm3Model::new(arm::<LinearSpring, 3>(0.0), Actuation::INSTANT, servo()).err(),
        act("stiffness_actuation", instant_fields)
    );
    // Servo models: a rate limit (with or without the servo), or no servo, is refused.
    assert_eq!(
        JointServoModel::new(joint::<QbmoveSpring>(), servo(), rate).err(),
        act("stiffness_actuation", servo_fields)
    );
    assert_eq!(
        Arm1ServoModel::new(arm::<QbmoveSpring, 1>(0.0), servo_rate, servo()).err(),
        act("equilibrium_actuation", servo_fields)
    );
    assert_eq!(
        Arm2ServoModel::new(arm::<QbmoveSpring, 2>(0.0), Actuation::INSTANT, servo()).err(),
        act("equilibrium_actuation", servo_fields)
    );
    let plant = JointPlant::at_rest(joint::<QbmoveSpring>(), servo(), rate, [0.0], [0.1]);
    assert_eq!(
        JointServoModel::of_plant(&plant).err(),
        act("stiffness_actuation", servo_fields)
    );
    assert!(
        ModelError::Actuation {
            field: "stiffness_actuation",
            expected: servo_fields
        }
        .to_string()
        .starts_with("stiffness_actuation: this model needs a servo")
    );
    assert!(Arm3ServoModel::new(arm::<QbmoveSpring, 3>(0.0), servo_eq(), servo()).is_ok());
}
