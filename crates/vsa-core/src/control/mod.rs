//! Control laws. Controllers are plain structs; a joint controller maps one joint's measured
//! state to one command, so an N-joint decentralized controller is N of them.
pub mod damping;
pub mod pid;

use crate::hal::{JointCommand, JointState};

/// A controller for one joint: called once per control period with the joint's latest state.
pub trait JointController {
    /// The command for the next period, given the state measured at `t_secs`.
    fn step(&mut self, t_secs: f64, state: &JointState) -> JointCommand;
    /// Forget internal state (integrators, estimators) before a new run.
    fn reset(&mut self) {}
}
