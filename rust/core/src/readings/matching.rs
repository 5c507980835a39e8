//! Match a target: the manufacturable paint nearest to a designer's readings (README "Match a
//! target").
//!
//! The objective is Σ_i ΔE00,i² over the target's geometries (CIEDE2000, CIE 142-2001, under
//! D65 and the CIE 1964 10° observer as ASTM E2194 reads multi-angle colour), plus
//! (ΔGU / [`solve::GLOSS_GU_PER_DE`])² per ISO 2813 gloss reading the target has and
//! (ΔFI / [`solve::FLOP_PER_DE`])² when it has the flop index's three geometries (45as15,
//! 45as45, 45as110). Squares rather than the plain sum because (1) ΔE00 is a distance, not
//! smooth where a geometry is matched exactly, and the sum of distances stalls a Gauss–Newton
//! method exactly where every geometry can be met, while the sum of squares, written as three
//! CIEDE2000 terms per geometry (instrument::ciede2000_terms), converges quadratically there;
//! (2) acceptance is per angle (each geometry within its tolerance), which squares approach
//! better than the sum by weighing the worst geometry most. The report gives the sum too.
//!
//! The paint moves within the manufacturing limits (design::LIMITS, a box in the composition):
//! the gloss spread w, the glitter spread (every population's δ scaled alike), and per band the
//! substrate albedo and the flakes (solve.rs). Held: η (the design never moves it), the flakes'
//! kind, the populations' relative spreads and shares, the flake size and the layer thickness;
//! translucent flakes keep the start's density unless a band needs more flakes than r ≤ 0.95
//! allows. Spectral targets give spectral paints where the start is spectral (31 bands, E308 on
//! both sides); otherwise the match is RGB (the paint by the Rec.709 route, as spectral::compare
//! reads an RGB paint).
//!
//! Start: the paint given; else the match is run from the fit from the readings (readings/fit.rs,
//! where it applies: 5–19 spectral or RGB readings) and from the preset nearest to the target,
//! and the one with the smaller Σ ΔE00² is kept.

pub mod solve;

use super::{Geometry as ReadingGeometry, ReadingSet, ValueKind};
use crate::colorimetry::{spectrum_rgb, weights, white_xyz, Illuminant, Observer, Spectrum, BANDS};
use crate::composition::{Composition, FlakeKind, FlakeLoading};
use crate::design::{project, Binding, LIMITS};
use crate::error::{Error, Location, Result};
use crate::instrument::rgb_to_xyz;
use crate::model::Geometry;
use crate::paint::{FlakeChoice, Paint, Provenance};
use crate::rgb::Rgb;
use crate::spectral::{compare, limits, paint_readings, Reflector, SpectralPaint};
use serde::Serialize;
use solve::{Point, Problem};

/// µm³ per mm³ (D per mm³, ⟨S⟩h in µm³).
const UM3_PER_MM3: f64 = 1e9;

/// ΔE00 at one of the target's geometries.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GeometryMatch {
    pub geometry: String,
    pub delta_e00: f64,
}

/// A gloss or flop reading of the match against the target's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReadingMatch {
    pub name: String,
    pub paint: f64,
    pub target: f64,
}

/// An appearance attribute the match moved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AttributeMove {
    pub attribute: &'static str,
    pub before: f64,
    pub after: f64,
}

/// The match's report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MatchReport {
    /// The start: "the paint given (NAME)", "the fit from the readings" or "preset:NAME (…)".
    pub start: String,
    /// "spectral" or "rgb".
    pub kind: String,
    pub colorimetry: String,
    pub objective: String,
    pub per_geometry: Vec<GeometryMatch>,
    /// Σ ΔE00 over the geometries, and Σ ΔE00² (the objective's colour part).
    pub total_delta_e00: f64,
    pub squared_delta_e00: f64,
    pub mean_delta_e00: f64,
    pub max_delta_e00: f64,
    /// The start's Σ ΔE00 against the target.
    pub start_total_delta_e00: f64,
    pub gloss: Vec<ReadingMatch>,
    pub flop_index: Option<ReadingMatch>,
    /// The limits the match rests on (the objective would move the paint past them), with the
    /// value it would need; bands of one limit next to each other are merged (`.400–450nm`).
    pub bindings: Vec<Binding>,
    /// The same in a designer's words (Binding::words), without repeats.
    pub limits: Vec<String>,
    pub attributes: Vec<AttributeMove>,
    pub held: Vec<String>,
    pub iterations: usize,
}

/// The matched paint and its report.
#[derive(Debug, Clone)]
pub struct MatchResult {
    pub paint: Paint,
    pub report: MatchReport,
}

/// A paint's readings at a named geometry set, as a target (spectra for a spectral paint, RGB
/// otherwise, with its ISO 2813 gloss).
pub fn target_of_paint(p: &Paint, geometries: &str) -> Result<ReadingSet> {
    let g = super::named_set(geometries)?;
    Ok(paint_readings(&Reflector::of_paint(p)?, &g, &p.name))
}

/// Σ ΔE00² of a paint against a target (the start's score).
fn score(p: &Paint, target: &ReadingSet) -> Result<f64> {
    let c = compare(&Reflector::of_paint(p)?, target)?;
    Ok(c.per_geometry.iter().map(|d| d.delta_e00 * d.delta_e00).sum())
}

/// The default starts (module notes): the readings fit where it applies, and the nearest preset.
pub fn default_starts(target: &ReadingSet) -> Result<Vec<(Paint, String)>> {
    let mut out = Vec::new();
    let n = target.readings.len();
    let (lo, hi) = super::fit::GEOMETRIES;
    if matches!(target.kind(), Some(ValueKind::Spectrum | ValueKind::Rgb)) && (lo..=hi).contains(&n) {
        if let Ok(r) = super::fit::fit_readings(target) {
            let prov = provenance("readings fit", &[], target);
            let choice = FlakeChoice::Kind(r.flake_kind);
            let p = match &r.paint {
                Reflector::Spectral(s) => Paint::spectral("fit", s, None, prov, choice),
                Reflector::Rgb(e) => Paint::with_flakes("fit", *e, None, prov, choice),
            };
            out.push((p, "the fit from the readings".to_string()));
        }
    }
    let mut best: Option<(f64, Paint)> = None;
    for (name, _) in crate::presets::PRESETS {
        let p = crate::presets::preset(name)?;
        let s = score(&p, target)?;
        if best.as_ref().is_none_or(|(b, _)| s < *b) {
            best = Some((s, p));
        }
    }
    let (s, p) = best.expect("there are presets");
    let why = format!("preset:{} (the nearest preset: Σ ΔE00² = {:.3})", p.name, s);
    out.push((p, why));
    Ok(out)
}

fn provenance(input: &str, bytes: &[u8], target: &ReadingSet) -> Provenance {
    Provenance {
        input: input.to_string(),
        sha256: if bytes.is_empty() { String::new() } else { crate::measurement::sha256_hex(bytes) },
        geometry: format!("readings match ({} geometries, {})", target.readings.len(), target.kind().map_or("none", |k| k.name())),
        samples_used: target.readings.len(),
        samples_valid: target.readings.len(),
        dropped_invalid: 0,
        flakelab_version: crate::VERSION.to_string(),
    }
}

/// The start as a problem and its point: spectral (per 10 nm band) or RGB (per channel).
struct Setup {
    problem: Problem,
    point: Point,
    spectral: bool,
    /// Flake size and thickness held (µm², µm), and the start's D⟨S⟩h.
    area: f64,
    thickness: f64,
    dsh0: f64,
    composition: Option<Composition>,
}

fn rgb_unit(c: usize) -> Rgb {
    let mut v = Rgb::ZERO;
    v[c] = 1.0;
    v
}

fn setup(start: &Paint, target: &ReadingSet) -> Result<Setup> {
    let spectral_target = target.kind() == Some(ValueKind::Spectrum);
    let refl = Reflector::of_paint(start)?;
    let geoms: Vec<ReadingGeometry> = target.readings.iter().map(|r| r.geometry).collect();
    let labs = target.lab(Observer::Cie1964TenDegree, Illuminant::D65)?;
    let gloss = crate::readings::Gloss::NAMES.iter().enumerate().filter_map(|(k, (n, _))| target.gloss.get(n).map(|v| (k, v))).collect();
    let at = |a: f64| ReadingGeometry::in_plane(45.0, a).ok().and_then(|g| geoms.iter().position(|x| *x == g));
    let flop = match (at(15.0), at(45.0), at(110.0)) {
        (Some(i), Some(j), Some(k)) => Some(([i, j, k], solve::flop(labs[i].l, labs[j].l, labs[k].l))),
        _ => None,
    };
    let (spectral, eta, kind, deltas, shares, a, r, dsh, area, thickness, composition) = match (&refl, spectral_target) {
        (Reflector::Spectral(sp), true) => {
            let (q, c, _) = limits::project(sp)?;
            let pops = q.populations();
            let mut total = [0.0; BANDS];
            for (_, s) in &pops {
                for k in 0..BANDS {
                    total[k] += s.0[k];
                }
            }
            let n = pops.len() as f64;
            let shares =
                pops.iter().map(|(_, s)| (0..BANDS).map(|k| if total[k] > 0.0 { s.0[k] / total[k] } else { 1.0 / n }).collect()).collect();
            let l = FlakeLoading::DEFAULT_SHAPE;
            let deltas = pops.iter().map(|p| p.0).collect();
            (
                true,
                q.rgb.eta,
                c.flake_kind,
                deltas,
                shares,
                c.substrate_albedo.0.to_vec(),
                c.flake_reflectance.0.to_vec(),
                c.dsh,
                l.flake_area,
                l.thickness,
                None,
            )
        }
        _ => {
            let e = refl.rgb();
            let c = match start.composition {
                Some(c) => c,
                None => Composition::from_effective(e, FlakeLoading::DEFAULT_SHAPE, FlakeKind::Translucent)
                    .or_else(|_| Composition::from_effective(e, FlakeLoading::DEFAULT_SHAPE, FlakeKind::Opaque))?,
            };
            let (c, _) = project(&c);
            let deltas = c.flakes.lobes().iter().map(|l| c.delta * l.scale).collect();
            let shares = c.flakes.lobes().iter().map(|l| l.share.0.to_vec()).collect();
            (
                false,
                c.eta,
                c.flake_kind,
                deltas,
                shares,
                c.substrate_albedo.0.to_vec(),
                c.flake_reflectance.0.to_vec(),
                c.dsh(),
                c.flake_area,
                c.thickness,
                Some(c),
            )
        }
    };
    let (o, i) = (Observer::Cie1964TenDegree, Illuminant::D65);
    let (route, white, rgb_of_band): (Vec<[f64; 3]>, [f64; 3], Vec<Rgb>) = if spectral {
        let unit = |k: usize| {
            let mut s = [0.0; BANDS];
            s[k] = 1.0;
            spectrum_rgb(&Spectrum(s))
        };
        (weights(o, i).to_vec(), white_xyz(o, i), (0..BANDS).map(unit).collect())
    } else {
        ((0..3).map(|c| rgb_to_xyz(rgb_unit(c))).collect(), rgb_to_xyz(Rgb::splat(1.0)), (0..3).map(rgb_unit).collect())
    };
    let geometries = geoms
        .iter()
        .map(|g| {
            let (wi, wo) = g.directions();
            Geometry::new(wi, wo, eta)
        })
        .collect();
    let dsh_max = LIMITS[5].hi * area * thickness / UM3_PER_MM3;
    let flakes = match kind {
        FlakeKind::Translucent => r.iter().map(|v| v * dsh).collect(),
        FlakeKind::Opaque => r,
    };
    let problem = Problem { kind, eta, deltas, shares, route, white, rgb_of_band, geometries, target: labs, gloss, flop, dsh_max };
    let w = refl.rgb().w;
    let point = Point { w, s: 1.0, a, flakes, dsh: dsh.max(1e-4) };
    Ok(Setup { problem, point, spectral, area, thickness, dsh0: dsh, composition })
}

/// Bindings of neighbouring bands of one limit merged into one (`substrate_albedo.400–450nm`),
/// the most extreme value needed kept.
fn merge_bands(b: Vec<Binding>) -> Vec<Binding> {
    let mut out: Vec<(Binding, u32, u32)> = Vec::new();
    for x in b {
        let band = x
            .parameter
            .split_once('.')
            .and_then(|(base, r)| r.strip_suffix("nm").and_then(|n| n.parse::<u32>().ok()).map(|n| (base.to_string(), n)));
        if let (Some((base, nm)), Some((last, lo, hi))) = (&band, out.last_mut()) {
            if last.parameter.starts_with(&format!("{base}.")) && last.side == x.side && *hi + 10 == *nm {
                *hi = *nm;
                last.parameter = format!("{base}.{lo}–{nm}nm");
                if (x.needed - last.limit).abs() > (last.needed - last.limit).abs() {
                    last.needed = x.needed;
                }
                continue;
            }
        }
        let nm = band.map_or(0, |b| b.1);
        out.push((x, nm, nm));
    }
    out.into_iter().map(|o| o.0).collect()
}

/// The manufacturable paint nearest to `target` from `start` (module notes), named `name`.
/// `start_note` says where the start came from.
pub fn match_readings(target: &ReadingSet, start: &Paint, start_note: &str, name: &str, provenance: Provenance) -> Result<MatchResult> {
    target.validate("target")?;
    let s = setup(start, target)?;
    let sol = solve::solve(&s.problem, &s.point);
    let p = &s.problem;
    let x = &sol.point;
    let (a_eff, r_eff) = solve::colours(p, x);
    let mut paint = if s.spectral {
        let pops: Vec<(f64, Spectrum)> = p
            .deltas
            .iter()
            .zip(&p.shares)
            .map(|(d, sh)| (d * x.s, solve::spectrum_of(&sh.iter().zip(&r_eff).map(|(a, b)| a * b).collect::<Vec<_>>())))
            .collect();
        let sp = SpectralPaint::from_parts(solve::spectrum_of(&a_eff), &pops, p.eta, x.w)?;
        let (q, c, _) = limits::project(&sp)?;
        Paint::spectral(name, &q, None, provenance, FlakeChoice::Kind(c.flake_kind))
    } else {
        let c0 = s.composition.expect("an RGB match starts from a composition");
        let (r, dsh) = match p.kind {
            FlakeKind::Translucent => {
                let dsh = s.dsh0.max(x.flakes.iter().fold(0.0f64, |m, t| m.max(*t)) / LIMITS[4].hi);
                (x.flakes.iter().map(|t| if dsh > 0.0 { (t / dsh).min(LIMITS[4].hi) } else { 0.0 }).collect::<Vec<_>>(), dsh)
            }
            FlakeKind::Opaque => (x.flakes.clone(), x.dsh),
        };
        let c = Composition {
            w: x.w,
            delta: c0.delta * x.s,
            substrate_albedo: Rgb([x.a[0], x.a[1], x.a[2]]),
            flake_reflectance: Rgb([r[0], r[1], r[2]]),
            flake_density: dsh * UM3_PER_MM3 / (s.area * s.thickness),
            ..c0
        };
        let mut out = start.designed(project(&c).0, []);
        out.name = name.to_string();
        out.provenance = provenance;
        out.design.clear();
        out
    };
    let refl = Reflector::of_paint(&paint)?;
    let cmp = compare(&refl, target)?;
    let start_cmp = compare(&Reflector::of_paint(start)?, target)?;
    let per_geometry: Vec<GeometryMatch> =
        cmp.per_geometry.iter().map(|d| GeometryMatch { geometry: d.geometry.clone(), delta_e00: d.delta_e00 }).collect();
    let total: f64 = per_geometry.iter().map(|d| d.delta_e00).sum();
    let squared: f64 = per_geometry.iter().map(|d| d.delta_e00 * d.delta_e00).sum();
    let bindings = merge_bands(sol.bindings);
    let mut words: Vec<String> = Vec::new();
    for b in &bindings {
        let w = b.words();
        if !words.contains(&w) {
            words.push(w);
        }
    }
    let flop_index = p.flop.map(|(idx, fi)| {
        let l = |k: usize| cmp.per_geometry[idx[k]].paint.l;
        ReadingMatch { name: "flop_index".into(), paint: solve::flop(l(0), l(1), l(2)), target: fi }
    });
    let attributes = match (&start.attributes, &paint.attributes) {
        (Some(a), Some(b)) => crate::design::Attribute::ALL
            .iter()
            .filter(|at| (a.get(**at) - b.get(**at)).abs() > 1e-4 * (1.0 + a.get(**at).abs()))
            .map(|at| AttributeMove { attribute: at.name(), before: a.get(*at), after: b.get(*at) })
            .collect(),
        _ => Vec::new(),
    };
    let mut held = vec![
        format!("η = {} (the binder; no design move changes it)", p.eta),
        format!("{} flakes, {} population(s) with their relative spreads and shares", p.kind.name(), p.deltas.len()),
        format!("flake size {:.1} µm² and base coat {:.1} µm", s.area, s.thickness),
    ];
    if p.gloss.is_empty() {
        held.push("no gloss readings: the gloss spread moves only as far as the aspecular readings ask".into());
    }
    paint.design.push(format!(
        "matched to {} ({} geometries) from {start_note}: Σ ΔE00 {:.3} → {:.3}, max {:.3}",
        if target.name.is_empty() { "the target" } else { &target.name },
        per_geometry.len(),
        start_cmp.per_geometry.iter().map(|d| d.delta_e00).sum::<f64>(),
        total,
        cmp.max_delta_e00
    ));
    paint.design.extend(bindings.iter().map(|b| format!("held at a limit: {}", b.describe())));
    let report = MatchReport {
        start: start_note.to_string(),
        kind: if s.spectral { "spectral" } else { "rgb" }.into(),
        colorimetry: cmp.colorimetry.clone(),
        objective: format!(
            "Σ ΔE00² over the geometries{}{}",
            if p.gloss.is_empty() { "" } else { " + Σ (ΔGU/2)²" },
            if p.flop.is_some() { " + (Δ flop index)²" } else { "" }
        ),
        mean_delta_e00: cmp.mean_delta_e00,
        max_delta_e00: cmp.max_delta_e00,
        per_geometry,
        total_delta_e00: total,
        squared_delta_e00: squared,
        start_total_delta_e00: start_cmp.per_geometry.iter().map(|d| d.delta_e00).sum(),
        gloss: cmp.gloss.iter().map(|g| ReadingMatch { name: g.name.into(), paint: g.paint, target: g.file }).collect(),
        flop_index,
        bindings,
        limits: words,
        attributes,
        held,
        iterations: sol.iterations,
    };
    Ok(MatchResult { paint, report })
}

/// Reads a target: a readings file (CxF3 or readings CSV, by content), or a paint file
/// (`.json`) read at the named geometry set. Returns the set and the file's bytes.
pub fn read_target(path: &str, geometries: &str) -> Result<(ReadingSet, Vec<u8>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    if path.to_ascii_lowercase().ends_with(".json") {
        let text = std::str::from_utf8(&bytes)
            .map_err(|e| Error::parse(path, Location::Byte(e.valid_up_to() as u64), "not a text file (invalid UTF-8)"))?;
        let p = Paint::from_json(text, path)?;
        let set = target_of_paint(&p, geometries).map_err(|e| Error::parse(path, Location::File, e.to_string()))?;
        return Ok((set, bytes));
    }
    Ok((super::parse_readings(&bytes, path)?, bytes))
}

/// The match job: the target file, the start (`None`: [`default_starts`]), the geometry set for
/// a paint-file target, and the name (default: the target's name or the file's stem).
pub fn match_file(path: &str, from: Option<(&Paint, &str)>, geometries: &str, name: Option<&str>) -> Result<MatchResult> {
    let (set, bytes) = read_target(path, geometries)?;
    let in_file = |e: Error| match e {
        Error::Parse { .. } | Error::Io { .. } => e,
        other => Error::parse(path, Location::File, other.to_string()),
    };
    let name = name
        .map(str::to_string)
        .or_else(|| Some(set.name.clone()).filter(|n| !n.is_empty()))
        .unwrap_or_else(|| std::path::Path::new(path).file_stem().and_then(|s| s.to_str()).unwrap_or("paint").to_string());
    let starts = match from {
        Some((p, note)) => vec![(p.clone(), note.to_string())],
        None => default_starts(&set).map_err(in_file)?,
    };
    // Without a start given, the better of the matches from the readings fit and from the
    // nearest preset (the fit holds η = 1.5; a preset has its own η and flake shape).
    let mut best: Option<MatchResult> = None;
    for (start, note) in &starts {
        let m = match_readings(&set, start, note, &name, provenance(path, &bytes, &set)).map_err(in_file)?;
        if best.as_ref().is_none_or(|b| m.report.squared_delta_e00 < b.report.squared_delta_e00) {
            best = Some(m);
        }
    }
    Ok(best.expect("at least one start"))
}
