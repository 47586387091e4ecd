extern crate std;

use std::println;
use std::vec;
use std::vec::Vec;

use super::*;

struct Buffers {
    x: Vec<f64>,
    u: Vec<f64>,
    gains: Vec<f64>,
    ff: Vec<f64>,
    xt: Vec<f64>,
    ut: Vec<f64>,
    best_x: Vec<f64>,
    best_u: Vec<f64>,
}

impl Buffers {
    fn new(n: usize, nx: usize, nu: usize) -> Self {
        Self {
            x: vec![0.0; (n + 1) * nx],
            u: vec![0.0; n * nu],
            gains: vec![0.0; n * nu * nx],
            ff: vec![0.0; n * nu],
            xt: vec![0.0; (n + 1) * nx],
            ut: vec![0.0; n * nu],
            best_x: vec![0.0; (n + 1) * nx],
            best_u: vec![0.0; n * nu],
        }
    }
    fn vsa(
        &mut self,
        p: &ThrowProblem,
        opts: &Ilqr,
        presets: &[f64],
        warm: Option<&[f64]>,
    ) -> ThrowPlanReport {
        let mut ws = IlqrWorkspace {
            x: &mut self.x,
            u: &mut self.u,
            gains: &mut self.gains,
            feedforward: &mut self.ff,
            x_trial: &mut self.xt,
            u_trial: &mut self.ut,
        };
        plan_vsa(
            p,
            opts,
            presets,
            warm,
            &mut ws,
            &mut self.best_x,
            &mut self.best_u,
            Some(&mut |i, s, r, d| {
                println!(
                    "  start {i} {s:?}: {d:.4} m, {:?}, {} its, pg {:.1e}",
                    r.stop, r.iterations, r.projected_gradient_relative
                );
            }),
        )
        .unwrap()
    }
    fn rigid(&mut self, p: &ThrowProblem, opts: &Ilqr) -> ThrowPlanReport {
        let mut ws = IlqrWorkspace {
            x: &mut self.x,
            u: &mut self.u,
            gains: &mut self.gains,
            feedforward: &mut self.ff,
            x_trial: &mut self.xt,
            u_trial: &mut self.ut,
        };
        plan_rigid(
            p,
            opts,
            None,
            &mut ws,
            &mut self.best_x,
            &mut self.best_u,
            None,
        )
        .unwrap()
    }
}

fn problem(bw: Bandwidth, variant: Variant, n: usize) -> ThrowProblem {
    let arm = ThrowArm::default();
    ThrowProblem {
        arm,
        bandwidths: arm.bandwidths(bw).unwrap(),
        variant,
        horizon_secs: 1.0,
        steps: n,
        epsilon: 1e-6,
        effort_weight: 0.0,
    }
}

#[test]
fn explore_throws() {
    let n: usize = std::env::var("THROW_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200);
    let bw = match std::env::var("THROW_BW").as_deref() {
        Ok("per") => Bandwidth::PerCoordinate,
        Ok("paper") => Bandwidth::PAPER,
        Ok(s) => Bandwidth::Bound {
            preset_speed_share: s.parse().unwrap(),
        },
        _ => Bandwidth::DEFAULT,
    };
    let opts = Ilqr {
        max_iterations: 200,
        ..Ilqr::default()
    };
    let arm = ThrowArm::default();
    let dmax = arm.spring.preset_max_rad;
    let mut b = Buffers::new(n, 12, 4);
    let mut best_sea = (f64::NEG_INFINITY, vec![]);
    for i in 0..=4 {
        let p = dmax * i as f64 / 4.0;
        let r = b.vsa(
            &problem(bw, Variant::Sea { preset_rad: p }, n),
            &opts,
            &[],
            None,
        );
        println!("SEA d = {p:.3}: {:.4} m", r.distance_m);
        if r.distance_m > best_sea.0 {
            best_sea = (r.distance_m, b.best_u.clone());
        }
    }
    let r = b.vsa(
        &problem(bw, Variant::Vsa, n),
        &opts,
        &[0.5 * dmax, dmax],
        Some(&best_sea.1),
    );
    let used = (0..n)
        .map(|k| b.best_u[4 * k + 1].max(b.best_u[4 * k + 3]))
        .fold(0.0, f64::max);
    println!(
        "VSA: {:.4} m ({:?}), max preset command {used:.3}",
        r.distance_m, r.start
    );
    let mut br = Buffers::new(n, 4, 2);
    let r = br.rigid(&problem(bw, Variant::Vsa, n), &opts);
    println!("rigid: {:.4} m", r.distance_m);
}
