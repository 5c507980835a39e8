//! How a view's candidate fits are scored: ΔE00 against the model at directions of their own
//! (the module notes of `view_fit`).

use super::{Lobes, ViewFit, FURNACE};
use crate::geometry::specular_centred;
use crate::instrument::{ciede2000, lab_of_reflectance, Lab};
use crate::material::fidelity::{mirror_quadrature, FURNACE_NODES};
use crate::model::Effective;
use crate::rgb::Rgb;
use std::f64::consts::PI;

/// The directions a view's candidate fits are compared at, and the model there: light in the
/// plane of incidence every 5° (±80°) and about the mirror direction (Θ 4–45°, rotated 30–165°);
/// apart from the fidelity measurement's geometries, which are not at the table's view angles.
pub(super) struct Scoring {
    pub(super) lights: Vec<[f64; 3]>,
    in_plane: usize,
    /// CIELAB of the model's π·f at each light.
    model: Vec<Lab>,
    /// For a sharp gloss lobe, the model's directional albedo (its reflection of a uniform white
    /// world) and its CIELAB, against which a candidate's ΔE00 is scored too.
    pub(super) furnace: Option<(Rgb, Lab)>,
}

impl Scoring {
    pub(super) fn new(p: &Effective, wo: [f64; 3], sharp: bool) -> Scoring {
        let mut lights = Vec::new();
        for k in -16..=16 {
            let s = (5.0 * k as f64).to_radians();
            lights.push([-s.sin(), 0.0, s.cos()]);
        }
        let in_plane = lights.len();
        let view_deg = wo[2].clamp(-1.0, 1.0).acos().to_degrees();
        for &t in &[4.0, 10.0, 18.0, 30.0, 45.0] {
            for &ph in &[30.0, 75.0, 120.0, 165.0] {
                let (_, l) = specular_centred(view_deg, t, ph);
                if l[2] > 0.05 {
                    lights.push(l);
                }
            }
        }
        let model = lights.iter().map(|&wi| lab_of_reflectance(p.eval(wi, wo) * PI)).collect();
        let furnace = sharp.then(|| {
            let (dirs, weights) = mirror_quadrature(wo, FURNACE_NODES.0, FURNACE_NODES.1, true);
            let albedo = dirs.iter().zip(&weights).fold(Rgb::ZERO, |a, (&wi, &w)| a + p.eval(wi, wo) * w);
            (albedo, lab_of_reflectance(albedo))
        });
        Scoring { lights, in_plane, model, furnace }
    }

    /// Mean ΔE00 in the plane of incidence plus mean ΔE00 out of it, of the fit's closures
    /// (their values at the scoring lights from `lobes`), plus the ΔE00 of their reflection of a
    /// uniform white world.
    pub(super) fn score(&self, fit: &ViewFit, lobes: &Lobes) -> f64 {
        let furnace = self.furnace.map_or(0.0, |(_, model)| FURNACE * ciede2000(lab_of_reflectance(fit.albedo(lobes)), model));
        let values = fit.values(lobes);
        let (mut sum, mut n) = ([0.0f64; 2], [0.0f64; 2]);
        for (k, (m, y)) in values.into_iter().zip(&self.model).enumerate() {
            let i = usize::from(k >= self.in_plane);
            sum[i] += ciede2000(lab_of_reflectance(m * PI), *y);
            n[i] += 1.0;
        }
        sum[0] / n[0].max(1.0) + sum[1] / n[1].max(1.0) + furnace
    }
}
