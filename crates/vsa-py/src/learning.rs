//! Bindings of TVLQR, ILC and iLQR.

use pyo3::prelude::*;

/// Adds this module's classes and functions to `vsa._vsa`.
pub(crate) fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
