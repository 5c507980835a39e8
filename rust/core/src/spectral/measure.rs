//! A paint's multi-angle readings at a readings file's geometries, and its CIEDE2000 difference
//! from the file's values (README "Readings out").
//!
//! The reading of a geometry is the reflectance factor π·BRDF (ASTM E2194 § 3; 1 = the perfect
//! white diffuser). A spectral paint's CIELAB is computed from the spectrum by ASTM E308 (the
//! E308 weights of colorimetry.rs); an RGB paint's by the RGB route of instrument.rs (Rec.709 →
//! XYZ, IEC 61966-2-1, D65 only).

use super::SpectralPaint;
use crate::colorimetry::{spectrum_lab, spectrum_rgb, Illuminant, Observer};
use crate::error::{Error, Result};
use crate::instrument::{ciede2000, gloss_units, lab_of_reflectance, Lab};
use crate::model::Effective;
use crate::paint::Paint;
use crate::readings::{Geometry, Gloss, Reading, ReadingSet, Value, ValueKind};
use serde::Serialize;
use std::f64::consts::PI;

/// A paint as a reflector: RGB, or spectral (with its RGB projection).
// One value per command; boxing the spectra would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Reflector {
    Rgb(Effective),
    Spectral(SpectralPaint),
}

impl Reflector {
    /// The paint of a paint file: spectral when the file carries spectra (already validated by
    /// `Paint::from_json`).
    pub fn of_paint(p: &Paint) -> Result<Reflector> {
        Ok(match &p.spectra {
            Some(s) => Reflector::Spectral(SpectralPaint::from_file(&p.effective, s)?),
            None => Reflector::Rgb(p.effective),
        })
    }

    /// The RGB paint (a spectral paint's projection).
    pub fn rgb(&self) -> &Effective {
        match self {
            Reflector::Rgb(e) => e,
            Reflector::Spectral(s) => &s.rgb,
        }
    }

    /// The reflectance factor π·BRDF at a geometry: a spectrum or linear RGB.
    pub fn reading(&self, g: &Geometry) -> Value {
        let (wi, wo) = g.directions();
        match self {
            Reflector::Rgb(e) => Value::Rgb(e.eval(wi, wo) * PI),
            Reflector::Spectral(s) => Value::Spectrum(crate::colorimetry::Spectrum(s.eval_spectrum(wi, wo).0.map(|v| v * PI))),
        }
    }
}

fn rgb_route_needs_d65(illuminant: Illuminant) -> Result<()> {
    if illuminant != Illuminant::D65 {
        return Err(Error::param(
            "illuminant",
            f64::NAN,
            format!("an RGB paint's CIELAB is the Rec.709 route under D65; {} needs a spectral paint", illuminant.name()),
        ));
    }
    Ok(())
}

/// CIELAB of π·BRDF at each geometry: ASTM E308 under `observer`/`illuminant` for a spectral
/// paint; for an RGB paint the RGB route (D65 only, the observer cannot be chosen).
pub fn readings_of(paint: &Reflector, geometries: &[Geometry], observer: Observer, illuminant: Illuminant) -> Result<Vec<Lab>> {
    if let Reflector::Rgb(_) = paint {
        rgb_route_needs_d65(illuminant)?;
    }
    Ok(geometries
        .iter()
        .map(|g| match paint.reading(g) {
            Value::Spectrum(s) => spectrum_lab(&s, observer, illuminant),
            Value::Rgb(c) => lab_of_reflectance(c),
            Value::Lab(l) => l,
        })
        .collect())
}

/// The readings a multi-angle instrument and a gloss meter would take of the paint at
/// `geometries`: spectra for a spectral paint, RGB for an RGB paint, and ISO 2813 gloss.
pub fn paint_readings(paint: &Reflector, geometries: &[Geometry], name: &str) -> ReadingSet {
    let readings = geometries.iter().map(|g| Reading { geometry: *g, value: paint.reading(g) }).collect();
    let gu = gloss_units(paint.rgb());
    let at = |k: usize| gu.get(k).map(|r| r.gloss_units);
    ReadingSet { name: name.to_string(), readings, gloss: Gloss { gloss20: at(0), gloss60: at(1), gloss85: at(2) } }
}

/// Writes [`paint_readings`] to `path`: CxF3 for a `.cxf` path (spectral paints only), else
/// the readings CSV; atomic. Returns the number of readings.
pub fn write_paint_readings(paint: &Reflector, geometries: &[Geometry], name: &str, path: &str) -> Result<usize> {
    if path.to_ascii_lowercase().ends_with(".cxf") && matches!(paint, Reflector::Rgb(_)) {
        return Err(Error::parse(
            path,
            crate::error::Location::File,
            "CxF3 needs spectra: this is an RGB paint (no 'spectra' in its file); write a CSV instead",
        ));
    }
    let set = paint_readings(paint, geometries, name);
    crate::readings::write_readings(path, &set)?;
    Ok(set.readings.len())
}

/// One geometry of a [`Comparison`].
#[derive(Debug, Clone, Serialize)]
pub struct GeometryDifference {
    pub geometry: String,
    pub paint: Lab,
    pub file: Lab,
    pub delta_e00: f64,
}

/// A gloss reading of the file against the paint's.
#[derive(Debug, Clone, Serialize)]
pub struct GlossDifference {
    pub name: &'static str,
    pub paint: f64,
    pub file: f64,
}

/// The paint against a readings file.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// How CIELAB was computed on either side.
    pub colorimetry: String,
    pub per_geometry: Vec<GeometryDifference>,
    pub mean_delta_e00: f64,
    pub max_delta_e00: f64,
    pub gloss: Vec<GlossDifference>,
}

/// CIEDE2000 (CIE 142-2001) between the paint's readings and a file's at each of its
/// geometries, under D65 and the 10° observer (ASTM E2194). Each side's CIELAB: a spectrum by
/// ASTM E308; a CIELAB value as given; RGB by the RGB route. A spectral paint against an RGB
/// file is compared in RGB (its projection), so that both sides take the same route.
pub fn compare(paint: &Reflector, set: &ReadingSet) -> Result<Comparison> {
    let (o, i) = (Observer::Cie1964TenDegree, Illuminant::D65);
    let kind = set.kind().ok_or_else(|| Error::param("readings", 0.0, "no readings"))?;
    let file = set.lab(o, i)?;
    let geoms: Vec<Geometry> = set.readings.iter().map(|r| r.geometry).collect();
    let (model, colorimetry) = match (paint, kind) {
        (Reflector::Spectral(_), ValueKind::Rgb) => (
            geoms
                .iter()
                .map(|g| match paint.reading(g) {
                    Value::Spectrum(s) => lab_of_reflectance(spectrum_rgb(&s)),
                    Value::Rgb(c) => lab_of_reflectance(c),
                    Value::Lab(l) => l,
                })
                .collect(),
            "RGB file: both sides by the Rec.709 route (IEC 61966-2-1, D65), the paint's spectra projected to RGB".to_string(),
        ),
        (Reflector::Spectral(_), _) => {
            (readings_of(paint, &geoms, o, i)?, "ASTM E308, D65, CIE 1964 10° observer on both sides".to_string())
        }
        (Reflector::Rgb(_), ValueKind::Rgb) => {
            (readings_of(paint, &geoms, o, i)?, "the Rec.709 route (IEC 61966-2-1, D65) on both sides".into())
        }
        (Reflector::Rgb(_), _) => (
            readings_of(paint, &geoms, o, i)?,
            "file: D65/10° (ASTM E308); paint: an RGB paint, by the Rec.709 route (D65; no 10° observer without spectra)".into(),
        ),
    };
    let per_geometry: Vec<GeometryDifference> = geoms
        .iter()
        .zip(model.iter().zip(&file))
        .map(|(g, (m, f))| GeometryDifference { geometry: g.to_string(), paint: *m, file: *f, delta_e00: ciede2000(*f, *m) })
        .collect();
    let n = per_geometry.len() as f64;
    let mean_delta_e00 = per_geometry.iter().map(|d| d.delta_e00).sum::<f64>() / n;
    let max_delta_e00 = per_geometry.iter().map(|d| d.delta_e00).fold(0.0, f64::max);
    let gu = gloss_units(paint.rgb());
    let gloss = Gloss::NAMES
        .iter()
        .zip(&gu)
        .filter_map(|((name, _), r)| set.gloss.get(name).map(|file| GlossDifference { name, paint: r.gloss_units, file }))
        .collect();
    Ok(Comparison { colorimetry, per_geometry, mean_delta_e00, max_delta_e00, gloss })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::colorimetry::{Spectrum, BANDS};
    use crate::readings::named_set;
    use crate::rgb::Rgb;

    fn paint() -> SpectralPaint {
        let sub = Spectrum(std::array::from_fn(|k| 0.05 + 0.5 * (k as f64 / 30.0)));
        let fl = Spectrum(std::array::from_fn(|k| 0.3 - 0.2 * (k as f64 / 30.0)));
        SpectralPaint::from_parts(sub, &[(0.02, fl)], 1.5, 0.03).unwrap()
    }

    #[test]
    fn a_paint_against_its_own_readings_differs_by_nothing_and_a_changed_one_by_something() {
        let p = Reflector::Spectral(paint());
        let geoms = named_set("ma-t12").unwrap();
        let set = paint_readings(&p, &geoms, "self");
        assert_eq!(set.readings.len(), 12);
        let c = compare(&p, &set).unwrap();
        assert!(c.max_delta_e00 < 1e-9, "{c:?}");
        assert_eq!(c.gloss.len(), 3);
        // A substrate 10 % lighter: the shade-dominated geometries (45as110) move, by more than a
        // just-noticeable difference.
        let mut q = paint();
        q.substrate = Spectrum(q.substrate.0.map(|v| v * 1.1));
        let q = SpectralPaint::from_parts(q.substrate, &q.populations(), 1.5, 0.03).unwrap();
        let c = compare(&Reflector::Spectral(q), &set).unwrap();
        let far = c.per_geometry.iter().find(|d| d.geometry == "45as110").unwrap();
        assert!(far.delta_e00 > 1.0, "{far:?}");
        // The RGB route for an RGB paint needs D65.
        let rgb = Reflector::Rgb(paint().rgb);
        assert!(readings_of(&rgb, &geoms, Observer::Cie1964TenDegree, Illuminant::A).is_err());
        // A spectral paint against RGB readings of its own projection: the same numbers.
        let rgb_set = paint_readings(&rgb, &geoms, "rgb");
        let c = compare(&p, &rgb_set).unwrap();
        assert!(c.max_delta_e00 < 1e-6, "{c:?}");
        let Value::Rgb(v) = rgb_set.readings[0].value else { panic!("RGB readings") };
        assert!(v.min_component() > 0.0 && v != Rgb::ZERO);
        assert_eq!(BANDS, 31);
    }
}
