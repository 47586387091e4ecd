//! The `vsa` experiment runner's library: the runner loop, the MCAP recorder, summaries.
pub mod recorder;
