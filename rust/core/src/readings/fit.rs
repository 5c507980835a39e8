//! A paint from a designer's sparse readings: 5–19 multi-angle geometries, spectral or RGB,
//! optionally ISO 2813 gloss (README "Fit from readings").
//!
//! What a dozen readings cannot determine is held at stated, physically typical values:
//! - η = [`HELD_ETA`] (1.5, an acrylic/polyurethane clear coat): multi-angle colour sees η only
//!   through Fresnel factors near 4 % that no aspecular reading separates from the colours;
//! - w from a gloss reading when the file has one (60°, else 20°, else 85°): the 1-D solve of
//!   instrument.rs's ISO 2813 model GU(w) = the reading, with the paint's colours; else
//!   [`DEFAULT_W`] — the aspecular angles (≥ 15°) lie outside the gloss lobe of any clear coat;
//! - one flake population; its δ by a 1-D search ([`linear::search_delta`]) when the readings
//!   span the flake lobe (at least three aspecular angles ≤ 45° and one ≥ 75°, where the shade
//!   alone is seen), else [`DEFAULT_SPREAD_DEG`];
//! - for fixed (η, w, δ) the colours are linear: non-negative least squares per band (or per
//!   RGB channel) under relative weights 1/y² ([`linear`]).
//!
//! The report states for every parameter whether the readings determined it (with its standard
//! error from the Gauss–Newton covariance) or a default did. The paint is then projected inside
//! the manufacturing limits (spectral::limits, design::project for RGB); the crossed limits are
//! named.

pub mod linear;

use super::{Gloss, ReadingSet, Value, ValueKind};
use crate::colorimetry::{Spectrum, BANDS};
use crate::composition::{Composition, FlakeKind, FlakeLoading};
use crate::error::{Error, Location, Result};
use crate::instrument::gloss_unit;
use crate::model::{Effective, Geometry};
use crate::paint::{FlakeChoice, Paint, Provenance};
use crate::rgb::Rgb;
use crate::spectral::{compare, into_gamut, limits, Reflector, SpectralPaint};
use serde::{Deserialize, Serialize};

/// The binder index the readings fit holds (module notes).
pub const HELD_ETA: f64 = 1.5;
/// The gloss width held without a gloss reading (rad; 1.7°, a typical automotive clear coat).
pub const DEFAULT_W: f64 = 0.03;
/// The glitter spread √δ held where the readings do not span the flake lobe (degrees; the
/// middle of the 5°–20° of measured automotive coatings).
pub const DEFAULT_SPREAD_DEG: f64 = 10.0;
/// The repeatability of a gloss meter (GU) that w's standard error assumes (ISO 2813 § 10
/// leaves it to the instrument; 0.5 GU is typical of laboratory gloss meters below 100 GU).
pub const GLOSS_REPEATABILITY_GU: f64 = 0.5;
/// How many geometries the fit accepts.
pub const GEOMETRIES: (usize, usize) = (5, 19);

/// The search ranges (physical, wider than the manufacturing limits the result is projected to).
const W_SEARCH: (f64, f64) = (1e-3, 0.6);
const DELTA_SEARCH: (f64, f64) = (7.6e-5, 0.5); // √δ 0.5°–40.5°

/// One parameter of the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Determination {
    pub parameter: String,
    pub value: f64,
    /// `None` for a default.
    pub std_error: Option<f64>,
    /// "readings", "gloss readings" or "default".
    pub by: String,
    pub reason: String,
}

/// ΔE00 of the fitted paint at one of the fitted geometries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeometryFit {
    pub geometry: String,
    pub delta_e00: f64,
}

/// The readings fit's report (the paint file's `readings_fit`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReadingsFit {
    pub readings: usize,
    /// "spectrum" or "rgb".
    pub kind: String,
    /// η, w, δ (as the glitter spread in degrees) and a summary of the colours.
    pub parameters: Vec<Determination>,
    /// a_eff and R per band (or channel), before the projection into the limits, with their
    /// standard errors (`None`: held at 0 by the non-negativity bound).
    pub substrate: Vec<f64>,
    pub substrate_se: Vec<Option<f64>>,
    pub flakes: Vec<f64>,
    pub flakes_se: Vec<Option<f64>>,
    /// RMS relative residual per degree of freedom.
    pub residual_rms: f64,
    /// ΔE00 (D65/10°) of the projected paint at each fitted geometry.
    pub per_geometry: Vec<GeometryFit>,
    pub mean_delta_e00: f64,
    pub max_delta_e00: f64,
    /// The manufacturing limits the fitted paint crossed (it was moved inside them).
    pub limits: Vec<String>,
    pub warnings: Vec<String>,
}

/// The fitted paint, inside the manufacturing limits, and the report.
#[derive(Debug, Clone)]
pub struct ReadingsFitResult {
    pub paint: Reflector,
    pub flake_kind: FlakeKind,
    pub report: ReadingsFit,
}

/// Whether `text` is a readings file (CxF3, or a CSV whose header has a `geometry` column or
/// `illumination_deg` and `aspecular_deg`) rather than a BRDF measurement.
pub fn looks_like_readings(bytes: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(bytes) else { return false };
    let t = text.trim_start_matches('\u{feff}').trim_start();
    if t.starts_with('<') {
        return true;
    }
    let header = t.lines().map(str::trim).find(|l| !l.is_empty() && !l.starts_with('#')).unwrap_or("");
    let cols: Vec<String> = header.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
    cols.iter().any(|c| c == "geometry") || (cols.iter().any(|c| c == "illumination_deg") && cols.iter().any(|c| c == "aspecular_deg"))
}

/// Whether the geometries span the flake lobe (module notes).
fn spans_lobe(set: &ReadingSet) -> bool {
    let mut near: Vec<f64> = set.readings.iter().map(|r| r.geometry.aspecular_deg.abs()).filter(|&a| a <= 45.0).collect();
    near.sort_by(f64::total_cmp);
    near.dedup();
    near.len() >= 3 && set.readings.iter().any(|r| r.geometry.aspecular_deg.abs() >= 75.0)
}

/// The first gloss reading of 60°, 20°, 85°: (name, index into GLOSS_GEOMETRIES, GU).
fn gloss_reading(g: &Gloss) -> Option<(&'static str, usize, f64)> {
    [("gloss60", 1), ("gloss20", 0), ("gloss85", 2)].into_iter().find_map(|(n, k)| g.get(n).map(|v| (n, k, v)))
}

/// The RGB of fitted colours (non-negative, for the gloss model's coloured terms).
fn rgb_of(v: &[f64]) -> Rgb {
    if v.len() == 3 {
        Rgb([v[0], v[1], v[2]])
    } else {
        let s = Spectrum(std::array::from_fn(|k| v[k]));
        crate::colorimetry::spectrum_rgb(&s).map(|c| c.max(0.0))
    }
}

/// w with GU(w) = `target` at gloss geometry `k` for the paint of colours (a, R) and δ: Illinois
/// regula falsi on ln w (GU decreases with w). Returns w and dGU/dw there.
fn solve_w(a: Rgb, r: Rgb, delta: f64, k: usize, target: f64) -> Result<(f64, f64)> {
    let gu = |w: f64| -> Result<f64> { Ok(gloss_unit(&Effective::with_populations(a, &[(delta, r)], HELD_ETA, w)?, k).gloss_units) };
    let (mut lo, mut hi) = (W_SEARCH.0.ln(), W_SEARCH.1.ln());
    let (mut flo, mut fhi) = (gu(lo.exp())? - target, gu(hi.exp())? - target);
    let t = if flo <= 0.0 {
        lo
    } else if fhi >= 0.0 {
        hi
    } else {
        let mut side = 0;
        let mut t = 0.5 * (lo + hi);
        for _ in 0..100 {
            t = (lo * fhi - hi * flo) / (fhi - flo);
            let ft = gu(t.exp())? - target;
            if ft.abs() < 1e-9 * target.max(1.0) || hi - lo < 1e-12 {
                break;
            }
            if ft > 0.0 {
                (lo, flo) = (t, ft);
                if side == 1 {
                    fhi *= 0.5;
                }
                side = 1;
            } else {
                (hi, fhi) = (t, ft);
                if side == -1 {
                    flo *= 0.5;
                }
                side = -1;
            }
        }
        t
    };
    let w = t.exp();
    let h = 1e-4 * w;
    Ok((w, (gu(w + h)? - gu(w - h)?) / (2.0 * h)))
}

/// Fits a paint to a reading set (module notes). Refuses CIELAB readings (not linear in the
/// colours) and fewer than 5 or more than 19 geometries.
pub fn fit_readings(set: &ReadingSet) -> Result<ReadingsFitResult> {
    set.validate("readings")?;
    let n = set.readings.len();
    if !(GEOMETRIES.0..=GEOMETRIES.1).contains(&n) {
        return Err(Error::param("readings", n as f64, format!("a readings fit needs {} to {} geometries", GEOMETRIES.0, GEOMETRIES.1)));
    }
    let kind = set.kind().unwrap_or(ValueKind::Lab);
    let values: Vec<Vec<f64>> = set
        .readings
        .iter()
        .map(|r| match r.value {
            Value::Spectrum(s) => Ok(s.0.to_vec()),
            Value::Rgb(c) => Ok(c.0.to_vec()),
            Value::Lab(_) => Err(Error::param(
                "readings",
                f64::NAN,
                "CIELAB readings cannot be fitted (the model is linear in reflectance, not in L*a*b*); give spectra or RGB",
            )),
        })
        .collect::<Result<_>>()?;
    let geometry: Vec<Geometry> = set
        .readings
        .iter()
        .map(|r| {
            let (wi, wo) = r.geometry.directions();
            Geometry::new(wi, wo, HELD_ETA)
        })
        .collect();
    let data = linear::Data::new(geometry, &values);
    let fit_delta = spans_lobe(set);
    let gloss = gloss_reading(&set.gloss);
    let mut w = DEFAULT_W;
    let mut delta = DEFAULT_SPREAD_DEG.to_radians().powi(2);
    let mut dgu_dw = f64::NAN;
    let mut bands = Vec::new();
    // Alternate: colours (and δ) at w, then w from the gloss reading with those colours; the
    // coupling is weak (the coloured terms are a few GU), so three rounds settle it.
    for _round in 0..if gloss.is_some() { 4 } else { 1 } {
        if fit_delta {
            delta = linear::search_delta(&data, w, DELTA_SEARCH.0, DELTA_SEARCH.1);
        }
        bands = linear::solve_all(&data, w, delta).0;
        let Some((_, k, target)) = gloss else { break };
        let a: Vec<f64> = bands.iter().map(|b| b.x[1]).collect();
        let r: Vec<f64> = bands.iter().map(|b| b.x[0]).collect();
        let (w_new, d) = solve_w(rgb_of(&a), rgb_of(&r), delta, k, target)?;
        dgu_dw = d;
        let settled = (w_new / w).ln().abs() < 1e-7;
        w = w_new;
        if settled {
            if fit_delta {
                delta = linear::search_delta(&data, w, DELTA_SEARCH.0, DELTA_SEARCH.1);
            }
            bands = linear::solve_all(&data, w, delta).0;
            break;
        }
    }
    let se = linear::std_errors(&data, w, delta, &bands, fit_delta);
    let substrate: Vec<f64> = bands.iter().map(|b| b.x[1]).collect();
    let flakes: Vec<f64> = bands.iter().map(|b| b.x[0]).collect();
    let mut warnings = Vec::new();
    let mut parameters = vec![Determination {
        parameter: "eta".into(),
        value: HELD_ETA,
        std_error: None,
        by: "default".into(),
        reason: "multi-angle readings do not separate the binder's Fresnel reflection from the colours; 1.5 is an acrylic/polyurethane clear coat".into(),
    }];
    parameters.push(match gloss {
        Some((name, _, gu)) => Determination {
            parameter: "w".into(),
            value: w,
            std_error: Some(GLOSS_REPEATABILITY_GU / dgu_dw.abs()),
            by: "gloss readings".into(),
            reason: format!(
                "{name} = {gu} GU solved for w by the ISO 2813 model (standard error for a gloss meter repeatability of {GLOSS_REPEATABILITY_GU} GU)"
            ),
        },
        None => Determination {
            parameter: "w".into(),
            value: w,
            std_error: None,
            by: "default".into(),
            reason: "no gloss reading, and the aspecular angles lie outside the gloss lobe; 0.03 rad (1.7°) is a typical automotive clear coat".into(),
        },
    });
    let spread = delta.sqrt().to_degrees();
    parameters.push(if fit_delta {
        Determination {
            parameter: "glitter_spread_deg".into(),
            value: spread,
            std_error: se.delta.map(|s| s / (2.0 * delta.sqrt()) * 180.0 / std::f64::consts::PI),
            by: "readings".into(),
            reason: "one flake population, √δ by a 1-D search over the readings' aspecular angles".into(),
        }
    } else {
        warnings.push("the readings do not span the flake lobe: the glitter spread is a default".to_string());
        Determination {
            parameter: "glitter_spread_deg".into(),
            value: spread,
            std_error: None,
            by: "default".into(),
            reason: format!("fewer than three aspecular angles ≤ 45° or none ≥ 75°; {DEFAULT_SPREAD_DEG}° is the middle of measured automotive coatings"),
        }
    });
    let held = |v: &[Option<f64>]| v.iter().filter(|s| s.is_none()).count();
    let substrate_se: Vec<Option<f64>> = se.colours.iter().map(|c| c[1]).collect();
    let flakes_se: Vec<Option<f64>> = se.colours.iter().map(|c| c[0]).collect();
    for (what, v, s) in [("substrate", &substrate, &substrate_se), ("flakes", &flakes, &flakes_se)] {
        let worst = v.iter().zip(s.iter()).filter_map(|(x, e)| e.map(|e| e / x.max(1e-12))).fold(0.0f64, f64::max);
        parameters.push(Determination {
            parameter: format!("{what}_colour"),
            value: v.iter().sum::<f64>() / v.len() as f64,
            std_error: None,
            by: "readings".into(),
            reason: format!(
                "per band by non-negative least squares (mean given; largest relative standard error {:.2} %); {} of {} bands held at 0 by the bound",
                100.0 * worst,
                held(s),
                v.len()
            ),
        });
    }
    // The paint, then inside the manufacturing limits.
    let (paint, flake_kind, crossed) = if kind == ValueKind::Spectrum {
        let mut gamut = |what: &str, v: &[f64]| {
            let (s, t) = into_gamut(&Spectrum(std::array::from_fn(|k| v[k])));
            if t > 0.0 {
                warnings.push(format!(
                    "the fitted {what} spectrum lies outside the Rec.709 gamut; desaturated towards grey by {:.2e} so that the RGB paint holds it",
                    t
                ));
            }
            s
        };
        let (sub, fl) = (gamut("substrate", &substrate), gamut("flake", &flakes));
        let sp = SpectralPaint::from_parts(sub, &[(delta, fl)], HELD_ETA, w)?;
        let (q, c, bind) = limits::project(&sp)?;
        (Reflector::Spectral(q), c.flake_kind, bind)
    } else {
        let e = Effective::with_populations(rgb_of(&substrate), &[(delta, rgb_of(&flakes))], HELD_ETA, w)?;
        let c = Composition::from_effective(&e, FlakeLoading::DEFAULT_SHAPE, FlakeKind::Translucent)
            .or_else(|_| Composition::from_effective(&e, FlakeLoading::DEFAULT_SHAPE, FlakeKind::Opaque))?;
        let (p, bind) = crate::design::project(&c);
        (Reflector::Rgb(p.effective()), p.flake_kind, bind)
    };
    let limits: Vec<String> = crossed.iter().map(|b| format!("{}: {}", b.describe(), b.words())).collect();
    let cmp = compare(&paint, set)?;
    let per_geometry = cmp.per_geometry.iter().map(|d| GeometryFit { geometry: d.geometry.clone(), delta_e00: d.delta_e00 }).collect();
    debug_assert!(substrate.len() == BANDS || substrate.len() == 3);
    let report = ReadingsFit {
        readings: n,
        kind: kind.name().into(),
        parameters,
        substrate,
        substrate_se,
        flakes,
        flakes_se,
        residual_rms: se.s,
        per_geometry,
        mean_delta_e00: cmp.mean_delta_e00,
        max_delta_e00: cmp.max_delta_e00,
        limits,
        warnings,
    };
    Ok(ReadingsFitResult { paint, flake_kind, report })
}

/// Reads a readings file and fits it; the paint (not yet written), named `name` or the file's stem.
pub fn fit_readings_file(path: &str, name: Option<&str>) -> Result<Paint> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    let set = super::parse_readings(&bytes, path)?;
    let r = fit_readings(&set).map_err(|e| match e {
        Error::Parse { .. } | Error::Io { .. } => e,
        other => Error::parse(path, Location::File, other.to_string()),
    })?;
    let name = name
        .map(str::to_string)
        .or_else(|| Some(set.name.clone()).filter(|n| !n.is_empty()))
        .unwrap_or_else(|| std::path::Path::new(path).file_stem().and_then(|s| s.to_str()).unwrap_or("paint").to_string());
    let provenance = Provenance {
        input: path.to_string(),
        sha256: crate::measurement::sha256_hex(&bytes),
        geometry: format!("readings ({} geometries, {})", set.readings.len(), r.report.kind),
        samples_used: set.readings.len(),
        samples_valid: set.readings.len(),
        dropped_invalid: 0,
        flakelab_version: crate::VERSION.to_string(),
    };
    let choice = FlakeChoice::Kind(r.flake_kind);
    let mut paint = match &r.paint {
        Reflector::Spectral(s) => Paint::spectral(&name, s, None, provenance, choice),
        Reflector::Rgb(e) => Paint::with_flakes(&name, *e, None, provenance, choice),
    };
    paint.readings_fit = Some(r.report);
    Ok(paint)
}
