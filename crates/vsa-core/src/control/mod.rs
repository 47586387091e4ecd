//! Control laws, and the two traits the tick loop ([`crate::run`]) drives them through.
//!
//! - [`Controller`]: a whole-arm controller. Once per control period it gets every joint's
//!   measured state and fills every joint's command. It says how many joints it was built for
//!   ([`Controller::joints`]); the loop checks that against the device **before the first tick**
//!   and refuses a mismatch with a typed error ([`crate::run::RunError::JointCount`]) without
//!   enabling anything. Its error type is its own ([`core::convert::Infallible`] for the laws
//!   here); a step that fails ends the run with [`crate::run::RunError::Controller`].
//! - [`JointController`]: a one-joint law (the damping laws, the PID). [`PerJoint`] makes
//!   N of them a [`Controller`] — joint `i`'s law sees joint `i`'s state and writes joint `i`'s
//!   command, nothing else — so a decentralized controller is N one-joint laws.
//!
//! Besides the feedback laws, [`kick`] holds open-loop plans that maximize the link speed at a
//! given position and a fixed terminal time (the VSA Kick paper): the one-switch SEA plans and
//! the bracketed root finder they use.
//!
//! - [`ilc`]: the anticipatory iterative learning control of D3.2.2 §4 (eq. (69)-(87)): the
//!   decentralized joint model and its linearization, the nominal feed-forward, the off-line
//!   gains, the learning update with a zero-phase Q-filter, and a controller playing a trial.
//! - [`energy`]: energy-optimal stiffness and pre-load for cyclic tasks (D3.2.2 §3): the SEA
//!   and PEA cost coefficients and costs (eq. (36)-(48), Table 1), the optimal parameters, and
//!   the trajectory optimized with the stiffness (§3.5).
//! - [`estimate`]: the inertia and damping of a joint from a step response (D3.2.2 §4.7: "β_i
//!   and I_i were estimated through step response in the first phase of each experiment").
//! - [`lqr`]: the linear-quadratic regulators of D3.2.2 §4.5: the steady-state continuous
//!   LQR (as python-control's `lqr`), the time-varying sweep of eq. (79)-(80) and its discrete
//!   counterpart.
//! - [`ilqr`]: a box-constrained iLQR (control-limited DDP, Braun et al. §VI eq. (43)-(45),
//!   the box-QP of Tassa et al. 2014) over fixed-size states and controls with trajectories in
//!   caller buffers; the discrete models' exact Jacobians or checked finite differences.
//! - [`throw`]: the ball-throwing cost of Braun et al. eq. (48): the distance of a ballistic
//!   release from an arm's tip with its exact gradient and Hessian, as an iLQR cost.
//!
//! # Time
//! Both traits take the time of the sample as `t_ns: u64`, nanoseconds since the run's start on
//! the device's [`crate::hal::Clock`], like the clock and the logs. A law that needs seconds
//! converts inside, always as `t_ns as f64 * 1e-9`, so a run through the loop, through
//! [`crate::closed_loop`] and on a firmware give the same bits.
//!
//! # Reset
//! [`Controller::reset`] / [`JointController::reset`] forget internal state (integrators,
//! velocity history) before a run; the loop calls it once before the first tick, so a trial
//! (ILC) can run the same controller again.
//!
//! # Forwarding
//! `&mut T` is a controller where `T` is (so a caller keeps ownership), and so is `Box<T>`
//! (including `Box<dyn Controller<Error = E>>`) with the `alloc` feature.
pub mod damping;
pub mod energy;
pub mod estimate;
pub mod ilc;
pub mod ilqr;
pub mod kick;
pub mod lqr;
pub mod pid;
pub mod throw;

use core::convert::Infallible;

use crate::hal::{JointCommand, JointState};

/// A whole-arm controller: every joint's state in, every joint's command out. See the
/// [module docs](self).
pub trait Controller {
    /// What a step can fail with ([`Infallible`] for the laws of this crate).
    type Error;

    /// How many joints this controller was built for; `None` if it adapts to any number. The
    /// loop checks it against [`crate::hal::Actuator::joints`] before the first tick.
    fn joints(&self) -> Option<usize>;

    /// Fill `commands[i]` for every joint `i` from `states` measured at `t_ns` (ns since the
    /// run's start). The loop passes slices of the device's joint count, both of the same
    /// length.
    fn step(
        &mut self,
        t_ns: u64,
        states: &[JointState],
        commands: &mut [JointCommand],
    ) -> Result<(), Self::Error>;

    /// Forget internal state before a new run (the loop calls it before the first tick).
    fn reset(&mut self) {}
}

impl<T: Controller + ?Sized> Controller for &mut T {
    type Error = T::Error;
    fn joints(&self) -> Option<usize> {
        (**self).joints()
    }
    fn step(
        &mut self,
        t_ns: u64,
        states: &[JointState],
        commands: &mut [JointCommand],
    ) -> Result<(), Self::Error> {
        (**self).step(t_ns, states, commands)
    }
    fn reset(&mut self) {
        (**self).reset();
    }
}

#[cfg(feature = "alloc")]
impl<T: Controller + ?Sized> Controller for alloc::boxed::Box<T> {
    type Error = T::Error;
    fn joints(&self) -> Option<usize> {
        (**self).joints()
    }
    fn step(
        &mut self,
        t_ns: u64,
        states: &[JointState],
        commands: &mut [JointCommand],
    ) -> Result<(), Self::Error> {
        (**self).step(t_ns, states, commands)
    }
    fn reset(&mut self) {
        (**self).reset();
    }
}

/// A controller for one joint: called once per control period with the joint's latest state.
pub trait JointController {
    /// The command for the next period, given the state measured at `t_ns` (ns since the run's
    /// start; a law that needs seconds uses `t_ns as f64 * 1e-9`).
    fn step(&mut self, t_ns: u64, state: &JointState) -> JointCommand;
    /// Forget internal state (integrators, estimators) before a new run.
    fn reset(&mut self) {}
}

impl<T: JointController + ?Sized> JointController for &mut T {
    fn step(&mut self, t_ns: u64, state: &JointState) -> JointCommand {
        (**self).step(t_ns, state)
    }
    fn reset(&mut self) {
        (**self).reset();
    }
}

#[cfg(feature = "alloc")]
impl<T: JointController + ?Sized> JointController for alloc::boxed::Box<T> {
    fn step(&mut self, t_ns: u64, state: &JointState) -> JointCommand {
        (**self).step(t_ns, state)
    }
    fn reset(&mut self) {
        (**self).reset();
    }
}

/// One-joint laws as a whole-arm [`Controller`]: law `i` drives joint `i`.
///
/// `L` is where the laws live: an array `[J; N]` (no allocation), a borrowed slice `&mut [J]`,
/// or, with the `alloc` feature, a `Vec<J>`. [`Controller::joints`] is the number of laws, so a
/// `PerJoint` built for two joints is refused by a three-joint device before anything moves.
/// Each law gets `t_ns` as the loop gives it (the laws convert to seconds themselves, as
/// `t_ns as f64 * 1e-9`), so wrapping a law changes no number. It cannot fail
/// (`Error = Infallible`); given slices shorter than its laws, it steps only the joints present.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PerJoint<L>(pub L);

impl<L> PerJoint<L> {
    /// Wrap `laws`.
    pub const fn new(laws: L) -> Self {
        Self(laws)
    }
    /// The laws back.
    pub fn into_inner(self) -> L {
        self.0
    }
}

fn step_each<J: JointController>(
    laws: &mut [J],
    t_ns: u64,
    states: &[JointState],
    commands: &mut [JointCommand],
) {
    for ((law, state), command) in laws.iter_mut().zip(states).zip(commands.iter_mut()) {
        *command = law.step(t_ns, state);
    }
}

fn reset_each<J: JointController>(laws: &mut [J]) {
    for law in laws {
        law.reset();
    }
}

macro_rules! per_joint_controller {
    ($([$($gen:tt)*] $storage:ty;)*) => {$(
        impl<$($gen)*> Controller for PerJoint<$storage> {
            type Error = Infallible;
            fn joints(&self) -> Option<usize> {
                Some(self.0.len())
            }
            fn step(
                &mut self,
                t_ns: u64,
                states: &[JointState],
                commands: &mut [JointCommand],
            ) -> Result<(), Infallible> {
                step_each(&mut self.0[..], t_ns, states, commands);
                Ok(())
            }
            fn reset(&mut self) {
                reset_each(&mut self.0[..]);
            }
        }
    )*};
}

per_joint_controller! {
    [J: JointController, const N: usize] [J; N];
    [J: JointController] &mut [J];
}

#[cfg(feature = "alloc")]
per_joint_controller! {
    [J: JointController] alloc::vec::Vec<J>;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::damping::{ConstantStiffness, DampingLaw};

    fn k_of(c: &JointCommand) -> f64 {
        match *c {
            JointCommand::EquilibriumStiffness {
                stiffness_nm_per_rad,
                ..
            } => stiffness_nm_per_rad,
            _ => f64::NAN,
        }
    }

    #[test]
    fn per_joint_steps_law_i_on_joint_i() {
        let law = DampingLaw::new(0.3, 1.0, 0.0).expect("valid");
        let mut c = PerJoint::new([law, law]);
        assert_eq!(c.joints(), Some(2));
        let states = [
            JointState {
                shaft_rad: 0.1,
                shaft_rad_per_sec: 1.0,
                ..JointState::default()
            },
            JointState {
                shaft_rad: 0.1,
                shaft_rad_per_sec: -1.0,
                ..JointState::default()
            },
        ];
        let mut cmds = [JointCommand::Motors {
            motor_1_rad: 0.0,
            motor_2_rad: 0.0,
        }; 2];
        c.step(0, &states, &mut cmds).expect("infallible");
        assert_eq!([k_of(&cmds[0]), k_of(&cmds[1])], [1.0, 0.3]);
    }

    #[test]
    fn slices_and_mut_refs_are_controllers_too() {
        let mut laws = [ConstantStiffness {
            stiffness_nm_per_rad: 0.5,
            equilibrium_rad: 0.0,
        }; 3];
        let mut c = PerJoint::new(&mut laws[..]);
        let mut by_ref = &mut c;
        assert_eq!(Controller::joints(&by_ref), Some(3));
        let states = [JointState::default(); 3];
        let mut cmds = [JointCommand::Motors {
            motor_1_rad: 0.0,
            motor_2_rad: 0.0,
        }; 3];
        by_ref.step(0, &states, &mut cmds).expect("infallible");
        Controller::reset(&mut by_ref);
        assert!(cmds.iter().all(|c| k_of(c) == 0.5));
    }

    #[cfg(feature = "alloc")]
    #[test]
    fn boxes_and_vecs_behind_alloc() {
        use alloc::boxed::Box;
        use alloc::vec;
        let law = DampingLaw::new(0.3, 1.0, 0.0).expect("valid");
        let laws: alloc::vec::Vec<Box<dyn JointController>> = vec![Box::new(law), Box::new(law)];
        let mut c: Box<dyn Controller<Error = Infallible>> = Box::new(PerJoint::new(laws));
        assert_eq!(c.joints(), Some(2));
        let states = [JointState {
            shaft_rad: 0.1,
            shaft_rad_per_sec: 1.0,
            ..JointState::default()
        }; 2];
        let mut cmds = [JointCommand::Motors {
            motor_1_rad: 0.0,
            motor_2_rad: 0.0,
        }; 2];
        c.step(0, &states, &mut cmds).expect("infallible");
        c.reset();
        assert_eq!([k_of(&cmds[0]), k_of(&cmds[1])], [1.0, 1.0]);
    }
}
