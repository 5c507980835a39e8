//! The renderer's material from Python: the per-view table, what its closures compute, the
//! sparkle's parameters, the table's EXR, the OpenPBR parameters of the exports and fidelity.

use crate::errors::{self, guarded, to_py};
use crate::{json, paint_of};
use flakelab_core::jobs;
use flakelab_core::material;
use pyo3::prelude::*;

/// The material's lookup table for a paint: (width, height, RGBA float pixels, bottom row
/// first — Blender's order). Rows: gloss, flake, broad flake, shade colours; roughnesses.
#[pyfunction]
pub fn material_table(py: Python<'_>, paint_json: &str) -> PyResult<(usize, usize, Vec<f32>)> {
    let paint = paint_of(paint_json, "<paint>")?;
    let lut = guarded(py, || material::fit_table(&paint.effective))?;
    Ok((material::TABLE_COLUMNS, material::TABLE_ROWS, lut.pixels()))
}

/// What the node group computes (the closures of the fitted table, by the reference
/// implementation of Cycles' Beckmann BSDF) at pairs of directions, and the model there.
#[pyfunction]
pub fn material_eval(py: Python<'_>, paint_json: &str, wi: Vec<[f64; 3]>, wo: Vec<[f64; 3]>) -> PyResult<(Vec<[f64; 3]>, Vec<[f64; 3]>)> {
    let paint = paint_of(paint_json, "<paint>")?;
    guarded(py, || {
        let lut = material::fit_table(&paint.effective);
        let m = wi.iter().zip(&wo).map(|(a, b)| lut.eval(*a, *b).0).collect();
        let f = wi.iter().zip(&wo).map(|(a, b)| paint.effective.eval(*a, *b).0).collect();
        (m, f)
    })
}

/// The node tree's sparkle parameters for a paint (JSON: cells_per_m, radius_cells, coverage, glint).
#[pyfunction]
pub fn material_sparkle(paint_json: &str) -> PyResult<String> {
    let paint = paint_of(paint_json, "<paint>")?;
    let c = paint
        .composition
        .ok_or_else(|| errors::ParameterError::new_err(format!("paint '{}' has no composition, so no flakes to sparkle", paint.name)))?;
    json(&material::sparkle(&c))
}

/// Writes the paint's material table as an EXR with its provenance in the header
/// (flakelab:format, paint, paint_sha256, source, flakelab_version, rows).
#[pyfunction]
pub fn write_material_exr(py: Python<'_>, paint_json: &str, path: String) -> PyResult<()> {
    use sha2::{Digest, Sha256};
    let paint = paint_of(paint_json, "<paint>")?;
    let text = paint.to_json();
    guarded(py, || {
        jobs::check_output_path(&path)?;
        let lut = material::fit_table(&paint.effective);
        let sha: String = Sha256::digest(text.as_bytes()).iter().map(|b| format!("{b:02x}")).collect();
        let prov = [
            ("format", "flakelab.material_table/2".to_string()),
            ("paint", paint.name.clone()),
            ("paint_sha256", sha),
            ("source", paint.provenance.input.clone()),
            ("flakelab_version", flakelab_core::VERSION.to_string()),
            (
                "rows",
                "bottom to top: gloss, flake, broad flake, shade colours; roughness (gloss, flake, broad); u = cos(view angle)".to_string(),
            ),
        ];
        material::write_table_exr(&lut, &path, &prov)
    })?
    .map_err(to_py)
}

/// The `flakelab:*` header attributes and the pixels of a material-table EXR.
#[pyfunction]
pub fn read_material_exr(py: Python<'_>, path: String) -> PyResult<(Vec<(String, String)>, Vec<f32>)> {
    guarded(py, || material::read_table_exr(&path))?.map_err(to_py)
}

/// The standard-material exports' parameters of a paint, fitted to the model (JSON):
/// `{"openpbr": {…}, "usd_preview_surface": {…}}`, each in OpenPBR's names — the second as the
/// Principled BSDF Blender's USD import makes of a UsdPreviewSurface (README "Exports") — with
/// the fit's ΔE00 median and p95 at its own geometries and the export's error (ΔE00 median, p95,
/// max at the in-plane fidelity geometries, through the reference). The two fits run side by side.
#[pyfunction]
pub fn standard_parameters(py: Python<'_>, paint_json: &str) -> PyResult<String> {
    let paint = paint_of(paint_json, "<paint>")?;
    let (openpbr, usd) = guarded(py, || {
        let lut = material::fit_table(&paint.effective);
        std::thread::scope(|s| {
            let usd = s.spawn(|| material::usd_preview(&paint.effective, &lut));
            (material::openpbr(&paint.effective, &lut), usd.join().expect("the USD fit"))
        })
    })?;
    let entry = |f: &material::StandardFit| {
        let (median, p95, max) = material::export_error(&paint.effective, &f.parameters);
        serde_json::json!({"parameters": f.parameters, "fit_median": f.fit_median, "fit_p95": f.fit_p95, "error": [median, p95, max]})
    };
    json(&serde_json::json!({"openpbr": entry(&openpbr), "usd_preview_surface": entry(&usd)}))
}

/// Cycles' Principled BSDF (the core's reference, `material::principled_eval`) of OpenPBR
/// parameters (JSON, as `standard_parameters` gives them) at pairs of directions; `blender` the
/// Blender version (major, minor) whose coat layering to follow, `multiscatter` the base's
/// distribution.
#[pyfunction]
#[pyo3(signature = (parameters_json, wi, wo, blender, multiscatter=true))]
pub fn principled_eval(
    parameters_json: &str,
    wi: Vec<[f64; 3]>,
    wo: Vec<[f64; 3]>,
    blender: (u32, u32),
    multiscatter: bool,
) -> PyResult<Vec<[f64; 3]>> {
    let p: material::OpenPbr =
        serde_json::from_str(parameters_json).map_err(|e| errors::ParameterError::new_err(format!("OpenPBR parameters: {e}")))?;
    let (coat, dist) = (
        material::CyclesCoat::of_version(blender.0, blender.1),
        if multiscatter { material::Distribution::MultiscatterGgx } else { material::Distribution::Ggx },
    );
    Ok(wi.iter().zip(&wo).map(|(a, b)| material::principled_eval(&p, dist, coat, *a, *b).0).collect())
}

/// Cycles' Beckmann Glossy BSDF (reference implementation) at pairs of directions.
#[pyfunction]
pub fn beckmann(wi: Vec<[f64; 3]>, wo: Vec<[f64; 3]>, alpha: f64) -> Vec<f64> {
    wi.iter().zip(&wo).map(|(a, b)| material::beckmann(*a, *b, alpha)).collect()
}

/// CIEDE2000 between BRDF values as CIELAB of their reflectance factors π·f, pairwise.
#[pyfunction]
pub fn delta_e_brdf(a: Vec<[f64; 3]>, b: Vec<[f64; 3]>) -> Vec<f64> {
    a.iter().zip(&b).map(|(x, y)| material::delta_e_of_brdf(flakelab_core::Rgb(*x), flakelab_core::Rgb(*y))).collect()
}

/// (median, p95, max) of CIEDE2000 between BRDF values pairwise, as the fidelity figures are
/// summarised (`material::stats`).
#[pyfunction]
pub fn delta_e_brdf_stats(a: Vec<[f64; 3]>, b: Vec<[f64; 3]>) -> (f64, f64, f64) {
    material::stats(delta_e_brdf(a, b))
}

/// The table material's fidelity to the model over the core's in-plane sweep (ΔE00 of π·BRDF):
/// (median, p95, max) — the figures the Blender test measures in Cycles, by the core's reference
/// of Cycles' closures.
#[pyfunction]
pub fn material_fidelity(py: Python<'_>, paint_json: &str) -> PyResult<(f64, f64, f64)> {
    let paint = paint_of(paint_json, "<paint>")?;
    guarded(py, || {
        let f = material::fidelity(&paint.effective, &material::fit_table(&paint.effective));
        material::stats(f.iter().map(|x| x.2).collect())
    })
}

/// The core's in-plane fidelity geometries (README "The paint material"): (wi, wo) pairs, the
/// sweep the export's error is measured over.
#[pyfunction]
pub fn fidelity_geometries() -> Vec<([f64; 3], [f64; 3])> {
    material::fidelity_geometries().into_iter().map(|(_, _, wi, wo)| (wi, wo)).collect()
}

/// The core's out-of-plane fidelity geometries (README "The paint material"): (wi, wo) pairs.
#[pyfunction]
pub fn fidelity_geometries_out_of_plane() -> Vec<([f64; 3], [f64; 3])> {
    material::fidelity_geometries_out_of_plane().into_iter().map(|(_, _, _, wi, wo)| (wi, wo)).collect()
}

/// The table material's fidelity to the model out of the plane of incidence: (median, p95, max).
#[pyfunction]
pub fn material_fidelity_out_of_plane(py: Python<'_>, paint_json: &str) -> PyResult<(f64, f64, f64)> {
    let paint = paint_of(paint_json, "<paint>")?;
    guarded(py, || material::stats(material::fidelity_out_of_plane(&paint.effective, &material::fit_table(&paint.effective))))
}
