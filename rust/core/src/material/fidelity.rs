//! How far the material is from the model: ΔE00 of π·BRDF at the fidelity geometries.

use super::table::MaterialTable;
use crate::instrument::{ciede2000, lab_of_reflectance};
use crate::model::Effective;
use crate::rgb::Rgb;
use std::f64::consts::PI;

/// Incidences and in-plane aspecular angles of the fidelity measurement: the viewer
/// at polar angle σ − γ on the light's far side for γ < σ, valid where |σ − γ| < 90°.
pub const FIDELITY_SIGMA_DEG: [f64; 6] = [0.0, 15.0, 30.0, 45.0, 60.0, 75.0];
pub const FIDELITY_GAMMA_DEG: [f64; 6] = [-15.0, 15.0, 25.0, 45.0, 75.0, 110.0];

/// The fidelity geometries: (σ, γ, wi, wo), light in the x–z plane at x < 0 … as Cycles' test
/// scene sets it: light at polar σ towards −x, viewer at signed polar σ − γ (positive: +x, the
/// mirror side).
pub fn fidelity_geometries() -> Vec<(f64, f64, [f64; 3], [f64; 3])> {
    let mut v = Vec::new();
    for &s in &FIDELITY_SIGMA_DEG {
        for &g in &FIDELITY_GAMMA_DEG {
            let view = s - g;
            if view.abs() >= 90.0 {
                continue;
            }
            let (sr, vr) = (s.to_radians(), view.to_radians());
            v.push((s, g, [-sr.sin(), 0.0, sr.cos()], [vr.sin(), 0.0, vr.cos()]));
        }
    }
    v
}

/// CIEDE2000 between two BRDF values as CIELAB of their reflectance factors π·f.
pub fn delta_e_of_brdf(a: Rgb, b: Rgb) -> f64 {
    ciede2000(lab_of_reflectance(a * PI), lab_of_reflectance(b * PI))
}

/// Median, 95th percentile and maximum of a list.
pub fn stats(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| {
        let x = p * (v.len() - 1) as f64;
        let (i, t) = (x.floor() as usize, x - x.floor());
        if i + 1 < v.len() {
            v[i] * (1.0 - t) + v[i + 1] * t
        } else {
            v[i]
        }
    };
    (q(0.5), q(0.95), *v.last().unwrap_or(&f64::NAN))
}

/// ΔE00 of the material (as [`MaterialTable::eval`] computes it) against the model at the fidelity
/// geometries: (σ, γ, ΔE00) each.
pub fn fidelity(p: &Effective, lut: &MaterialTable) -> Vec<(f64, f64, f64)> {
    fidelity_geometries().into_iter().map(|(s, g, wi, wo)| (s, g, delta_e_of_brdf(lut.eval(wi, wo), p.eval(wi, wo)))).collect()
}
