//! A bar on the table: D3.2.2 §4.7.3's Experiment 3 (Fig. 32d, Fig. 37-38), where a 2-DoF arm
//! moving in a horizontal plane hits a brass bar lying next to it. The paper gives no bar
//! model; this one is (issue 12 item 3):
//!
//! - the bar is a **point mass** `m_b` (default 0.5 kg) with a radius `r_b` (0.01 m), sliding on
//!   the plane with **Coulomb friction** `F_c` (default 1 N) and nothing else;
//! - the arm touches it with its **tip**, a disk of radius `r_t` (0.01 m) at the end of the last
//!   link: tip `p(q) = Σ_j l_j (cos φ_j, sin φ_j)`, `φ_j = β + q_1 + … + q_j` (β the arm's base
//!   angle), Jacobian `J_k = Σ_{j ≥ k} l_j (−sin φ_j, cos φ_j)`;
//! - **contact** is a penalty spring-damper along the normal `n = (b − p)/|b − p|`: with the
//!   penetration `δ = r_t + r_b − |b − p|` and its rate `δ̇ = −(v_b − J q̇)·n`, the push
//!   `F_n = max(0, k δ + c δ̇)` for `δ > 0` (no pull), default `k = 2000 N/m`, `c = 20 N s/m`
//!   (a contact frequency `√(k/m_b) ≈ 63 rad/s`, damping ratio `c/(2√(k m_b)) ≈ 0.32`); the
//!   bar gets `F_n n`, the arm `τ = Jᵀ(−F_n n)` on its joints.
//!
//! # Through the core's torque hook
//! The arm feels the bar through [`BarContact`], a [`StateTorque`] the plant evaluates at every
//! RK4 stage, with the bar's state held over the step. [`WithBar`] is the plant the simulator
//! runs: it advances the arm in sub-steps of at most [`BarConfig::max_step_secs`] (0.5 ms) and,
//! before each, the bar by a semi-implicit Euler step under the contact force at the start of
//! the sub-step and its friction (velocity projection: a bar pushed by less than `F_c` does not
//! creep, one sliding stops exactly at zero speed). The coupling is first order in the sub-step
//! (`h·√(k/m_b) ≈ 0.03`): with an elastic contact and no friction the arm's and the bar's
//! energies add up to the arm's before the hit within 2 % of the bar's share (test
//! `the_contact_neither_makes_nor_destroys_energy`).
//!
//! `∂τ/∂(q, q̇)` of the hook ([`StateTorque::add_jacobian`]) is by central differences (the
//! contact's onset is not differentiable; no planner linearizes through the bar).

use nalgebra::{SMatrix, SVector};
use vsa_core::ConfigError;
use vsa_core::device::Plant;
use vsa_core::disturbance::Impact;
use vsa_core::error::{finite, non_negative, positive};
use vsa_core::hal::JointState;
use vsa_core::model::joint::JointTarget;
use vsa_core::model::links::LinkDynamics;
use vsa_core::model::plant::VsaPlant;
use vsa_core::model::torque::StateTorque;

/// The bar and its contact with the arm's tip (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BarConfig {
    /// The bar's mass `m_b` (kg).
    pub mass_kg: f64,
    /// Its radius `r_b` (m).
    pub radius_m: f64,
    /// Its sliding friction `F_c` on the plane (N).
    pub coulomb_n: f64,
    /// The radius of the arm's tip `r_t` (m).
    pub tip_radius_m: f64,
    /// Contact stiffness `k` along the normal (N/m).
    pub contact_stiffness_n_per_m: f64,
    /// Contact damping `c` along the normal (N s/m).
    pub contact_damping_n_s_per_m: f64,
    /// Largest sub-step of the arm–bar coupling (s).
    pub max_step_secs: f64,
}

impl Default for BarConfig {
    /// Issue 12's bar: 0.5 kg, 1 N of Coulomb friction; the contact values of the
    /// [module docs](self).
    fn default() -> Self {
        Self {
            mass_kg: 0.5,
            radius_m: 0.01,
            coulomb_n: 1.0,
            tip_radius_m: 0.01,
            contact_stiffness_n_per_m: 2000.0,
            contact_damping_n_s_per_m: 20.0,
            max_step_secs: 0.5e-3,
        }
    }
}

impl BarConfig {
    /// Every field finite, masses, radii, stiffness and step `> 0`, friction and damping `≥ 0`;
    /// keys are `bar.<field>`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("bar.mass_kg", self.mass_kg)?;
        positive("bar.radius_m", self.radius_m)?;
        non_negative("bar.coulomb_n", self.coulomb_n)?;
        positive("bar.tip_radius_m", self.tip_radius_m)?;
        positive(
            "bar.contact_stiffness_n_per_m",
            self.contact_stiffness_n_per_m,
        )?;
        non_negative(
            "bar.contact_damping_n_s_per_m",
            self.contact_damping_n_s_per_m,
        )?;
        positive("bar.max_step_secs", self.max_step_secs)?;
        Ok(())
    }
}

/// The bar's state on the plane.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BarState {
    /// Position (m), in the arm's base frame.
    pub position_m: [f64; 2],
    /// Velocity (m/s).
    pub velocity_m_per_s: [f64; 2],
}

/// The contact of an `N`-link arm's tip with the bar, as a torque hook (the bar held).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BarContact<const N: usize> {
    /// The bar and contact constants.
    pub config: BarConfig,
    /// The links' lengths (m), base first.
    pub lengths_m: [f64; N],
    /// The arm's base angle β (rad).
    pub base_angle_rad: f64,
    /// The bar, held over a step.
    pub bar: BarState,
}

impl<const N: usize> BarContact<N> {
    /// A checked contact for links of `lengths_m` (each `> 0`) and base angle
    /// `base_angle_rad`, the bar at rest at `position_m`.
    pub fn new(
        config: BarConfig,
        lengths_m: [f64; N],
        base_angle_rad: f64,
        position_m: [f64; 2],
    ) -> Result<Self, ConfigError> {
        let c = Self {
            config,
            lengths_m,
            base_angle_rad,
            bar: BarState {
                position_m,
                velocity_m_per_s: [0.0; 2],
            },
        };
        c.validate()?;
        Ok(c)
    }

    /// The tip's position (m) and the Jacobian columns `J_k` (m/rad) at `q`.
    pub fn tip(&self, q: &SVector<f64, N>) -> ([f64; 2], [[f64; 2]; N]) {
        let mut phi = self.base_angle_rad;
        let mut p = [0.0; 2];
        let mut seg = [[0.0; 2]; N];
        for j in 0..N {
            phi += q[j];
            let (s, c) = phi.sin_cos();
            let l = self.lengths_m[j];
            p[0] += l * c;
            p[1] += l * s;
            seg[j] = [-l * s, l * c];
        }
        let mut jac = [[0.0; 2]; N];
        let mut acc = [0.0; 2];
        for k in (0..N).rev() {
            acc[0] += seg[k][0];
            acc[1] += seg[k][1];
            jac[k] = acc;
        }
        (p, jac)
    }

    /// The push on the bar `F_n n` (N), 0 without contact, at arm state `(q, q̇)`.
    pub fn force_on_bar_n(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> [f64; 2] {
        let (p, jac) = self.tip(q);
        let b = self.bar.position_m;
        let d = [b[0] - p[0], b[1] - p[1]];
        let dist = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let reach = self.config.tip_radius_m + self.config.radius_m;
        if dist >= reach || dist <= 1e-12 {
            return [0.0; 2];
        }
        let n = [d[0] / dist, d[1] / dist];
        let mut vt = [0.0; 2];
        for k in 0..N {
            vt[0] += jac[k][0] * qd[k];
            vt[1] += jac[k][1] * qd[k];
        }
        let vb = self.bar.velocity_m_per_s;
        let pen = reach - dist;
        let pen_rate = -((vb[0] - vt[0]) * n[0] + (vb[1] - vt[1]) * n[1]);
        let f = (self.config.contact_stiffness_n_per_m * pen
            + self.config.contact_damping_n_s_per_m * pen_rate)
            .max(0.0);
        [f * n[0], f * n[1]]
    }
}

impl<const N: usize> StateTorque<N> for BarContact<N> {
    fn add_torque(
        &self,
        _t_secs: f64,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &mut [f64; N],
    ) {
        let f = self.force_on_bar_n(q, qd);
        if f == [0.0; 2] {
            return;
        }
        let (_, jac) = self.tip(q);
        for k in 0..N {
            // τ = Jᵀ F_tip, F_tip = −F_bar.
            tau[k] -= jac[k][0] * f[0] + jac[k][1] * f[1];
        }
    }

    fn add_jacobian(
        &self,
        t_secs: f64,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        d_q: &mut SMatrix<f64, N, N>,
        d_qd: &mut SMatrix<f64, N, N>,
    ) {
        let h = 1e-7;
        for k in 0..N {
            for (x, out) in [(0, &mut *d_q), (1, &mut *d_qd)] {
                let (mut qp, mut qm, mut vp, mut vm) = (*q, *q, *qd, *qd);
                if x == 0 {
                    qp[k] += h;
                    qm[k] -= h;
                } else {
                    vp[k] += h;
                    vm[k] -= h;
                }
                let (mut tp, mut tm) = ([0.0; N], [0.0; N]);
                self.add_torque(t_secs, &qp, &vp, &mut tp);
                self.add_torque(t_secs, &qm, &vm, &mut tm);
                for i in 0..N {
                    out[(i, k)] += (tp[i] - tm[i]) / (2.0 * h);
                }
            }
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        self.config.validate()?;
        for l in self.lengths_m {
            positive("bar.link_length_m", l)?;
        }
        finite("bar.base_angle_rad", self.base_angle_rad)?;
        finite("bar.position_m", self.bar.position_m[0])?;
        finite("bar.position_m", self.bar.position_m[1])?;
        Ok(())
    }
}

/// A plant of `N` joints whose torque hook is `(H, BarContact<N>)`, with the bar advanced
/// between sub-steps (see the [module docs](self)). Implements [`Plant`], so the simulator
/// ([`crate::Sim::new`]) runs it like any other.
#[derive(Clone, Debug)]
pub struct WithBar<L, const N: usize, H> {
    /// The arm with the contact hook.
    pub plant: VsaPlant<L, N, (H, BarContact<N>)>,
}

impl<L: LinkDynamics<N>, const N: usize, H: StateTorque<N>> WithBar<L, N, H> {
    /// The bar's state now.
    pub fn bar(&self) -> BarState {
        self.plant.torques.1.bar
    }

    /// The push on the bar now (N).
    pub fn force_on_bar_n(&self) -> [f64; 2] {
        self.plant
            .torques
            .1
            .force_on_bar_n(&self.plant.x.q, &self.plant.x.qd)
    }

    /// Advance the bar by `h` under the contact force at the current arm state and its
    /// friction (semi-implicit Euler, friction by velocity projection).
    fn advance_bar(&mut self, h: f64) {
        let f = self.force_on_bar_n();
        let c = self.plant.torques.1.config;
        let bar = &mut self.plant.torques.1.bar;
        let mut v = bar.velocity_m_per_s;
        v[0] += h * f[0] / c.mass_kg;
        v[1] += h * f[1] / c.mass_kg;
        let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
        let dv = h * c.coulomb_n / c.mass_kg;
        if speed <= dv {
            v = [0.0; 2];
        } else {
            let k = (speed - dv) / speed;
            v = [v[0] * k, v[1] * k];
        }
        bar.velocity_m_per_s = v;
        bar.position_m[0] += h * v[0];
        bar.position_m[1] += h * v[1];
    }
}

impl<L: LinkDynamics<N>, const N: usize, H: StateTorque<N>> Plant<N> for WithBar<L, N, H> {
    type Spring = L::Spring;
    fn spring(&self, i: usize) -> &L::Spring {
        self.plant.links.spring(i)
    }
    fn t_secs(&self) -> f64 {
        self.plant.t_secs
    }
    fn advance_to(
        &mut self,
        t_end_secs: f64,
        max_step_secs: f64,
        targets: &[JointTarget; N],
        impact: &Impact,
    ) {
        let h_max = max_step_secs.min(self.plant.torques.1.config.max_step_secs);
        let mut guard = 0u64;
        while self.plant.t_secs < t_end_secs && guard < 100_000_000 {
            let h = (t_end_secs - self.plant.t_secs).min(h_max);
            if h <= 0.0 {
                break;
            }
            self.advance_bar(h);
            let t_next = if t_end_secs - self.plant.t_secs <= h_max {
                t_end_secs
            } else {
                self.plant.t_secs + h
            };
            self.plant.advance_to(t_next, h_max, targets, impact);
            guard += 1;
        }
    }
    fn measure(&self, stamp_ns: u64, out: &mut [JointState]) {
        self.plant.measure(stamp_ns, out);
    }
    fn current_targets(&self) -> [JointTarget; N] {
        self.plant.current_targets()
    }
    fn is_finite(&self) -> bool {
        let b = self.bar();
        self.plant.is_finite()
            && b.position_m
                .iter()
                .chain(&b.velocity_m_per_s)
                .all(|x| x.is_finite())
    }
    fn stiffness_change_time_secs(&self, i: usize) -> f64 {
        self.plant.stiffness_change_time_secs(i)
    }
    fn max_natural_frequency(&self, max_deflection_rad: f64) -> f64 {
        Plant::max_natural_frequency(&self.plant, max_deflection_rad)
    }
}
