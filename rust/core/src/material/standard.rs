//! The standard-material exports' parameters, fitted to the model (README "Exports"): the
//! parameters that make Cycles' Principled BSDF v2 ([`principled::eval`], Blender 4.5 and later,
//! Multiscatter GGX) nearest the paint, in ΔE00 of π·BRDF, over light and view directions all
//! around the hemisphere ([`fit_geometries`], disjoint from the fidelity measurement's).
//!
//! The two standards carry different things:
//! - OpenPBR (MaterialX `open_pbr_surface`, and the plain Principled BSDF material): base colour,
//!   metalness, the metal's roughness and edge tint (specular_color, F82), the coat's roughness
//!   and colour; the coat's IOR is the binder's η, held (a physical index, not a shape knob), and
//!   there is no base specular (the coat is the paint's only specular interface);
//! - UsdPreviewSurface: diffuseColor, metallic, roughness, clearcoat and its roughness, and ior —
//!   the *base's* index (its clear coat has the fixed IOR 1.5 and no colour; Blender's USD import
//!   makes exactly that Principled BSDF: README "Exports"), with no edge tint.
//!
//! The fit is a projected Levenberg–Marquardt on the CIEDE2000 terms
//! ([`crate::instrument::ciede2000_terms`], whose squares add up to ΔE00²) from three starts
//! that differ in metalness around [`openpbr_start`], the best kept. Deterministic.

use super::export::openpbr_start;
use super::principled::{eval, CyclesCoat, Distribution, OpenPbr};
use super::table::MaterialTable;
use crate::instrument::{ciede2000_terms, lab_of_reflectance, Lab};
use crate::model::Effective;
use crate::rgb::Rgb;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// Which standard a parameter set is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Standard {
    OpenPbr,
    UsdPreviewSurface,
}

/// The geometries the export is fitted at: in the plane of incidence σ ∈ {5, 20, 35, 50, 65, 80}°
/// × aspecular γ ∈ {−30, −10, 5, 10, 20, 35, 60, 90}° (views within 85° of the normal), and out
/// of it σ ∈ {20, 40, 55, 70}° × Θ ∈ {5, 12, 20, 30, 50}° from the mirror direction × φ ∈ {60,
/// 120, 160}° about it (views above 5° elevation). None is a fidelity geometry (σ there is a
/// multiple of 15°).
pub fn fit_geometries() -> Vec<([f64; 3], [f64; 3])> {
    let mut v = Vec::new();
    for s in [5.0f64, 20.0, 35.0, 50.0, 65.0, 80.0] {
        for g in [-30.0f64, -10.0, 0.0, 2.0, 5.0, 10.0, 20.0, 35.0, 60.0, 90.0] {
            let view = s - g;
            if view.abs() < 85.0 {
                let (sr, vr) = (s.to_radians(), view.to_radians());
                v.push(([-sr.sin(), 0.0, sr.cos()], [vr.sin(), 0.0, vr.cos()]));
            }
        }
    }
    for s in [20.0, 40.0, 55.0, 70.0] {
        for t in [5.0, 12.0, 20.0, 30.0, 50.0] {
            for ph in [60.0, 120.0, 160.0] {
                let (wi, wo) = crate::geometry::specular_centred(s, t, ph);
                if wo[2] > 5f64.to_radians().sin() {
                    v.push((wi, wo));
                }
            }
        }
    }
    v
}

/// The lowest roughness the fit gives a lobe: Cycles treats α² ≤ 5e-7 (r < 0.027, Blender 4.2)
/// as a mirror, which a sun lamp does not light.
const ROUGHNESS_MIN: f64 = 0.03;

/// The free parameters of a standard, packed: (lower, upper) bounds and the packing.
struct Layout {
    standard: Standard,
    eta: f64,
    /// The coat's roughness range: the binder's gloss, within a factor 1.5 of the model's own
    /// width (√(w/√2)) either way, so that the coat stays the paint's gloss and does not become a
    /// broad lobe standing in for the flakes.
    coat: (f64, f64),
}

impl Layout {
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        match self.standard {
            // base colour, metalness, roughness, specular colour, coat roughness, coat colour
            Standard::OpenPbr => {
                let mut lo = vec![0.0; 12];
                let mut hi = vec![1.0; 12];
                lo[4] = ROUGHNESS_MIN;
                (lo[8], hi[8]) = self.coat;
                (lo, hi)
            }
            // diffuse colour, metallic, roughness, clearcoat, clearcoat roughness, ior
            Standard::UsdPreviewSurface => {
                (vec![0.0, 0.0, 0.0, 0.0, ROUGHNESS_MIN, 0.0, self.coat.0, 1.0], vec![1.0, 1.0, 1.0, 1.0, 1.0, 1.0, self.coat.1, 2.5])
            }
        }
    }

    fn pack(&self, o: &OpenPbr) -> Vec<f64> {
        let c = o.base_color;
        match self.standard {
            Standard::OpenPbr => {
                let (s, k) = (o.specular_color, o.coat_color);
                vec![c[0], c[1], c[2], o.base_metalness, o.specular_roughness, s[0], s[1], s[2], o.coat_roughness, k[0], k[1], k[2]]
            }
            Standard::UsdPreviewSurface => {
                let ior = if o.specular_weight > 0.0 { o.specular_ior } else { 1.0 };
                vec![c[0], c[1], c[2], o.base_metalness, o.specular_roughness, o.coat_weight, o.coat_roughness, ior]
            }
        }
    }

    fn unpack(&self, x: &[f64]) -> OpenPbr {
        match self.standard {
            Standard::OpenPbr => OpenPbr {
                base_weight: 1.0,
                base_color: [x[0], x[1], x[2]],
                base_metalness: x[3],
                specular_weight: 0.0,
                specular_color: [x[5], x[6], x[7]],
                specular_roughness: x[4],
                specular_ior: 1.5,
                coat_weight: 1.0,
                coat_ior: self.eta,
                coat_roughness: x[8],
                coat_color: [x[9], x[10], x[11]],
            },
            // Blender's USD import: Specular IOR Level 0.5 (specular_weight 1) with IOR = ior,
            // the coat of IOR 1.5.
            Standard::UsdPreviewSurface => OpenPbr {
                base_weight: 1.0,
                base_color: [x[0], x[1], x[2]],
                base_metalness: x[3],
                specular_weight: 1.0,
                specular_color: [1.0; 3],
                specular_roughness: x[4],
                specular_ior: x[7],
                coat_weight: x[5],
                coat_ior: 1.5,
                coat_roughness: x[6],
                coat_color: [1.0; 3],
            },
        }
    }
}

/// The target of a fit: CIELAB of π·f at each geometry.
pub struct Target {
    geometries: Vec<([f64; 3], [f64; 3])>,
    lab: Vec<Lab>,
}

impl Target {
    /// The model of a paint at [`fit_geometries`].
    pub fn of_paint(p: &Effective) -> Target {
        Target::of(fit_geometries(), |wi, wo| p.eval(wi, wo))
    }

    /// Any BRDF at the given geometries.
    pub fn of(geometries: Vec<([f64; 3], [f64; 3])>, f: impl Fn([f64; 3], [f64; 3]) -> Rgb) -> Target {
        let lab = geometries.iter().map(|&(wi, wo)| lab_of_reflectance(f(wi, wo) * PI)).collect();
        Target { geometries, lab }
    }

    /// ΔE00 of the Principled BSDF of `o` at each geometry.
    pub fn delta_e(&self, o: &OpenPbr) -> Vec<f64> {
        self.residuals_with(o, false).chunks(3).map(|t| (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt()).collect()
    }

    fn residuals(&self, o: &OpenPbr) -> Vec<f64> {
        self.residuals_with(o, true)
    }

    fn residuals_with(&self, o: &OpenPbr, soft: bool) -> Vec<f64> {
        let mut r = Vec::with_capacity(3 * self.lab.len());
        for (&(wi, wo), &want) in self.geometries.iter().zip(&self.lab) {
            let got = lab_of_reflectance(eval(o, Distribution::MultiscatterGgx, CyclesCoat::Compensated, wi, wo) * PI);
            let t = ciede2000_terms(want, got);
            // Soft-L1: the cost grows as ΔE, not ΔE², past ΔE ≈ 1, so that a few geometries no
            // standard lobe can follow do not pull every other one off.
            let de = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
            let k = if soft && de > 0.0 { (2.0 * ((1.0 + de * de).sqrt() - 1.0)).sqrt() / de } else { 1.0 };
            r.extend(t.map(|v| v * k));
        }
        r
    }
}

/// The fitted parameters of a standard, and their ΔE00 at the fit geometries (median, p95).
#[derive(Debug, Clone, Copy)]
pub struct StandardFit {
    pub parameters: OpenPbr,
    pub fit_median: f64,
    pub fit_p95: f64,
}

/// The export's error as the files state it: ΔE00 (median, p95, max) of the Principled BSDF of
/// `o` (Blender 4.5+) against the model at the in-plane fidelity geometries (the material's
/// fidelity sweep), through the reference, which renders as Cycles does to 5e-4 (README
/// "Exports"; the Blender tests hold the two together).
pub fn export_error(p: &Effective, o: &OpenPbr) -> (f64, f64, f64) {
    let de = super::fidelity_geometries()
        .into_iter()
        .map(|(_, _, wi, wo)| {
            super::delta_e_of_brdf(eval(o, Distribution::MultiscatterGgx, CyclesCoat::Compensated, wi, wo), p.eval(wi, wo))
        })
        .collect();
    super::stats(de)
}

/// Fits a standard's parameters to `target` from `start` (its fixed parts, η among them, are
/// `start`'s: the coat IOR of OpenPBR, for one).
pub fn fit_standard(target: &Target, standard: Standard, start: &OpenPbr) -> StandardFit {
    let rc = start.coat_roughness.max(ROUGHNESS_MIN);
    let layout = Layout { standard, eta: start.coat_ior, coat: ((rc / 1.5).max(ROUGHNESS_MIN), (rc * 1.5).min(1.0)) };
    let (lo, hi) = layout.bounds();
    let x0 = layout.pack(start);
    let mut best: Option<(f64, Vec<f64>)> = None;
    // Three metalness starts: the albedo split and either side of it (the metal–diffuse trade
    // has more than one basin when the flakes and the shade have different colours).
    for m in [x0[3], 0.5 * x0[3], (0.5 + 0.5 * x0[3]).min(1.0)] {
        let mut x = x0.clone();
        x[3] = m;
        let (x, cost) = projected_lm(|v| target.residuals(&layout.unpack(v)), x, &lo, &hi);
        if best.as_ref().is_none_or(|(c, _)| cost < *c) {
            best = Some((cost, x));
        }
    }
    let (_, x) = best.expect("three starts");
    let parameters = layout.unpack(&x);
    let (fit_median, fit_p95, _) = super::stats(target.delta_e(&parameters));
    StandardFit { parameters, fit_median, fit_p95 }
}

/// The OpenPBR parameters of a paint, fitted ([`fit_standard`] from [`openpbr_start`]).
pub fn openpbr(p: &Effective, lut: &MaterialTable) -> StandardFit {
    fit_standard(&Target::of_paint(p), Standard::OpenPbr, &openpbr_start(p, lut))
}

/// The UsdPreviewSurface parameters of a paint as the Principled BSDF Blender's USD import
/// makes of them, fitted.
pub fn usd_preview(p: &Effective, lut: &MaterialTable) -> StandardFit {
    let mut start = openpbr_start(p, lut);
    start.coat_ior = 1.5;
    start.specular_ior = 1.0;
    fit_standard(&Target::of_paint(p), Standard::UsdPreviewSurface, &start)
}

/// The Levenberg–Marquardt iterations a start may take (the fits converge in 15–40; a USD fit
/// creeping along the bound of its base IOR may take the rest for 0.01 ΔE00).
const MAX_ITERATIONS: usize = 40;

fn cost(r: &[f64]) -> f64 {
    0.5 * r.iter().map(|v| v * v).sum::<f64>()
}

/// Levenberg–Marquardt with every step projected into the bounds and parameters at a bound
/// whose gradient points outwards held (as `readings::matching::solve` does): at most
/// [`MAX_ITERATIONS`], stopped when a step gains less than 1e-9 of the cost.
fn projected_lm(res: impl Fn(&[f64]) -> Vec<f64>, mut x: Vec<f64>, lo: &[f64], hi: &[f64]) -> (Vec<f64>, f64) {
    let n = x.len();
    for k in 0..n {
        x[k] = x[k].clamp(lo[k], hi[k]);
    }
    let mut r = res(&x);
    let mut c = cost(&r);
    let mut lambda = 1e-3;
    for _ in 0..MAX_ITERATIONS {
        // Forward differences, stepping inwards at the upper bound.
        let j = {
            let mut j = DMatrix::zeros(r.len(), n);
            for k in 0..n {
                let h = if x[k] + 1e-6 > hi[k] { -1e-6 } else { 1e-6 };
                let mut t = x.clone();
                t[k] += h;
                let rt = res(&t);
                for i in 0..r.len() {
                    j[(i, k)] = (rt[i] - r[i]) / h;
                }
            }
            j
        };
        let g = j.tr_mul(&DVector::from_column_slice(&r));
        let free: Vec<usize> = (0..n).filter(|&k| !((x[k] <= lo[k] && g[k] > 0.0) || (x[k] >= hi[k] && g[k] < 0.0))).collect();
        if free.is_empty() {
            break;
        }
        let jf = DMatrix::from_fn(r.len(), free.len(), |i, k| j[(i, free[k])]);
        let gf = DVector::from_fn(free.len(), |k, _| g[free[k]]);
        let h0 = jf.tr_mul(&jf);
        let mut improved = false;
        for _ in 0..8 {
            let mut h = h0.clone();
            for k in 0..free.len() {
                h[(k, k)] += lambda * h0[(k, k)].max(1e-9);
            }
            let Some(step) = h.cholesky().map(|ch| ch.solve(&(-&gf))) else {
                lambda *= 10.0;
                continue;
            };
            let mut t = x.clone();
            for (k, &i) in free.iter().enumerate() {
                t[i] = (x[i] + step[k]).clamp(lo[i], hi[i]);
            }
            let rt = res(&t);
            let ct = cost(&rt);
            if ct.is_finite() && ct < c {
                let gain = (c - ct) / c.max(1e-300);
                x = t;
                r = rt;
                c = ct;
                lambda = (lambda * 0.3).max(1e-9);
                improved = gain > 1e-9;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (x, c)
}
