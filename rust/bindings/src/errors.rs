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
