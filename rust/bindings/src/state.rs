//! One crossing per user action: a paint after a fit, a preset or a design move comes back once
//! with everything the add-on shows of it — the paint file's text, the design report (the
//! attributes and their feasible ranges), the instrument readings, the material's table and the
//! sparkle parameters — as Python objects (`py_of`), so nothing is parsed twice.

use crate::errors::{self, guarded, to_py};
use crate::{fit_job, paint_of, py_of};
use flakelab_core::design::{DesignReport, SetRequest};
use flakelab_core::jobs;
use flakelab_core::material::{self, MaterialTable};
use flakelab_core::measurement::ReadOptions;
use flakelab_core::paint::Paint;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

/// What the core computes for a paint's state, before it becomes Python objects.
struct Computed {
    paint: Paint,
    report: Result<DesignReport, String>,
    readings: flakelab_core::instrument::Readings,
    table: MaterialTable,
    sparkle: Result<material::Sparkle, String>,
}

fn compute(paint: Paint, report: Option<DesignReport>) -> Computed {
    let report = match report {
        Some(r) => Ok(r),
        None => jobs::design_paint(&paint, &[]).map(|(_, r)| r).map_err(|e| e.to_string()),
    };
    let table = material::fit_table(&paint.effective);
    let readings = flakelab_core::instrument::readings(&paint.effective);
    let sparkle = paint
        .composition
        .as_ref()
        .map(material::sparkle)
        .ok_or_else(|| format!("paint '{}' has no composition, so no flakes to sparkle", paint.name));
    Computed { paint, report, readings, table, sparkle }
}

fn value<T: serde::Serialize>(v: &T) -> PyResult<serde_json::Value> {
    serde_json::to_value(v).map_err(|e| errors::FlakelabError::new_err(e.to_string()))
}

fn to_dict<'py>(py: Python<'py>, c: Computed) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("paint", c.paint.to_json())?;
    match &c.report {
        Ok(r) => {
            d.set_item("report", py_of(py, &value(r)?)?)?;
            d.set_item("design_error", py.None())?;
        }
        Err(e) => {
            d.set_item("report", py.None())?;
            d.set_item("design_error", e)?;
        }
    }
    d.set_item("readings", py_of(py, &value(&c.readings)?)?)?;
    let pixels: Vec<u8> = c.table.pixels().iter().flat_map(|v| v.to_le_bytes()).collect();
    let table = PyDict::new(py);
    table.set_item("width", material::TABLE_COLUMNS)?;
    table.set_item("height", material::TABLE_ROWS)?;
    table.set_item("pixels", PyBytes::new(py, &pixels))?;
    d.set_item("table", table)?;
    match &c.sparkle {
        Ok(s) => {
            d.set_item("sparkle", py_of(py, &value(s)?)?)?;
            d.set_item("sparkle_error", py.None())?;
        }
        Err(e) => {
            d.set_item("sparkle", py.None())?;
            d.set_item("sparkle_error", e)?;
        }
    }
    Ok(d)
}

/// The state of a paint (its file text), after `moves` — (attribute, value) pairs applied in
/// order by the design; without moves the paint is kept as it is and only described. A move the
/// design refuses raises, and nothing changes. Returns a dict: paint (text), report (design
/// report; None without a composition, then design_error says why), readings, table {width,
/// height, pixels: RGBA float32 little-endian, bottom row first}, sparkle (None, then
/// sparkle_error says why).
#[pyfunction]
#[pyo3(signature = (paint_json, moves=Vec::new(), source="<paint>"))]
pub fn paint_state<'py>(py: Python<'py>, paint_json: &str, moves: Vec<(String, f64)>, source: &str) -> PyResult<Bound<'py, PyDict>> {
    let paint = paint_of(paint_json, source)?;
    let requests = moves.iter().map(|(n, v)| SetRequest::one(n, *v)).collect::<Result<Vec<_>, _>>().map_err(to_py)?;
    let computed = py
        .detach(|| -> flakelab_core::Result<Computed> {
            if requests.is_empty() {
                Ok(compute(paint, None))
            } else {
                let (out, report) = jobs::design_paint(&paint, &requests)?;
                Ok(compute(out, Some(report)))
            }
        })
        .map_err(to_py)?;
    to_dict(py, computed)
}

/// The state of a built-in preset (as [`paint_state`]).
#[pyfunction]
pub fn preset_state<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    let paint = flakelab_core::presets::preset(name).map_err(to_py)?;
    let computed = guarded(py, || compute(paint, None))?;
    to_dict(py, computed)
}

/// Fits a measurement file and returns the fitted paint's state (as [`paint_state`]); the
/// keywords are `fit_file`'s.
#[pyfunction]
#[pyo3(signature = (path, *, eta=None, loss="log", drop_invalid=false, name=None, merl_stride=0, flakes="populations", flake_kind="auto", eta_range=None))]
pub fn fit_state<'py>(
    py: Python<'py>,
    path: String,
    eta: Option<f64>,
    loss: &str,
    drop_invalid: bool,
    name: Option<String>,
    merl_stride: usize,
    flakes: &str,
    flake_kind: &str,
    eta_range: Option<(f64, f64)>,
) -> PyResult<Bound<'py, PyDict>> {
    let job = fit_job(eta, loss, flakes, flake_kind, eta_range, ReadOptions { drop_invalid, merl_stride }, name)?;
    let computed = guarded(py, || jobs::fit_file(&path, &job).map(|p| compute(p, None)))?.map_err(to_py)?;
    to_dict(py, computed)
}

/// The appearance attributes, in order, as the panel shows them: name, label, unit (as stored),
/// symbol (as shown), slider range, the hard range any paint allows (min, max) and what the
/// attribute does to the look.
#[pyfunction]
pub fn attribute_table(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    flakelab_core::design::Attribute::ALL
        .iter()
        .map(|a| {
            let d = PyDict::new(py);
            let (lo, hi) = a.slider_range();
            d.set_item("name", a.name())?;
            d.set_item("label", a.label())?;
            d.set_item("unit", a.unit())?;
            d.set_item("symbol", a.symbol())?;
            d.set_item("slider_min", lo)?;
            d.set_item("slider_max", hi)?;
            let (min, max) = a.any_domain();
            d.set_item("min", min)?;
            d.set_item("max", max)?;
            d.set_item("description", a.description())?;
            Ok(d)
        })
        .collect()
}

/// The material table's axes: width (view angles), height (rows), the row names bottom first,
/// u = u_scale·cos ϑ + u_offset (texel centres), the cos ϑ of each column, the v of each row.
#[pyfunction]
pub fn table_axes(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    let (a, b) = material::texel_u_coefficients();
    d.set_item("width", material::TABLE_COLUMNS)?;
    d.set_item("height", material::TABLE_ROWS)?;
    d.set_item("rows", material::ROW_NAMES.to_vec())?;
    d.set_item("u_scale", a)?;
    d.set_item("u_offset", b)?;
    d.set_item("column_cos", (0..material::TABLE_COLUMNS).map(material::column_cos).collect::<Vec<_>>())?;
    d.set_item("row_v", (0..material::TABLE_ROWS).map(material::row_v).collect::<Vec<_>>())?;
    Ok(d)
}
