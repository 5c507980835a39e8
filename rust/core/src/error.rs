//! One error type for the core, by kind of failure. Every variant names *where* the problem is
//! (a parameter, a file and line or byte offset) and *why*, in words a user can act on.

use std::fmt;

/// Where in an input a problem was found.
#[derive(Debug, Clone, PartialEq)]
pub enum Location {
    /// 1-based line of a text file.
    Line(usize),
    /// Byte offset in a binary file.
    Byte(u64),
    /// The file as a whole.
    File,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A model or composition parameter outside its valid range (or not finite).
    InvalidParameter { name: String, value: f64, reason: String },
    /// A measurement or paint file that cannot be read as what it claims to be.
    Parse { file: String, at: Location, reason: String },
    /// The operating system refused a read or write.
    Io { path: String, reason: String },
    /// The data do not determine a parameter; the fit refuses to guess it.
    Unidentifiable { parameter: String, reason: String },
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub fn parse(file: &str, at: Location, reason: impl Into<String>) -> Self {
        Error::Parse { file: file.to_string(), at, reason: reason.into() }
    }
    pub fn param(name: &str, value: f64, reason: impl Into<String>) -> Self {
        Error::InvalidParameter { name: name.to_string(), value, reason: reason.into() }
    }
    pub fn io(path: &str, err: &std::io::Error) -> Self {
        Error::Io { path: path.to_string(), reason: err.to_string() }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidParameter { name, value, reason } => {
                write!(f, "invalid parameter {name} = {value}: {reason}")
            }
            Error::Parse { file, at, reason } => match at {
                Location::Line(l) => write!(f, "{file}:{l}: {reason}"),
                Location::Byte(b) => write!(f, "{file}: at byte {b}: {reason}"),
                Location::File => write!(f, "{file}: {reason}"),
            },
            Error::Io { path, reason } => write!(f, "{path}: {reason}"),
            Error::Unidentifiable { parameter, reason } => {
                write!(f, "cannot identify {parameter}: {reason}")
            }
        }
    }
}

impl std::error::Error for Error {}

/// The longest excerpt of rejected input a message carries, in characters (escapes included).
pub const EXCERPT_CHARS: usize = 40;

/// A short, escaped excerpt of rejected input for an error message: at most [`EXCERPT_CHARS`]
/// characters, control characters and quotes escaped as `{:?}` does (`\n`, `\0`, `\u{1b}`,
/// `\'`; an escape is never cut in half), and an ellipsis where it was cut. The message adds
/// its own quotes.
pub fn excerpt(s: &str) -> String {
    let mut out = String::new();
    let mut used = 0;
    for c in s.chars() {
        let e: String = c.escape_debug().collect();
        let n = e.chars().count();
        if used + n > EXCERPT_CHARS {
            out.push('…');
            break;
        }
        out.push_str(&e);
        used += n;
    }
    out
}

/// Checks that `value` is finite and inside `[lo, hi]` (or the open ends where `open` says so).
pub(crate) fn check_range(name: &str, value: f64, lo: f64, hi: f64, lo_open: bool, hi_open: bool) -> Result<f64> {
    if !value.is_finite() {
        return Err(Error::param(name, value, "not a finite number"));
    }
    let below = if lo_open { value <= lo } else { value < lo };
    let above = if hi_open { value >= hi } else { value > hi };
    if below || above {
        let l = if lo_open { "(" } else { "[" };
        let h = if hi_open { ")" } else { "]" };
        return Err(Error::param(name, value, format!("must lie in {l}{lo}, {hi}{h}")));
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn excerpt_is_short_and_escaped() {
        assert_eq!(excerpt("abc"), "abc");
        assert_eq!(excerpt("a\nb\0\u{1b}'"), "a\\nb\\0\\u{1b}\\'");
        let long = "7".repeat(10_000_000);
        assert_eq!(excerpt(&long), format!("{}…", "7".repeat(EXCERPT_CHARS)));
        assert_eq!(excerpt(&"7".repeat(EXCERPT_CHARS)), "7".repeat(EXCERPT_CHARS), "at the limit: not cut");
        // An escape is never cut in half: 40 / 5 = 8 whole `\u{1}`.
        assert_eq!(excerpt(&"\u{1}".repeat(100)), format!("{}…", "\\u{1}".repeat(8)));
        assert_eq!(excerpt(&"é".repeat(41)), format!("{}…", "é".repeat(40)));
    }
}
