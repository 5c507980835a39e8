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

/// Out-of-plane fidelity geometries (σ, Θ, φ, wi, wo): the light at polar σ, the viewer Θ from
/// the mirror direction rotated by φ about it (`specular_centred`; φ = 90° is perpendicular to the
/// plane of incidence, φ = 180° away from the normal), and the instruments' out-of-plane
/// geometries (X-Rite's 45as25az90 and 45as60az125.3, 15as38.3az43 and 15as46.9az104.5, their
/// 45° pairs, from `readings::geometry`). Views within 5° of the horizon are left out.
pub fn fidelity_geometries_out_of_plane() -> Vec<(f64, f64, f64, [f64; 3], [f64; 3])> {
    let mut v = Vec::new();
    for &s in &[15.0, 30.0, 45.0, 60.0, 75.0] {
        for &t in &OUT_OF_PLANE_THETA_DEG {
            for &ph in &OUT_OF_PLANE_PHI_DEG {
                let (wi, wo) = crate::geometry::specular_centred(s, t, ph);
                if wo[2] > 5f64.to_radians().sin() {
                    v.push((s, t, ph, wi, wo));
                }
            }
        }
    }
    for name in ["45as25az90", "45as60az125.3", "15as38.3az43", "15as46.9az104.5"] {
        let g = crate::readings::Geometry::parse(name).expect("a valid instrument geometry");
        let (wi, wo) = g.directions();
        v.push((g.illumination_deg, g.aspecular_deg, g.azimuth_deg, wi, wo));
    }
    v
}

/// The out-of-plane set's angles from the mirror direction and rotations about it (degrees).
pub const OUT_OF_PLANE_THETA_DEG: [f64; 5] = [3.0, 8.0, 15.0, 25.0, 40.0];
pub const OUT_OF_PLANE_PHI_DEG: [f64; 3] = [45.0, 90.0, 135.0];

/// ΔE00 of the material against the model at the out-of-plane geometries.
pub fn fidelity_out_of_plane(p: &Effective, lut: &MaterialTable) -> Vec<f64> {
    fidelity_geometries_out_of_plane().into_iter().map(|(_, _, _, wi, wo)| delta_e_of_brdf(lut.eval(wi, wo), p.eval(wi, wo))).collect()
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

/// The view angles (degrees) of [`uniform_world`]'s sweep, up to the silhouette's grazing views.
pub const UNIFORM_WORLD_VIEWS_DEG: [f64; 12] = [0.0, 20.0, 40.0, 55.0, 65.0, 70.0, 75.0, 80.0, 82.0, 84.0, 86.0, 88.0];

/// Nodes and weights for integrating a BRDF about the mirror direction of a view `wo` (in the
/// x–z plane, x ≥ 0): directions and dωi·cos σ, Θ from the mirror direction as π u³ over `nt`
/// nodes (dense where the lobes are: with 48, the first node within 10⁻⁵ rad and a tenth of them
/// within 0.5°), φ over `np` nodes of the whole circle or, for an integrand `symmetric` about
/// the plane of incidence (the model, every closure of the table), of the half circle doubled;
/// below the horizon left out.
pub(super) fn mirror_quadrature(wo: [f64; 3], nt: usize, np: usize, symmetric: bool) -> (Vec<[f64; 3]>, Vec<f64>) {
    let (m, e1) = ([-wo[0], -wo[1], wo[2]], [wo[2], 0.0, wo[0]]);
    let (span, fold) = if symmetric { (PI, 2.0) } else { (2.0 * PI, 1.0) };
    let dp = span / np as f64;
    let (mut dirs, mut weights) = (Vec::with_capacity(nt * np), Vec::with_capacity(nt * np));
    for a in 0..nt {
        let u = (a as f64 + 0.5) / nt as f64;
        let (th, dth) = (PI * u * u * u, 3.0 * PI * u * u / nt as f64);
        let (st, ct) = th.sin_cos();
        for b in 0..np {
            let (sp, cp) = ((b as f64 + 0.5) * dp).sin_cos();
            let wi = [ct * m[0] + st * cp * e1[0], st * sp, ct * m[2] + st * cp * e1[2]];
            if wi[2] > 0.0 {
                dirs.push(wi);
                weights.push(fold * st * dth * dp * wi[2]);
            }
        }
    }
    (dirs, weights)
}

/// The nodes (Θ, φ over the half circle) of the fit's reflection of a uniform world
/// ([`mirror_quadrature`]): the closures' albedo table and the model's albedo per view angle.
pub(super) const FURNACE_NODES: (usize, usize) = (48, 16);

/// What a BRDF `f(wi, wo)` reflects of a uniform white world (radiance 1) at view angle
/// `view_deg`: ∫ f cos σ dωi by `mirror_quadrature` (160 × 96 nodes over the whole circle), the
/// directional albedo that an environment-lit render shows wherever its world is smooth — at a
/// silhouette's grazing views above all. The table's fit is held to the model's (README "The
/// paint material").
pub fn uniform_world(f: impl Fn([f64; 3], [f64; 3]) -> Rgb, view_deg: f64) -> Rgb {
    let (s, c) = view_deg.to_radians().sin_cos();
    let wo = [s, 0.0, c];
    let (dirs, weights) = mirror_quadrature(wo, 160, 96, false);
    dirs.iter().zip(&weights).fold(Rgb::ZERO, |a, (&wi, &w)| a + f(wi, wo) * w)
}
