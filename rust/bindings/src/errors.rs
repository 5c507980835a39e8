//! The one place where core errors become Python exceptions.

use flakelab_core::Error;
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::PyErr;

create_exception!(_native, FlakelabError, PyValueError, "Base of every error Flakelab reports about its inputs.");
create_exception!(
    _native,
    InputError,
    FlakelabError,
    "A measurement or paint file that cannot be read; names file, line or byte and reason."
);
create_exception!(_native, ParameterError, FlakelabError, "A parameter outside its valid range.");
create_exception!(_native, FileError, FlakelabError, "A file that cannot be read or written.");
create_exception!(_native, FitError, FlakelabError, "The data do not determine a parameter; the fit refuses to guess.");

pub fn to_py(e: Error) -> PyErr {
    let msg = e.to_string();
    match e {
        Error::Parse { .. } => InputError::new_err(msg),
        Error::InvalidParameter { .. } => ParameterError::new_err(msg),
        Error::Io { .. } => FileError::new_err(msg),
        Error::Unidentifiable { .. } => FitError::new_err(msg),
    }
}

create_exception!(
    _native,
    InternalError,
    FlakelabError,
    "A defect inside Flakelab (a Rust panic), caught at the binding: the message says where; the inputs and files are untouched."
);

/// Runs `f` without the GIL and turns a panic inside it into an InternalError naming the panic
/// (where and why), so that no defect of the core ends the user's Blender or Python session
/// with an abort, and a caller's `except FlakelabError` sees it like any other error.
pub fn guarded<T: Send, F: FnOnce() -> T + Send>(py: pyo3::Python<'_>, f: F) -> pyo3::PyResult<T> {
    py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))).map_err(|payload| {
        let why = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".to_string());
        InternalError::new_err(format!("internal error in Flakelab (please report it): {why}"))
    })
}
