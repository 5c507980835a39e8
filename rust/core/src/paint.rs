//! The paint file: versioned JSON, `"format": "flakelab.paint/2"` (documented in README.md).
//! It carries no timestamp, so the same input fitted twice gives byte-identical files.
//! `flakelab.paint/1` files (one flake lobe, translucent flakes, no sharpness) are read and
//! upgraded: the same paint, written as `/2`. A field this Flakelab does not know is an error in
//! either version, never silently dropped.

use crate::composition::{Composition, FlakeKind, FlakeLoading};
use crate::design::{attributes, Attributes};
use crate::error::{excerpt, shorten, Error, Location, Result};
use crate::fit::FitReport;
use crate::model::Effective;
use crate::readings::fit::ReadingsFit;
use crate::spectral::{Spectra, SpectralPaint};
use serde::{Deserialize, Serialize};

pub const FORMAT: &str = "flakelab.paint/2";
/// The previous format, read and upgraded.
pub const FORMAT_1: &str = "flakelab.paint/1";

/// Which kind of flakes a paint's composition assumes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FlakeChoice {
    /// Translucent where such flakes can give the paint (R_eff < 1/2 and a ≤ 1), else opaque.
    #[default]
    Auto,
    Kind(FlakeKind),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The measurement file as given on the command line (or "synthetic", "preset:…").
    pub input: String,
    /// SHA-256 of the input file's bytes (empty when there was no file).
    pub sha256: String,
    /// "specular-centred", "spherical" or "half-difference".
    pub geometry: String,
    pub samples_used: usize,
    pub samples_valid: usize,
    pub dropped_invalid: usize,
    pub flakelab_version: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Paint {
    pub format: String,
    pub name: String,
    pub effective: Effective,
    /// `None` when the effective parameters need an unphysical substrate (a > 1); the reason is in
    /// `composition_error`.
    pub composition: Option<Composition>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub composition_error: Option<String>,
    pub fit: Option<FitReport>,
    pub provenance: Provenance,
    /// The appearance attributes of the composition (README "Appearance design"), recomputed
    /// from the composition whenever a paint is made or read; absent without a composition.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attributes: Option<Attributes>,
    /// The design moves that made this paint from its source, one line each, oldest first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub design: Vec<String>,
    /// A spectral paint's colours as reflectance spectra (README "Spectral paints"); the RGB
    /// colours of `effective` are their projection. Absent for an RGB paint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spectra: Option<Spectra>,
    /// The report of a fit from multi-angle readings (README "Fit from readings"): what the
    /// readings determined and what was held at defaults. Absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub readings_fit: Option<ReadingsFit>,
}

impl Paint {
    /// A paint from effective parameters, with the default flake loading for its composition
    /// and the flakes' kind chosen by the data (translucent where they can hold it).
    pub fn new(name: &str, effective: Effective, fit: Option<FitReport>, provenance: Provenance) -> Paint {
        Paint::with_flakes(name, effective, fit, provenance, FlakeChoice::Auto)
    }

    /// [`Paint::new`] with the flakes' kind chosen by `choice`.
    pub fn with_flakes(name: &str, effective: Effective, fit: Option<FitReport>, provenance: Provenance, choice: FlakeChoice) -> Paint {
        let kinds: &[FlakeKind] = match choice {
            FlakeChoice::Auto => &[FlakeKind::Translucent, FlakeKind::Opaque],
            FlakeChoice::Kind(FlakeKind::Translucent) => &[FlakeKind::Translucent],
            FlakeChoice::Kind(FlakeKind::Opaque) => &[FlakeKind::Opaque],
        };
        let mut first_error = None;
        let mut composition = None;
        for &k in kinds {
            match Composition::from_effective(&effective, FlakeLoading::DEFAULT_SHAPE, k) {
                Ok(c) => {
                    composition = Some(c);
                    break;
                }
                Err(e) => {
                    first_error.get_or_insert(e.to_string());
                }
            }
        }
        let composition_error = if composition.is_some() { None } else { first_error };
        let attributes = composition.as_ref().map(attributes);
        Paint {
            format: FORMAT.to_string(),
            name: name.to_string(),
            effective,
            composition,
            composition_error,
            fit,
            provenance,
            attributes,
            design: Vec::new(),
            spectra: None,
            readings_fit: None,
        }
    }

    /// The paint of a spectral paint: its RGB projection as [`Paint::with_flakes`] makes it, and
    /// its spectra.
    pub fn spectral(name: &str, paint: &SpectralPaint, fit: Option<FitReport>, provenance: Provenance, choice: FlakeChoice) -> Paint {
        Paint { spectra: Some(paint.spectra()), ..Paint::with_flakes(name, paint.rgb, fit, provenance, choice) }
    }

    /// The paint of a new composition made by design from `self`: the effective parameters
    /// follow (Eq. 3), the fit report is dropped (it described the measured paint, not this
    /// one), the provenance is kept, and `moves` are appended to the design history. The design
    /// moves RGB colours: a spectral paint's spectra no longer describe the result and are
    /// dropped (README "Spectral paints").
    pub fn designed(&self, c: Composition, moves: impl IntoIterator<Item = String>) -> Paint {
        let mut design = self.design.clone();
        design.extend(moves);
        Paint {
            format: FORMAT.to_string(),
            name: self.name.clone(),
            effective: c.effective(),
            composition: Some(c),
            composition_error: None,
            fit: None,
            provenance: self.provenance.clone(),
            attributes: Some(attributes(&c)),
            design,
            spectra: None,
            readings_fit: None,
        }
    }

    pub fn to_json(&self) -> String {
        // Serialising plain structs of numbers and strings cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }

    /// Parses and validates a paint file; `name` is used in error messages.
    pub fn from_json(text: &str, name: &str) -> Result<Paint> {
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| Error::parse(name, Location::Line(e.line()), format!("not valid JSON: {}", shorten(&e.to_string()))))?;
        let mut value = value;
        match value.get("format").and_then(|f| f.as_str()) {
            Some(FORMAT) => {}
            Some(FORMAT_1) => {
                // Upgrade: the fields of /1 are a subset of /2's (one lobe, translucent flakes).
                for field in ["effective", "composition"] {
                    if let Some(v) = value.get(field).filter(|v| !v.is_null()) {
                        if v.get("flakes").is_some() || v.get("flake_kind").is_some() {
                            return Err(Error::parse(
                                name,
                                Location::File,
                                format!("{field}: a {FORMAT_1} file has no flake populations or kind (those came with {FORMAT})"),
                            ));
                        }
                    }
                }
                value["format"] = serde_json::Value::String(FORMAT.to_string());
            }
            Some(other) => {
                return Err(Error::parse(
                    name,
                    Location::File,
                    format!("format is '{}'; this Flakelab reads '{FORMAT}' and '{FORMAT_1}'", excerpt(other)),
                ))
            }
            None => return Err(Error::parse(name, Location::File, format!("no \"format\" field; not a Flakelab paint file ({FORMAT})"))),
        }
        let mut paint: Paint = serde_json::from_value(value).map_err(|e| Error::parse(name, Location::File, shorten(&e.to_string())))?;
        let e = paint.effective;
        Effective::new(e.a_eff, e.r_eff, e.delta, e.eta, e.w)
            .map_err(|err| Error::parse(name, Location::File, format!("effective: {err}")))?;
        for (k, (d, _)) in e.populations().iter().enumerate() {
            crate::error::check_range(
                &format!("flakes[{k}].delta"),
                *d,
                crate::model::DELTA_RANGE.0,
                crate::model::DELTA_RANGE.1,
                false,
                false,
            )
            .map_err(|err| Error::parse(name, Location::File, format!("effective: {err}")))?;
        }
        if let Some(c) = paint.composition {
            if c.flakes != e.flakes {
                return Err(Error::parse(name, Location::File, "composition and effective parameters have different flake distributions"));
            }
            let checked =
                Composition::new(c.eta, c.w, c.delta, c.substrate_albedo, c.flake_reflectance, c.flake_density, c.flake_area, c.thickness)
                    .map_err(|err| Error::parse(name, Location::File, format!("composition: {err}")))?;
            let checked = Composition { flakes: c.flakes, flake_kind: c.flake_kind, ..checked };
            let back = checked.effective();
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * (1.0 + x.abs().max(y.abs()));
            let ok = (0..3).all(|k| close(back.a_eff[k], e.a_eff[k]) && close(back.r_eff[k], e.r_eff[k]))
                && close(back.eta, e.eta)
                && close(back.w, e.w)
                && close(back.delta, e.delta);
            if !ok {
                return Err(Error::parse(
                    name,
                    Location::File,
                    "composition and effective parameters disagree (Eq. 3); the file was edited inconsistently",
                ));
            }
        }
        if let Some(s) = &paint.spectra {
            SpectralPaint::from_file(&e, s).map_err(|err| Error::parse(name, Location::File, err.to_string()))?;
        }
        // The attributes are a read-out of the composition, never an input.
        paint.attributes = paint.composition.as_ref().map(attributes);
        Ok(paint)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SILVER_1: &str = include_str!("../tests/data/silver-metallic.paint1.json");

    #[test]
    fn what_a_file_says_wrong_is_quoted_short() {
        // Found by the fuzzer (rust/fuzz/seeds/paint): the format field, an unknown field's name
        // and a string of the wrong type came back whole.
        let long = "x".repeat(1_000_000);
        let with = |from: &str, to: &str| {
            assert!(SILVER_1.contains(from), "{from}");
            SILVER_1.replacen(from, to, 1)
        };
        for (text, want) in [
            (with("flakelab.paint/1", &long), format!("format is '{}…'", "x".repeat(40))),
            (with("\"name\"", &format!("\"{long}\"")), "unknown field `xxx".to_string()),
            (with("\"eta\": 1.4", &format!("\"eta\": \"{long}\"")), "invalid type: string \"xxx".to_string()),
            (with("\"eta\": 1.4", "\"eta\": \"a\\u001b[2J\""), "invalid type: string \"a\\u{1b}[2J\"".to_string()),
            (with("\"eta\": 1.4", "\"eta\": 1e999"), "not valid JSON: number out of range at line".to_string()),
            (with("\"eta\": 1.4", "\"eta\": 1e308"), "invalid parameter eta = 1e308".to_string()),
        ] {
            let e = Paint::from_json(&text, "p.json").unwrap_err().to_string();
            assert!(e.contains(&want), "want '{want}' in '{}'", &e[..e.len().min(400)]);
            assert!(e.chars().count() <= 300, "a {}-character message", e.chars().count());
        }
    }
}
