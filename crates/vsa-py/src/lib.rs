//! `vsa._vsa`: the native module of the Python package `vsa` (`python/vsa/__init__.py`
//! re-exports it). It binds the libraries — vsa-core, vsa-sim, vsa-qbmove, vsa-log and
//! vsa-cli's library without its CLI crates — never the `vsa` binary. numpy float64 arrays in
//! and out; long calls release the GIL.

// The `///` comments on the `#[pyfunction]`s and `#[pyclass]`es are the Python docstrings
// (numpy style, verbatim in `help()`): their `[1]` (a list) and `:class:` roles are Python's, not
// rustdoc's intra-doc links. Escaping them would print the backslashes in Python.
#![allow(rustdoc::broken_intra_doc_links)]

use pyo3::prelude::*;

pub mod damping;
pub mod devices;
pub mod errors;
pub mod kick;
pub mod learning;
pub mod log;
pub mod lqr;
pub mod models;
pub mod plans;
pub mod run;

/// The native module.
#[pymodule]
fn _vsa(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(lqr::lqr, m)?)?;
    m.add_function(wrap_pyfunction!(log::read_topic, m)?)?;
    m.add_function(wrap_pyfunction!(log::read_log, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(damping::simulate_damping_batch, m)?)?;

    // Models and simulation.
    models::register(m)?;

    // The kick and the hammer.
    kick::register(m)?;

    // Energy-optimal stiffness and pre-load; the throw planner.
    plans::register(m)?;

    // TVLQR, ILC, iLQR.
    learning::register(m)?;

    // Devices and the Python controller.
    devices::register(m)?;
    Ok(())
}
