//! The cached affine step of a linear plant.
//!
//! One RK4 step of a *linear* system `ẋ = Ax + b` is an affine map `x ↦ Φx + γ` (Φ the
//! fourth-order Taylor polynomial of `e^{Ah}`). With a linear body, linear springs and held
//! inputs the map is computed once from `2N + 1` RK4 steps (`γ = RK4(0)`,
//! `Φ e_j = RK4(e_j) − γ`) and then applied with `(2N)²` multiplies: the same RK4 step, without
//! re-evaluating its four stages every time.

use nalgebra::{SMatrix, SVector};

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
    u[0].r == u[1].r && u[1].r == u[2].r && u[0].c == u[1].c && u[1].c == u[2].c
}

/// `x⁺ = Φ x + γ` in blocks: `q⁺ = Φ_qq q + Φ_qv q̇ + γ_q`, `q̇⁺ = Φ_vq q + Φ_vv q̇ + γ_v`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct AffineStep<const N: usize> {
    pub(super) key: Key<N>,
    qq: SMatrix<f64, N, N>,
    qv: SMatrix<f64, N, N>,
    vq: SMatrix<f64, N, N>,
    vv: SMatrix<f64, N, N>,
    gq: SVector<f64, N>,
    gv: SVector<f64, N>,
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
            qq: SMatrix::zeros(),
            qv: SMatrix::zeros(),
            vq: SMatrix::zeros(),
            vv: SMatrix::zeros(),
            gq: g.q,
            gv: g.qd,
        };
        for j in 0..N {
            let mut e = zero;
            e.q[j] = 1.0;
            let p = rk4_step(sys, t_secs, &e, h_secs, stages);
            let mut e = zero;
            e.qd[j] = 1.0;
            let v = rk4_step(sys, t_secs, &e, h_secs, stages);
            for i in 0..N {
                m.qq[(i, j)] = p.q[i] - g.q[i];
                m.vq[(i, j)] = p.qd[i] - g.qd[i];
                m.qv[(i, j)] = v.q[i] - g.q[i];
                m.vv[(i, j)] = v.qd[i] - g.qd[i];
            }
        }
        m
    }

    /// `Φ x + γ`.
    #[inline]
    pub(super) fn apply(&self, x: &LinkState<N>) -> LinkState<N> {
        let mut out = *x;
        for i in 0..N {
            let mut q = 0.0;
            let mut v = 0.0;
            for j in 0..N {
                q += self.qq[(i, j)] * x.q[j];
                v += self.vq[(i, j)] * x.q[j];
            }
            for j in 0..N {
                q += self.qv[(i, j)] * x.qd[j];
                v += self.vv[(i, j)] * x.qd[j];
            }
            out.q[i] = q + self.gq[i];
            out.qd[i] = v + self.gv[i];
        }
        out
    }
}
