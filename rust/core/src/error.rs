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
                write!(f, "invalid parameter {name} = {}: {reason}", short_num(*value))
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

/// A number for a message: as `{}` writes it where that is short, else in exponent form (`{}`
/// writes 1e308 with 309 digits, 1e-300 with 302).
pub fn short_num(v: f64) -> String {
    let s = format!("{v}");
    if s.len() <= 24 {
        s
    } else {
        format!("{v:e}")
    }
}

/// The longest message of another library (serde's, exr's) that an error carries, in characters.
pub const MESSAGE_CHARS: usize = 160;

/// Another library's message made short and safe to print: control characters escaped, and
/// cut in the middle (its end keeps where the problem is, e.g. "at line 3 column 7") when it is
/// longer than [`MESSAGE_CHARS`]. A JSON library quotes the rejected string or key whole.
pub fn shorten(msg: &str) -> String {
    // Streams over the message: one of ten million characters costs no more than its own bytes.
    let width = |c: char| if c.is_control() { c.escape_debug().count() } else { 1 };
    let push = |out: &mut String, c: char| {
        if c.is_control() {
            out.extend(c.escape_debug());
        } else {
            out.push(c);
        }
    };
    let mut out = String::new();
    if msg.chars().map(width).sum::<usize>() <= MESSAGE_CHARS {
        msg.chars().for_each(|c| push(&mut out, c));
        return out;
    }
    let (head, tail) = (MESSAGE_CHARS - 41, 40);
    let mut used = 0;
    for c in msg.chars() {
        used += width(c);
        if used > head {
            break;
        }
        push(&mut out, c);
    }
    let mut end: Vec<char> = Vec::new();
    let mut used_end = 0;
    for c in msg.chars().rev() {
        used_end += width(c);
        if used_end > tail {
            break;
        }
        end.push(c);
    }
    out.push('…');
    end.into_iter().rev().for_each(|c| push(&mut out, c));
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

    #[test]
    fn numbers_and_foreign_messages_in_messages_are_short() {
        assert_eq!(short_num(95.0), "95");
        assert_eq!(short_num(-0.25), "-0.25");
        assert_eq!(short_num(1e308), "1e308");
        assert_eq!(short_num(-1.7976931348623157e308), "-1.7976931348623157e308");
        assert_eq!(short_num(1e-300), "1e-300");
        assert_eq!(short_num(f64::NAN), "NaN");
        // Found by the fuzzer: "sigma_deg = 1000…(309 digits) is outside [0, 90]".
        let e = Error::param("sigma_deg", 1e308, "must lie in [0, 90]").to_string();
        assert_eq!(e, "invalid parameter sigma_deg = 1e308: must lie in [0, 90]");
        assert_eq!(shorten("unknown field `a\u{1b}b`"), "unknown field `a\\u{1b}b`");
        let long = format!("invalid type: string \"{}\", expected f64 at line 3 column 100007", "9".repeat(100_000));
        let s = shorten(&long);
        assert_eq!(s.chars().count(), MESSAGE_CHARS, "{s}");
        assert!(s.starts_with("invalid type: string \"999") && s.ends_with("expected f64 at line 3 column 100007"), "{s}");
        // Found by the fuzzer (gbuffer-meta, a 10 MB meta; too large to keep as a seed): shortening a ten-million-character
        // message took 283 MiB; now it takes the result's few bytes.
        let esc = shorten(&"\u{1b}".repeat(10_000_000));
        assert!(esc.chars().count() <= MESSAGE_CHARS && esc.starts_with("\\u{1b}") && esc.contains('…'), "{esc}");
    }
}
