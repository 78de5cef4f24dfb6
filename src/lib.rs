//! Python bindings for navscope-core (thin translation layer only).
use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", navscope_core::version())?;
    Ok(())
}
