//! Thin pyo3 binding of `flakelab-core`: convert → release the GIL → call the core → convert.
//! Paints cross the boundary as their JSON text (the paint file format), so Python never holds
//! a second definition of them; `fit_samples`, the in-memory fit that loops call, hands over the
//! same content already as Python objects (`py_of`: what `json.loads` of that text gives).
//! Every call into the core runs in `errors::guarded`: without the GIL, and with a panic caught
//! and raised as `InternalError` (a FlakelabError naming the panic), so a defect of the core never
//! aborts the user's Blender. No `unwrap()` here all the same.

mod errors;
mod material;
mod preview;
mod readings;
mod state;

use errors::{guarded, to_py};
use flakelab_core::design as design_core;
use flakelab_core::fit::{closed_form, Loss};
use flakelab_core::jobs::{self, FitJob};
use flakelab_core::measurement::{self, ReadOptions};
use flakelab_core::paint::Paint;
use flakelab_core::synth;
use pyo3::buffer::PyBuffer;
use pyo3::prelude::*;

fn loss_of(name: &str) -> PyResult<Loss> {
    match name {
        "log" => Ok(Loss::Log),
        "linear" => Ok(Loss::Linear),
        other => Err(errors::ParameterError::new_err(format!("unknown loss '{other}' (expected 'log' or 'linear')"))),
    }
}

pub(crate) fn paint_of(text: &str, name: &str) -> PyResult<Paint> {
    Paint::from_json(text, name).map_err(to_py)
}

/// Reads and fits a measurement file; returns the paint file's JSON text.
#[pyfunction]
#[pyo3(signature = (path, *, eta=None, loss="log", drop_invalid=false, name=None, merl_stride=0, flakes="populations", flake_kind="auto", eta_range=None))]
#[allow(clippy::too_many_arguments)]
fn fit_file(
    py: Python<'_>,
    path: String,
    eta: Option<f64>,
    loss: &str,
    drop_invalid: bool,
    name: Option<String>,
    merl_stride: usize,
    flakes: &str,
    flake_kind: &str,
    eta_range: Option<(f64, f64)>,
) -> PyResult<String> {
    let job = fit_job(eta, loss, flakes, flake_kind, eta_range, ReadOptions { drop_invalid, merl_stride }, name)?;
    guarded(py, || jobs::fit_file(&path, &job).map(|p| p.to_json()))?.map_err(to_py)
}

/// The fit job of the binding's keyword arguments (names checked, η's range too).
pub(crate) fn fit_job(
    eta: Option<f64>,
    loss: &str,
    flakes: &str,
    flake_kind: &str,
    eta_range: Option<(f64, f64)>,
    read: ReadOptions,
    name: Option<String>,
) -> PyResult<FitJob> {
    if let Some((lo, hi)) = eta_range {
        if !(lo.is_finite() && hi.is_finite() && 1.0 < lo && lo <= hi && hi <= 3.0) {
            return Err(errors::ParameterError::new_err(format!("eta_range ({lo}, {hi}): needs 1 < low ≤ high ≤ 3")));
        }
    }
    Ok(FitJob {
        fixed_eta: eta,
        loss: Some(loss_of(loss)?),
        read,
        name,
        flakes: Some(jobs::flake_model(flakes).map_err(to_py)?),
        eta_range,
        flake_kind: jobs::flake_choice(flake_kind).map_err(to_py)?,
    })
}

/// Flat float64 buffer (buffer protocol: array.array('d'), a NumPy array, bytes of doubles) →
/// rows of three.
fn triples(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<[f64; 3]>> {
    let buf =
        PyBuffer::<f64>::get(obj).map_err(|e| errors::ParameterError::new_err(format!("{what}: {e} (expected a buffer of float64)")))?;
    let flat = buf.to_vec(obj.py())?;
    if flat.len() % 3 != 0 {
        return Err(errors::ParameterError::new_err(format!("{what}: {} numbers, not a multiple of 3", flat.len())));
    }
    Ok(flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// Fits samples given in memory: unit directions `wi`, `wo` (local frame) and BRDF values
/// (1/sr, RGB), each a flat float64 buffer of 3n numbers. Returns the paint as a dict (the
/// paint file's content, built here rather than parsed from its text: a fit in a loop should
/// not spend a tenth of its time in `json.loads`).
#[pyfunction]
#[pyo3(signature = (wi, wo, values, *, eta=None, loss="log", name="paint", flakes="populations", flake_kind="auto", eta_range=None))]
#[allow(clippy::too_many_arguments)]
fn fit_samples<'py>(
    py: Python<'py>,
    wi: &Bound<'py, PyAny>,
    wo: &Bound<'py, PyAny>,
    values: &Bound<'py, PyAny>,
    eta: Option<f64>,
    loss: &str,
    name: &str,
    flakes: &str,
    flake_kind: &str,
    eta_range: Option<(f64, f64)>,
) -> PyResult<Bound<'py, PyAny>> {
    let job = fit_job(eta, loss, flakes, flake_kind, eta_range, ReadOptions::default(), None)?;
    let (wi, wo, values) = (triples(wi, "wi")?, triples(wo, "wo")?, triples(values, "values")?);
    if wi.len() != wo.len() || wi.len() != values.len() {
        return Err(errors::ParameterError::new_err(format!("wi, wo, values have {}, {}, {} rows", wi.len(), wo.len(), values.len())));
    }
    let opts = jobs::fit_options(&job);
    let value = py
        .detach(|| {
            let samples = measurement::samples_from_directions(&wi, &wo, &values)?;
            let r = flakelab_core::fit::fit(&samples, opts)?;
            let mut prov = provenance("in-memory samples");
            prov.samples_used = samples.len();
            prov.samples_valid = samples.len();
            Ok(serde_json::to_value(Paint::with_flakes(name, r.effective, Some(r.report), prov, job.flake_kind)))
        })
        .map_err(to_py)?
        .map_err(|e| errors::FlakelabError::new_err(e.to_string()))?;
    py_of(py, &value)
}

/// Validates a paint file's JSON text and returns it normalised (as Flakelab writes it).
#[pyfunction]
#[pyo3(signature = (text, source="<paint>"))]
fn parse_paint(text: &str, source: &str) -> PyResult<String> {
    Ok(paint_of(text, source)?.to_json())
}

/// Reads and validates a paint file; returns its JSON text.
#[pyfunction]
fn read_paint(py: Python<'_>, path: String) -> PyResult<String> {
    guarded(py, || jobs::read_paint(&path).map(|p| p.to_json()))?.map_err(to_py)
}

/// Writes a paint (JSON text, validated first) to `path` atomically.
#[pyfunction]
fn write_paint(py: Python<'_>, text: &str, path: String) -> PyResult<()> {
    let paint = paint_of(text, "<paint>")?;
    guarded(py, || jobs::write_paint(&paint, &path))?.map_err(to_py)
}

/// Fails with FileError unless `path` can be written.
#[pyfunction]
fn check_output_path(path: &str) -> PyResult<()> {
    jobs::check_output_path(path).map_err(to_py)
}

/// Writes the model's values at every valid sample of `meas_path` to `out_path` (CSV).
#[pyfunction]
#[pyo3(signature = (paint_json, meas_path, out_path, *, drop_invalid=false))]
fn eval_file(py: Python<'_>, paint_json: &str, meas_path: String, out_path: String, drop_invalid: bool) -> PyResult<usize> {
    let paint = paint_of(paint_json, "<paint>")?;
    let read = ReadOptions { drop_invalid, merl_stride: 1 };
    guarded(py, || jobs::eval_file(&paint, &meas_path, read, &out_path))?.map_err(to_py)
}

/// BRDF (1/sr, RGB) of a paint at pairs of unit directions (local frame, z = normal).
#[pyfunction]
fn brdf(py: Python<'_>, paint_json: &str, wi: Vec<[f64; 3]>, wo: Vec<[f64; 3]>) -> PyResult<Vec<[f64; 3]>> {
    let paint = paint_of(paint_json, "<paint>")?;
    if wi.len() != wo.len() {
        return Err(errors::ParameterError::new_err(format!("wi has {} directions, wo {}", wi.len(), wo.len())));
    }
    guarded(py, || wi.iter().zip(&wo).map(|(a, b)| paint.effective.eval(*a, *b).0).collect())
}

/// The built-in reference paint (a red metallic) as paint JSON.
#[pyfunction]
fn sample_paint() -> String {
    Paint::new(synth::SAMPLE_PAINT_NAME, synth::sample_paint(), None, provenance("built-in sample paint")).to_json()
}

pub(crate) fn provenance(input: &str) -> flakelab_core::paint::Provenance {
    flakelab_core::paint::Provenance {
        input: input.into(),
        sha256: String::new(),
        geometry: String::new(),
        samples_used: 0,
        samples_valid: 0,
        dropped_invalid: 0,
        flakelab_version: flakelab_core::VERSION.into(),
    }
}

/// A paint from effective parameters: a_eff, r_eff (RGB), spread_deg = √δ in degrees, eta, w.
#[pyfunction]
#[pyo3(signature = (name, a_eff, r_eff, spread_deg, eta, w))]
fn paint_from_effective(name: &str, a_eff: [f64; 3], r_eff: [f64; 3], spread_deg: f64, eta: f64, w: f64) -> PyResult<String> {
    let delta = spread_deg.to_radians().powi(2);
    let eff = flakelab_core::Effective::new(flakelab_core::Rgb(a_eff), flakelab_core::Rgb(r_eff), delta, eta, w).map_err(to_py)?;
    Ok(Paint::new(name, eff, None, provenance("effective parameters")).to_json())
}

/// Writes the paint sampled on the paper's 980-direction grid (Sect. 8.1) as a measurement CSV,
/// with multiplicative Gaussian noise of relative size `noise` (deterministic for a `seed`).
#[pyfunction]
#[pyo3(signature = (paint_json, out_path, *, noise=0.01, seed=1))]
fn write_paper_grid(py: Python<'_>, paint_json: &str, out_path: String, noise: f64, seed: u64) -> PyResult<usize> {
    let paint = paint_of(paint_json, "<paint>")?;
    guarded(py, || {
        jobs::check_output_path(&out_path)?;
        let m = synth::paper_grid_measurement(&paint.effective, noise, seed);
        let values: Vec<_> = m.samples.iter().map(|s| s.value).collect();
        let comment = format!(
            "Synthetic measurement: paint '{}' on the grid of Ershov et al. 2004, Sect. 8.1, {:.1} % noise (seed {seed}).\nBRDF in 1/sr, linear Rec.709 RGB.",
            paint.name,
            100.0 * noise
        );
        measurement::write_csv(&out_path, &m, &values, &comment)?;
        Ok(values.len())
    })?
    .map_err(to_py)
}

/// Writes the paint as a MERL isotropic binary table.
#[pyfunction]
fn write_merl(py: Python<'_>, paint_json: &str, out_path: String) -> PyResult<()> {
    let paint = paint_of(paint_json, "<paint>")?;
    guarded(py, || {
        jobs::check_output_path(&out_path)?;
        measurement::merl::write(&out_path, |wi, wo| paint.effective.eval(wi, wo))
    })?
    .map_err(to_py)
}

/// Number of samples a measurement file yields, and its geometry name (a quick validation).
#[pyfunction]
#[pyo3(signature = (path, *, drop_invalid=false))]
fn inspect_measurement(py: Python<'_>, path: String, drop_invalid: bool) -> PyResult<(String, usize, usize, String)> {
    guarded(py, || {
        measurement::read_measurement(&path, ReadOptions { drop_invalid, merl_stride: 0 })
            .map(|m| (m.kind.name().to_string(), m.samples.len(), m.dropped_invalid, m.sha256))
    })?
    .map_err(to_py)
}

/// The paper's closed form (Problems 1, 2) with the lobe-following basis on a measurement
/// without gloss; returns (a_eff, r_eff, delta).
#[pyfunction]
fn closed_form_file(py: Python<'_>, path: String, eta: f64) -> PyResult<([f64; 3], [f64; 3], f64)> {
    guarded(py, || {
        let m = measurement::read_measurement(&path, ReadOptions::default())?;
        closed_form::solve_adaptive(&m.samples, eta).map(|c| (c.a_eff.0, c.r_eff.0, c.delta))
    })?
    .map_err(to_py)
}

/// Instrument readings of a paint (multi-angle CIELAB, flop index, ISO 2813 gloss) as JSON.
#[pyfunction]
fn measure(paint_json: &str) -> PyResult<String> {
    let paint = paint_of(paint_json, "<paint>")?;
    let r = flakelab_core::instrument::readings(&paint.effective);
    serde_json::to_string(&r).map_err(|e| errors::FlakelabError::new_err(e.to_string()))
}

/// CIEDE2000 between two paints at each aspecular angle: [(angle_deg, delta_e00)].
#[pyfunction]
fn delta_e(paint_a: &str, paint_b: &str) -> PyResult<Vec<(f64, f64)>> {
    let (a, b) = (paint_of(paint_a, "<paint a>")?, paint_of(paint_b, "<paint b>")?);
    Ok(flakelab_core::instrument::delta_e_per_angle(&a.effective, &b.effective))
}

/// A JSON value as Python objects (what `json.loads` of its text gives, without the text):
/// objects in their serialisation order, integers as int, other numbers as float.
pub(crate) fn py_of<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use pyo3::types::{PyDict, PyList};
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(f)) => f.into_pyobject(py)?.into_any(),
            (None, None) => return Err(errors::FlakelabError::new_err(format!("number {n} has no Python form"))),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => PyList::new(py, a.iter().map(|x| py_of(py, x)).collect::<PyResult<Vec<_>>>()?)?.into_any(),
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, py_of(py, x)?)?;
            }
            d.into_any()
        }
    })
}

pub(crate) fn json<T: serde::Serialize>(v: &T) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| errors::FlakelabError::new_err(e.to_string()))
}

/// Applies `sets` ("name=value", "shade_hsl=h,s,l", …) in order to a paint; returns the new
/// paint's JSON and the design report's JSON (moves, limits that bound, feasible ranges).
#[pyfunction]
fn design(py: Python<'_>, paint_json: &str, sets: Vec<String>) -> PyResult<(String, String)> {
    let paint = paint_of(paint_json, "<paint>")?;
    let requests = sets.iter().map(|t| design_core::parse_set(t)).collect::<Result<Vec<_>, _>>().map_err(to_py)?;
    let (out, report) = guarded(py, || jobs::design_paint(&paint, &requests))?.map_err(to_py)?;
    Ok((out.to_json(), json(&report)?))
}

/// Polar plots (one panel per incidence, plane of incidence, log scale) of a measurement against
/// a paint, as PNG; returns the number of panels.
#[pyfunction]
#[pyo3(signature = (paint_json, meas_path, out_path, *, drop_invalid=false))]
fn write_polar_plot(py: Python<'_>, paint_json: &str, meas_path: String, out_path: String, drop_invalid: bool) -> PyResult<usize> {
    let paint = paint_of(paint_json, "<paint>")?;
    guarded(py, || {
        jobs::check_output_path(&out_path)?;
        let m = measurement::read_measurement(&meas_path, ReadOptions { drop_invalid, merl_stride: 0 })?;
        flakelab_core::plot::write_polar_png(&m.samples, &paint.effective, &out_path)
    })?
    .map_err(to_py)
}

/// The paint's multi-angle readings as a plot (L* against the aspecular angle, each reading in
/// its colour, the flop strip and index), as PNG.
#[pyfunction]
fn write_flop_plot(py: Python<'_>, paint_json: &str, out_path: String) -> PyResult<()> {
    let paint = paint_of(paint_json, "<paint>")?;
    guarded(py, || {
        jobs::check_output_path(&out_path)?;
        flakelab_core::plot::write_flop_png(&flakelab_core::instrument::readings(&paint.effective), &out_path)
    })?
    .map_err(to_py)
}

/// The names of the built-in presets, in order.
#[pyfunction]
fn preset_names() -> Vec<&'static str> {
    flakelab_core::presets::PRESETS.iter().map(|(n, _)| *n).collect()
}

/// A built-in preset's paint JSON.
#[pyfunction]
fn preset(name: &str) -> PyResult<String> {
    flakelab_core::presets::preset(name).map(|p| p.to_json()).map_err(to_py)
}

/// The manufacturing limits, as JSON rows {parameter, lo, hi, unit, reason}.
#[pyfunction]
fn limits() -> PyResult<String> {
    json(&design_core::LIMITS)
}

/// The names of the appearance attributes, in order, with their units.
#[pyfunction]
fn attribute_names() -> Vec<(&'static str, &'static str)> {
    design_core::Attribute::ALL.iter().map(|a| (a.name(), a.unit())).collect()
}

/// The fit's RMS log error in a word: excellent, good, fair or poor (README "The fit").
#[pyfunction]
fn fit_judgement(log_rms: f64) -> &'static str {
    flakelab_core::fit::judgement(log_rms)
}

/// Unpolarised Fresnel reflectance and F(η) (Eq. 4), for checks from Python.
#[pyfunction]
fn fresnel(cos_theta: f64, eta: f64) -> f64 {
    flakelab_core::fresnel::fresnel(cos_theta, eta)
}

#[pyfunction]
fn average_fresnel(eta: f64) -> f64 {
    flakelab_core::fresnel::average_fresnel_internal(eta)
}

/// Panics inside the core's call path on purpose, so that a test can check a panic arrives as
/// InternalError with its message (and Python goes on). Not part of the API.
#[pyfunction]
fn _panic_for_tests(py: Python<'_>, message: String) -> PyResult<()> {
    guarded(py, || -> () { panic!("{message}") })
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", flakelab_core::VERSION)?;
    m.add("PAINT_FORMAT", flakelab_core::paint::FORMAT)?;
    m.add("FlakelabError", py.get_type::<errors::FlakelabError>())?;
    m.add("InputError", py.get_type::<errors::InputError>())?;
    m.add("ParameterError", py.get_type::<errors::ParameterError>())?;
    m.add("FileError", py.get_type::<errors::FileError>())?;
    m.add("FitError", py.get_type::<errors::FitError>())?;
    m.add("InternalError", py.get_type::<errors::InternalError>())?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add_function(wrap_pyfunction!(fit_file, m)?)?;
    m.add_function(wrap_pyfunction!(preview::gbuffer_from_blender, m)?)?;
    m.add_function(wrap_pyfunction!(preview::gbuffer_key, m)?)?;
    m.add_function(wrap_pyfunction!(preview::gbuffer_trace, m)?)?;
    m.add_function(wrap_pyfunction!(preview::gbuffer_read, m)?)?;
    m.add_function(wrap_pyfunction!(preview::env_lights, m)?)?;
    m.add_function(wrap_pyfunction!(preview::upward_irradiance, m)?)?;
    m.add_function(wrap_pyfunction!(preview::shade_reference, m)?)?;
    m.add_function(wrap_pyfunction!(preview::standard_view_transform, m)?)?;
    m.add_class::<preview::Preview>()?;
    m.add_function(wrap_pyfunction!(fit_samples, m)?)?;
    m.add_function(wrap_pyfunction!(state::paint_state, m)?)?;
    m.add_function(wrap_pyfunction!(state::preset_state, m)?)?;
    m.add_function(wrap_pyfunction!(state::fit_state, m)?)?;
    m.add_function(wrap_pyfunction!(state::attribute_table, m)?)?;
    m.add_function(wrap_pyfunction!(state::table_axes, m)?)?;
    m.add_function(wrap_pyfunction!(parse_paint, m)?)?;
    m.add_function(wrap_pyfunction!(read_paint, m)?)?;
    m.add_function(wrap_pyfunction!(write_paint, m)?)?;
    m.add_function(wrap_pyfunction!(check_output_path, m)?)?;
    m.add_function(wrap_pyfunction!(eval_file, m)?)?;
    m.add_function(wrap_pyfunction!(brdf, m)?)?;
    m.add_function(wrap_pyfunction!(paint_from_effective, m)?)?;
    m.add_function(wrap_pyfunction!(sample_paint, m)?)?;
    m.add_function(wrap_pyfunction!(write_paper_grid, m)?)?;
    m.add_function(wrap_pyfunction!(write_merl, m)?)?;
    m.add_function(wrap_pyfunction!(inspect_measurement, m)?)?;
    m.add_function(wrap_pyfunction!(closed_form_file, m)?)?;
    m.add_function(wrap_pyfunction!(measure, m)?)?;
    m.add_function(wrap_pyfunction!(delta_e, m)?)?;
    m.add_function(wrap_pyfunction!(design, m)?)?;
    m.add_function(wrap_pyfunction!(limits, m)?)?;
    m.add_function(wrap_pyfunction!(preset_names, m)?)?;
    m.add_function(wrap_pyfunction!(material::material_table, m)?)?;
    m.add_function(wrap_pyfunction!(material::material_eval, m)?)?;
    m.add_function(wrap_pyfunction!(material::material_sparkle, m)?)?;
    m.add_function(wrap_pyfunction!(material::write_material_exr, m)?)?;
    m.add_function(wrap_pyfunction!(material::standard_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(material::principled_eval, m)?)?;
    m.add_function(wrap_pyfunction!(write_polar_plot, m)?)?;
    m.add_function(wrap_pyfunction!(write_flop_plot, m)?)?;
    m.add_function(wrap_pyfunction!(material::read_material_exr, m)?)?;
    m.add_function(wrap_pyfunction!(material::beckmann, m)?)?;
    m.add_function(wrap_pyfunction!(material::delta_e_brdf, m)?)?;
    m.add_function(wrap_pyfunction!(material::material_fidelity, m)?)?;
    m.add_function(wrap_pyfunction!(material::material_fidelity_out_of_plane, m)?)?;
    m.add_function(wrap_pyfunction!(material::fidelity_geometries, m)?)?;
    m.add_function(wrap_pyfunction!(material::delta_e_brdf_stats, m)?)?;
    m.add_function(wrap_pyfunction!(material::fidelity_geometries_out_of_plane, m)?)?;
    m.add_function(wrap_pyfunction!(preset, m)?)?;
    m.add_function(wrap_pyfunction!(attribute_names, m)?)?;
    m.add_function(wrap_pyfunction!(fresnel, m)?)?;
    m.add_function(wrap_pyfunction!(fit_judgement, m)?)?;
    m.add_function(wrap_pyfunction!(average_fresnel, m)?)?;
    m.add_function(wrap_pyfunction!(readings::spectrum_lab, m)?)?;
    m.add_function(wrap_pyfunction!(readings::spectrum_xyz, m)?)?;
    m.add_function(wrap_pyfunction!(readings::spectrum_rgb, m)?)?;
    m.add_function(wrap_pyfunction!(readings::read_readings, m)?)?;
    m.add_function(wrap_pyfunction!(readings::write_readings, m)?)?;
    m.add_function(wrap_pyfunction!(readings::measure_at, m)?)?;
    m.add_function(wrap_pyfunction!(readings::write_paint_readings, m)?)?;
    m.add_function(wrap_pyfunction!(readings::geometry_directions, m)?)?;
    m.add_function(wrap_pyfunction!(readings::spectral_paint, m)?)?;
    m.add_function(wrap_pyfunction!(readings::brdf_spectrum, m)?)?;
    m.add_function(wrap_pyfunction!(readings::is_readings_file, m)?)?;
    m.add_function(wrap_pyfunction!(readings::fit_readings_file, m)?)?;
    m.add_function(wrap_pyfunction!(readings::match_readings_file, m)?)?;
    Ok(())
}
