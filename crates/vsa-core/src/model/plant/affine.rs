//! The cached affine step of a linear plant.
//!
//! One RK4 step of a *linear* system `ẋ = Ax + b` is an affine map `x ↦ Φx + γ` (Φ the
//! fourth-order Taylor polynomial of `e^{Ah}`). With a linear body, linear springs and held
//! inputs the map is computed once from `2N + 1` RK4 steps (`γ = RK4(0)`,
//! `Φ e_j = RK4(e_j) − γ`) and then applied with `(2N)²` multiplies: the same RK4 step, without
//! re-evaluating its four stages every time.

use nalgebra::SVector;

use super::{StageInput, Stages};
use crate::integrate::rk4_step;
use crate::model::links::{LinkDynamics, LinkState};
use crate::model::torque::StateTorque;

/// What a map was built for: the step and the held inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Key<const N: usize> {
    h_secs: f64,
    c: [f64; N],
    r: [f64; N],
    tau: [f64; N],
}

impl<const N: usize> Key<N> {
    /// Whether `other` is the same key (bit-level float equality, as `==`), without
    /// short-circuiting: one branch in the step's hot path instead of one per field.
    #[inline]
    pub(super) fn matches(&self, other: &Self) -> bool {
        let mut same = self.h_secs == other.h_secs;
        for i in 0..N {
            same &= (self.c[i] == other.c[i]) & (self.r[i] == other.r[i]);
            same &= self.tau[i] == other.tau[i];
        }
        same
    }

    pub(super) fn new(h_secs: f64, u: &StageInput<N>) -> Self {
        Self {
            h_secs,
            c: u.c,
            r: u.r,
            tau: u.tau,
        }
    }
}

/// Whether the inputs are the same at the three RK4 instants.
#[inline]
pub(super) fn held<const N: usize>(u: &[StageInput<N>; 3]) -> bool {
    let mut same = true;
    for i in 0..N {
        same &= (u[0].r[i] == u[1].r[i]) & (u[1].r[i] == u[2].r[i]);
        same &= (u[0].c[i] == u[1].c[i]) & (u[1].c[i] == u[2].c[i]);
    }
    same
}

/// One output of the map: its coefficients on `q` and on `q̇`, side by side in memory so that
/// the product with the state (`q` then `q̇`, also contiguous) is a plain dot product.
#[derive(Clone, Copy, Debug)]
struct Row<const N: usize> {
    on_q: [f64; N],
    on_qd: [f64; N],
    gamma: f64,
}

impl<const N: usize> Row<N> {
    const ZERO: Self = Self {
        on_q: [0.0; N],
        on_qd: [0.0; N],
        gamma: 0.0,
    };

    /// `Σ_j on_q_j q_j + Σ_j on_qd_j q̇_j + γ`, summed in that order.
    #[inline]
    fn apply(&self, x: &LinkState<N>) -> f64 {
        let mut acc = self.on_q[0] * x.q[0];
        for j in 1..N {
            acc += self.on_q[j] * x.q[j];
        }
        for j in 0..N {
            acc += self.on_qd[j] * x.qd[j];
        }
        acc + self.gamma
    }
}

/// `x⁺ = Φ x + γ`, one [`Row`] per component of `q⁺` and of `q̇⁺`.
#[derive(Clone, Copy, Debug)]
pub(super) struct AffineStep<const N: usize> {
    pub(super) key: Key<N>,
    q: [Row<N>; N],
    qd: [Row<N>; N],
}

impl<const N: usize> AffineStep<N> {
    /// The map of one RK4 step of `sys` from `t_secs` under the held `stages`.
    pub(super) fn build<L: LinkDynamics<N>, H: StateTorque<N>>(
        sys: &Stages<'_, L, H, N>,
        t_secs: f64,
        h_secs: f64,
        stages: &[StageInput<N>; 3],
        key: Key<N>,
    ) -> Self {
        let zero = LinkState {
            q: SVector::zeros(),
            qd: SVector::zeros(),
        };
        let g = rk4_step(sys, t_secs, &zero, h_secs, stages);
        let mut m = Self {
            key,
            q: [Row::ZERO; N],
            qd: [Row::ZERO; N],
        };
        for i in 0..N {
            m.q[i].gamma = g.q[i];
            m.qd[i].gamma = g.qd[i];
        }
        for j in 0..N {
            let mut e = zero;
            e.q[j] = 1.0;
            let p = rk4_step(sys, t_secs, &e, h_secs, stages);
            let mut e = zero;
            e.qd[j] = 1.0;
            let v = rk4_step(sys, t_secs, &e, h_secs, stages);
            for i in 0..N {
                m.q[i].on_q[j] = p.q[i] - g.q[i];
                m.qd[i].on_q[j] = p.qd[i] - g.qd[i];
                m.q[i].on_qd[j] = v.q[i] - g.q[i];
                m.qd[i].on_qd[j] = v.qd[i] - g.qd[i];
            }
        }
        m
    }

    /// `Φ x + γ`.
    #[inline]
    pub(super) fn apply(&self, x: &LinkState<N>) -> LinkState<N> {
        let mut q = [0.0; N];
        let mut qd = [0.0; N];
        for i in 0..N {
            q[i] = self.q[i].apply(x);
            qd[i] = self.qd[i].apply(x);
        }
        LinkState {
            q: SVector::from(q),
            qd: SVector::from(qd),
        }
    }
}
