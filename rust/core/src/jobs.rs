//! The whole jobs behind the command line, so that every front end (the `flakelab` CLI, the
//! Blender add-on, batch scripts) runs the same code: read → fit → paint file; paint → model
//! values at a measurement's geometry.

use crate::atomic::write_bytes as write_atomic;
use crate::composition::FlakeKind;
use crate::design::{project, Design, DesignReport, SetRequest};
use crate::error::{Error, Result};
use crate::fit::{fit, FitOptions, FlakeModel, Loss};
use crate::measurement::{read_measurement, write_csv, ReadOptions};
use crate::paint::{FlakeChoice, Paint, Provenance};

#[derive(Debug, Clone, Default)]
pub struct FitJob {
    pub fixed_eta: Option<f64>,
    pub loss: Option<Loss>,
    pub read: ReadOptions,
    /// Paint name; defaults to the file's stem.
    pub name: Option<String>,
    /// The flake distribution's model (populations by default) and η's search range (the
    /// binder limits by default).
    pub flakes: Option<FlakeModel>,
    pub eta_range: Option<(f64, f64)>,
    /// Translucent or opaque flakes for the composition (chosen by the data by default).
    pub flake_kind: FlakeChoice,
}

/// Parses a flake model name (`populations`, `single`).
pub fn flake_model(name: &str) -> Result<FlakeModel> {
    match name {
        "populations" => Ok(FlakeModel::Populations),
        "single" => Ok(FlakeModel::Single),
        other => Err(Error::param("flakes", f64::NAN, format!("'{other}' is not a flake model (populations, single)"))),
    }
}

/// Parses a flake kind choice (`auto`, `translucent`, `opaque`).
pub fn flake_choice(name: &str) -> Result<FlakeChoice> {
    match name {
        "auto" => Ok(FlakeChoice::Auto),
        other => FlakeKind::from_name(other).map(FlakeChoice::Kind),
    }
}

/// The fit options of a job.
pub fn fit_options(job: &FitJob) -> FitOptions {
    let d = FitOptions::default();
    FitOptions {
        loss: job.loss.unwrap_or(Loss::Log),
        fixed_eta: job.fixed_eta,
        eta_range: job.eta_range.unwrap_or(d.eta_range),
        flakes: job.flakes.unwrap_or(d.flakes),
    }
}

/// Checks, before any work, that `path` can be written (its folder exists).
pub fn check_output_path(path: &str) -> Result<()> {
    let p = std::path::Path::new(path);
    let dir = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
    if !dir.is_dir() {
        return Err(Error::Io { path: path.to_string(), reason: format!("cannot write: folder '{}' does not exist", dir.display()) });
    }
    if p.is_dir() {
        return Err(Error::Io { path: path.to_string(), reason: "cannot write: it is a folder".into() });
    }
    Ok(())
}

/// Reads a measurement and fits it; returns the paint (not yet written).
pub fn fit_file(path: &str, job: &FitJob) -> Result<Paint> {
    let m = read_measurement(path, job.read)?;
    let opts = fit_options(job);
    let result = fit(&m.samples, opts).map_err(|e| match e {
        Error::Unidentifiable { parameter, reason } => Error::Unidentifiable { parameter, reason: format!("{reason} (in {path})") },
        other => other,
    })?;
    let name =
        job.name.clone().unwrap_or_else(|| std::path::Path::new(path).file_stem().and_then(|s| s.to_str()).unwrap_or("paint").to_string());
    let provenance = Provenance {
        input: path.to_string(),
        sha256: m.sha256.clone(),
        geometry: m.kind.name().to_string(),
        samples_used: m.samples.len(),
        samples_valid: m.total_valid,
        dropped_invalid: m.dropped_invalid,
        flakelab_version: crate::VERSION.to_string(),
    };
    Ok(Paint::with_flakes(&name, result.effective, Some(result.report), provenance, job.flake_kind))
}

/// Writes a paint file atomically.
pub fn write_paint(paint: &Paint, path: &str) -> Result<()> {
    write_atomic(path, paint.to_json().as_bytes())
}

pub fn read_paint(path: &str) -> Result<Paint> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, &e))?;
    Paint::from_json(&text, path)
}

/// The model's values at every valid sample of the measurement at `meas_path`, written as a CSV
/// in the same geometry columns and order. MERL tables are written at every valid cell.
/// Returns the number of rows.
pub fn eval_file(paint: &Paint, meas_path: &str, read: ReadOptions, out_path: &str) -> Result<usize> {
    check_output_path(out_path)?;
    let read = ReadOptions { merl_stride: 1, ..read };
    let m = read_measurement(meas_path, read)?;
    let values = crate::fit::model_values(&paint.effective, &m.samples);
    let comment = format!(
        "flakelab {} model values of paint '{}' at the geometry of {} (sha256 {})",
        crate::VERSION,
        paint.name,
        meas_path,
        m.sha256
    );
    write_csv(out_path, &m, &values, &comment)?;
    Ok(values.len())
}

/// A number for people: six significant digits, no trailing zeros.
fn short(v: f64) -> String {
    let t = format!("{:.*}", (5 - v.abs().max(1e-300).log10().floor() as i64).clamp(0, 12) as usize, v);
    if t.contains('.') {
        t.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        t
    }
}

/// Applies `sets` in order to a paint. A paint outside the limits is first projected to the
/// nearest feasible one (reported). Fails, leaving nothing changed, on a paint without a
/// composition or an out-of-domain value.
pub fn design_paint(paint: &Paint, sets: &[SetRequest]) -> Result<(Paint, DesignReport)> {
    let c = paint.composition.ok_or_else(|| {
        Error::param(
            "composition",
            f64::NAN,
            format!("paint '{}' has no composition to design: {}", paint.name, paint.composition_error.as_deref().unwrap_or("none")),
        )
    })?;
    let (start, projected) = project(&c);
    let mut d = Design::new(start)?;
    let mut moves = Vec::new();
    let mut history: Vec<String> = projected.iter().map(|b| format!("projected into the limits: {}", b.describe())).collect();
    for req in sets {
        let m = d.set_many(&req.targets)?;
        for mv in &m {
            history.push(match &mv.binding {
                None => format!("{} {} → {}", mv.attribute, short(mv.before), short(mv.after)),
                Some(b) => {
                    format!("{} {} → {} (asked {}; {})", mv.attribute, short(mv.before), short(mv.after), short(mv.requested), b.describe())
                }
            });
        }
        moves.extend(m);
    }
    let out = paint.designed(*d.composition(), history);
    let report = DesignReport { projected, moves, attributes: *d.attributes(), ranges: d.ranges().into_iter().collect() };
    Ok((out, report))
}
