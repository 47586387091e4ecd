//! Bindings of energy-optimal stiffness and pre-load, the throw planner.

use pyo3::prelude::*;

/// Adds this module's classes and functions to `vsa._vsa`.
pub(crate) fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
