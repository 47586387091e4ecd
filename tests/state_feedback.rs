//! Whole-arm full-state feedback through the one loop: an LQR `u = u* − K (x − x*)` on a
//! vertical 2-DoF arm with a VSA in each joint, computed from the discrete model's Jacobians,
//! run by `vsa::base::run::run` on the core's plant-backed device, settles where the linear
//! model `δx_{k+1} = (A − BK) δx_k` says it does.
//!
//! The arm: link 1 a qbmove cube, link 2 the D3.2.2 §2.4.1 link, gravity 9.81 m/s², linear
//! springs `k ∈ [0.3, 1]` N m/rad held at 0.65, `b = 0.01` N m s/rad, instant actuation, 1 kHz.
//! The equilibrium at `q* = (0.3, −0.4)` rad needs the spring deflections that hold gravity:
//! `k (q* − r*) = −G(q*)`, so `r* = q* + G(q*)/k`.

use std::convert::Infallible;
use std::sync::atomic::AtomicBool;

use nalgebra::{SMatrix, SVector};
use vsa::base::control::Controller;
use vsa::base::device::{DeviceConfig, PlantDevice};
use vsa::base::disturbance::Impact;
use vsa::base::hal::{JointCommand, JointState};
use vsa::base::model::actuation::Actuation;
use vsa::base::model::arm::{ArmPlant, PlanarArm};
use vsa::base::model::discrete::Arm2Model;
use vsa::base::model::spring::LinearSpring;
use vsa::base::run::{Observer, RunSpec, Tick, run};

const DT_SECS: f64 = 1e-3;
const K_HOLD: f64 = 0.65;
const Q_STAR: [f64; 2] = [0.3, -0.4];
/// Initial offset from the equilibrium (rad).
const OFFSET: [f64; 2] = [0.05, -0.05];
/// Settling band (rad): 10 % of the offset.
const BAND: f64 = 0.005;
const DURATION_SECS: f64 = 4.0;

fn arm() -> PlanarArm<2, LinearSpring> {
    PlanarArm::paper_two_link(9.81).expect("valid arm")
}

/// `(x*, u*)`: at rest at `q*`, equilibria holding gravity, stiffness `K_HOLD`.
fn equilibrium() -> (SVector<f64, 4>, SVector<f64, 4>) {
    let arm = arm();
    let q = SVector::<f64, 2>::from(Q_STAR);
    let g = arm.gravity(&q);
    let x = SVector::<f64, 4>::new(q[0], q[1], 0.0, 0.0);
    let u = SVector::<f64, 4>::new(q[0] + g[0] / K_HOLD, K_HOLD, q[1] + g[1] / K_HOLD, K_HOLD);
    (x, u)
}

/// The discrete-time LQR gain for `(A, B, Q, R)` by iterating the Riccati recursion to its
/// fixed point: `P = Q + Aᵀ P A − Aᵀ P B (R + Bᵀ P B)⁻¹ Bᵀ P A`, `K = (R + Bᵀ P B)⁻¹ Bᵀ P A`.
fn dlqr(
    a: &SMatrix<f64, 4, 4>,
    b: &SMatrix<f64, 4, 4>,
    q: &SMatrix<f64, 4, 4>,
    r: &SMatrix<f64, 4, 4>,
) -> SMatrix<f64, 4, 4> {
    let mut p = *q;
    let mut k = SMatrix::<f64, 4, 4>::zeros();
    for _ in 0..200_000 {
        let s = r + b.transpose() * p * b;
        let k_new = s.try_inverse().expect("R + BᵀPB is positive definite") * b.transpose() * p * a;
        let p_new = q + a.transpose() * p * (a - b * k_new);
        let change = (p_new - p).amax() / p_new.amax();
        p = p_new;
        k = k_new;
        if change < 1e-14 {
            break;
        }
    }
    k
}

/// `u = u* − K (x − x*)`, the stiffness clamped into the spring's range.
struct Lqr {
    k: SMatrix<f64, 4, 4>,
    x_eq: SVector<f64, 4>,
    u_eq: SVector<f64, 4>,
}

impl Controller for Lqr {
    type Error = Infallible;
    fn joints(&self) -> Option<usize> {
        Some(2)
    }
    fn step(
        &mut self,
        _t_ns: u64,
        states: &[JointState],
        commands: &mut [JointCommand],
    ) -> Result<(), Infallible> {
        let x = SVector::<f64, 4>::new(
            states[0].shaft_rad,
            states[1].shaft_rad,
            states[0].shaft_rad_per_sec,
            states[1].shaft_rad_per_sec,
        );
        let u = self.u_eq - self.k * (x - self.x_eq);
        for (i, c) in commands.iter_mut().enumerate() {
            *c = JointCommand::EquilibriumStiffness {
                equilibrium_rad: u[2 * i],
                stiffness_nm_per_rad: u[2 * i + 1].clamp(0.3, 1.0),
            };
        }
        Ok(())
    }
}

/// The joint positions at every tick.
#[derive(Default)]
struct Positions(Vec<[f64; 2]>);

impl Observer for Positions {
    type Error = Infallible;
    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), Infallible> {
        self.0
            .push([tick.states[0].shaft_rad, tick.states[1].shaft_rad]);
        Ok(())
    }
}

/// Last time (s) `max_i |q_i − q*_i| > BAND`, interpolating nothing (tick resolution).
fn settling(errors: &[[f64; 2]]) -> f64 {
    let last_out = errors
        .iter()
        .rposition(|e| e[0].abs().max(e[1].abs()) > BAND)
        .map_or(0, |k| k + 1);
    last_out as f64 * DT_SECS
}

/// Run the loop with gain `k` from the offset start; the errors `q − q*` at every tick.
fn closed_loop(k: SMatrix<f64, 4, 4>) -> Vec<[f64; 2]> {
    let (x_eq, u_eq) = equilibrium();
    let mut plant = ArmPlant::at_rest(
        arm(),
        Actuation::INSTANT,
        Actuation::INSTANT,
        [u_eq[0], u_eq[2]],
        [K_HOLD; 2],
    );
    plant.x.q = SVector::from([Q_STAR[0] + OFFSET[0], Q_STAR[1] + OFFSET[1]]);
    let mut device =
        PlantDevice::new(plant, DeviceConfig::default(), Impact::NONE).expect("valid device");
    let spec = RunSpec::new(1_000_000, (DURATION_SECS * 1e9) as u64);
    let mut states = [JointState::default(); 2];
    let mut commands = [JointCommand::EquilibriumStiffness {
        equilibrium_rad: 0.0,
        stiffness_nm_per_rad: K_HOLD,
    }; 2];
    let mut positions = Positions::default();
    let outcome = run(
        &mut device,
        Lqr { k, x_eq, u_eq },
        &spec,
        &AtomicBool::new(false),
        &mut states,
        &mut commands,
        &mut positions,
    )
    .expect("observer never fails");
    assert!(outcome.completed(), "{outcome:?}");
    positions
        .0
        .iter()
        .map(|q| [q[0] - Q_STAR[0], q[1] - Q_STAR[1]])
        .collect()
}

#[test]
fn lqr_through_the_loop_settles_where_the_linear_model_says() {
    let (x_eq, u_eq) = equilibrium();
    let model = Arm2Model::new(arm(), Actuation::INSTANT, Actuation::INSTANT).expect("model");
    // The equilibrium is one: the step leaves it in place.
    let next = model.step(&x_eq, &u_eq, DT_SECS).expect("in range");
    assert!((next - x_eq).amax() < 1e-12, "not an equilibrium: {next}");
    let (a, b) = model.jacobians(&x_eq, &u_eq, DT_SECS).expect("in range");
    let q = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::from([100.0, 100.0, 1.0, 1.0]));
    let r = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::from([1.0, 10.0, 1.0, 10.0]));
    let k = dlqr(&a, &b, &q, &r);
    let closed = a - b * k;
    let spectral = closed
        .complex_eigenvalues()
        .iter()
        .map(|l| (l.re * l.re + l.im * l.im).sqrt())
        .fold(0.0, f64::max);
    assert!(spectral < 1.0, "unstable closed loop: |λ| = {spectral}");

    // The linear model's prediction from the same offset.
    let mut dx = SVector::<f64, 4>::new(OFFSET[0], OFFSET[1], 0.0, 0.0);
    let ticks = (DURATION_SECS / DT_SECS) as usize + 1;
    let mut linear = Vec::with_capacity(ticks);
    for _ in 0..ticks {
        linear.push([dx[0], dx[1]]);
        dx = closed * dx;
    }
    let sim = closed_loop(k);
    assert_eq!(sim.len(), ticks);
    let worst = sim
        .iter()
        .zip(&linear)
        .map(|(s, l)| (s[0] - l[0]).abs().max((s[1] - l[1]).abs()))
        .fold(0.0, f64::max);
    let (t_sim, t_lin) = (settling(&sim), settling(&linear));
    let open = settling(&closed_loop(SMatrix::zeros()));
    eprintln!(
        "LQR on the vertical 2-DoF arm: settling {t_sim:.3} s (linear model {t_lin:.3} s, no \
         feedback {open:.3} s); largest distance to the linear prediction {worst:.2e} rad \
         (offset {:.2} rad); closed-loop spectral radius {spectral:.6}",
        OFFSET[0]
    );
    // Nonlinear terms are second order in the offset: a few percent of it at most.
    assert!(worst < 0.05 * OFFSET[0], "{worst}");
    assert!(
        (t_sim - t_lin).abs() <= 0.05 * t_lin + 0.01,
        "{t_sim} vs {t_lin}"
    );
    assert!(t_sim < 0.5 * DURATION_SECS, "{t_sim}");
    // Without feedback the lightly damped arm is still outside the band at the end.
    assert!(open > 2.0 * t_sim, "open loop settles at {open} s");
    let last = sim.last().expect("ticks");
    assert!(
        last[0].abs().max(last[1].abs()) < 1e-3 * OFFSET[0],
        "{last:?}"
    );
}
