//! Physical models: springs, the 1-DoF joint, the planar arm, actuation dynamics.
pub mod actuation;
pub mod arm;
pub mod joint;
pub mod spring;
pub mod torque;
