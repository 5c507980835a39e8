//! Cycles' Principled BSDF (v2, the OpenPBR-like node of Blender 4.x and 5.x), written as Cycles
//! computes it for direct light on an opaque surface: the reference the standard-material exports
//! are fitted through (`export_fit.rs`) and that the Blender tests check Cycles renders against
//! (README "Exports").
//!
//! The layers, top down, each scaling what lies below it by one minus its albedo *as seen from
//! the view direction* (Cycles' layering does not look at the light):
//!
//! - coat: a GGX dielectric of IOR η_c, roughness r_c (α = r_c²), always energy-compensated from
//!   Blender 4.5 on; its albedo for the layering is E-darkened mix(F0, 1, S) from the tables below
//!   (4.2–4.4: the smooth Fresnel F(μ_v; η_c)); then the coat colour's absorption
//!   tint^(1/cos ϑ_t), ϑ_t the view refracted into the coat;
//! - metal, weight m: GGX with the F82-tint Fresnel F0 + (1 − F0)(1 − c)⁵ − b c (1 − c)⁶,
//!   b = F_Schlick(1/7)·(1 − tint)·7/(6/7)⁶ (F0 the base colour, tint the specular colour);
//! - the dielectric base specular of F0 = 0.08·s·tint (s the specular weight, OpenPBR's
//!   specular_weight/2 as Principled's Specular IOR Level; the export writes s = 0, and then the
//!   layer is absent);
//! - diffuse: Lambert of the base colour, weight (1 − m).
//!
//! Each GGX lobe is F(h·v) D G₂ / (4 cos σ cos ϑ), D = α²/(π((1 − c²) + α²c²)²), G₂ the
//! height-correlated Smith 1/(1 + Λ_i + Λ_v), Λ = ½(√(1 + α² tan²θ) − 1). Multiple scattering
//! ("Multiscatter GGX", the node's default) multiplies a lobe by 1 + F_ms(1 − E)/E with E(r, μ_v)
//! the single-scatter directional albedo, F_ms = F_ss E_avg/(1 − F_ss(1 − E_avg)) and F_ss the
//! lobe's mean Fresnel (Kulla and Conty 2017, as Cycles uses it).
//!
//! The tables (E, E_avg, S) are Cycles' definitions — E(r, μ) = ∫ D G₂/(4μ) dω, E_avg =
//! ∫ 2μ E dμ, S(r, μ, z) = ∫ D G₁(v)/(4μ) s(h·v) dω with s the Fresnel remapped onto 0…1 and
//! z = F0^¼ — integrated here on Cycles' nodes (i/(n − 1), clamped to 1e-4) and read with its
//! linear interpolation, so that a lookup between nodes is Cycles' lookup. Integrated by
//! `examples/ggx_tables.rs` (a 512 × 256 midpoint rule a node) into `principled/tables.rs`; a
//! test recomputes nodes of each.

use crate::fresnel::fresnel;
use crate::rgb::Rgb;
use std::f64::consts::PI;

/// OpenPBR surface parameters (the names of the OpenPBR specification and of MaterialX's
/// `open_pbr_surface`), as Blender's Principled BSDF v2 takes them (README "Exports": the sockets).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenPbr {
    pub base_weight: f64,
    pub base_color: [f64; 3],
    pub base_metalness: f64,
    /// The base dielectric's specular weight (Principled's Specular IOR Level is half of it);
    /// 0 in the OpenPBR export: the only specular interface of a paint is its coat.
    pub specular_weight: f64,
    /// The metal's edge tint (F82) and the base specular's tint.
    pub specular_color: [f64; 3],
    /// The base's roughness (metal and base specular), α = r².
    pub specular_roughness: f64,
    /// The base dielectric's index (Principled's IOR).
    pub specular_ior: f64,
    pub coat_weight: f64,
    pub coat_ior: f64,
    pub coat_roughness: f64,
    pub coat_color: [f64; 3],
}

/// Cycles' microfacet distribution for the base (the coat has none to choose).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Distribution {
    Ggx,
    /// "Multiscatter GGX", the node's default.
    MultiscatterGgx,
}

/// Which Cycles: the coat's layering changed in Blender 4.5.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CyclesCoat {
    /// Blender 4.2–4.4: the coat is not energy-compensated and its albedo is F(μ_v; η_c).
    Smooth,
    /// Blender 4.5 and later.
    Compensated,
}

impl CyclesCoat {
    /// The coat layering of Blender `major.minor`.
    pub fn of_version(major: u32, minor: u32) -> CyclesCoat {
        if (major, minor) < (4, 5) {
            CyclesCoat::Smooth
        } else {
            CyclesCoat::Compensated
        }
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// GGX Smith Λ of a direction of polar cosine `c`.
#[inline]
fn lambda(alpha: f64, c: f64) -> f64 {
    let t2 = (1.0 - c * c).max(0.0) / (c * c);
    0.5 * ((1.0 + alpha * alpha * t2).sqrt() - 1.0)
}

/// The GGX lobe without its Fresnel: D G₂ / (4 cos σ cos ϑ), and h·v (the Fresnel's cosine).
#[inline]
fn ggx(wi: [f64; 3], wo: [f64; 3], alpha: f64) -> (f64, f64) {
    let (ci, co) = (wi[2], wo[2]);
    let h = [wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]];
    let hl = dot(h, h).sqrt();
    let ch = h[2] / hl;
    let hv = dot(h, wo) / hl;
    let a2 = alpha * alpha;
    let c2 = ch * ch;
    let den = (1.0 - c2) + a2 * c2;
    let d = a2 / (PI * den * den);
    let g = 1.0 / (1.0 + lambda(alpha, ci) + lambda(alpha, co));
    (d * g / (4.0 * ci * co), hv)
}

/// Cycles' Kulla–Conty fit of a dielectric's mean Fresnel (η ≥ 1).
fn dielectric_fss(eta: f64) -> f64 {
    (eta - 1.0) / (4.08567 + 1.00071 * eta)
}

/// F0 of a dielectric of index η, and the index of an F0.
fn f0_of_ior(eta: f64) -> f64 {
    ((eta - 1.0) / (eta + 1.0)).powi(2)
}
fn ior_of_f0(f0: f64) -> f64 {
    let s = f0.clamp(0.0, 0.99).sqrt();
    (1.0 + s) / (1.0 - s)
}

mod tables;

const E_N: usize = 32;
const S_N: usize = 16;

/// ∫ over light directions of `weight(cos σ, h·v, cos θh)` against D(h) cos θh dω_h, the common
/// form of the tables: the half vector drawn from D cos θh (tan²θh = α² ξ/(1 − ξ)), its azimuth
/// over [0, π] (the integrands are even in it), the light the view mirrored about h, directions
/// below the horizon counting 0; an `n` × `n`/2 midpoint rule.
fn integrate_half_vectors(alpha: f64, mu: f64, n: usize, weight: impl Fn(f64, f64, f64) -> f64) -> f64 {
    let v = [(1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu];
    let (nx, np) = (n, n / 2);
    let mut sum = 0.0;
    for i in 0..nx {
        let xi = (i as f64 + 0.5) / nx as f64;
        let t2 = alpha * alpha * xi / (1.0 - xi);
        let ct = 1.0 / (1.0 + t2).sqrt();
        let st = (1.0 - ct * ct).max(0.0).sqrt();
        for j in 0..np {
            let ph = (j as f64 + 0.5) / np as f64 * PI;
            let h = [st * ph.cos(), st * ph.sin(), ct];
            let hv = dot(h, v);
            let ci = 2.0 * hv * h[2] - v[2];
            if hv > 0.0 && ci > 0.0 {
                sum += weight(ci, hv, ct);
            }
        }
    }
    sum / (nx * np) as f64
}

/// Cycles' table node i of n: i/(n − 1), clamped to 1e-4 (and z to 0.99) as Cycles computed them.
fn node(i: usize, n: usize) -> f64 {
    (i as f64 / (n - 1) as f64).clamp(1e-4, 1.0)
}

/// E(r, μ) = ∫ D G₂/(4μ) dω by an `n`-point rule: ∫ G₂ (h·v)/(μ cos θh) against D cos θh dω_h.
pub(crate) fn e_node(r: f64, mu: f64, n: usize) -> f64 {
    let alpha = r * r;
    integrate_half_vectors(alpha, mu, n, |ci, hv, ct| hv / (mu * ct) / (1.0 + lambda(alpha, ci) + lambda(alpha, mu)))
}

/// S(r, μ, z) = ∫ D G₁(v)/(4μ) s(h·v) dω, s the Fresnel of F0 = z⁴ remapped onto 0…1.
pub(crate) fn s_node(r: f64, mu: f64, z: f64, n: usize) -> f64 {
    let alpha = r * r;
    let f0 = z.powi(4);
    let eta = ior_of_f0(f0);
    let g1 = 1.0 / (1.0 + lambda(alpha, mu));
    integrate_half_vectors(alpha, mu, n, |_, hv, ct| g1 * hv / (mu * ct) * ((fresnel(hv, eta) - f0) / (1.0 - f0)).clamp(0.0, 1.0))
}

/// The tables on Cycles' nodes, as `examples/ggx_tables.rs` writes them (r fastest, then μ,
/// then z): E 32 × 32, E_avg 32 (∫ 2μ E dμ over the piecewise-linear E between the μ nodes),
/// S 16 × 16 × 16.
pub fn table_values(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut e = vec![0.0; E_N * E_N];
    for j in 0..E_N {
        for i in 0..E_N {
            e[j * E_N + i] = e_node(node(i, E_N), node(j, E_N), n);
        }
    }
    let avg = (0..E_N)
        .map(|i| {
            (0..E_N - 1)
                .map(|j| {
                    let (m0, m1) = (j as f64 / (E_N - 1) as f64, (j + 1) as f64 / (E_N - 1) as f64);
                    let (e0, e1) = (e[j * E_N + i], e[(j + 1) * E_N + i]);
                    // ∫_{m0}^{m1} 2μ (e0 + (e1 − e0)(μ − m0)/(m1 − m0)) dμ
                    let (p1, p2) = (m1 * m1 - m0 * m0, (m1.powi(3) - m0.powi(3)) * 2.0 / 3.0);
                    e0 * p1 + (e1 - e0) / (m1 - m0) * (p2 - m0 * p1)
                })
                .sum()
        })
        .collect();
    let mut s = vec![0.0; S_N * S_N * S_N];
    for k in 0..S_N {
        let z = (k as f64 / (S_N - 1) as f64).clamp(1e-4, 0.99);
        for j in 0..S_N {
            for i in 0..S_N {
                s[(k * S_N + j) * S_N + i] = s_node(node(i, S_N), node(j, S_N), z, n);
            }
        }
    }
    (e, avg, s)
}

/// Cycles' linear interpolation on nodes i/(n − 1): (index, fraction).
fn cell(x: f64, n: usize) -> (usize, f64) {
    let x = x.clamp(0.0, 1.0) * (n - 1) as f64;
    let i = (x as usize).min(n - 2);
    (i, x - i as f64)
}

fn bilinear(t: &[f64], n: usize, x: f64, y: f64) -> f64 {
    let ((i, tx), (j, ty)) = (cell(x, n), cell(y, n));
    let at = |i: usize, j: usize| t[j * n + i];
    (1.0 - ty) * ((1.0 - tx) * at(i, j) + tx * at(i + 1, j)) + ty * ((1.0 - tx) * at(i, j + 1) + tx * at(i + 1, j + 1))
}

/// E(r, μ) and E_avg(r) as Cycles reads them.
fn e_of(r: f64, mu: f64) -> (f64, f64) {
    let (i, t) = cell(r, E_N);
    (bilinear(&tables::E, E_N, r, mu), (1.0 - t) * tables::E_AVG[i] + t * tables::E_AVG[i + 1])
}

/// S(r, μ, z) as Cycles reads it (trilinear).
fn s_of(r: f64, mu: f64, z: f64) -> f64 {
    let (k, t) = cell(z, S_N);
    let slice = |k: usize| &tables::S[k * S_N * S_N..(k + 1) * S_N * S_N];
    (1.0 - t) * bilinear(slice(k), S_N, r, mu) + t * bilinear(slice(k + 1), S_N, r, mu)
}

/// The multiple-scattering factor 1 + F_ms(1 − E)/E and the darkening E + F_ms(1 − E) of a lobe
/// of roughness r seen at μ, mean Fresnel `fss`.
fn multiscatter(r: f64, mu: f64, fss: Rgb) -> (Rgb, Rgb) {
    let (e, e_avg) = e_of(r, mu);
    let fms = fss.map(|f| f * e_avg / (1.0 - f * (1.0 - e_avg)));
    (fms.map(|f| 1.0 + f * (1.0 - e) / e), fms.map(|f| e + f * (1.0 - e)))
}

/// F82-tint Fresnel at cosine c, and its mean (∫ 2c F dc: 1/21 and 1/126 of the two terms).
/// F0 (clamped) and the F82 term's b = F_Schlick(1/7)·(1 − tint)·7/(6/7)⁶.
fn f82_terms(f0: f64, tint: f64) -> (f64, f64) {
    let f0 = f0.clamp(0.0, 1.0);
    (f0, (f0 + (1.0 - f0) * (6.0f64 / 7.0).powi(5)) * (7.0 / (6.0f64 / 7.0).powi(6)) * (1.0 - tint.clamp(0.0, 1.0)))
}

fn f82(f0: f64, tint: f64, c: f64) -> f64 {
    let (f0, b) = f82_terms(f0, tint);
    let s = (1.0 - c).powi(5);
    (f0 + (1.0 - f0) * s - b * c * (1.0 - c) * s).clamp(0.0, 1.0)
}
fn f82_mean(f0: f64, tint: f64) -> f64 {
    let (f0, b) = f82_terms(f0, tint);
    f0 + (1.0 - f0) / 21.0 - b / 126.0
}

/// The Principled BSDF for light from `wi` seen from `wo` (unit vectors, local frame, z the
/// normal), 1/sr: what a Cycles render of it under a sun of 1 W/m² returns, divided by cos σ.
pub fn eval(p: &OpenPbr, distribution: Distribution, coat: CyclesCoat, wi: [f64; 3], wo: [f64; 3]) -> Rgb {
    let multi = distribution == Distribution::MultiscatterGgx;
    let (ci, mu) = (wi[2], wo[2]);
    if ci <= 0.0 || mu <= 0.0 {
        return Rgb::ZERO;
    }
    let mut f = Rgb::ZERO;
    let mut w = Rgb::splat(1.0);
    let cw = p.coat_weight.clamp(0.0, 1.0);
    if cw > 0.0 {
        let (rc, eta) = (p.coat_roughness.clamp(0.0, 1.0), p.coat_ior.max(1.0));
        let (lobe, hv) = ggx(wi, wo, rc * rc);
        let (ms, albedo) = match coat {
            CyclesCoat::Smooth => (1.0, fresnel(mu, eta)),
            CyclesCoat::Compensated => {
                let (ms, dk) = multiscatter(rc, mu, Rgb::splat(dielectric_fss(eta)));
                let f0 = f0_of_ior(eta);
                (ms[0], dk[0] * (f0 + (1.0 - f0) * s_of(rc, mu, f0.sqrt().sqrt())))
            }
        };
        f = f + Rgb::splat(cw * lobe * fresnel(hv, eta) * ms);
        w = w * (1.0 - cw * albedo).clamp(0.0, 1.0);
        let cos_t = (1.0 - (1.0 - mu * mu) / (eta * eta)).max(0.0).sqrt();
        w = Rgb([0, 1, 2].map(|c| w[c] * ((1.0 - cw) + cw * p.coat_color[c].max(0.0).powf(1.0 / cos_t))));
    }
    let r = p.specular_roughness.clamp(0.0, 1.0);
    let (lobe, hv) = ggx(wi, wo, r * r);
    let m = p.base_metalness.clamp(0.0, 1.0);
    if m > 0.0 {
        let c = p.base_color.map(|v| v * p.base_weight);
        let fresnel = Rgb([0, 1, 2].map(|k| f82(c[k], p.specular_color[k], hv)));
        let ms = if multi { multiscatter(r, mu, Rgb([0, 1, 2].map(|k| f82_mean(c[k], p.specular_color[k])))).0 } else { Rgb::splat(1.0) };
        f = f + Rgb([0, 1, 2].map(|k| w[k] * m * lobe * fresnel[k] * ms[k]));
        w = w * (1.0 - m);
    }
    let level = 0.5 * p.specular_weight.max(0.0);
    if level > 0.0 {
        // Specular IOR Level s: F0 = F0(IOR)·2s, the Fresnel remapped onto F0t…1 (absent at s = 0).
        let f0 = f0_of_ior(p.specular_ior.max(1.0)) * 2.0 * level;
        let eta = ior_of_f0(f0);
        let f0t = Rgb(p.specular_color.map(|t| (f0 * t).clamp(0.0, 1.0)));
        let s = ((fresnel(hv, eta) - f0) / (1.0 - f0)).clamp(0.0, 1.0);
        let fss_remap = ((dielectric_fss(eta) - f0) / (1.0 - f0)).clamp(0.0, 1.0);
        let (ms, dk) = if multi { multiscatter(r, mu, f0t.map(|t| t + (1.0 - t) * fss_remap)) } else { (Rgb::splat(1.0), Rgb::splat(1.0)) };
        f = f + Rgb([0, 1, 2].map(|k| w[k] * lobe * (f0t[k] + (1.0 - f0t[k]) * s) * ms[k]));
        let sa = s_of(r, mu, f0.sqrt().sqrt());
        let albedo = Rgb([0, 1, 2].map(|k| dk[k] * (f0t[k] + (1.0 - f0t[k]) * sa))).max_component();
        w = w * (1.0 - albedo).clamp(0.0, 1.0);
    }
    f + Rgb([0, 1, 2].map(|k| w[k] * p.base_weight * p.base_color[k].max(0.0) / PI))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_are_their_definitions_and_cycles_values() {
        // The generated tables against their definitions recomputed here at a few nodes (the
        // same 512-point rule: equal to the 6 printed decimals, 5e-7).
        for (i, j) in [(0, 31), (16, 16), (31, 31), (5, 2), (31, 0)] {
            let want = e_node(node(i, E_N), node(j, E_N), 512);
            assert!((tables::E[j * E_N + i] - want).abs() < 5.1e-7, "E node ({i}, {j}): {} against {want}", tables::E[j * E_N + i]);
        }
        for (i, j, k) in [(8, 8, 7), (15, 3, 2), (2, 15, 12)] {
            let z = (k as f64 / 15.0).clamp(1e-4, 0.99);
            let want = s_node(node(i, S_N), node(j, S_N), z, 512);
            let got = tables::S[(k * S_N + j) * S_N + i];
            assert!((got - want).abs() < 5.1e-7, "S node ({i}, {j}, {k}): {got} against {want}");
        }
        // A mirror-smooth lobe reflects everything: E = E_avg = 1 at r = 1e-4 (the 512-point
        // rule's error there: measured 1e-6).
        let (e, avg) = e_of(0.0, 0.7);
        assert!((e - 1.0).abs() < 1e-4 && (avg - 1.0).abs() < 1e-4, "E and E_avg at r = 0: {e}, {avg}");
        // Cycles' own tables (computed by Monte Carlo in Blender's source, printed to 4 decimals
        // here): E(16/31, 16/31) = 0.8474, E(1, 1) = 0.3069, S(8/15, 8/15, 7/15) = 0.0347; 3e-4
        // covers their noise (about 1e-4) and the rounding (measured 1.2e-4 at most).
        let r = 16.0 / 31.0;
        for (got, want, what) in [
            (e_of(r, r).0, 0.8474, "E(16/31, 16/31)"),
            (e_of(1.0, 1.0).0, 0.3069, "E(1, 1)"),
            (s_of(8.0 / 15.0, 8.0 / 15.0, 7.0 / 15.0), 0.0347, "S(8/15, 8/15, 7/15)"),
        ] {
            assert!((got - want).abs() < 3e-4, "{what} = {got} against Cycles' {want}");
        }
    }

    #[test]
    fn f82_without_tint_is_schlick_and_its_mean_is_the_integral() {
        for (f0, c) in [(0.9, 0.3), (0.2, 0.05), (0.5, 1.0)] {
            let schlick = f0 + (1.0 - f0) * (1.0f64 - c).powi(5);
            assert!((f82(f0, 1.0, c) - schlick).abs() < 1e-15, "F82 untinted at {f0}, {c}");
        }
        for (f0, t) in [(0.9, 0.5), (0.3, 0.8)] {
            let n = 200_000;
            let mean: f64 = (0..n).map(|i| (i as f64 + 0.5) / n as f64).map(|c| 2.0 * c * f82(f0, t, c)).sum::<f64>() / n as f64;
            assert!((f82_mean(f0, t) - mean).abs() < 1e-9, "mean F82 of {f0}, tint {t}: {} against {mean}", f82_mean(f0, t));
        }
    }
}
