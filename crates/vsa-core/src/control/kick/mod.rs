//! Stiffness control for speed: the VSA kick and hammer of Garabini et al., "Optimality
//! Principles in Stiffness Control: The VSA Kick" (ICRA 2012), and of the free-time "hammer"
//! problem it builds on (its ref. \[10\]).
//!
//! - [`hammer`]: the free-time hammer law `k = k_max if q̇·q̈ > 0 else k_min` (corrected from
//!   the printed `q·q̈`) as a closed-loop [`crate::control::JointController`], and the SEA
//!   model-S result that one motor switch brings the link to `4·u_max`.
//! - [`constrained`]: the SEA of model (A) under motor position, speed and acceleration limits
//!   (§III-B): the best one-reversal motor motion, the optimal constant stiffness for each `T`,
//!   and what more reversals give.
pub mod constrained;
pub mod hammer;
