//! The readings CSV (README "Readings files"): one row per geometry.
//!
//! `#` starts a comment line; the first other line is the header. Columns, in any order, no others:
//! - the geometry: `geometry` (an instrument name, e.g. `45as15`, `r45as15`, `45as25az90`), or
//!   `illumination_deg,aspecular_deg` with an optional `azimuth_deg` (module `geometry`);
//! - the value: the 31 bands `400,410,…,700`, or `r,g,b` (linear Rec.709), or `L,a,b` (D65/10°).
//!
//! With a `geometry` column, rows named `gloss20`, `gloss60`, `gloss85` carry ISO 2813 gloss in
//! gloss units in the **first value column** of the header, the other value cells left empty.

use super::{check_value, Gloss, Reading, ReadingSet, Value};
use crate::colorimetry::{wavelength_nm, Spectrum, BANDS};
use crate::error::{excerpt, short_num, Error, Location, Result};
use crate::instrument::Lab;
use crate::readings::Geometry;
use crate::rgb::Rgb;
use std::fmt::Write;

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Spectrum,
    Rgb,
    Lab,
}

fn value_columns(kind: Kind) -> Vec<String> {
    match kind {
        Kind::Spectrum => (0..BANDS).map(|k| wavelength_nm(k).to_string()).collect(),
        Kind::Rgb => ["r", "g", "b"].map(String::from).to_vec(),
        Kind::Lab => ["l", "a", "b"].map(String::from).to_vec(),
    }
}

struct Header {
    /// Column index of `geometry`, or of illumination, aspecular, azimuth (optional).
    named: Option<usize>,
    angles: [Option<usize>; 3],
    kind: Kind,
    values: Vec<usize>,
    cols: Vec<String>,
}

fn header(line: &str, file: &str, ln: usize) -> Result<Header> {
    let at = |why: String| Error::parse(file, Location::Line(ln), why);
    let cols: Vec<String> = line.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
    for (k, c) in cols.iter().enumerate() {
        if cols[..k].contains(c) {
            return Err(at(format!("column '{}' appears twice in the header", excerpt(c))));
        }
    }
    let has = |c: &str| cols.iter().position(|x| x == c);
    let kind = if has("400").is_some() || has("700").is_some() {
        Kind::Spectrum
    } else if has("r").is_some() || has("g").is_some() {
        Kind::Rgb
    } else if has("l").is_some() || has("a").is_some() {
        Kind::Lab
    } else {
        return Err(at(format!(
            "no value columns in the header '{}': expected the bands 400,410,…,700, or r,g,b, or L,a,b",
            excerpt(line)
        )));
    };
    let want = value_columns(kind);
    let mut values = Vec::with_capacity(want.len());
    for w in &want {
        values.push(has(w).ok_or_else(|| at(format!("missing column '{w}' (a {} reading has {})", kind_name(kind), want.join(","))))?);
    }
    let named = has("geometry");
    let angles = [has("illumination_deg"), has("aspecular_deg"), has("azimuth_deg")];
    match (named, angles) {
        (Some(_), [None, None, None]) => {}
        (None, [Some(_), Some(_), _]) => {}
        (Some(_), _) => return Err(at("both a 'geometry' column and angle columns: give one or the other".into())),
        (None, _) => {
            return Err(at(
                "missing the geometry: a 'geometry' column, or 'illumination_deg,aspecular_deg' (and optionally 'azimuth_deg')".into()
            ))
        }
    }
    let known = |c: &String| want.contains(c) || ["geometry", "illumination_deg", "aspecular_deg", "azimuth_deg"].contains(&c.as_str());
    if let Some(extra) = cols.iter().find(|c| !known(c)) {
        return Err(at(format!("unknown column '{}' for {} readings", excerpt(extra), kind_name(kind))));
    }
    Ok(Header { named, angles, kind, values, cols })
}

fn kind_name(k: Kind) -> &'static str {
    match k {
        Kind::Spectrum => "spectral",
        Kind::Rgb => "RGB",
        Kind::Lab => "CIELAB",
    }
}

/// Parses the readings CSV; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<ReadingSet> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim().trim_start_matches('\u{feff}')));
    let h = loop {
        match lines.next() {
            None => return Err(Error::parse(file, Location::File, "empty file: no header line")),
            Some((_, l)) if l.is_empty() || l.starts_with('#') => continue,
            Some((ln, l)) => break header(l, file, ln)?,
        }
    };
    let mut set = ReadingSet { name: String::new(), readings: Vec::new(), gloss: Gloss::default() };
    let mut origin: Vec<usize> = Vec::new();
    let mut gloss_line = [0usize; 3];
    for (ln, line) in lines {
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let at = |why: String| Error::parse(file, Location::Line(ln), why);
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != h.cols.len() {
            return Err(at(format!("expected {} values, found {}", h.cols.len(), fields.len())));
        }
        let number = |col: usize| -> Result<f64> {
            let s = fields[col];
            let v: f64 = s.parse().map_err(|_| at(format!("column {}: not a number: '{}'", h.cols[col], excerpt(s))))?;
            if !v.is_finite() {
                return Err(at(format!("column {}: value is {}, not a finite number", h.cols[col], excerpt(s))));
            }
            Ok(v)
        };
        if let Some(gc) = h.named {
            if let Some(slot) = Gloss::NAMES.iter().position(|(n, _)| n.eq_ignore_ascii_case(fields[gc])) {
                let name = Gloss::NAMES[slot].0;
                if gloss_line[slot] > 0 {
                    return Err(at(format!("repeats {name} of line {}", gloss_line[slot])));
                }
                let (first, rest) = (h.values[0], &h.values[1..]);
                if let Some(&c) = rest.iter().find(|&&c| !fields[c].is_empty()) {
                    return Err(at(format!(
                        "column {}: a {name} row has its gloss units in column {} only; leave the others empty",
                        h.cols[c], h.cols[first]
                    )));
                }
                let gu = number(first)?;
                if gu < 0.0 {
                    return Err(at(format!("column {}: negative gloss {}", h.cols[first], short_num(gu))));
                }
                *set.gloss.slot(name).expect("a gloss name") = Some(gu);
                gloss_line[slot] = ln;
                continue;
            }
        }
        let geometry = match h.named {
            Some(gc) => Geometry::parse(fields[gc]).map_err(|why| at(format!("column geometry: {why}")))?,
            None => {
                let [i, a, z] = h.angles;
                let (i, a) = (number(i.expect("checked"))?, number(a.expect("checked"))?);
                let z = match z {
                    Some(c) => number(c)?,
                    None => 0.0,
                };
                Geometry::new(i, a, z, false).map_err(|why| at(format!("geometry: {why}")))?
            }
        };
        let v: Vec<f64> = h.values.iter().map(|&c| number(c)).collect::<Result<_>>()?;
        let value = match h.kind {
            Kind::Spectrum => Value::Spectrum(Spectrum(v.try_into().expect("31 columns"))),
            Kind::Rgb => Value::Rgb(Rgb([v[0], v[1], v[2]])),
            Kind::Lab => Value::Lab(Lab { l: v[0], a: v[1], b: v[2] }),
        };
        check_value(&value).map_err(|why| at(format!("{why} (a reflectance factor)")))?;
        if let Some(j) = set.readings.iter().position(|r| r.geometry == geometry) {
            return Err(at(format!("repeats the geometry {geometry} of line {}", origin[j])));
        }
        set.readings.push(Reading { geometry, value });
        origin.push(ln);
    }
    if set.readings.is_empty() {
        return Err(Error::parse(file, Location::File, "no readings after the header"));
    }
    Ok(set)
}

/// The readings CSV of a set (geometry names; numbers as Rust writes them, which read back
/// exactly), `comment` lines first as `#` lines.
pub fn to_string(set: &ReadingSet, comment: &str) -> String {
    let mut out = String::new();
    for l in comment.lines() {
        writeln!(out, "# {l}").ok();
    }
    let kind = match set.readings.first().map(|r| r.value) {
        Some(Value::Rgb(_)) => Kind::Rgb,
        Some(Value::Lab(_)) => Kind::Lab,
        _ => Kind::Spectrum,
    };
    let mut cols = value_columns(kind);
    if kind == Kind::Lab {
        cols[0] = "L".into();
    }
    writeln!(out, "geometry,{}", cols.join(",")).ok();
    for r in &set.readings {
        let v: Vec<f64> = match r.value {
            Value::Spectrum(s) => s.0.to_vec(),
            Value::Rgb(c) => c.0.to_vec(),
            Value::Lab(l) => vec![l.l, l.a, l.b],
        };
        writeln!(out, "{},{}", r.geometry, v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",")).ok();
    }
    for (name, _) in Gloss::NAMES {
        if let Some(gu) = set.gloss.get(name) {
            writeln!(out, "{name},{gu}{}", ",".repeat(cols.len() - 1)).ok();
        }
    }
    out
}
