//! Design requests: `--set NAME=VALUE` parsed, and a whole design run on a paint.

use super::attributes::{Attribute, Attribute::*, Attributes};
use super::limits::Binding;
use super::session::{Move, Range};
use crate::error::{excerpt, Error, Result};
use serde::Serialize;

/// One `--set` request: `name=value`, or `shade_hsl=h,s,l` / `glitter_hsl=h,s,l`.
#[derive(Debug, Clone, PartialEq)]
pub struct SetRequest {
    pub text: String,
    pub targets: Vec<(Attribute, f64)>,
}

impl SetRequest {
    /// One attribute to one value, as a slider sets it (no text to parse); the error names the
    /// attribute and the value.
    pub fn one(name: &str, value: f64) -> Result<SetRequest> {
        let a = Attribute::from_name(name)?;
        if !value.is_finite() {
            return Err(Error::param(name, value, "not a finite number".to_string()));
        }
        Ok(SetRequest { text: format!("{name}={value}"), targets: vec![(a, value)] })
    }
}

/// Parses `name=value` (or an HSL triple); the error names the request and what is wrong.
pub fn parse_set(text: &str) -> Result<SetRequest> {
    // The request is quoted as a short excerpt (a long one is cut, its control characters escaped).
    let bad = |why: String| Error::parse(&format!("--set {}", excerpt(text)), crate::error::Location::File, why);
    let (name, value) = text.split_once('=').ok_or_else(|| bad("expected NAME=VALUE".into()))?;
    let (name, value) = (name.trim(), value.trim());
    let numbers = value
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|_| bad(format!("'{}' is not a number", excerpt(v.trim())))))
        .collect::<Result<Vec<f64>>>()?;
    if let Some(v) = numbers.iter().find(|v| !v.is_finite()) {
        return Err(bad(format!("{v} is not a finite number")));
    }
    let triple = match name {
        "shade_hsl" => Some([ShadeHue, ShadeSaturation, ShadeLightness]),
        "glitter_hsl" => Some([GlitterHue, GlitterSaturation, GlitterIntensity]),
        _ => None,
    };
    let targets = match triple {
        Some(t) => {
            if numbers.len() != 3 {
                return Err(bad(format!("{name} takes three numbers HUE,SATURATION,LIGHTNESS, got {}", numbers.len())));
            }
            t.iter().copied().zip(numbers).collect()
        }
        None => {
            let a = Attribute::from_name(name).map_err(|e| match e {
                Error::InvalidParameter { reason, .. } => bad(reason),
                e => bad(e.to_string()),
            })?;
            if numbers.len() != 1 {
                return Err(bad(format!("{name} takes one number, got {}", numbers.len())));
            }
            vec![(a, numbers[0])]
        }
    };
    Ok(SetRequest { text: text.to_string(), targets })
}

/// What a design run did: the limits the starting paint crossed (it was projected inside), each
/// move, and every attribute's feasible range at the end.
#[derive(Debug, Clone, Serialize)]
pub struct DesignReport {
    pub projected: Vec<Binding>,
    pub moves: Vec<Move>,
    pub attributes: Attributes,
    pub ranges: std::collections::BTreeMap<&'static str, Range>,
}

#[cfg(test)]
mod set_tests {
    use super::*;

    #[test]
    fn set_strings_parse_or_say_why_not() {
        let r = parse_set("glitter_spread=6").unwrap();
        assert_eq!(r.targets, vec![(GlitterSpread, 6.0)]);
        let r = parse_set("shade_hsl=210,0.5,0.2").unwrap();
        assert_eq!(r.targets, vec![(ShadeHue, 210.0), (ShadeSaturation, 0.5), (ShadeLightness, 0.2)]);
        for (text, why) in [
            ("glitter_spread", "expected NAME=VALUE"),
            ("glitter_spread=six", "'six' is not a number"),
            ("shade_hsl=210,0.5", "takes three numbers"),
            ("sparkle=3", "unknown attribute"),
            ("gloss_spread=1,2", "takes one number"),
            ("gloss_spread=nan", "not a finite number"),
        ] {
            let e = parse_set(text).unwrap_err().to_string();
            assert!(e.contains(why) && e.contains(text), "{text}: {e}");
        }
    }

    #[test]
    fn a_long_request_is_quoted_short() {
        // Found by the fuzzer (rust/fuzz/seeds/set): the request was quoted whole, and an unknown
        // name twice.
        let digits = "9".repeat(100_000);
        for (text, why) in [
            (format!("glitter_spread={digits}x"), format!("'{}…' is not a number", "9".repeat(40))),
            (format!("{digits}=1"), format!("--set {}…: unknown attribute", "9".repeat(40))),
            ("glitter_\0\u{1b}spread=1".to_string(), "--set glitter_\\0\\u{1b}spread=1: unknown attribute".to_string()),
        ] {
            let e = parse_set(&text).unwrap_err().to_string();
            assert!(e.contains(&why), "{e}");
            assert!(e.chars().count() <= 300, "a {}-character message: {}", e.chars().count(), &e[..300]);
        }
    }
}
