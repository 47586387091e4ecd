//! `vsa ilc` (in progress, issue 12): anticipatory control of D3.2.2 §4, a TVLQR feedback and a
//! feed-forward learned by iterative learning control, on chains of qbmoves.
//!
//! - [`spec`]: the experiments of §4.7 as data (trajectories, stiffness profiles, weights) and
//!   the paper's measures (the error integral of Fig. 34a, the feed-forward/feedback ratio of
//!   Fig. 34b).

pub mod spec;
