//! The designer's own data: multi-angle spectrophotometer readings (README "Readings files").
//!
//! A [`ReadingSet`] is one panel measured at several geometries ([`Geometry`]: ASTM E2194 /
//! E2539 aspecular angles, X-Rite's names for out-of-plane and reciprocal ones). Each reading is
//! a reflectance factor (π·BRDF; 1 = the perfect white diffuser) given as a 31-band spectrum
//! (400–700 nm, 10 nm), as linear Rec.709 RGB, or as CIELAB (D65, 10° observer); all readings of
//! a set are of one kind. Optional ISO 2813 gloss readings (20°, 60°, 85°) are in gloss units.
//!
//! Files: the readings CSV ([`csv`]) and CxF3, ISO 17972-1 ([`cxf`]); every rejected input is
//! reported with the file, the line (and column or element) and the reason.

use crate::colorimetry::{spectrum_lab, Illuminant, Observer, Spectrum};
use crate::error::{Error, Location, Result};
use crate::instrument::{lab_of_reflectance, Lab};
use crate::rgb::Rgb;
use serde::{Deserialize, Serialize};

pub mod csv;
pub mod cxf;
pub mod fit;
pub mod geometry;
pub mod matching;

pub use geometry::{named_set, Geometry, NamedSet, NAMED_SETS};

/// One reading's value (a reflectance factor).
// A set holds tens of readings, most of them spectra: boxing the spectrum would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Value {
    Spectrum(Spectrum),
    /// Linear Rec.709 RGB.
    Rgb(Rgb),
    /// CIELAB under D65 with the CIE 1964 10° observer.
    Lab(Lab),
}

/// The kind of a [`Value`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ValueKind {
    Spectrum,
    Rgb,
    Lab,
}

impl Value {
    pub fn kind(&self) -> ValueKind {
        match self {
            Value::Spectrum(_) => ValueKind::Spectrum,
            Value::Rgb(_) => ValueKind::Rgb,
            Value::Lab(_) => ValueKind::Lab,
        }
    }
}

impl ValueKind {
    pub fn name(self) -> &'static str {
        match self {
            ValueKind::Spectrum => "spectrum",
            ValueKind::Rgb => "rgb",
            ValueKind::Lab => "lab",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reading {
    pub geometry: Geometry,
    pub value: Value,
}

/// ISO 2813 specular gloss, gloss units, at the three standard geometries (absent: not measured).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Gloss {
    pub gloss20: Option<f64>,
    pub gloss60: Option<f64>,
    pub gloss85: Option<f64>,
}

impl Gloss {
    /// The row names of the readings CSV, in order, with their incidence angles.
    pub const NAMES: [(&'static str, f64); 3] = [("gloss20", 20.0), ("gloss60", 60.0), ("gloss85", 85.0)];

    pub fn get(&self, name: &str) -> Option<f64> {
        match name {
            "gloss20" => self.gloss20,
            "gloss60" => self.gloss60,
            "gloss85" => self.gloss85,
            _ => None,
        }
    }

    pub(crate) fn slot(&mut self, name: &str) -> Option<&mut Option<f64>> {
        match name {
            "gloss20" => Some(&mut self.gloss20),
            "gloss60" => Some(&mut self.gloss60),
            "gloss85" => Some(&mut self.gloss85),
            _ => None,
        }
    }
}

/// One panel's readings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReadingSet {
    /// The panel's name (CxF3 `Object/@Name`; empty when the file names none).
    pub name: String,
    pub readings: Vec<Reading>,
    pub gloss: Gloss,
}

impl ReadingSet {
    /// Checks what a file reader checks: at least one reading, one kind of value, no geometry
    /// twice, non-negative finite values, gloss finite and ≥ 0. `file` names the source in errors.
    pub fn validate(&self, file: &str) -> Result<()> {
        let first = self.readings.first().ok_or_else(|| Error::parse(file, Location::File, "no readings"))?;
        for (k, r) in self.readings.iter().enumerate() {
            let at = |why: String| Error::parse(file, Location::File, format!("reading {} ({}): {why}", k + 1, r.geometry));
            Geometry::new(r.geometry.illumination_deg, r.geometry.aspecular_deg, r.geometry.azimuth_deg, r.geometry.reciprocal)
                .map_err(at)?;
            if r.value.kind() != first.value.kind() {
                return Err(at(format!("a {} value in a set of {} values", r.value.kind().name(), first.value.kind().name())));
            }
            check_value(&r.value).map_err(at)?;
            if let Some(j) = self.readings[..k].iter().position(|p| p.geometry == r.geometry) {
                return Err(at(format!("repeats the geometry of reading {}", j + 1)));
            }
        }
        for (name, _) in Gloss::NAMES {
            if let Some(v) = self.gloss.get(name) {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(Error::parse(
                        file,
                        Location::File,
                        format!("{name} = {}: gloss units must be finite and ≥ 0", crate::error::short_num(v)),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The kind of the set's values (of its first reading).
    pub fn kind(&self) -> Option<ValueKind> {
        self.readings.first().map(|r| r.value.kind())
    }

    /// The reading at a geometry.
    pub fn get(&self, g: &Geometry) -> Option<&Reading> {
        self.readings.iter().find(|r| r.geometry == *g)
    }

    /// CIELAB of every reading under an observer and illuminant: computed from spectra (ASTM
    /// E308); CIELAB values are returned as they are and need D65/10°; RGB values (the RGB → XYZ
    /// path of instrument.rs, white RGB (1, 1, 1)) need D65.
    pub fn lab(&self, observer: Observer, illuminant: Illuminant) -> Result<Vec<Lab>> {
        self.readings
            .iter()
            .map(|r| match r.value {
                Value::Spectrum(s) => Ok(spectrum_lab(&s, observer, illuminant)),
                Value::Lab(l) if observer == Observer::Cie1964TenDegree && illuminant == Illuminant::D65 => Ok(l),
                Value::Rgb(c) if illuminant == Illuminant::D65 => Ok(lab_of_reflectance(c)),
                _ => Err(Error::param(
                    "illuminant",
                    f64::NAN,
                    format!(
                        "the readings are {} values; CIELAB under {}/{}° needs spectra",
                        r.value.kind().name(),
                        illuminant.name(),
                        observer.name()
                    ),
                )),
            })
            .collect()
    }
}

/// The reason a value is refused (non-finite, or negative where a reflectance factor must not be).
pub(crate) fn check_value(v: &Value) -> std::result::Result<(), String> {
    let bad = |what: &str, x: f64| {
        if !x.is_finite() {
            Err(format!("{what} is not a finite number"))
        } else {
            Err(format!("{what} = {} is negative", crate::error::short_num(x)))
        }
    };
    match v {
        Value::Spectrum(s) => {
            for (k, &x) in s.0.iter().enumerate() {
                if !(x.is_finite() && x >= 0.0) {
                    return bad(&format!("band {} nm", crate::colorimetry::wavelength_nm(k)), x);
                }
            }
        }
        Value::Rgb(c) => {
            for (ch, &x) in ["r", "g", "b"].iter().zip(&c.0) {
                if !(x.is_finite() && x >= 0.0) {
                    return bad(ch, x);
                }
            }
        }
        Value::Lab(l) => {
            if !(l.l.is_finite() && l.l >= 0.0) {
                return bad("L", l.l);
            }
            for (ch, x) in [("a", l.a), ("b", l.b)] {
                if !x.is_finite() {
                    return bad(ch, x);
                }
            }
        }
    }
    Ok(())
}

/// Reads a readings file: CxF3 when its first non-blank character is `<`, else the readings CSV.
/// A CxF3 file must hold exactly one `Object` (use [`cxf::parse`] for several).
pub fn read_readings(path: &str) -> Result<ReadingSet> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    parse_readings(&bytes, path)
}

/// [`read_readings`] of bytes already read (`path` names them in errors).
pub fn parse_readings(bytes: &[u8], path: &str) -> Result<ReadingSet> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        Error::parse(
            path,
            Location::Byte(e.valid_up_to() as u64),
            "not a text file (invalid UTF-8); expected a readings CSV or a CxF3 file",
        )
    })?;
    if text.trim_start_matches('\u{feff}').trim_start().starts_with('<') {
        let mut sets = cxf::parse(text, path)?;
        if sets.len() != 1 {
            return Err(Error::parse(path, Location::File, format!("{} Objects with readings; expected one", sets.len())));
        }
        Ok(sets.remove(0))
    } else {
        csv::parse(text, path)
    }
}

/// Writes a readings file: CxF3 when `path` ends in `.cxf` (spectral readings only), else the
/// readings CSV. Atomic (a temporary sibling, renamed).
pub fn write_readings(path: &str, set: &ReadingSet) -> Result<()> {
    set.validate(path)?;
    let text = if path.to_ascii_lowercase().ends_with(".cxf") { cxf::to_string(set, path)? } else { csv::to_string(set, "") };
    crate::atomic::write_bytes(path, text.as_bytes())
}
