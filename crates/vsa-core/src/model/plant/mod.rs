//! The one plant type: a body of `N` joints ([`LinkDynamics`]), its springs, the actuators of
//! each joint's equilibrium and stiffness input ([`crate::model::actuation`]), and a
//! state-dependent torque hook ([`StateTorque`]).
//!
//! [`VsaPlant`] serves the 1-DoF joint ([`crate::model::joint::JointPlant`], `N = 1`) and the
//! planar arm ([`crate::model::arm::ArmPlant`]) with one set of methods: measure, impacts,
//! [`step`](VsaPlant::step), [`advance_to`](VsaPlant::advance_to) and the event-located
//! [`step_located`](VsaPlant::step_located).
//!
//! # One step
//! Over a step of length `h` the actuators follow their held commands in closed form
//! ([`ActuatorState::advance`]), giving each joint's equilibrium `r` and stiffness input `u` at
//! the three instants RK4 samples (start, middle, end). The spring's input-only term (its
//! *torque coefficient*: the linear spring's `k`, the qbmove's `2k·cosh(a·d)`) is computed once
//! per distinct sample, then RK4 integrates the link with those values at its stages:
//! `τ = τ_ext + τ_hook(t, q, q̇) − τ_e(q − r, c) − B q̇`, `q̈ = M⁻¹(τ − C q̇ − G)`.
//!
//! # Fast path
//! With a linear body (constant `M`, no `C`, no `G`: the joint), linear springs, no hook and
//! held inputs, the RK4 step is an affine map `x ↦ Φx + γ` of the state (`affine`); it is
//! built once from `2N + 1` RK4 steps and reused while its inputs are unchanged (rebuilt at
//! each stiffness switch). The map *is* the RK4 step, rearranged: the trajectories agree to
//! rounding (tested).

// Index loops mirror per-joint subscripts (r_i, u_i, c_i) across several arrays.
#![allow(clippy::needless_range_loop)]

mod affine;

use nalgebra::SVector;

use crate::disturbance::{DisturbanceKind, Impact};
use crate::hal::JointState;
use crate::integrate::{Dynamics, Located, OdeState, rk4_step, rk4_step_located};
use crate::model::actuation::{Actuation, ActuatorState};
use crate::model::joint::JointTarget;
use crate::model::links::{LinkDynamics, LinkState};
use crate::model::spring::Spring;
use crate::model::torque::StateTorque;

use affine::AffineStep;

/// A body with its actuators and torque hook. See the [module docs](self).
///
/// Two plants are equal when their parameters and states are (the cached affine map, a pure
/// function of them, is not compared).
#[derive(Clone, Copy, Debug)]
pub struct VsaPlant<L, const N: usize, H = ()> {
    /// The body: the link dynamics and each joint's spring and viscous friction.
    pub links: L,
    /// Torques that depend on the state, evaluated at every RK4 stage (`()`: none).
    pub torques: H,
    /// How each equilibrium follows its command.
    pub equilibrium_actuation: Actuation,
    /// How each stiffness input follows its command.
    pub stiffness_actuation: Actuation,
    /// Simulated time (s).
    pub t_secs: f64,
    /// Joint state `(q, q̇)`.
    pub x: LinkState<N>,
    /// Equilibrium actuators.
    pub equilibrium: [ActuatorState; N],
    /// Stiffness actuators.
    pub stiffness: [ActuatorState; N],
    /// The last affine step map (linear body and springs, held inputs), reused while its key
    /// holds.
    affine: Option<AffineStep<N>>,
}

impl<L: PartialEq, const N: usize, H: PartialEq> PartialEq for VsaPlant<L, N, H> {
    fn eq(&self, other: &Self) -> bool {
        self.links == other.links
            && self.torques == other.torques
            && self.equilibrium_actuation == other.equilibrium_actuation
            && self.stiffness_actuation == other.stiffness_actuation
            && self.t_secs == other.t_secs
            && self.x == other.x
            && self.equilibrium == other.equilibrium
            && self.stiffness == other.stiffness
    }
}

/// What the link equations see at one RK4 stage, per joint: the equilibrium, the spring's
/// torque coefficient and the external torque.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct StageInput<const N: usize> {
    pub(crate) r: [f64; N],
    pub(crate) c: [f64; N],
    pub(crate) tau: [f64; N],
}

/// The link equations with the springs' torque coefficients given: what a step integrates.
pub(crate) struct Stages<'a, L: LinkDynamics<N>, H, const N: usize> {
    pub(crate) links: &'a L,
    pub(crate) torques: &'a H,
    /// The body's parameter-only terms, once per step (kept in registers across the stages,
    /// which call the opaque `libm` functions).
    pub(crate) prepared: L::Prepared,
}

impl<'a, L: LinkDynamics<N>, H, const N: usize> Stages<'a, L, H, N> {
    /// The link equations of `links` with the hook `torques`.
    #[inline]
    pub(crate) fn new(links: &'a L, torques: &'a H) -> Self {
        Self {
            links,
            torques,
            prepared: links.prepare(),
        }
    }
}

impl<L: LinkDynamics<N>, H: StateTorque<N>, const N: usize> Stages<'_, L, H, N> {
    /// The net joint torque `τ_ext + τ_hook − τ_e − B q̇`.
    #[inline]
    pub(crate) fn net_torque(&self, t_secs: f64, x: &LinkState<N>, u: &StageInput<N>) -> [f64; N] {
        let mut ext = u.tau;
        if !H::NONE {
            self.torques.add_torque(t_secs, &x.q, &x.qd, &mut ext);
        }
        let mut tau = [0.0; N];
        for (i, t) in tau.iter_mut().enumerate() {
            let s = self.links.spring(i);
            *t = ext[i]
                - s.torque_with(x.q[i] - u.r[i], u.c[i])
                - self.links.damping_nm_s_per_rad(i) * x.qd[i];
        }
        tau
    }
}

impl<L: LinkDynamics<N>, H: StateTorque<N>, const N: usize> Dynamics for Stages<'_, L, H, N> {
    type State = LinkState<N>;
    type Input = StageInput<N>;
    #[inline]
    fn derivative(&self, t_secs: f64, x: &LinkState<N>, u: &StageInput<N>) -> LinkState<N> {
        let tau = self.net_torque(t_secs, x, u);
        LinkState {
            q: x.qd,
            qd: self.links.acceleration_prepared(&self.prepared, x, &tau),
        }
    }
}

/// Advance every joint's actuators by `h_secs` under the held `targets` (stiffness targets
/// clamped into the spring's range) and return the stage inputs: `r` and the torque
/// coefficient at the start, middle and end of the step. The coefficient is computed once per
/// distinct input sample (a held input: once).
// The plant passes its fields and the model its unpacked state: both own the same parts, so
// they are passed one by one rather than bundled into a struct built on every step.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn actuator_stages<L: LinkDynamics<N>, const N: usize>(
    links: &L,
    equilibrium_actuation: &Actuation,
    stiffness_actuation: &Actuation,
    equilibrium: &mut [ActuatorState; N],
    stiffness: &mut [ActuatorState; N],
    h_secs: f64,
    targets: &[JointTarget; N],
    external_torque_nm: [f64; N],
) -> [StageInput<N>; 3] {
    let mut u = [StageInput {
        r: [0.0; N],
        c: [0.0; N],
        tau: external_torque_nm,
    }; 3];
    for i in 0..N {
        let spring = links.spring(i);
        let range = spring.input_range();
        // On local copies: the compiler keeps them in registers, then writes each back once.
        let mut eq = equilibrium[i];
        let mut st = stiffness[i];
        let r = eq.advance(equilibrium_actuation, targets[i].equilibrium_rad, h_secs);
        let s = st.advance(
            stiffness_actuation,
            range.clamp(targets[i].stiffness_input),
            h_secs,
        );
        equilibrium[i] = eq;
        stiffness[i] = st;
        let mut prev: Option<(f64, f64)> = None;
        for (k, stage) in u.iter_mut().enumerate() {
            stage.r[i] = r[k];
            let c = match prev {
                Some((sp, cp)) if sp == s[k] => cp,
                _ => spring.torque_coefficient(range.clamp(s[k])),
            };
            prev = Some((s[k], c));
            stage.c[i] = c;
        }
    }
    u
}

impl<L: LinkDynamics<N>, const N: usize> VsaPlant<L, N, ()> {
    /// At rest at `q = r = equilibrium_rad`, stiffness inputs `stiffness_input` (clamped into
    /// each spring's range), time 0, no torque hook.
    pub fn at_rest(
        links: L,
        equilibrium_actuation: Actuation,
        stiffness_actuation: Actuation,
        equilibrium_rad: [f64; N],
        stiffness_input: [f64; N],
    ) -> Self {
        let mut stiffness = [ActuatorState::at_rest(0.0); N];
        let mut equilibrium = [ActuatorState::at_rest(0.0); N];
        for i in 0..N {
            stiffness[i] =
                ActuatorState::at_rest(links.spring(i).input_range().clamp(stiffness_input[i]));
            equilibrium[i] = ActuatorState::at_rest(equilibrium_rad[i]);
        }
        Self {
            links,
            torques: (),
            equilibrium_actuation,
            stiffness_actuation,
            t_secs: 0.0,
            x: LinkState::at_rest(equilibrium_rad),
            equilibrium,
            stiffness,
            affine: None,
        }
    }

    /// The same plant with the state-dependent torques `torques` acting at every RK4 stage.
    pub fn with_torques<H: StateTorque<N>>(self, torques: H) -> VsaPlant<L, N, H> {
        VsaPlant {
            links: self.links,
            torques,
            equilibrium_actuation: self.equilibrium_actuation,
            stiffness_actuation: self.stiffness_actuation,
            t_secs: self.t_secs,
            x: self.x,
            equilibrium: self.equilibrium,
            stiffness: self.stiffness,
            affine: None,
        }
    }
}

impl<L: LinkDynamics<N>, const N: usize, H: StateTorque<N>> VsaPlant<L, N, H> {
    /// Deflection of joint `i`, `q_i − r_i` (rad).
    pub fn deflection_rad(&self, i: usize) -> f64 {
        self.x.q[i] - self.equilibrium[i].value
    }

    /// Joint `i`'s stiffness `∂τ_e/∂q` at its current deflection (N m/rad).
    pub fn stiffness_nm_per_rad(&self, i: usize) -> f64 {
        self.links
            .spring(i)
            .stiffness(self.deflection_rad(i), self.stiffness[i].value)
    }

    /// Mechanical energy `T + U_g + Σ U_spring` (J).
    pub fn energy_j(&self) -> f64 {
        let mut e = self.links.kinetic_energy(&self.x) + self.links.potential_energy(&self.x.q);
        for i in 0..N {
            e += self
                .links
                .spring(i)
                .energy(self.deflection_rad(i), self.stiffness[i].value);
        }
        e
    }

    /// Joint `i`'s measured state at `stamp_ns`: shaft, motors (`m1,2 = r ± d`, with `d = 0`
    /// for a spring set by stiffness), no currents, the stiffness at the current deflection.
    pub fn joint_state(&self, i: usize, stamp_ns: u64) -> JointState {
        let r = self.equilibrium[i].value;
        let u = self.stiffness[i].value;
        let d = self.links.spring(i).preset_rad(u);
        JointState {
            stamp_ns,
            shaft_rad: self.x.q[i],
            shaft_rad_per_sec: self.x.qd[i],
            motor_1_rad: r + d,
            motor_2_rad: r - d,
            currents_a: [0.0; 2],
            stiffness_nm_per_rad: self.stiffness_nm_per_rad(i),
        }
    }

    /// Every joint's measured state at `stamp_ns` into `out` (up to `N` entries).
    pub fn measure(&self, stamp_ns: u64, out: &mut [JointState]) {
        for (i, o) in out.iter_mut().enumerate().take(N) {
            *o = self.joint_state(i, stamp_ns);
        }
    }

    /// The actuators' current values as targets (what "hold" means).
    pub fn current_targets(&self) -> [JointTarget; N] {
        let mut t = [JointTarget {
            equilibrium_rad: 0.0,
            stiffness_input: 0.0,
        }; N];
        for (i, o) in t.iter_mut().enumerate() {
            *o = JointTarget {
                equilibrium_rad: self.equilibrium[i].value,
                stiffness_input: self.stiffness[i].value,
            };
        }
        t
    }

    /// Whether the joint state is finite.
    pub fn is_finite(&self) -> bool {
        OdeState::is_finite(&self.x)
    }

    /// Time joint `i`'s stiffness actuation needs from minimum to maximum (s).
    pub fn stiffness_change_time_secs(&self, i: usize) -> f64 {
        self.stiffness_actuation
            .transition_secs(self.links.spring(i).input_range().width())
    }

    /// Apply the instantaneous part of `impact` on its joint (an impulse: `Δq̇ = M⁻¹ e_j J`; a
    /// release: `q_j = r_j + q0`, all velocities zero).
    pub fn apply_jump(&mut self, impact: &Impact) {
        let j = impact.joint.min(N - 1);
        match impact.kind {
            DisturbanceKind::Impulse { impulse_nms } => {
                self.x.qd += self.links.velocity_jump(&self.x.q, j, impulse_nms);
            }
            DisturbanceKind::Release { deflection_rad } => {
                self.x.q[j] = self.equilibrium[j].value + deflection_rad;
                self.x.qd = SVector::zeros();
            }
            DisturbanceKind::None | DisturbanceKind::Pulse { .. } => {}
        }
    }

    /// Integrate from the current time to `t_end_secs` in steps of at most `max_step_secs`,
    /// splitting steps where `impact` starts or ends and applying its jumps there. Commands hold
    /// (zero-order) over the whole interval.
    pub fn advance_to(
        &mut self,
        t_end_secs: f64,
        max_step_secs: f64,
        targets: &[JointTarget; N],
        impact: &Impact,
    ) {
        impact.for_each_substep(self.t_secs, t_end_secs, max_step_secs, |t0, t1, h, jump| {
            if jump {
                self.apply_jump(impact);
            }
            let mut tau = [0.0; N];
            for (i, t) in tau.iter_mut().enumerate() {
                *t = impact.torque_nm(i, t0);
            }
            self.step(h, targets, tau);
            self.t_secs = t1;
        });
    }

    /// Advance by `h_secs` with RK4, the actuators following `targets` (stiffness inputs clamped
    /// into each spring's range), under external torques held over the step (state-dependent
    /// torques act through the hook at every stage). See the [module docs](self).
    #[inline]
    pub fn step(&mut self, h_secs: f64, targets: &[JointTarget; N], external_torque_nm: [f64; N]) {
        if self.equilibrium_actuation.is_instant() && self.stiffness_actuation.is_instant() {
            // Instant actuation holds every input over the step: one stage input.
            let u = self.instant_stage(targets, external_torque_nm);
            self.x = if H::NONE && self.links.is_linear() && self.linear_springs() {
                self.affine_step(h_secs, &[u; 3])
            } else {
                let sys = Stages::new(&self.links, &self.torques);
                rk4_step(&sys, self.t_secs, &self.x, h_secs, &[u; 3])
            };
        } else {
            let stages = actuator_stages(
                &self.links,
                &self.equilibrium_actuation,
                &self.stiffness_actuation,
                &mut self.equilibrium,
                &mut self.stiffness,
                h_secs,
                targets,
                external_torque_nm,
            );
            self.x = if H::NONE
                && self.links.is_linear()
                && affine::held(&stages)
                && self.linear_springs()
            {
                self.affine_step(h_secs, &stages)
            } else {
                let sys = Stages::new(&self.links, &self.torques);
                rk4_step(&sys, self.t_secs, &self.x, h_secs, &stages)
            };
        }
        self.t_secs += h_secs;
    }

    /// Instant actuators set to `targets` (stiffness clamped into each spring's range), and the
    /// one stage input they give.
    #[inline]
    fn instant_stage(
        &mut self,
        targets: &[JointTarget; N],
        external_torque_nm: [f64; N],
    ) -> StageInput<N> {
        let mut u = StageInput {
            r: [0.0; N],
            c: [0.0; N],
            tau: external_torque_nm,
        };
        for i in 0..N {
            let spring = self.links.spring(i);
            let s = spring.input_range().clamp(targets[i].stiffness_input);
            self.equilibrium[i] = ActuatorState::at_rest(targets[i].equilibrium_rad);
            self.stiffness[i] = ActuatorState::at_rest(s);
            u.r[i] = targets[i].equilibrium_rad;
            u.c[i] = spring.torque_coefficient(s);
        }
        u
    }

    /// The cached affine map of a step under held inputs (rebuilt when they change), applied.
    #[inline]
    fn affine_step(&mut self, h_secs: f64, stages: &[StageInput<N>; 3]) -> LinkState<N> {
        let key = affine::Key::new(h_secs, &stages[0]);
        match &self.affine {
            Some(a) if a.key.matches(&key) => a.apply(&self.x),
            _ => {
                let sys = Stages::new(&self.links, &self.torques);
                let a = AffineStep::build(&sys, self.t_secs, h_secs, stages, key);
                self.affine = Some(a);
                a.apply(&self.x)
            }
        }
    }

    fn linear_springs(&self) -> bool {
        (0..N).all(|i| self.links.spring(i).is_linear())
    }

    /// Like [`step`](Self::step) with instantaneous actuation (the actuator states are set to the
    /// targets, whatever the configured actuation), but stopping just past the first instant
    /// `mode(x)` changes ([`crate::integrate::rk4_step_located`]; see its notes on sliding).
    /// Returns the time taken (s) and whether a mode change ended the step.
    pub fn step_located<M: PartialEq>(
        &mut self,
        h_secs: f64,
        targets: &[JointTarget; N],
        external_torque_nm: [f64; N],
        mode: impl Fn(&LinkState<N>) -> M,
    ) -> (f64, bool) {
        let u = self.instant_stage(targets, external_torque_nm);
        let sys = Stages::new(&self.links, &self.torques);
        let Located {
            state,
            taken_secs,
            event,
        } = rk4_step_located(&sys, self.t_secs, &self.x, h_secs, &u, mode);
        self.x = state;
        self.t_secs += taken_secs;
        (taken_secs, event)
    }
}

impl<S: Spring, H: StateTorque<1>> VsaPlant<crate::model::joint::JointParams<S>, 1, H> {
    /// Link angle `q` (rad) of the 1-DoF joint.
    pub fn q_rad(&self) -> f64 {
        self.x.q[0]
    }
    /// Link velocity `q̇` (rad/s) of the 1-DoF joint.
    pub fn qd_rad_per_sec(&self) -> f64 {
        self.x.qd[0]
    }
}

#[cfg(test)]
mod tests;
