//! Multi-angle readings and the colorimetry of spectra from Python (README "Readings files").
//! A reading set crosses the boundary as a dict: {"name": str, "readings": [{"geometry": "45as15",
//! and one of "spectrum": [31 floats] | "rgb": [r, g, b] | "lab": [L, a, b]}], "gloss":
//! {"gloss20"/"gloss60"/"gloss85": GU}}.

use crate::errors::{self, guarded, to_py};
use flakelab_core::colorimetry::{self, Illuminant, Observer, Spectrum};
use flakelab_core::instrument::Lab;
use flakelab_core::paint::{FlakeChoice, Paint};
use flakelab_core::readings::{self, Geometry, Gloss, Reading, ReadingSet, Value};
use flakelab_core::spectral;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

fn spectrum_of(values: &[f64]) -> PyResult<Spectrum> {
    Spectrum::new(values, "spectrum").map_err(to_py)
}

fn observer_illuminant(observer: &str, illuminant: &str) -> PyResult<(Observer, Illuminant)> {
    Ok((Observer::parse(observer).map_err(to_py)?, Illuminant::parse(illuminant).map_err(to_py)?))
}

/// CIELAB (L*, a*, b*) of a 31-band reflectance spectrum (400–700 nm, 10 nm) by ASTM E308.
#[pyfunction]
#[pyo3(signature = (values, observer="10", illuminant="D65"))]
pub fn spectrum_lab(values: Vec<f64>, observer: &str, illuminant: &str) -> PyResult<(f64, f64, f64)> {
    let (o, i) = observer_illuminant(observer, illuminant)?;
    let l = colorimetry::spectrum_lab(&spectrum_of(&values)?, o, i);
    Ok((l.l, l.a, l.b))
}

/// XYZ (the perfect white diffuser: Y = 100) of a 31-band reflectance spectrum by ASTM E308.
#[pyfunction]
#[pyo3(signature = (values, observer="10", illuminant="D65"))]
pub fn spectrum_xyz(values: Vec<f64>, observer: &str, illuminant: &str) -> PyResult<(f64, f64, f64)> {
    let (o, i) = observer_illuminant(observer, illuminant)?;
    let [x, y, z] = colorimetry::spectrum_xyz(&spectrum_of(&values)?, o, i);
    Ok((x, y, z))
}

/// The renderer's linear Rec.709 RGB of a 31-band reflectance spectrum (white → (1, 1, 1)).
#[pyfunction]
pub fn spectrum_rgb(values: Vec<f64>) -> PyResult<(f64, f64, f64)> {
    let [r, g, b] = colorimetry::spectrum_rgb(&spectrum_of(&values)?).0;
    Ok((r, g, b))
}

/// Reads a readings file (CSV or CxF3) into a dict.
#[pyfunction]
pub fn read_readings<'py>(py: Python<'py>, path: String) -> PyResult<Bound<'py, PyDict>> {
    let set = guarded(py, || readings::read_readings(&path))?.map_err(to_py)?;
    let out = PyDict::new(py);
    out.set_item("name", &set.name)?;
    let list = PyList::empty(py);
    for r in &set.readings {
        let d = PyDict::new(py);
        d.set_item("geometry", r.geometry.to_string())?;
        match r.value {
            Value::Spectrum(s) => d.set_item("spectrum", s.0.to_vec())?,
            Value::Rgb(c) => d.set_item("rgb", c.0.to_vec())?,
            Value::Lab(l) => d.set_item("lab", vec![l.l, l.a, l.b])?,
        }
        list.append(d)?;
    }
    out.set_item("readings", list)?;
    let gloss = PyDict::new(py);
    for (name, _) in Gloss::NAMES {
        if let Some(gu) = set.gloss.get(name) {
            gloss.set_item(name, gu)?;
        }
    }
    out.set_item("gloss", gloss)?;
    Ok(out)
}

fn set_of(readings: &Bound<'_, PyDict>) -> PyResult<ReadingSet> {
    let bad = |why: String| errors::ParameterError::new_err(format!("readings: {why}"));
    let name: String = readings.get_item("name")?.map(|n| n.extract()).transpose()?.unwrap_or_default();
    let list = readings.get_item("readings")?.ok_or_else(|| bad("no 'readings' list".into()))?;
    let mut out = Vec::new();
    for (k, item) in list.try_iter()?.enumerate() {
        let item = item?;
        let d = item.cast::<PyDict>().map_err(|_| bad(format!("reading {} is not a dict", k + 1)))?;
        let g: String = d.get_item("geometry")?.ok_or_else(|| bad(format!("reading {}: no 'geometry'", k + 1)))?.extract()?;
        let geometry = Geometry::parse(&g).map_err(|why| bad(format!("reading {}: {why}", k + 1)))?;
        let three = |v: Vec<f64>| -> PyResult<[f64; 3]> {
            v.try_into().map_err(|v: Vec<f64>| bad(format!("reading {}: {} numbers, expected 3", k + 1, v.len())))
        };
        let value = if let Some(v) = d.get_item("spectrum")? {
            Value::Spectrum(spectrum_of(&v.extract::<Vec<f64>>()?)?)
        } else if let Some(v) = d.get_item("rgb")? {
            Value::Rgb(flakelab_core::Rgb(three(v.extract()?)?))
        } else if let Some(v) = d.get_item("lab")? {
            let [l, a, b] = three(v.extract()?)?;
            Value::Lab(Lab { l, a, b })
        } else {
            return Err(bad(format!("reading {}: no 'spectrum', 'rgb' or 'lab'", k + 1)));
        };
        out.push(Reading { geometry, value });
    }
    let mut gloss = Gloss::default();
    if let Some(g) = readings.get_item("gloss")? {
        let g = g.cast::<PyDict>().map_err(|_| bad("'gloss' is not a dict".into()))?;
        gloss = Gloss {
            gloss20: g.get_item("gloss20")?.map(|v| v.extract()).transpose()?,
            gloss60: g.get_item("gloss60")?.map(|v| v.extract()).transpose()?,
            gloss85: g.get_item("gloss85")?.map(|v| v.extract()).transpose()?,
        };
    }
    Ok(ReadingSet { name, readings: out, gloss })
}

/// Writes a readings dict (as `read_readings` returns) as CxF3 (`.cxf`, spectra only) or CSV.
#[pyfunction]
pub fn write_readings(py: Python<'_>, path: String, readings: &Bound<'_, PyDict>) -> PyResult<()> {
    let set = set_of(readings)?;
    guarded(py, || readings::write_readings(&path, &set))?.map_err(to_py)
}

fn reflector_of(paint_json: &str) -> PyResult<spectral::Reflector> {
    spectral::Reflector::of_paint(&crate::paint_of(paint_json, "<paint>")?).map_err(to_py)
}

/// A paint against a readings file (CSV or CxF3): CIEDE2000 per geometry, mean and max, as JSON.
#[pyfunction]
pub fn measure_at(py: Python<'_>, paint_json: &str, readings_path: String) -> PyResult<String> {
    let paint = reflector_of(paint_json)?;
    let c = guarded(py, || readings::read_readings(&readings_path).and_then(|set| spectral::compare(&paint, &set)))?.map_err(to_py)?;
    crate::json(&c)
}

/// Writes the paint's readings at a named geometry set (`ma-t12`, …) as CxF3 (`.cxf`, spectral
/// paints) or CSV; returns the number of readings.
#[pyfunction]
pub fn write_paint_readings(py: Python<'_>, paint_json: &str, geometries: &str, out_path: String, name: &str) -> PyResult<usize> {
    let paint = reflector_of(paint_json)?;
    let geoms = readings::named_set(geometries).map_err(to_py)?;
    guarded(py, || spectral::write_paint_readings(&paint, &geoms, name, &out_path))?.map_err(to_py)
}

/// The directions (wi, wo) of instrument geometries given by name (`45as15`, …).
#[pyfunction]
pub fn geometry_directions(names: Vec<String>) -> PyResult<Vec<([f64; 3], [f64; 3])>> {
    names.iter().map(|n| Geometry::parse(n).map(|g| g.directions()).map_err(errors::ParameterError::new_err)).collect()
}

/// A spectral paint from its substrate spectrum and flake populations [(spread_deg, spectrum)]:
/// the paint file's JSON (RGB colours the spectra's projection).
#[pyfunction]
pub fn spectral_paint(name: &str, substrate: Vec<f64>, populations: Vec<(f64, Vec<f64>)>, eta: f64, w: f64) -> PyResult<String> {
    let sub = spectrum_of(&substrate)?;
    let mut pops = Vec::with_capacity(populations.len());
    for (deg, s) in &populations {
        pops.push((deg.to_radians().powi(2), spectrum_of(s)?));
    }
    let p = spectral::SpectralPaint::from_parts(sub, &pops, eta, w).map_err(to_py)?;
    let paint = Paint::spectral(name, &p, None, crate::provenance("spectra"), FlakeChoice::Auto);
    Ok(paint.to_json())
}

/// The BRDF spectra (1/sr, 31 bands) of a spectral paint at direction pairs.
#[pyfunction]
pub fn brdf_spectrum(paint_json: &str, wi: Vec<[f64; 3]>, wo: Vec<[f64; 3]>) -> PyResult<Vec<Vec<f64>>> {
    let spectral::Reflector::Spectral(p) = reflector_of(paint_json)? else {
        return Err(errors::ParameterError::new_err("brdf_spectrum: an RGB paint (no 'spectra')"));
    };
    Ok(wi.iter().zip(&wo).map(|(a, b)| p.eval_spectrum(*a, *b).0.to_vec()).collect())
}

/// Whether a file is a readings file (CxF3, or a CSV with a `geometry` column or
/// `illumination_deg,aspecular_deg`) rather than a BRDF measurement. False for an unreadable file
/// (the fit that follows reports why).
#[pyfunction]
pub fn is_readings_file(path: &str) -> bool {
    std::fs::read(path).map(|b| readings::fit::looks_like_readings(&b)).unwrap_or(false)
}

/// Fits a paint to a readings file (README "Fit from readings"); returns the paint file's JSON
/// (its `readings_fit` is the report).
#[pyfunction]
#[pyo3(signature = (path, name=None))]
pub fn fit_readings_file(py: Python<'_>, path: String, name: Option<String>) -> PyResult<String> {
    guarded(py, || readings::fit::fit_readings_file(&path, name.as_deref()).map(|p| p.to_json()))?.map_err(to_py)
}

/// Matches a target (README "Match a target"): a readings file (CxF3 or CSV) or a paint file
/// (`.json`, read at the geometry set `geometries`); from the paint `start_json` (described by
/// `start_note`) or, without one, the readings fit or the nearest preset. Returns the matched
/// paint's JSON and the report's JSON (ΔE00 per geometry, total, binding limits in words).
#[pyfunction]
#[pyo3(signature = (target_path, start_json=None, start_note=None, geometries="ma-t12", name=None))]
pub fn match_readings_file(
    py: Python<'_>,
    target_path: String,
    start_json: Option<&str>,
    start_note: Option<String>,
    geometries: &str,
    name: Option<String>,
) -> PyResult<(String, String)> {
    let note = start_note.unwrap_or_else(|| "the paint given".to_string());
    let start = start_json.map(|t| crate::paint_of(t, &note)).transpose()?;
    let geometries = geometries.to_string();
    let r = guarded(py, || {
        readings::matching::match_file(&target_path, start.as_ref().map(|p| (p, note.as_str())), &geometries, name.as_deref())
    })?
    .map_err(to_py)?;
    Ok((r.paint.to_json(), crate::json(&r.report)?))
}
