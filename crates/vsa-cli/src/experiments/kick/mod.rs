//! `vsa kick`: the VSA Kick paper's experiment (Garabini et al., ICRA 2012): the sweep of Figs. 2-6
//! ([`sweep`]) and its plot ([`plot`]).
pub mod plot;
pub mod sweep;
