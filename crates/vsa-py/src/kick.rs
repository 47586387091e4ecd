//! Bindings of the kick and hammer laws.

use pyo3::prelude::*;

/// Adds this module's classes and functions to `vsa._vsa`.
pub(crate) fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
