extern crate std;

use super::*;
use crate::control::energy::dynamics::arm_inverse_dynamics;
use crate::control::energy::optimal::sea_j2_small_amplitude_stiffness;
use crate::control::energy::trajectory::PeriodicTrajectory;
use crate::model::arm::Link;
use crate::model::spring::LinearSpring;
use core::f64::consts::TAU;
use nalgebra::Complex;
use std::println;
use std::vec;
use std::vec::Vec;

/// `TwoLinkCase::arm` of the CLI (D3.2.2 §3.4.2's masses and lengths): point masses at the
/// link ends, horizontal, no damping.
fn table3_arm() -> PlanarArm<2, LinearSpring> {
    PlanarArm::new(
        [Link::point_mass(0.34, 0.1), Link::point_mass(0.135, 0.1)],
        [0.0; 2],
        [LinearSpring::PAPER_2_4_1; 2],
        0.0,
    )
    .expect("valid")
}

/// Table 3's task with `h` harmonics per joint.
fn table3_tasks(h: usize) -> [TaskTrajectory; 2] {
    [
        TaskTrajectory::new(TAU, 1.4, 1.6, h).expect("valid"),
        TaskTrajectory::new(TAU, -1.7, 1.7, h).expect("valid"),
    ]
}

/// Owns the buffers of an [`ArmWorkspace`] of `n` samples for two joints.
struct Buffers {
    twiddles: Vec<Complex<f64>>,
    spectral: Vec<Complex<f64>>,
    cycle: Vec<f64>,
}

impl Buffers {
    fn new(n: usize) -> Self {
        Self {
            twiddles: vec![Complex::new(0.0, 0.0); n],
            spectral: vec![Complex::new(0.0, 0.0); 3 * n],
            cycle: vec![0.0; ArmWorkspace::buffer_len(2, n)],
        }
    }

    fn workspace(&mut self) -> ArmWorkspace<'_> {
        let sd = SpectralDifferentiator::new(&mut self.twiddles, &mut self.spectral).expect("ok");
        ArmWorkspace::new(2, &mut self.cycle, sd).expect("ok")
    }
}

/// Every task condition of Table 3 / §3.5.1 to `tol`: `q(0) = q(T) = q_s`, `q(T/2) = q_m`,
/// `q̇ = 0` at all three.
fn assert_task(task: &TaskTrajectory, series: &FourierSeries, tol: f64) {
    let t = task.period_secs();
    for (time, target) in [
        (0.0, task.start_rad()),
        (0.5 * t, task.half_period_rad()),
        (t, task.start_rad()),
    ] {
        let d = series.at(time);
        assert!(
            (d.q - target).abs() <= tol,
            "q({time}) = {} ≠ {target}",
            d.q
        );
        assert!(d.qd.abs() <= tol, "q̇({time}) = {}", d.qd);
    }
}

#[test]
fn every_parameter_vector_meets_the_task_and_zero_is_the_sinusoid() {
    for h in 1..=MAX_HARMONICS {
        let task = TaskTrajectory::new(2.5, 0.3, -1.1, h).expect("valid");
        assert_eq!(task.free_parameters(), if h == 1 { 0 } else { 2 * h - 3 });
        // A deterministic spread of values, some large.
        let p: Vec<f64> = (0..task.free_parameters())
            .map(|i| libm::sin(1.7 * i as f64 + 0.3) * (1.0 + i as f64))
            .collect();
        let s = task.series(&p).expect("ok");
        assert_eq!(s.harmonics(), h);
        assert_task(&task, &s, 1e-12 * (1.0 + p.len() as f64).powi(2));
        // Not merely the sinusoid: q differs from it somewhere when a parameter is nonzero.
        let base = task.sinusoid().expect("ok");
        let w = TAU / 2.5;
        for i in 0..40 {
            let t = 0.0625 * i as f64;
            let expected = -0.4 + 0.7 * libm::cos(w * t);
            assert!((base.at(t).q - expected).abs() < 1e-14);
        }
        if h >= 2 {
            let moved = (0..40)
                .any(|i| (s.at(0.0625 * i as f64).q - base.at(0.0625 * i as f64).q).abs() > 1e-3);
            assert!(moved, "{h}");
        }
    }
}

/// §3.5.1: unit inertias (`M = J_m = 1`), horizontal, no damping, `T = 2π`,
/// `q(0) = 1`, `q(T/2) = −1`. The sinusoid `q = cos t` is resonant with
/// `K̂ = M J_m ω²/(M + J_m) = 0.5` (the paper's analytic value): `τ ≡ 0`, `J₂ = 0`. From a
/// start full of higher harmonics the optimizer must come back to it.
#[test]
fn single_joint_optimum_is_the_sinusoid() {
    let joint = SingleJoint::new(1.0, 0.0, 0.0).expect("valid");
    let task = TaskTrajectory::new(TAU, 1.0, -1.0, 5).expect("valid");
    let problem = SingleJointProblem {
        joint,
        task,
        motor_inertia_kg_m2: 1.0,
        // Excludes cos 3t (resonant at K = 4.5) and the faster odd harmonics, which meet the
        // task with J₂ = 0 too.
        bounds: StiffnessBounds::new(0.01, 1.0).expect("valid"),
        samples: 64,
    };
    let k_closed = sea_j2_small_amplitude_stiffness(&joint, 1.0, 1.0).expect("ok");
    assert_eq!(k_closed, 0.5);
    let zero = [0.0; 7];
    let at_sinusoid = problem.evaluate(&zero).expect("ok");
    assert!((at_sinusoid.stiffness_nm_per_rad - k_closed).abs() < 1e-12);
    assert!(at_sinusoid.cost <= 1e-14 * at_sinusoid.cost_rigid);
    assert!(at_sinusoid.cost_rigid > 1.0, "{}", at_sinusoid.cost_rigid);

    let mut x = [0.2, 0.15, -0.1, 0.05, 0.1, -0.05, 0.02];
    let start = problem.evaluate(&x).expect("ok").cost;
    assert!(start > 0.1, "{start}");
    let t0 = std::time::Instant::now();
    let (report, best) = problem
        .optimize(&mut x, &BfgsOptions::default())
        .expect("ok");
    println!(
        "§3.5.1: J₂ {start:.3e} → {:.3e}, K̂ = {}, x = {x:?}, {report:?}, {:?}",
        best.cost,
        best.stiffness_nm_per_rad,
        t0.elapsed()
    );
    assert!(
        matches!(report.stop, Stop::Gradient | Stop::Cost),
        "{report:?}"
    );
    assert!(x.iter().all(|v| v.abs() < 1e-5), "{x:?}");
    assert!(best.cost < 1e-10 * start, "{}", best.cost);
    assert!((best.stiffness_nm_per_rad - k_closed).abs() < 1e-6);
    assert_task(&task, &task.series(&x).expect("ok"), 1e-12);
}

/// D3.2.2 §3.5.2, Table 3 on this project's two-link model.
fn table3(h: usize, k_min: f64, n: usize) -> (ArmCost<2>, ArmCost<2>, Report, Vec<f64>) {
    let arm = table3_arm();
    let bounds = StiffnessBounds::new(k_min, 100.0).expect("valid");
    let problem = ArmProblem {
        arm: &arm,
        tasks: table3_tasks(h),
        motor_inertia_kg_m2: [1e-5; 2],
        bounds: [bounds; 2],
    };
    let mut b = Buffers::new(n);
    let mut ws = b.workspace();
    let mut x = vec![0.0; problem.dimension()];
    let base = problem.evaluate(&x, &mut ws).expect("ok");
    let t0 = std::time::Instant::now();
    let (report, best) = problem
        .optimize(&mut ws, &mut x, &BfgsOptions::default())
        .expect("ok");
    let elapsed = t0.elapsed();
    println!(
        "Table 3, H = {h}, K ∈ [{k_min}, 100], n = {n}: sinusoid J₂ = {:.4e} (K̂ = {:.3e}, {:.3e}; \
         rigid {:.4e}), optimized J₂ = {:.4e} (K̂ = {:.3e}, {:.3e}; J₂,ⱼ = {:.3e}, {:.3e}), \
         reduction {:.1} %, {} iterations, {} evaluations, {:?}, {:?}",
        base.total,
        base.joints[0].stiffness_nm_per_rad,
        base.joints[1].stiffness_nm_per_rad,
        base.joints[0].cost_rigid + base.joints[1].cost_rigid,
        best.total,
        best.joints[0].stiffness_nm_per_rad,
        best.joints[1].stiffness_nm_per_rad,
        best.joints[0].cost,
        best.joints[1].cost,
        100.0 * (1.0 - best.total / base.total),
        report.iterations,
        report.evaluations,
        report.stop,
        elapsed
    );
    // Every constraint of Table 3 at the optimum.
    let tr = problem.trajectories(&x).expect("ok");
    // What it is: the joints' costs before and after, the largest spring deflection |f|/K̂.
    let mut deflection = [0.0f64; 2];
    for i in 0..n {
        let t = TAU * i as f64 / n as f64;
        let (f, _) = arm_inverse_dynamics(&arm, &[tr[0].at(t), tr[1].at(t)]);
        for j in 0..2 {
            deflection[j] = deflection[j].max(f[j].abs() / best.joints[j].stiffness_nm_per_rad);
        }
    }
    println!(
        "   J₂,ⱼ {:.3e}, {:.3e} → {:.3e}, {:.3e}; max |f|/K̂ = {:.3e}, {:.3e} rad; x = {x:.5?}",
        base.joints[0].cost,
        base.joints[1].cost,
        best.joints[0].cost,
        best.joints[1].cost,
        deflection[0],
        deflection[1]
    );
    for (task, series) in problem.tasks.iter().zip(&tr) {
        assert_task(task, series, 1e-9);
    }
    // The report's cost is the optimum's.
    assert_eq!(report.cost, best.total);
    // A local minimum: no coordinate step of 1e-3 rad lowers the cost.
    for i in 0..x.len() {
        for step in [-1e-3, 1e-3] {
            let mut y = x.clone();
            y[i] += step;
            let c = problem.evaluate(&y, &mut ws).expect("ok").total;
            assert!(
                c >= best.total * (1.0 - 1e-9),
                "{i} {step}: {c} < {}",
                best.total
            );
        }
    }
    (base, best, report, x)
}

#[test]
fn table3_optimized_trajectory_beats_the_sinusoid() {
    // K ≥ 1e-6 N m/rad: the joints' own optimum is interior (K̂ ~ J_m ω² = 1e-5).
    let (base, best, report, x) = table3(6, 1e-6, 256);
    assert!(
        matches!(report.stop, Stop::Gradient | Stop::Cost),
        "{report:?}"
    );
    assert!((base.total - 5.2736e-5).abs() < 1e-8, "{}", base.total);
    // Measured 79.3 %.
    assert!(
        best.total < 0.25 * base.total,
        "{} vs {}",
        best.total,
        base.total
    );
    for j in &best.joints {
        assert_eq!(j.candidate, Candidate::Stationary);
    }
    // The quadrature is converged: twice the samples give the same cost.
    let arm = table3_arm();
    let problem = ArmProblem {
        arm: &arm,
        tasks: table3_tasks(6),
        motor_inertia_kg_m2: [1e-5; 2],
        bounds: [StiffnessBounds::new(1e-6, 100.0).expect("valid"); 2],
    };
    let mut b = Buffers::new(512);
    let fine = problem.evaluate(&x, &mut b.workspace()).expect("ok").total;
    assert!(
        (fine - best.total).abs() <= 1e-9 * best.total,
        "{fine} {}",
        best.total
    );
    // More harmonics never do worse (the H = 4 family is inside the H = 6 one, and that
    // inside the H = 8 one).
    let (_, best4, _, _) = table3(4, 1e-6, 256);
    let (_, best8, _, _) = table3(8, 1e-6, 256);
    assert!(
        best8.total <= best.total * (1.0 + 1e-9),
        "{} {}",
        best8.total,
        best.total
    );
    assert!(
        best.total <= best4.total * (1.0 + 1e-9),
        "{} {}",
        best.total,
        best4.total
    );
}

#[test]
fn table3_with_the_cli_stiffness_range() {
    // The CLI's default K ∈ [1e-3, 100]: the optimum sits at K_min for both joints.
    let (base, best, report, _) = table3(6, 1e-3, 256);
    assert!(
        matches!(report.stop, Stop::Gradient | Stop::Cost),
        "{report:?}"
    );
    // Measured 34.2 %.
    assert!(
        best.total < 0.7 * base.total,
        "{} vs {}",
        best.total,
        base.total
    );
    for j in best.joints.iter().chain(&base.joints) {
        assert_eq!(j.candidate, Candidate::LowerBound);
    }
}

#[test]
fn minimize_finds_the_rosenbrock_minimum_and_keeps_its_budget() {
    let rosen = |x: &[f64]| -> Result<f64, EnergyError> {
        Ok((1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2))
    };
    let mut x = [-1.2, 1.0];
    let opts = BfgsOptions {
        max_step: 1.0,
        ..BfgsOptions::default()
    };
    let r = minimize(rosen, &mut x, &opts).expect("ok");
    assert!(
        (x[0] - 1.0).abs() < 1e-5 && (x[1] - 1.0).abs() < 1e-5,
        "{x:?} {r:?}"
    );
    assert!(
        r.cost < 1e-10 && (r.initial_cost - 24.2).abs() < 1e-12,
        "{r:?}"
    );
    assert_eq!(r.stop, Stop::Gradient);
    assert_eq!(r.evaluations, {
        // Every evaluation is counted: re-run counting by hand.
        let mut count = 0;
        let mut y = [-1.2, 1.0];
        minimize(
            |x| {
                count += 1;
                rosen(x)
            },
            &mut y,
            &opts,
        )
        .expect("ok");
        count
    });
    let mut x = [-1.2, 1.0];
    let few = BfgsOptions {
        max_evaluations: 50,
        ..opts
    };
    let r = minimize(rosen, &mut x, &few).expect("ok");
    assert_eq!(r.stop, Stop::MaxEvaluations);
    assert!(r.evaluations <= 50 && r.cost < r.initial_cost, "{r:?}");
    let mut x = [-1.2, 1.0];
    let r = minimize(
        rosen,
        &mut x,
        &BfgsOptions {
            max_iterations: 3,
            ..opts
        },
    )
    .expect("ok");
    assert_eq!((r.stop, r.iterations), (Stop::MaxIterations, 3));
}

fn config_field(e: EnergyError) -> Option<(&'static str, f64)> {
    match e {
        EnergyError::Config(c) => Some((c.field, c.value)),
        _ => None,
    }
}

#[test]
fn bad_input_is_refused_with_its_field_value_and_range() {
    let range = Allowed::Range {
        min: 1.0,
        max: MAX_HARMONICS as f64,
    };
    assert_eq!(
        TaskTrajectory::new(TAU, 1.0, -1.0, 0),
        Err(ConfigError::new("harmonics", 0.0, range))
    );
    assert_eq!(
        TaskTrajectory::new(TAU, 1.0, -1.0, 17),
        Err(ConfigError::new("harmonics", 17.0, range))
    );
    assert_eq!(
        TaskTrajectory::new(TAU, f64::NAN, -1.0, 3).map_err(|e| e.field),
        Err("start_rad")
    );
    assert_eq!(
        TaskTrajectory::new(TAU, 1.0, f64::INFINITY, 3),
        Err(ConfigError::new(
            "half_period_rad",
            f64::INFINITY,
            Allowed::Finite
        ))
    );
    assert_eq!(
        TaskTrajectory::new(0.0, 1.0, -1.0, 3),
        Err(ConfigError::new("period_secs", 0.0, Allowed::Positive))
    );
    let task = TaskTrajectory::new(TAU, 1.0, -1.0, 3).expect("valid");
    assert_eq!(
        task.series(&[0.0; 4]),
        Err(EnergyError::LengthMismatch {
            buffer: "parameters",
            len: 4,
            expected: 3
        })
    );
    assert!(matches!(
        task.series(&[0.0, f64::NAN, 0.0]),
        Err(EnergyError::Config(ConfigError {
            field: "parameters",
            ..
        }))
    ));

    // Bounds: the constructor and a hand-made struct reaching the optimum.
    assert_eq!(
        StiffnessBounds::new(1.0, 0.5).map_err(|e| e.field),
        Err("k_min_nm_per_rad")
    );
    let joint = SingleJoint::new(1.0, 0.0, 0.0).expect("valid");
    let bad = SingleJointProblem {
        joint,
        task,
        motor_inertia_kg_m2: 1.0,
        bounds: StiffnessBounds {
            k_min_nm_per_rad: -1.0,
            k_max_nm_per_rad: 1.0,
        },
        samples: 64,
    };
    assert_eq!(
        bad.evaluate(&[0.0; 3]),
        Err(EnergyError::Config(ConfigError::new(
            "k_min_nm_per_rad",
            -1.0,
            Allowed::Positive
        )))
    );
    let bad = SingleJointProblem {
        motor_inertia_kg_m2: -1.0,
        bounds: StiffnessBounds::new(0.1, 1.0).expect("valid"),
        ..bad
    };
    assert_eq!(
        bad.evaluate(&[0.0; 3]).map_err(config_field),
        Err(Some(("motor_inertia_kg_m2", -1.0)))
    );
    let bad = SingleJointProblem {
        motor_inertia_kg_m2: 1.0,
        samples: 7,
        ..bad
    };
    assert_eq!(
        bad.evaluate(&[0.0; 3]),
        Err(EnergyError::TooFewSamples { samples: 7, min: 8 })
    );

    // The optimizer: dimension, options, start.
    let ok = |x: &[f64]| -> Result<f64, EnergyError> { Ok(x.iter().map(|v| v * v).sum()) };
    let o = BfgsOptions::default();
    let dim = |d: f64| {
        Err(EnergyError::Config(ConfigError::new(
            "dimension",
            d,
            Allowed::Range {
                min: 1.0,
                max: MAX_PARAMETERS as f64,
            },
        )))
    };
    assert_eq!(minimize(ok, &mut [], &o), dim(0.0));
    assert_eq!(minimize(ok, &mut [0.0; 33], &o), dim(33.0));
    assert_eq!(
        minimize(ok, &mut [1.0], &BfgsOptions { fd_step: 0.0, ..o }).map_err(config_field),
        Err(Some(("fd_step", 0.0)))
    );
    assert_eq!(
        minimize(
            ok,
            &mut [1.0],
            &BfgsOptions {
                max_step: f64::NAN,
                ..o
            }
        )
        .map_err(|e| config_field(e).map(|c| c.0)),
        Err(Some("max_step"))
    );
    assert_eq!(
        minimize(
            ok,
            &mut [1.0],
            &BfgsOptions {
                max_iterations: 0,
                ..o
            }
        )
        .map_err(config_field),
        Err(Some(("max_iterations", 0.0)))
    );
    assert_eq!(
        minimize(ok, &mut [f64::INFINITY], &o).map_err(config_field),
        Err(Some(("x", f64::INFINITY)))
    );
    assert_eq!(
        minimize(|_| Ok(f64::NAN), &mut [1.0], &o).map_err(|e| config_field(e).map(|c| c.0)),
        Err(Some("initial_cost"))
    );
    let failing = |_: &[f64]| -> Result<f64, EnergyError> {
        Err(EnergyError::TooFewSamples { samples: 1, min: 8 })
    };
    assert_eq!(
        minimize(failing, &mut [1.0], &o),
        Err(EnergyError::TooFewSamples { samples: 1, min: 8 })
    );

    // The arm: workspace sizes, parameter length, periods.
    let arm = table3_arm();
    let mut b = Buffers::new(64);
    let sd = SpectralDifferentiator::new(&mut b.twiddles, &mut b.spectral).expect("ok");
    assert!(matches!(
        ArmWorkspace::new(2, &mut b.cycle[..100], sd),
        Err(EnergyError::LengthMismatch {
            buffer: "buffer",
            len: 100,
            expected: 768
        })
    ));
    let problem = ArmProblem {
        arm: &arm,
        tasks: table3_tasks(3),
        motor_inertia_kg_m2: [1e-5; 2],
        bounds: [StiffnessBounds::new(1e-6, 100.0).expect("valid"); 2],
    };
    let mut ws = b.workspace();
    assert_eq!(
        problem.evaluate(&[0.0; 5], &mut ws),
        Err(EnergyError::LengthMismatch {
            buffer: "parameters",
            len: 5,
            expected: 6
        })
    );
    let mut tasks = table3_tasks(3);
    tasks[1] = TaskTrajectory::new(3.0, -1.7, 1.7, 3).expect("valid");
    let other = ArmProblem { tasks, ..problem };
    assert!(matches!(
        other.evaluate(&[0.0; 6], &mut ws),
        Err(EnergyError::PeriodMismatch { joint: 1, .. })
    ));
    let mut one = vec![0.0; ArmWorkspace::buffer_len(1, 64)];
    let mut tw = vec![Complex::new(0.0, 0.0); 64];
    let mut sw = vec![Complex::new(0.0, 0.0); 192];
    let sd = SpectralDifferentiator::new(&mut tw, &mut sw).expect("ok");
    let mut ws1 = ArmWorkspace::new(1, &mut one, sd).expect("ok");
    assert_eq!(
        problem.evaluate(&[0.0; 6], &mut ws1),
        Err(EnergyError::LengthMismatch {
            buffer: "workspace joints",
            len: 1,
            expected: 2
        })
    );
    let ok = problem.evaluate(&[0.0; 6], &mut ws).expect("ok");
    assert!(ok.total > 0.0 && ok.total.is_finite());
}
